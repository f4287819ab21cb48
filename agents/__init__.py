"""Agents for the grasping environment: the certified expert, classic baselines, learners, evaluation.

The public API, imported on first use (``import agents`` loads neither torch nor the simulator)::

    from agents import CertifiedExpert, expert_env, baselines

``agents.learn`` (BC, DAgger, PPO; needs the ``learn`` extra), ``agents.evaluate`` (the comparison
harness) and ``agents.datasets`` (Minari demonstrations) are imported from their modules.
"""

from certifier._lazy import lazy_package

lazy_package(__name__, {
    "CertifiedExpert": "agents.expert",
    "expert_env": "agents.plan_library",
    "get_plan": "agents.plan_library",
}, submodules=("baselines",))
