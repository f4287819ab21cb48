"""Gymnasium / SB3 conformance of every registered id and obs type, vector envs, pickling, rendering."""

from __future__ import annotations

import json
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import grasp_env
from grasp_env.config import OBS_TYPES, EnvConfig

IDS = list(grasp_env.VARIANTS)


@pytest.mark.parametrize("env_id", grasp_env.VARIANT_IDS)
@pytest.mark.parametrize("obs_type", OBS_TYPES)
def test_check_env_gymnasium_and_sb3(env_id: str, obs_type: str) -> None:
    env = gym.make(env_id, obs_type=obs_type, render_mode="rgb_array")  # -v0: Gymnasium's "out of date"
    plain = gym.make(env_id, obs_type=obs_type)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        check_env(env.unwrapped)
        sb3_check_env(plain.unwrapped)
    env.close()


def test_registration_is_namespaced_versioned_and_json_serialisable() -> None:
    for env_id in IDS:
        spec = gym.spec(env_id)
        assert spec.namespace == "grasp_env" and spec.version == 0
        assert isinstance(spec.entry_point, str)
        json.loads(spec.to_json())  # Minari stores this
    env = gym.make(IDS[0], shape="square", obs_type="state", speed_limit=0.04)
    assert json.loads(env.spec.to_json())["kwargs"]["shape"] == "square"
    assert env.unwrapped.config.speed_limit == 0.04


def test_config_round_trips_through_json() -> None:
    cfg = EnvConfig(shape="L", n_fingers=4)
    assert EnvConfig(**json.loads(json.dumps(cfg.to_dict()))) == cfg


def test_spaces_dtypes_and_bounds() -> None:
    env = gym.make(IDS[0], obs_type="state")
    n = env.unwrapped.config.n_fingers
    assert env.action_space.shape == (n, 2) and env.action_space.dtype == np.float32
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (2 * n + 5,)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode: str) -> None:
    venv = gym.make_vec(IDS[1], num_envs=2, vectorization_mode=mode)
    try:
        obs, infos = venv.reset(seed=[1, 2])
        assert obs.shape == (2, *venv.single_observation_space.shape)
        assert not np.array_equal(infos["object_pose"][0], infos["object_pose"][1])
        for _ in range(3):
            obs, rew, term, trunc, infos = venv.step(venv.action_space.sample())
        assert obs.dtype == np.float32 and rew.shape == (2,)
    finally:
        venv.close()


def test_pickle_round_trip_continues_from_the_same_state() -> None:
    env = gym.make(IDS[0]).unwrapped
    env.reset(seed=3)
    action = np.full(env.action_space.shape, 0.5, np.float32)
    env.step(action)
    clone = pickle.loads(pickle.dumps(env))
    o1, r1, *_, i1 = env.step(action)
    o2, r2, *_, i2 = clone.step(action)
    np.testing.assert_allclose(o1, o2, atol=1e-6)  # warm starts are lost: close, not bit-identical
    np.testing.assert_allclose(i1["object_pose"], i2["object_pose"], atol=1e-6)
    a, _ = clone.reset(seed=3)
    b, _ = gym.make(IDS[0]).unwrapped.reset(seed=3)
    np.testing.assert_array_equal(a, b)


def test_rgb_array_frame_shows_object_and_fingers() -> None:
    env = gym.make(IDS[0], render_mode="rgb_array", render_size=200)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (200, 200, 3) and frame.dtype == np.uint8
    from grasp_env.render import PALETTE

    colours = {tuple(c) for c in frame.reshape(-1, 3)}
    assert PALETTE.object_fill in colours and PALETTE.finger in colours and PALETTE.goal_outline in colours
    frame2 = env.render()
    assert frame2 is not frame and np.array_equal(frame, frame2)
    assert env.unwrapped.render_mode == "rgb_array"


def test_pixel_observation_changes_when_fingers_move() -> None:
    env = gym.make(IDS[1], obs_type="pixels_proprio")
    obs, _ = env.reset(seed=0)
    obs2, *_ = env.step(np.ones(env.action_space.shape, np.float32))
    assert obs["pixels"].shape == (96, 96, 3)
    assert not np.array_equal(obs["pixels"], obs2["pixels"])
    assert not np.shares_memory(obs["agent_pos"], obs2["agent_pos"])


def test_human_mode_through_gymnasium_wrapper(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Gymnasium warns that it adds HumanRendering
        env = gym.make(IDS[1], render_mode="human", render_size=64)
    assert isinstance(env, gym.wrappers.HumanRendering)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()


def test_record_video(tmp_path) -> None:
    pytest.importorskip("moviepy")
    env = gym.make(IDS[1], render_mode="rgb_array", render_size=64)
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda e: True,
                                   disable_logger=True)
    env.reset(seed=0)
    for _ in range(5):
        env.step(env.action_space.sample())
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 0


def test_render_without_mode_warns_and_returns_none() -> None:
    env = gym.make(IDS[1]).unwrapped
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_close_twice_is_safe() -> None:
    env = gym.make(IDS[1], render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    env.close()
    env.close()
