"""Plan synthesis with the verifier as judge: planners propose, :mod:`certifier.search` verifies.

* :mod:`certifier.planners.base` — :class:`PlanRequest`, :class:`Candidate`, the :class:`Planner` protocol.
* :mod:`certifier.planners.goals` — goal grasps (the MIP's candidates, an existing plan's last waypoint).
* :mod:`certifier.planners.mip` — the trajectory MIP.
* :mod:`certifier.planners.funnel` — funnels straight onto a goal grasp from a bisected back-off.
* :mod:`certifier.planners.ring` — ring cages closing by radial squeezes onto a goal grasp.
* :mod:`certifier.planners.growth` — backward growth of a certified plan.
* :mod:`certifier.planners.startcage` — start cages whose caged component holds a requested box.
* :mod:`certifier.planners.cagefirst` — a start cage connected to a certified plan by staged moves.
* :mod:`certifier.planners.climb` — a certified plan's start walked outward one finger move at a time.
* :mod:`certifier.planners.warmstart` — goal grasps transferred from similar certified shapes.
"""

from certifier.planners.base import Candidate, GivenPlans, Planner, PlanRequest, Proposals
from certifier.planners.cagefirst import CageFirstOptions, CageFirstPlanner
from certifier.planners.climb import ClimbOptions, VolumeClimbPlanner
from certifier.planners.funnel import FunnelOptions, FunnelPlanner
from certifier.planners.goals import GoalGrasp, goal_grasps, goal_of_plan, mip_goal_grasps
from certifier.planners.growth import GrowthOptions, GrowthPlanner
from certifier.planners.mip import MipPlanner, MipSpec
from certifier.planners.ring import RingOptions, RingPlanner

__all__ = [
    "CageFirstOptions",
    "CageFirstPlanner",
    "Candidate",
    "ClimbOptions",
    "FunnelOptions",
    "FunnelPlanner",
    "GivenPlans",
    "GoalGrasp",
    "GrowthOptions",
    "GrowthPlanner",
    "MipPlanner",
    "MipSpec",
    "PlanRequest",
    "Planner",
    "Proposals",
    "RingOptions",
    "RingPlanner",
    "VolumeClimbPlanner",
    "goal_grasps",
    "goal_of_plan",
    "mip_goal_grasps",
]
