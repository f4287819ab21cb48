"""Expert demonstrations as Minari datasets (hdf5), built from episode buffers (no jax needed).

:func:`record_demos` rolls the certified expert out from initial poses drawn with a seeded
generator from the certificate's certified initial set; every episode is reset with its own seed
and ``options={"initial_pose": ...}``, both stored by Minari, so ``(seed, options, actions)``
replays it exactly in ``dataset.recover_environment()``. The environment spec embeds the
certificate's JSON document (no file path), so a dataset is self-contained: it recovers its
environment from any checkout. The dataset also stores the per-step ``infos``, the ``eval_env``
(the same environment without recording-only options), ``author`` and ``code_permalink`` (the
package version and git commit that recorded it). Episode metadata adds the initial pose, the
certificate's content hash, success and the final pose error. :func:`load_demos` returns flat
arrays for behaviour cloning. Datasets live under ``root`` (or ``$MINARI_DATASETS_PATH``, Minari's
default otherwise).
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import tempfile
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grasp_env import ENV_ID

#: Default ``author`` of recorded datasets.
AUTHOR = "certgrasp"


@dataclass(frozen=True)
class BCArrays:
    """Transitions of a dataset as arrays: ``observations[i]`` was answered by ``actions[i]``."""

    observations: np.ndarray  # (M, obs_dim) float32
    actions: np.ndarray  # (M, N, 2) float32
    episode_ids: np.ndarray  # (M,) int
    next_observations: np.ndarray
    terminals: np.ndarray  # (M,) bool


@contextmanager
def dataset_root(root: str | Path | None):
    """Temporarily point ``MINARI_DATASETS_PATH`` at ``root`` (no change when None)."""
    if root is None:
        yield
        return
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(root).resolve())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def record_demos(
    certificate: Any,
    dataset_id: str,
    episodes: int,
    seed: int = 0,
    root: str | Path | None = None,
    env_kwargs: dict | None = None,
    progress: bool = False,
    author: str = AUTHOR,
    env_id: str = ENV_ID,
) -> Any:
    """Record ``episodes`` expert rollouts into a new Minari dataset; returns the ``MinariDataset``.

    ``env_id`` is the registered id the episodes run in (its version's physics; stored in the
    dataset's environment spec, default :data:`grasp_env.ENV_ID`).

    ``certificate`` is a certified certificate or the path of its JSON file (loaded and checked).

    ``env_kwargs`` override environment options while recording (e.g. ``success_rest_steps``);
    the dataset's ``eval_env`` is the environment without them.
    """
    import minari
    from minari.data_collector import EpisodeBuffer
    from tqdm import tqdm

    import grasp_env  # noqa: F401
    from agents.expert import CertifiedExpert
    from agents.plan_library import load_checked
    from agents.simulate import sample_initial_poses

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    cert = certificate if hasattr(certificate, "waypoints") else load_checked(Path(certificate))
    base = {
        "certificate": cert.to_json(indent=None),  # embedded: the spec holds no file path
        "shape": cert.shape.to_dict(),
        "n_fingers": cert.n_fingers,
        "finger_radius": cert.finger_radius,
        "open_hand_margin": 0.0,
    }
    env = _make(env_id, {**base, **(env_kwargs or {})})
    eval_env = _make(env_id, base)  # the dataset's eval_env: without the recording-only options
    eval_spec = eval_env.spec
    eval_env.close()
    expert = CertifiedExpert(cert, env)
    rng = np.random.default_rng(seed)
    poses = sample_initial_poses(
        cert.initial_set, rng, episodes, cert.shape, np.asarray(cert.waypoints[0]), cert.finger_radius
    )
    digest = cert.digest()
    buffers, metas = [], []
    for i, pose in enumerate(tqdm(poses, desc=f"demos {dataset_id}", unit="episode", disable=not progress)):
        ep_seed = seed + i
        options = {"initial_pose": [float(v) for v in pose]}
        obs, info = env.reset(seed=ep_seed, options=options)
        observations, actions, rewards, terms, truncs, infos = [obs], [], [], [], [], [info]
        done = False
        while not done:
            action = expert.act(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            infos.append(info)
            observations.append(obs)
            actions.append(action)
            rewards.append(float(reward))
            terms.append(bool(terminated))
            truncs.append(bool(truncated))
            done = terminated or truncated
        buffers.append(
            EpisodeBuffer(
                id=i,
                seed=ep_seed,
                options=options,
                observations=np.stack(observations),
                actions=np.stack(actions),
                rewards=rewards,
                terminations=terms,
                truncations=truncs,
                infos=_stack_infos(infos),
            )
        )
        metas.append(
            {
                "initial_pose": np.asarray(pose, dtype=float),
                "certificate_sha256": digest,
                "success": bool(info["is_success"]),
                "final_error_mm": 1e3 * float(info["translation_error"]),
                "final_error_deg": math.degrees(float(info["rotation_error"])),
            }
        )
    with dataset_root(root):
        datasets = minari.storage.get_dataset_path()  # the root directory of every dataset
    final = datasets / dataset_id
    if final.exists():
        raise FileExistsError(f"a Minari dataset {dataset_id!r} already exists at {final}")
    # Written under a staging root next to the final one and moved in by one rename: a reader (or a
    # crash mid-write) never sees a partial dataset under the final id.
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=datasets))
    try:
        with dataset_root(staging), warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*author_email.*")
            staged = minari.create_dataset_from_buffers(
                dataset_id,
                buffers,
                env=env.spec,
                eval_env=eval_spec,
                algorithm_name="certgrasp certified expert",
                author=author,
                code_permalink=code_reference(),
                description=f"Certified-expert rollouts, {cert.shape.name!r} ({cert.n_fingers} fingers) "
                f"from the certified initial set; certificate sha256 {digest}",
                data_format="hdf5",
            )
            staged.storage.update_episode_metadata(metas, range(len(metas)))
            del staged
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging / dataset_id, final)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    ds = load_dataset(dataset_id, root)
    env.close()
    return ds


def _make(env_id: str, kwargs: dict[str, Any]) -> Any:
    """``gym.make`` with the TimeLimit at the environment's own episode length (stored in the spec)."""
    import gymnasium as gym

    from grasp_env.config import EnvConfig

    steps = int(kwargs.get("episode_steps", EnvConfig().episode_steps))
    return gym.make(env_id, max_episode_steps=steps, **kwargs)


def _stack_infos(infos: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-step info dicts (reset included) -> one dict of stacked arrays, nested dicts recursively."""
    first = infos[0]
    return {
        k: _stack_infos([d[k] for d in infos])
        if isinstance(first[k], dict)
        else np.asarray([d[k] for d in infos])
        for k in first
    }


def code_reference() -> str:
    """``certgrasp VERSION`` and the git commit of the recording checkout (``-dirty``: local changes)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        ref = f"certgrasp {version('certgrasp')}"
    except PackageNotFoundError:
        ref = "certgrasp"
    try:
        sha = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=40"],
            cwd=Path(__file__).parent, capture_output=True, text=True,
            timeout=10, check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ref
    return f"{ref}, git commit {sha}" if sha else ref


def load_dataset(dataset_id: str, root: str | Path | None = None) -> Any:
    """``minari.load_dataset`` under ``root``."""
    import minari

    with dataset_root(root):
        return minari.load_dataset(dataset_id)


def episode_metadata(dataset: Any) -> list[dict[str, Any]]:
    """Per-episode metadata (Minari's seed/options plus ours), in episode order."""
    return list(dataset.storage.get_episode_metadata(range(dataset.total_episodes)))


def load_demos(dataset_id: str, root: str | Path | None = None, only_success: bool = False) -> BCArrays:
    """All transitions of a dataset as arrays for behaviour cloning."""
    ds = load_dataset(dataset_id, root)
    metas = episode_metadata(ds)
    obs, nxt, act, ids, term = [], [], [], [], []
    for ep, meta in zip(ds.iterate_episodes(), metas, strict=True):
        if only_success and not bool(meta.get("success", False)):
            continue
        o = np.asarray(ep.observations)
        obs.append(o[:-1])
        nxt.append(o[1:])
        act.append(np.asarray(ep.actions))
        ids.append(np.full(len(ep.actions), ep.id))
        term.append(np.asarray(ep.terminations, dtype=bool))
    if not obs:
        raise ValueError(f"dataset {dataset_id!r} has no episodes to load")
    return BCArrays(
        np.concatenate(obs).astype(np.float32),
        np.concatenate(act).astype(np.float32),
        np.concatenate(ids),
        np.concatenate(nxt).astype(np.float32),
        np.concatenate(term),
    )


def replay_episode(dataset: Any, episode: Any, meta: dict[str, Any], env: Any = None) -> np.ndarray:
    """Replay a stored episode's actions from its stored seed and options; returns the observations."""
    env = env or dataset.recover_environment()
    options = meta.get("options") or {}
    options = {k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v) for k, v in options.items()}
    obs, _ = env.reset(seed=int(meta["seed"]), options=options)
    out = [obs]
    for a in np.asarray(episode.actions):
        obs, *_ = env.step(a)
        out.append(obs)
    return np.stack(out)
