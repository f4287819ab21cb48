"""Minari round trip: a rollout with its infos stored as a dataset and recovered (no jax needed)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401

minari = pytest.importorskip("minari")
pytest.importorskip("h5py")


def _stack(dicts: list[dict]) -> dict:
    """Per-step info dicts -> one dict of stacked arrays (nested dicts recursively)."""
    first = dicts[0]
    return {k: _stack([d[k] for d in dicts]) if isinstance(first[k], dict)
            else np.asarray([d[k] for d in dicts]) for k in first}


def test_rollout_round_trips_through_a_minari_dataset(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    from minari.data_collector import EpisodeBuffer

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    env = gym.make("grasp_env/SensorlessGraspEasy-v0", obs_type="state", reward_mode="dense",
                   episode_steps=20)
    env.action_space.seed(0)
    obs, info = env.reset(seed=11)
    observations, actions, rewards, terms, truncs, infos = [obs], [], [], [], [], [info]
    done = False
    while not done:
        a = env.action_space.sample()
        obs, r, te, tr, info = env.step(a)
        observations.append(obs), actions.append(a), rewards.append(r), terms.append(te), truncs.append(tr)
        infos.append(info)
        done = te or tr
    buffer = EpisodeBuffer(id=0, seed=11, observations=np.asarray(observations), actions=np.asarray(actions),
                           rewards=np.asarray(rewards), terminations=np.asarray(terms),
                           truncations=np.asarray(truncs), infos=_stack(infos))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Minari warns about the optional metadata left out here
        minari.create_dataset_from_buffers("grasp_env/easy/test-v0", [buffer], env=env.spec,
                                           algorithm_name="random", data_format="hdf5")
    ds = minari.load_dataset("grasp_env/easy/test-v0")
    ep = next(ds.iterate_episodes())
    np.testing.assert_array_equal(ep.observations, np.asarray(observations))
    np.testing.assert_array_equal(ep.infos["object_pose"], np.asarray([i["object_pose"] for i in infos]))
    assert set(ep.infos["reward_terms"]) == {"success", "pose_cost"}
    recovered = ds.recover_environment()
    assert recovered.spec.id == "grasp_env/SensorlessGraspEasy-v0"
    np.testing.assert_array_equal(recovered.reset(seed=11)[0], observations[0])
