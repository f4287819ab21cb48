"""Every agent of the comparison by name, built for one shape, its certificate and an evaluation pose set.

Names: ``expert`` (certified plan), the classic baselines ``force_closure``, ``centroid``,
``goldberg``, ``random``, and learned agents loaded from a models directory laid out by
``python -m scripts.train_all`` / ``certgrasp train``: ``MODELS/SHAPE/NAME/`` holding ``policy.pt`` (BC,
DAgger) or ``model.zip`` (PPO, SAC, RecurrentPPO) plus ``train.json`` (with the content hash of the
certificate the agent learned from: a model is used only with that certificate). Learned names are ``bc``,
``dagger`` and ``ALGO-REWARD[-hK][-residual][-curriculum][-shaped][-goalcost][-OBS]``
(``agents.learn.train.TrainSpec.name``; ALGO ppo, sac or recurrentppo, hK a history of K
observations, OBS an observation type other than proprio, which the agent is then run on); a
residual agent is rebuilt on the certified expert of the evaluated environment.

Each agent also says where its fingers start: ``"certificate"`` (the certificate's first waypoints,
as in the demonstrations and in training) or ``"open_hand"`` (the environment's open hand around
the evaluated pose set, for the classic baselines, which plan their own approach).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.base import Agent
from certifier.geometry import Shape
from grasp_env.config import EnvConfig

CLASSIC = ("force_closure", "centroid", "goldberg", "random")
#: Name prefixes of agents trained by reinforcement learning (``agents.learn.ppo.SB3_ALGOS``).
RL_PREFIXES = ("ppo-", "sac-", "recurrentppo-")
REWARDS = ("sparse", "dense", "certificate", "tracking")


@dataclass(frozen=True)
class AgentContext:
    """What a builder needs: shape, certificate, env configs of both starts, pose-set θ half-width, models."""

    shape: Shape
    shape_name: str
    certificate: Any
    cert_config: EnvConfig
    open_config: EnvConfig
    theta_half_width: float
    models_dir: Path
    seed: int = 0


def model_dir(models_dir: str | Path, shape_name: str, agent: str) -> Path:
    """Directory of a learned agent's files."""
    return Path(models_dir) / shape_name.replace(":", "_") / agent


def is_learned(name: str) -> bool:
    """Whether ``name`` is a learned agent (loaded from the models directory)."""
    return name in ("bc", "dagger") or name.startswith(RL_PREFIXES)


def start_of(name: str) -> str:
    """``"open_hand"`` for the classic baselines, ``"certificate"`` otherwise."""
    return "open_hand" if name in CLASSIC else "certificate"


def model_unavailable(name: str, ctx: AgentContext) -> str | None:
    """Why the learned agent ``name`` cannot run in ``ctx`` (None when it can, or when ``name`` is not
    learned): no trained model for the shape, a model trained on another certificate than
    ``ctx.certificate`` (its ``train.json`` records the content hash of the certificate it learned
    from; a policy trained on one plan's start and trajectory is not the agent of another plan), or
    one trained with another episode length than ``ctx.cert_config`` (the observation ends with the
    elapsed fraction ``step / episode_steps``, so another length shows the policy other states), or
    one trained on another environment version's physics than ``ctx.cert_config`` has (its
    ``train.json``'s ``spec.env_version``; results of two physics are never mixed)."""
    if not is_learned(name):
        return None
    meta_path = model_dir(ctx.models_dir, ctx.shape_name, name) / "train.json"
    if not meta_path.is_file():
        return "no trained model"
    meta = json.loads(meta_path.read_text())
    trained_steps = (meta.get("spec") or {}).get("episode_steps")
    if trained_steps is not None and int(trained_steps) != ctx.cert_config.episode_steps:
        return (f"trained with {trained_steps}-step episodes, evaluated with {ctx.cert_config.episode_steps} "
                f"(the observation's elapsed fraction would differ): evaluate it with --episode-steps "
                f"{trained_steps}")
    stored = meta.get("certificate_digest")
    if stored is None:
        return "its train.json records no certificate (trained before plans were recorded): retrain it"
    want = ctx.certificate.digest()
    if stored != want:
        return (f"trained on another certificate ({stored[:12]}, evaluated plan {want[:12]}): retrain it "
                "on this plan")
    from agents.learn.train import trained_env_version
    from grasp_env import physics_of, version_of

    trained_version = trained_env_version(meta)
    physics = physics_of(trained_version).overrides()
    if any(getattr(ctx.cert_config, k) != v for k, v in physics.items()):
        evaluated = version_of(ctx.cert_config)
        where = f"the -{evaluated} physics" if evaluated else "physics of no environment version"
        retrain = f"retrain it with --env-version {evaluated} or " if evaluated else ""
        return (f"trained on the -{trained_version} physics, evaluated on {where}: {retrain}evaluate it "
                f"with --env-version {trained_version}")
    return None


