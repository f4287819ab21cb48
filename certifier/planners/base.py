"""The planner interface: planners propose candidate plans, the independent verifier judges them.

``Planner.propose(shape, request)`` returns a generator of :class:`Candidate` plans. The search
(:mod:`certifier.search`) verifies every candidate and sends the verifier's
:class:`~certifier.verify.types.PlanResult` back into the generator (``generator.send(result)``),
so a planner may use the verdicts and witnesses of its earlier candidates (bisection, repair);
planners that do not need feedback simply ignore the value their ``yield`` returns. Nothing a
planner says is a certificate: only the verifier's three CERTIFIED verdicts are.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from certifier.constants import DEFAULTS
from certifier.geometry import Shape
from certifier.uncertainty import Uncertainty


@dataclass(frozen=True)
class PlanRequest:
    """What the user asks for: finger count and radius, and optionally the uncertainty to cover."""

    n_fingers: int = DEFAULTS.n_fingers
    finger_radius: float = DEFAULTS.finger_radius
    #: The box the certified initial set must contain (None: as large as found).
    uncertainty: Uncertainty | None = None
    #: HiGHS seconds per trajectory-MIP solve (for the planners that solve one).
    mip_time_limit: float = 60.0

    def __post_init__(self) -> None:
        if self.n_fingers < 2:
            raise ValueError(f"n_fingers must be at least 2, got {self.n_fingers}")
        if not self.finger_radius >= 0:
            raise ValueError(f"finger_radius must be >= 0, got {self.finger_radius}")


@dataclass(frozen=True, eq=False)
class Candidate:
    """A plan to verify: waypoints (T+1, N, 2) and what the certificate records about its origin."""

    waypoints: np.ndarray
    planner: str
    params: dict[str, Any] = field(default_factory=dict)
    #: Per finger: (facet index, goal point) or None (a finger that ends clear of the object).
    goal_contacts: tuple[Any, ...] | None = None
    theta_schedule: tuple[float, ...] = ()
    limit_rule: str = "isolating"
    #: The verifier configuration a certificate of this plan (or of the plan it grew from) was
    #: certified with, e.g. a finer resolution; the search judges it at that resolution with its own
    #: wedge search (None: the search's configuration).
    verifier: Any = None

    def describe(self) -> str:
        """'planner(k=v, ...)'."""
        inner = ", ".join(f"{k}={_fmt(v)}" for k, v in self.params.items())
        return f"{self.planner}({inner})"


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


#: What ``propose`` returns: yields candidates, receives each one's PlanResult.
Proposals = Generator[Candidate, Any, None]


def capped(proposals: Proposals, limit: int) -> Proposals:
    """The first ``limit`` candidates of ``proposals``, each verifier result sent back into it; then
    ``proposals`` is closed (a planner's share of a search's candidates)."""
    if limit < 1:
        proposals.close()
        return
    try:
        candidate = next(proposals)
    except StopIteration:
        return
    for proposed in range(1, limit + 1):
        result = yield candidate
        if proposed == limit:
            break
        try:
            candidate = proposals.send(result)
        except StopIteration:
            return
    proposals.close()


class Planner(Protocol):
    """A source of candidate plans (see the module docstring)."""

    name: str

    def propose(self, shape: Shape, request: PlanRequest) -> Proposals:
        """Candidates for ``shape`` and ``request``, best guess first."""


class GivenPlans:
    """A planner of plans already at hand (a shipped certificate's waypoints, a user's file)."""

    name = "given"

    def __init__(self, plans: list[Candidate]) -> None:
        """The candidates are proposed as they are, in order."""
        self.plans = list(plans)

    def propose(self, shape: Shape, request: PlanRequest) -> Proposals:
        """Each plan whose finger count matches the request."""
        for c in self.plans:
            if np.asarray(c.waypoints).shape[1] == request.n_fingers:
                yield c
