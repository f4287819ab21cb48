"""PPO, SAC (stable-baselines3) and RecurrentPPO (sb3-contrib) on the sensorless-grasp environment,
trained the SB3 way.

:func:`train_ppo` (any algorithm of :data:`SB3_ALGOS`, ``PPOConfig.algo``) builds ``n_envs``
training environments with ``make_vec_env`` (``Monitor``, then
the history stack when ``history > 1``, then ``VecNormalize`` when the hyperparameters ask for
it) and trains with SB3's own machinery: ``progress_bar``, ``EvalCallback`` (the deterministic
policy on the same evaluation seeds every time, ``evaluations.npz``, and ``best_model.zip`` written
atomically by :class:`SaveBestModel`),
``CheckpointCallback`` (``checkpoints/``) and the SB3 logger writing ``progress.csv`` and
TensorBoard event files. Hyperparameters are a zoo entry (:mod:`agents.learn.hyperparams`).
:class:`SB3Agent` runs a trained model, with the same history stacking and observation
normalisation, through the common :class:`~agents.base.Agent` interface.
"""

from __future__ import annotations

import pickle
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize, VecTransposeImage

from agents.base import Agent
from agents.learn import single_threaded_torch
from agents.learn.asymmetric import AsymmetricActorCriticPolicy, pad_privileged
from agents.learn.history import HistoryBuffer, history_stack
from agents.learn.hyperparams import Hyperparams
from agents.learn.train import EVAL_SEED0
from certifier.jsonio import atomic_open, atomic_write_csv

#: Algorithms of ``certgrasp train`` trained through :func:`train_ppo` (``hyperparams/ALGO.yml``).
SB3_ALGOS = ("ppo", "sac", "recurrentppo")


def algo_class(algo: str) -> Any:
    """The SB3 class of ``algo`` (RecurrentPPO is imported from sb3-contrib only when asked for)."""
    if algo == "ppo":
        return PPO
    if algo == "sac":
        return SAC
    if algo == "recurrentppo":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    raise ValueError(f"unknown SB3 algorithm {algo!r}; use one of {', '.join(SB3_ALGOS)}")


def model_class(algo: str, hp: Hyperparams) -> Any:
    """The class trained for ``algo``: :class:`~agents.learn.hold.HoldStillSAC` when a SAC entry sets
    ``hold_prob`` (an exploration that sometimes holds still), else :func:`algo_class`; a
    ``hold_prob`` for another algorithm is a ``ValueError``. Its models load as plain SAC."""
    if "hold_prob" not in hp.algo_kwargs:
        return algo_class(algo)
    if algo != "sac":
        raise ValueError(f"hold_prob is a SAC exploration setting, not one of {algo!r}")
    from agents.learn.hold import HoldStillSAC

    return HoldStillSAC


#: File of the ``VecNormalize`` statistics next to a model trained with ``normalize``.
VECNORMALIZE_FILE = "vecnormalize.pkl"


@dataclass(frozen=True)
class PPOConfig:
    """Budget, evaluation and history of one run; the algorithm's hyperparameters are a zoo entry."""

    hyperparams: Hyperparams
    #: Environment steps (``None``: the entry's ``n_timesteps``).
    total_steps: int | None = None
    history: int = 1
    eval_every: int = 50_000
    eval_episodes: int = 20
    checkpoints: int = 4
    seed: int = 0
    #: One of :data:`SB3_ALGOS`.
    algo: str = "ppo"
    #: Reset seed of the periodic evaluations' episodes (every evaluation replays the same ones).
    eval_seed: int = EVAL_SEED0
    #: > 0: asymmetric actor-critic (PPO with ``MlpPolicy`` only): the last ``privileged_dims``
    #: observation entries are seen by the critic, not by the actor
    #: (:class:`~agents.learn.asymmetric.AsymmetricActorCriticPolicy`).
    privileged_dims: int = 0

    @property
    def steps(self) -> int:
        """The training budget in environment steps."""
        return self.hyperparams.n_timesteps if self.total_steps is None else self.total_steps


class ReseedEvalEnv(BaseCallback):
    """``callback_after_eval`` of the ``EvalCallback``: reseed its environment for the next evaluation.

    ``VecEnv.seed`` applies at the next ``reset``, which is how every evaluation starts, so every
    evaluation replays the same episodes.
    """

    def __init__(self, eval_env: VecEnv, seed: int) -> None:
        """Seeds ``eval_env`` now (for the first evaluation) and after each evaluation."""
        super().__init__()
        self.eval_env, self.seed = eval_env, seed
        eval_env.seed(seed)

    def _on_step(self) -> bool:
        self.eval_env.seed(self.seed)
        return True


class SaveBestModel(BaseCallback):
    """``callback_on_new_best`` of the ``EvalCallback``: write the new best model atomically.

    SB3's own ``best_model_save_path`` overwrites the previous best in place, so a crash during the
    write would lose it; this writes a temporary file and renames it over the old one.
    """

    def __init__(self, path: Path) -> None:
        """The best model goes to ``path`` (a ``.zip``)."""
        super().__init__()
        self.path = Path(path)

    def _on_step(self) -> bool:
        with atomic_open(self.path, "wb") as fh:
            self.model.save(fh)
        return True