def trained_env_options(name: str, ctx: AgentContext) -> dict[str, Any]:
    """Environment options a learned agent ``name`` must be run with beyond ``ctx``'s configuration:
    the observation it was trained on (``obs_type``, ``obs_size``, from its ``train.json``; none for
    models trained on the default proprio observation, and for agents not learned or not trained)."""
    if not is_learned(name):
        return {}
    meta_path = model_dir(ctx.models_dir, ctx.shape_name, name) / "train.json"
    if not meta_path.is_file():
        return {}
    from agents.learn.train import trained_obs_kwargs

    return trained_obs_kwargs(json.loads(meta_path.read_text()))


def build_agent(name: str, ctx: AgentContext) -> Agent | None:
    """The agent ``name`` for ``ctx``; ``None`` when a learned agent cannot run here
    (:func:`model_unavailable`)."""
    from agents.baselines import CentroidAgent, ForceClosureAgent, GoldbergAgent, RandomAgent

    if name == "expert":
        from agents.expert import CertifiedExpert

        return CertifiedExpert(ctx.certificate, ctx.cert_config)
    if name == "force_closure":
        return ForceClosureAgent(ctx.shape, ctx.open_config)
    if name == "centroid":
        return CentroidAgent(ctx.shape, ctx.open_config)
    if name == "goldberg":
        return GoldbergAgent(ctx.shape, ctx.open_config, ctx.theta_half_width)
    if name == "random":
        return RandomAgent(ctx.open_config.n_fingers, ctx.seed)
    if not is_learned(name):
        raise ValueError(
            f"unknown agent {name!r}; known: expert, {', '.join(CLASSIC)}, bc, dagger, "
            f"ppo|sac|recurrentppo-REWARD[-hK][-residual][-curriculum][-shaped] with REWARD in {REWARDS}"
        )
    if model_unavailable(name, ctx) is not None:
        return None
    d = model_dir(ctx.models_dir, ctx.shape_name, name)
    meta = json.loads((d / "train.json").read_text())
    n = ctx.cert_config.n_fingers
    if name in ("bc", "dagger"):
        from agents.learn.policy import TorchPolicyAgent

        agent = TorchPolicyAgent.load(d / "policy.pt")
    else:
        from agents.learn.ppo import SB3Agent

        spec = meta.get("spec", {})
        agent = SB3Agent.load(d / "model.zip", n, int(meta["history"]), name, spec.get("algo", "ppo"))
        if float(spec.get("residual", 0.0)) > 0:
            from agents.expert import CertifiedExpert
            from agents.learn.wrappers import ResidualAgent

            expert = CertifiedExpert(ctx.certificate, ctx.cert_config)
            agent = ResidualAgent(agent, expert, float(spec["residual"]), name)
    agent.name = name
    return agent


def parse_ppo_name(name: str) -> tuple[str, int]:
    """``ppo-REWARD[-hK]`` -> (reward mode, history length)."""
    parts = name.split("-")
    if len(parts) not in (2, 3) or parts[0] != "ppo" or parts[1] not in REWARDS:
        raise ValueError(
            f"PPO agent names are ppo-REWARD or ppo-REWARD-hK with REWARD in {REWARDS}, got {name!r}"
        )
    history = 1
    if len(parts) == 3:
        if not (parts[2].startswith("h") and parts[2][1:].isdigit() and int(parts[2][1:]) >= 1):
            raise ValueError(f"history suffix must be hK with K >= 1, got {parts[2]!r}")
        history = int(parts[2][1:])
    return parts[1], history
