"""Classic open-loop baselines: force closure, centroid closing, Goldberg squeeze, random."""

from agents.baselines.centroid import CentroidAgent
from agents.baselines.force_closure import ForceClosureAgent, ForceClosureConfig, best_grasp, ferrari_canny_q1
from agents.baselines.goldberg import GoldbergAgent, GoldbergConfig, squeeze_function, squeeze_plan
from agents.baselines.planned import PlannedAgent
from agents.baselines.random_agent import RandomAgent

__all__ = [
    "CentroidAgent",
    "ForceClosureAgent",
    "ForceClosureConfig",
    "GoldbergAgent",
    "GoldbergConfig",
    "PlannedAgent",
    "RandomAgent",
    "best_grasp",
    "ferrari_canny_q1",
    "squeeze_function",
    "squeeze_plan",
]