class SB3Agent(Agent):
    """An SB3 model as an :class:`Agent`, stacking (and normalising) observations as in training."""

    def __init__(
        self, model: Any, n_fingers: int, history: int = 1, name: str = "ppo", normalizer: Any = None
    ) -> None:
        """``history`` must match the training wrapper; ``normalizer`` is its ``VecNormalize`` (or None)."""
        single_threaded_torch()
        self.model, self.n_fingers, self.history, self.name = model, n_fingers, history, name
        self.normalizer = normalizer
        self._buffer = HistoryBuffer(history)
        self._started = False
        self._state: Any = None  # the LSTM state of a recurrent policy (None for the others)
        #: entries an asymmetric policy's actor ignores, padded with NaN onto proprio observations
        self.privileged_dims = int(getattr(getattr(model, "policy", None), "privileged_dims", 0))
        space = getattr(model, "observation_space", None)
        self._model_dim = int(space.shape[-1]) if getattr(space, "shape", None) else 0

    def reset(self, seed: int | None = None) -> None:
        """Clear the history window (and a recurrent policy's state)."""
        self._started = False
        self._state = None

    def act(self, observation: Any) -> np.ndarray:
        """Deterministic action."""
        start = not self._started
        if self.history > 1:
            x = self._buffer.reset(observation) if start else self._buffer.push(observation)
        else:  # as the environment gives it (an image or a dict of pixel observations stays one)
            x = observation
        self._started = True
        if self.privileged_dims and np.shape(x)[-1] == self._model_dim - self.privileged_dims:
            x = pad_privileged(x, self.privileged_dims)
        if self.normalizer is not None:
            x = self.normalizer.normalize_obs(x)
            if isinstance(x, np.ndarray):
                x = x.astype(np.float32)
        a, self._state = self.model.predict(
            x, state=self._state, episode_start=np.array([start]), deterministic=True
        )
        return np.asarray(a, np.float32).reshape(self.n_fingers, 2)

    @classmethod
    def load(
        cls, path: str | Path, n_fingers: int, history: int, name: str = "ppo", algo: str = "ppo"
    ) -> SB3Agent:
        """Load a saved SB3 ``algo`` zip (and the ``vecnormalize.pkl`` next to it, if any)."""
        single_threaded_torch()
        path = Path(path)
        normalizer = None
        stats = path.parent / VECNORMALIZE_FILE
        if stats.is_file():
            with open(stats, "rb") as fh:
                normalizer = pickle.load(fh)
        return cls(algo_class(algo).load(str(path), device="cpu"), n_fingers, history, name, normalizer)


def evaluate_success(env: gym.Env, agent: Agent, seeds: list[int]) -> tuple[float, float]:
    """Success rate and mean return of ``agent`` over episodes reset with ``seeds`` (raw env)."""
    wins, returns = 0, []
    for s in seeds:
        obs, _ = env.reset(seed=s)
        agent.reset(s)
        total, done, info = 0.0, False, {}
        while not done:
            obs, r, te, tr, info = env.step(agent.act(obs))
            total += float(r)
            done = te or tr
        wins += bool(info.get("is_success", False))
        returns.append(total)
    return wins / len(seeds), float(np.mean(returns))


def _vec_env(make_env: Callable[[], gym.Env], n: int, history: int, seed: int) -> VecEnv:
    """``n`` environments (Monitor, then the history stack), stepped in one process."""
    return make_vec_env(
        make_env,
        n_envs=n,
        seed=seed,
        vec_env_cls=DummyVecEnv,
        wrapper_class=history_stack if history > 1 else None,
        wrapper_kwargs={"k": history} if history > 1 else None,
    )


def _has_channels_last_image(space: gym.Space) -> bool:
    """Whether ``space`` (or a subspace of a ``Dict``) is an (H, W, C) image, which SB3 transposes."""
    subspaces = space.spaces.values() if isinstance(space, gym.spaces.Dict) else (space,)
    return any(is_image_space(s) and not is_image_space_channels_first(s) for s in subspaces)


def learning_curve(out: Path) -> list[dict[str, float]]:
    """Rows (timesteps, eval_success, eval_return, eval_length) of the EvalCallback's ``evaluations.npz``."""
    path = out / "evaluations.npz"
    if not path.is_file():
        return []
    data = np.load(path)
    successes = data["successes"] if "successes" in data and len(data["successes"]) else None
    rows = []
    for i, t in enumerate(data["timesteps"]):
        rows.append(
            {
                "timesteps": int(t),
                "eval_success": float(np.mean(successes[i])) if successes is not None else float("nan"),
                "eval_return": float(np.mean(data["results"][i])),
                "eval_length": float(np.mean(data["ep_lengths"][i])),
            }
        )
    return rows


