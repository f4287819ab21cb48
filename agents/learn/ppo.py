"""PPO (stable-baselines3) on the sensorless-grasp environment, every reward mode, optionally with history.

:func:`train_ppo` trains with a tqdm progress bar, evaluates the deterministic policy every
``eval_every`` environment steps on a fixed list of seeds (success rate and mean return), keeps
checkpoints, and writes the learning curve as CSV. :class:`SB3Agent` runs a trained model (with the
same history stacking) through the common :class:`~agents.base.Agent` interface.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv
from tqdm import tqdm

from agents.base import Agent
from agents.learn import single_threaded_torch
from agents.learn.history import HistoryBuffer, history_stack


@dataclass(frozen=True)
class PPOConfig:
    """Budget and hyper-parameters (SB3 defaults unless stated)."""

    total_steps: int = 1_000_000
    history: int = 1
    #: Environments stepped together (DummyVecEnv, one process): batches the policy's forward passes.
    n_envs: int = 8
    #: Rollout length per environment (n_envs * n_steps samples per update).
    n_steps: int = 256
    batch_size: int = 256
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    ent_coef: float = 0.0
    eval_every: int = 50_000
    eval_episodes: int = 20
    checkpoints: int = 4
    seed: int = 0


def wrap_env(env: gym.Env, history: int) -> gym.Env:
    """Monitor (episode returns) then history stacking when ``history > 1``."""
    env = Monitor(env)
    return history_stack(env, history) if history > 1 else env


class SB3Agent(Agent):
    """An SB3 model as an :class:`Agent`, stacking the observation history the model was trained with."""

    def __init__(self, model: Any, n_fingers: int, history: int = 1, name: str = "ppo") -> None:
        """``history`` must match the training wrapper."""
        single_threaded_torch()
        self.model, self.n_fingers, self.history, self.name = model, n_fingers, history, name
        self._buffer = HistoryBuffer(history)
        self._started = False

    def reset(self, seed: int | None = None) -> None:
        """Clear the history window."""
        self._started = False

    def act(self, observation: Any) -> np.ndarray:
        """Deterministic action."""
        x = self._buffer.push(observation) if self._started else self._buffer.reset(observation)
        self._started = True
        a, _ = self.model.predict(x, deterministic=True)
        return np.asarray(a, np.float32).reshape(self.n_fingers, 2)

    @classmethod
    def load(cls, path: str | Path, n_fingers: int, history: int, name: str = "ppo") -> SB3Agent:
        """Load a saved SB3 PPO zip."""
        single_threaded_torch()
        return cls(PPO.load(str(path), device="cpu"), n_fingers, history, name)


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


class _Progress(BaseCallback):
    """tqdm bar, periodic evaluation, checkpoints and the learning curve."""

    def __init__(
        self, cfg: PPOConfig, make_eval_env: Callable[[], gym.Env], n_fingers: int, out: Path, progress: bool
    ) -> None:
        super().__init__()
        self.cfg, self.make_eval_env, self.n_fingers, self.out = cfg, make_eval_env, n_fingers, out
        self.curve: list[dict[str, float]] = []
        self.progress = progress
        self._next_eval = cfg.eval_every
        self._next_ckpt = cfg.total_steps // max(cfg.checkpoints, 1)
        self._t0 = time.time()
        self._eval_env: gym.Env | None = None
        self._bar: tqdm | None = None

    def _on_training_start(self) -> None:
        self._bar = tqdm(total=self.cfg.total_steps, desc="ppo", unit="step", disable=not self.progress)
        self._eval_env = self.make_eval_env()
        self._evaluate()

    def _evaluate(self) -> None:
        agent = SB3Agent(self.model, self.n_fingers, self.cfg.history)
        seeds = list(range(10_000_000, 10_000_000 + self.cfg.eval_episodes))
        rate, ret = evaluate_success(self._eval_env, agent, seeds)
        self.curve.append(
            {
                "timesteps": int(self.num_timesteps),
                "wall_seconds": time.time() - self._t0,
                "eval_success": rate,
                "eval_return": ret,
            }
        )

    def _on_step(self) -> bool:
        if self._bar is not None:
            self._bar.update(self.num_timesteps - self._bar.n)
        if self.num_timesteps >= self._next_eval:
            self._next_eval += self.cfg.eval_every
            self._evaluate()
            if self._bar is not None:
                self._bar.set_postfix(success=self.curve[-1]["eval_success"])
        if self.num_timesteps >= self._next_ckpt:
            self._next_ckpt += self.cfg.total_steps // max(self.cfg.checkpoints, 1)
            self.model.save(str(self.out / f"checkpoint_{self.num_timesteps}.zip"))
        return True

    def _on_training_end(self) -> None:
        if self.curve[-1]["timesteps"] != self.num_timesteps:
            self._evaluate()
        if self._bar is not None:
            self._bar.close()


def train_ppo(
    make_env: Callable[[], gym.Env],
    n_fingers: int,
    config: PPOConfig,
    out_dir: str | Path,
    progress: bool = True,
    make_eval_env: Callable[[], gym.Env] | None = None,
) -> tuple[SB3Agent, list[dict[str, float]], dict[str, Any]]:
    """Train PPO; writes ``model.zip``, ``checkpoint_*.zip``, ``learning_curve.csv`` to ``out_dir``.

    ``make_env()`` builds one raw training environment; ``make_eval_env()`` (default: ``make_env``)
    the environment of the periodic evaluation (success does not depend on the reward mode, so a
    cheap sparse-reward environment saves the oracle's cost).
    Returns the agent, the learning curve and a summary (wall time, environment steps, final success).
    """
    single_threaded_torch()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env = DummyVecEnv([lambda: wrap_env(make_env(), config.history) for _ in range(config.n_envs)])
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=config.n_steps,
        batch_size=config.batch_size,
        n_epochs=config.n_epochs,
        learning_rate=config.learning_rate,
        gamma=config.gamma,
        ent_coef=config.ent_coef,
        seed=config.seed,
        device="cpu",
        verbose=0,
    )
    cb = _Progress(config, make_eval_env or make_env, n_fingers, out, progress)
    t0 = time.time()
    model.learn(total_timesteps=config.total_steps, callback=cb)
    wall = time.time() - t0
    model.save(str(out / "model.zip"))
    with open(out / "learning_curve.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(cb.curve[0]))
        w.writeheader()
        w.writerows(cb.curve)
    summary = {
        "config": asdict(config),
        "wall_seconds": wall,
        "env_steps": int(model.num_timesteps),
        "final_eval_success": cb.curve[-1]["eval_success"],
        "eval_episodes": config.eval_episodes,
    }
    return SB3Agent(model, n_fingers, config.history), cb.curve, summary