def sb3_policy(config: PPOConfig) -> tuple[Any, dict[str, Any]]:
    """The policy (a name or, for the asymmetric actor-critic and SAC with ``action_power`` in its
    ``policy_kwargs``, :class:`~agents.learn.power.PowerActionSACPolicy`, the class) and its keyword
    arguments."""
    hp = config.hyperparams
    if "action_power" in hp.policy_kwargs:  # SAC acting in a power-law action space
        if config.algo != "sac" or hp.policy != "MlpPolicy" or config.privileged_dims:
            raise ValueError("action_power needs SAC with MlpPolicy (no asymmetric critic), got "
                             f"{config.algo} with {hp.policy}")
        from agents.learn.power import PowerActionSACPolicy

        return PowerActionSACPolicy, dict(hp.policy_kwargs)
    if not config.privileged_dims:
        return hp.policy, dict(hp.policy_kwargs)
    if config.algo != "ppo" or hp.policy != "MlpPolicy":
        raise ValueError("the asymmetric actor-critic needs PPO with MlpPolicy, got "
                         f"{config.algo} with {hp.policy}")
    return AsymmetricActorCriticPolicy, {**hp.policy_kwargs, "privileged_dims": config.privileged_dims}


def train_ppo(
    make_env: Callable[[], gym.Env],
    n_fingers: int,
    config: PPOConfig,
    out_dir: str | Path,
    progress: bool = True,
    make_eval_env: Callable[[], gym.Env] | None = None,
    extra_callbacks: tuple[BaseCallback, ...] = (),
) -> tuple[SB3Agent, list[dict[str, float]], dict[str, Any]]:
    """Train ``config.algo``; writes to ``out_dir``: ``model.zip``, ``best_model.zip``, ``checkpoints/``,
    ``evaluations.npz``, ``progress.csv``, TensorBoard events, ``learning_curve.csv`` (and
    ``vecnormalize.pkl`` with ``normalize``).

    ``make_env()`` builds one raw training environment; ``make_eval_env()`` (default: ``make_env``)
    the environment of the periodic evaluation (success does not depend on the reward mode, so a
    cheap sparse-reward environment saves the oracle's cost).
    Returns the agent, the learning curve and a summary (wall time, environment steps, best model).
    """
    single_threaded_torch()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    hp = config.hyperparams
    env = _vec_env(make_env, hp.n_envs, config.history, config.seed)
    eval_env: VecEnv = _vec_env(make_eval_env or make_env, 1, config.history, config.eval_seed)
    if hp.normalize is not None:
        gamma = float(hp.algo_kwargs.get("gamma", 0.99))
        env = VecNormalize(env, gamma=gamma, **hp.normalize)
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False, **{
            k: v for k, v in hp.normalize.items() if k != "norm_reward"})
    normalized = env if isinstance(env, VecNormalize) else None
    if _has_channels_last_image(env.observation_space):
        # SB3 would transpose the training images only, and the EvalCallback's normalisation sync
        # then fails on the differently wrapped evaluation env: wrap both alike
        env, eval_env = VecTransposeImage(env), VecTransposeImage(eval_env)
    policy, policy_kwargs = sb3_policy(config)
    try:
        model = model_class(config.algo, hp)(policy, env, seed=config.seed, device="cpu", verbose=0,
                    policy_kwargs=policy_kwargs or None, **hp.algo_kwargs)
    except TypeError as exc:
        raise ValueError(f"{config.algo} hyperparameters: {exc}") from exc
    model.set_logger(configure(str(out), ["csv", "tensorboard"]))
    callbacks = [
        CheckpointCallback(
            save_freq=max(config.steps // max(config.checkpoints, 1) // hp.n_envs, 1),
            save_path=str(out / "checkpoints"),
            name_prefix="model",
            save_vecnormalize=hp.normalize is not None,
        ),
        EvalCallback(
            eval_env,
            n_eval_episodes=config.eval_episodes,
            eval_freq=max(config.eval_every // hp.n_envs, 1),
            callback_on_new_best=SaveBestModel(out / "best_model.zip"),
            log_path=str(out),
            deterministic=True,
            verbose=0,
            callback_after_eval=ReseedEvalEnv(eval_env, config.eval_seed),
        ),
        *extra_callbacks,
    ]
    t0 = time.time()
    model.learn(total_timesteps=config.steps, callback=callbacks, progress_bar=progress)
    wall = time.time() - t0
    with atomic_open(out / "model.zip", "wb") as fh:
        model.save(fh)
    normalizer = None
    if normalized is not None:
        with atomic_open(out / VECNORMALIZE_FILE, "wb") as fh:
            pickle.dump(normalized, fh)
        with open(out / VECNORMALIZE_FILE, "rb") as fh:
            normalizer = pickle.load(fh)
    env.close()
    eval_env.close()
    curve = learning_curve(out)
    if curve:
        atomic_write_csv(out / "learning_curve.csv", curve)
    summary = {
        "config": {**asdict(config), "hyperparams": asdict(hp)},
        "wall_seconds": wall,
        "env_steps": int(model.num_timesteps),
        "evaluations": len(curve),
        "best_eval_return": max((c["eval_return"] for c in curve), default=float("nan")),
        "eval_episodes": config.eval_episodes,
    }
    return SB3Agent(model, n_fingers, config.history, normalizer=normalizer), curve, summary
