"""The search for the largest certified set, with the independent verifier as the objective.

:func:`search` runs the planners' candidates through :func:`certifier.verify.verify_plan` (with the
adversarial wedge search of :class:`certifier.certify.CertifyOptions`), sends each result back to
its planner (:mod:`certifier.planners.base`), and keeps the best *certified* plan: the one whose
certified initial set contains the requested uncertainty, else the largest by volume. Then it grows
the best plan backwards (:class:`certifier.planners.growth.GrowthPlanner`) while that enlarges the
set or until the request is met, and, when ``SearchOptions.climb`` is set (off by default: it gave
no larger set at the budgets measured, docs/sets.md), last climbs the static caged volume from the
best plan's start one finger move at a time (:class:`certifier.planners.climb.VolumeClimbPlanner`,
the verifier bisecting how much of each walk certifies). The phases share the budget: the growth
and the climb each have a share reserved (``SearchOptions.growth_share``, ``climb_share``), the
planners stop at the rest, and what an earlier phase leaves unused goes to the next. The budget is a
wall-clock limit and a candidate count, checked between verifications, and a limit on each
verification (:class:`certifier.verify.limits.VerificationLimit`: ``candidate_work`` work units and
``candidate_seconds``, the latter clipped to what is left of the current phase), so no single
verification runs past its phase (a slow planner candidate cannot eat the growth's and the climb's
shares); a verification stopped by its limit is an UNKNOWN trial like any other non-certified one
(its reason names the limit), sent back to its planner, and the search goes on or stops with the
best certificate found so far. When the growth of the best plan finds nothing larger, the search
grows the next largest certified plan of another goal grasp or funnel lane
(``SearchOptions.growth_seeds``). Every certificate it returns
carries only the verifier's verdicts: a plan is certified here exactly when all three are
CERTIFIED. A candidate identical to one verified
before (two planner rules can give the same plan) gets the earlier verdict without a second run. A
candidate that carries a verifier configuration (a shipped certificate proved at a finer
resolution, and the plans grown from it) is judged at that resolution, with the search's wedge
search, and its certificate records that configuration.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from certifier.certificate import VERIFIER_CONFIG_NOTE, Certificate, unverified_verdicts
from certifier.constants import DEFAULTS
from certifier.geometry import Shape
from certifier.geometry.symmetry import symmetry_group
from certifier.planners.base import Candidate, Planner, PlanRequest
from certifier.planners.climb import ClimbOptions, VolumeClimbPlanner, static_volume
from certifier.planners.goals import GoalGrasp
from certifier.planners.growth import GrowthOptions, GrowthPlanner
from certifier.uncertainty import SetSize, coverage_gap, set_size
from certifier.verify import VerifierConfig, verify_plan
from certifier.verify.limits import VerificationLimit
from certifier.verify.types import PlanResult

#: Shortest time limit (seconds) a verification is started with (when the phase is nearly spent).
MIN_CANDIDATE_SECONDS = 0.01


@dataclass(frozen=True)
class SearchOptions:
    """Budget and judge of one search."""

    #: Wall-clock seconds; checked between verifications, and no verification runs past it.
    #: ``math.inf``: none, so that the candidate count and the work limit bound the search and its
    #: result does not depend on the machine's speed (unless a single verification reaches
    #: ``candidate_seconds``, the guard).
    time_budget: float = 600.0
    #: Work units (:class:`certifier.verify.limits.WorkCosts`) one candidate's verification may use;
    #: past it the candidate is UNKNOWN. Deterministic: it does not depend on the machine's speed.
    candidate_work: float = DEFAULTS.search_candidate_work
    #: Wall-clock seconds one candidate's verification may take (the guard against what the work
    #: count misses; also clipped to what is left of the current phase of the budget).
    candidate_seconds: float = DEFAULTS.search_candidate_seconds
    #: Most candidates verified; most are refuted in under a second (an escape at the first
    #: waypoint), so the time budget is what normally limits the search.
    max_candidates: int = 200
    #: Grow the best certified plan backwards after the planners.
    grow: bool = True
    #: Share of the time budget and of the candidates reserved for the growth (the planners stop
    #: at what the growth and the climb leave).
    growth_share: float = 0.4
    growth: GrowthOptions = GrowthOptions()
    #: Climb the best certified plan's start after the growth (:mod:`certifier.planners.climb`); off
    #: by default (no larger set in the A/B runs of docs/sets.md, section "The climb in the search").
    climb: bool = False
    #: Share of the time budget and of the candidates reserved for the climb (the last phase).
    climb_share: float = 0.2
    #: The climb's moves: walks of one move (a walk cut by the phase's end is never judged, and each
    #: move of a walk ranks every single-finger move by static caged volumes, so a short phase must
    #: not spend itself walking), four directions per finger, four rounds, then verified single moves.
    climb_options: ClimbOptions = ClimbOptions(directions=4, max_walk=1, rounds=4)
    #: Certified plans the growth starts from, largest first: when the growth of one stops without
    #: a larger set than the best so far, the next one is grown (the planners' best certified plan
    #: per goal grasp and funnel lane, :func:`_growth_seeds`), while the growth's budget lasts.
    growth_seeds: int = 3
    #: Stop at the first certified plan containing the request (else keep maximising the volume).
    stop_at_request: bool = True
    #: The verifier configuration (None: the default one with certify's wedge search).
    verifier: VerifierConfig | None = None

    def __post_init__(self) -> None:
        if self.growth_seeds < 1:
            raise ValueError(f"SearchOptions: growth_seeds must be >= 1, got {self.growth_seeds}")
        for name in ("time_budget", "candidate_work", "candidate_seconds"):
            v = getattr(self, name)
            if not v > 0:  # also rejects NaN
                raise ValueError(f"SearchOptions: {name} must be positive (math.inf for none), got {v!r}")
        for name in ("growth_share", "climb_share"):
            v = getattr(self, name)
            if not 0 <= v < 1:
                raise ValueError(f"SearchOptions: {name} must be in [0, 1), got {v!r}")
        if not sum(self.shares()) < 1:
            raise ValueError(f"SearchOptions: growth_share + climb_share must be below 1 (the planners "
                             f"need a share), got {self.growth_share!r} + {self.climb_share!r}")

    def shares(self) -> tuple[float, float]:
        """The shares of the budget reserved for the growth and the climb (0 for a phase switched off)."""
        return (self.growth_share if self.grow else 0.0, self.climb_share if self.climb else 0.0)

    def phase_ends(self) -> tuple[float, float, float]:
        """The fractions of the budget at which the planners', the growth's and the climb's phases end."""
        growth, climb = self.shares()
        return (1.0 - growth - climb, 1.0 - climb, 1.0)

    def candidate_limit(self, remaining: float) -> VerificationLimit:
        """The limit of one candidate's verification with ``remaining`` seconds left of its phase."""
        return VerificationLimit(
            seconds=max(min(self.candidate_seconds, remaining), MIN_CANDIDATE_SECONDS),
            work=self.candidate_work,
        )

    def judge_config(self) -> VerifierConfig:
        """The verifier configuration the search judges with."""
        if self.verifier is not None:
            return self.verifier
        from certifier.certify import CertifyOptions

        c = CertifyOptions()
        return VerifierConfig(
            wedge_search_poses=c.wedge_search_poses, wedge_search_drift=c.wedge_search_drift
        )


@dataclass(frozen=True)
class Trial:
    """One verified candidate."""

    candidate: str
    verdicts: dict[str, str]
    size: SetSize | None
    seconds: float
    reason: str
    #: Seconds since the search started when this verification finished (planning time included).
    elapsed: float = 0.0
    #: The verification was stopped by its limit (:class:`~certifier.verify.limits.VerificationLimit`):
    #: "time" or "work"; "" when it ran to its verdict.
    limit: str = ""
    #: Work units the verification spent (:class:`certifier.verify.limits.WorkCosts`; deterministic).
    work: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (``limit`` only when one was reached, so other trials keep their format)."""
        s = self.size
        extra = {"limit": self.limit} if self.limit else {}
        return {
            **extra,
            "candidate": self.candidate,
            "verdicts": self.verdicts,
            "seconds": round(self.seconds, 3),
            "elapsed": round(self.elapsed, 3),
            "work": round(self.work, 1),
            "reason": self.reason,
            "size": None
            if s is None
            else {"theta_range": list(s.theta_range), "box": s.box, "volume": s.volume},
        }


@dataclass(frozen=True)
class SearchResult:
    """The best certified plan found (None if none), whether it contains the request, and every trial."""

    certificate: Certificate | None
    satisfied: bool
    reason: str
    trials: tuple[Trial, ...] = ()
    seconds: float = 0.0
    best_size: SetSize | None = None
    #: What the planners and the phases report (the goal grasps searched, what the climb did).
    notes: tuple[str, ...] = ()

    @property
    def certified(self) -> bool:
        """True only with a verifier-certified certificate."""
        return self.certificate is not None and self.certificate.is_certified


@dataclass
class _State:
    best: tuple[Candidate, PlanResult] | None = None
    trials: list[Trial] = field(default_factory=list)
    stop: str = ""
    #: Every certified candidate, in order, with its set's volume.
    certified: list[tuple[Candidate, PlanResult, float]] = field(default_factory=list)


def search(
    shape: Shape,
    request: PlanRequest,
    planners: Sequence[Planner],
    options: SearchOptions = SearchOptions(),
    progress: bool = False,
) -> SearchResult:
    """Verify the planners' candidates, keep the best certified plan, grow it (module docstring)."""
    t0 = time.perf_counter()
    config = options.judge_config()
    st = _State()
    seen: dict[bytes, PlanResult] = {}

    ends = options.phase_ends()
    # (seconds, candidates) at which the current phase ends: the planners', the growth's, the climb's
    phase_end = [0.0, 0]

    def enter(fraction: float) -> None:
        """Start the phase that ends at ``fraction`` of the budget (with what earlier phases left)."""
        phase_end[:] = [options.time_budget * fraction, max(1, round(options.max_candidates * fraction))]
        st.stop = ""  # set again by out_of_budget() if this phase has nothing left either

    enter(ends[0])

    def out_of_budget() -> bool:
        if time.perf_counter() - t0 > phase_end[0]:
            st.stop = f"time budget of {options.time_budget:g} s spent"
        elif len(st.trials) >= phase_end[1]:
            st.stop = f"candidate budget of {options.max_candidates} spent"
        return bool(st.stop)

    def met() -> bool:
        return request.uncertainty is not None and st.best is not None and _contains(request, st.best[1])

    def run(planner: Planner) -> None:
        if out_of_budget():
            return
        if hasattr(planner, "deadline"):  # a planner that may work long between candidates (the MIP)
            planner.deadline = t0 + phase_end[0]
        gen = planner.propose(shape, request)
        try:
            cand = next(gen)
            while True:
                if out_of_budget() or (options.stop_at_request and met()):
                    return
                key = (
                    np.round(np.asarray(cand.waypoints, dtype=float), 9).tobytes()
                    + repr(_judge(cand, config)).encode()
                )
                if key in seen:  # the same plan from another rule: its verdict is known
                    cand = gen.send(seen[key])
                    continue
                t = time.perf_counter()
                limit = options.candidate_limit(phase_end[0] - (t - t0))  # the phase's end, not the budget's
                res = verify_plan(
                    shape, cand.waypoints, request.finger_radius, config=_judge(cand, config), limit=limit
                )
                seen[key] = res
                size = set_size(res.initial_set) if res.is_certified else None
                reason = "certified" if res.is_certified else res.failure_summary()
                verdicts = {k: v["verdict"] for k, v in res.verdicts().items()}
                now = time.perf_counter()
                hit = res.limit_kind if res.limit_reached else ""
                st.trials.append(
                    Trial(cand.describe(), verdicts, size, now - t, reason, now - t0, hit, res.work)
                )
                if progress:
                    print(
                        f"  [{time.perf_counter() - t0:6.1f} s] {cand.describe()}: "
                        f"{size.describe() if size else reason[:160]}",
                        flush=True,
                    )
                if res.is_certified and size is not None:
                    st.certified.append((cand, res, size.volume))
                if res.is_certified and _better(request, res, None if st.best is None else st.best[1]):
                    st.best = (cand, res)
                cand = gen.send(res)
        except StopIteration:
            return

    for planner in planners:
        run(planner)
        if st.stop or (options.stop_at_request and met()):
            break
    notes = [n for p in planners for n in getattr(p, "notes", ())]
    if options.grow and st.best is not None and not (options.stop_at_request and met()):
        enter(ends[1])
        seeds = _growth_seeds(st.certified, st.best)[: options.growth_seeds]
        current = (st.best[0], set_size(st.best[1].initial_set).volume)
        while current is not None and not st.stop and not (options.stop_at_request and met()):
            before = st.best
            run(GrowthPlanner(current[0], current[1], options.growth))
            if st.best is not before:  # a larger set: grow it again
                current = (st.best[0], set_size(st.best[1].initial_set).volume)
                continue
            seeds = [sd for sd in seeds if sd[0] is not current[0]]  # nothing larger: the next seed
            current = seeds.pop(0) if seeds else None
    if options.climb and st.best is not None and not (options.stop_at_request and met()):
        enter(ends[2])
        start = st.best
        if static_volume(shape, np.asarray(start[0].waypoints)[0], request.finger_radius,
                         _judge(start[0], config)) is None:
            notes.append("climb: not run (the best plan's first waypoint does not cage the nominal pose "
                         "statically)")
        else:
            climber = VolumeClimbPlanner([start[0]], options.climb_options)
            first = len(st.trials)
            run(climber)
            out_of_budget()  # a climb stopped by its deadline: say that the budget was spent
            notes.append(_climb_note(climber, start[1], st.best[1], len(st.trials) - first, st.stop))
    phases = "the planners, the growth and the climb" if options.climb else "the planners and the growth"
    return _result(shape, request, st, config, time.perf_counter() - t0, tuple(notes), phases)


def _climb_note(climber: VolumeClimbPlanner, start: PlanResult, best: PlanResult, trials: int,
                stop: str) -> str:
    """What the climb phase did: candidates verified, walks (moves, prefix certified), single moves
    kept, and the certified volume before and after."""
    walks = ", ".join(f"{lo}/{k}" for k, lo, _ in climber.rounds) or "none"
    before, after = (volume_mm2_rad(set_size(r.initial_set)) for r in (start, best))
    why = f"; stopped: {stop}" if stop else ""
    return (f"climb: {trials} candidates verified, walks (moves certified/walked) {walks}, "
            f"{climber.steps_taken} single moves kept; certified volume {before:.4g} -> {after:.4g} "
            f"mm²·rad{why}")


def _growth_seeds(
    certified: list[tuple[Candidate, PlanResult, float]], best: tuple[Candidate, PlanResult] | None
) -> list[tuple[Candidate, float]]:
    """The plans the growth may start from, the best first: the planners' largest certified plan per
    planner, goal grasp and funnel lane (the extra fingers' start), largest first."""
    top: dict[tuple[str, str, str], tuple[Candidate, float]] = {}
    for cand, _, vol in certified:
        key = (cand.planner, str(cand.params.get("goal")), str(cand.params.get("extra_start_mm")))
        if key not in top or vol > top[key][1]:
            top[key] = (cand, vol)
    out = sorted(top.values(), key=lambda cv: -cv[1])
    if best is not None:
        out = [cv for cv in out if cv[0] is best[0]] + [cv for cv in out if cv[0] is not best[0]]
    return out


def _judge(cand: Candidate, config: VerifierConfig) -> VerifierConfig:
    """The configuration ``cand`` is verified with: its own (a certificate's resolution) with the
    search's wedge search, else the search's."""
    if cand.verifier is None:
        return config
    return replace(
        cand.verifier,
        wedge_search_poses=config.wedge_search_poses,
        wedge_search_drift=config.wedge_search_drift,
        wedge_search_seed=config.wedge_search_seed,
    )


def _contains(request: PlanRequest, res: PlanResult) -> bool:
    return request.uncertainty is not None and request.uncertainty.contained_in(res.initial_set)


def _better(request: PlanRequest, res: PlanResult, old: PlanResult | None) -> bool:
    """Containing the request beats not containing it; then the larger volume."""
    if old is None:
        return True
    a, b = _contains(request, res), _contains(request, old)
    if a != b:
        return a
    return set_size(res.initial_set).volume > set_size(old.initial_set).volume


def _result(
    shape: Shape,
    request: PlanRequest,
    st: _State,
    config: VerifierConfig,
    seconds: float,
    notes: tuple[str, ...] = (),
    phases: str = "the planners and the growth",
) -> SearchResult:
    trials = tuple(st.trials)
    if st.best is None:
        why = st.stop or "every planner's candidates were exhausted"
        fails = [t.reason for t in trials]
        last = f"; last verdict: {fails[-1]}" if fails else "; no planner produced a candidate"
        goals = "".join(f"; {n}" for n in notes)
        return SearchResult(
            None,
            False,
            f"no certified plan among {len(trials)} candidates ({why}){last}{goals}",
            trials,
            seconds,
            notes=notes,
        )
    cand, res = st.best
    cert = certificate_of(shape, request, cand, res, _judge(cand, config), trials, seconds)
    size = set_size(res.initial_set)
    if request.uncertainty is None:
        why = f"largest certified set found: {size.describe()}"
        return SearchResult(cert, True, why, trials, seconds, size, notes)
    if _contains(request, res):
        why = f"the certified set contains the request {request.uncertainty.describe()}: {size.describe()}"
        return SearchResult(cert, True, why, trials, seconds, size, notes)
    gap = coverage_gap(request.uncertainty, res.initial_set)
    why = st.stop or f"{phases} found nothing larger"
    return SearchResult(
        cert,
        False,
        f"the largest certified set found ({size.describe()}) misses the request "
        f"{request.uncertainty.describe()}: {gap}; stopped because {why}",
        trials,
        seconds,
        size,
        notes,
    )


def certificate_of(
    shape: Shape,
    request: PlanRequest,
    cand: Candidate,
    res: PlanResult,
    config: VerifierConfig,
    trials: tuple[Trial, ...] = (),
    seconds: float = 0.0,
) -> Certificate:
    """The certificate of a verified candidate (its verdicts are the verifier's)."""
    n = request.n_fingers
    contacts = cand.goal_contacts if cand.goal_contacts is not None else (None,) * n
    cert = Certificate(
        shape=shape,
        n_fingers=n,
        finger_radius=request.finger_radius,
        waypoints=cand.waypoints,
        theta_schedule=cand.theta_schedule,
        goal_pose=(0.0, 0.0, 0.0),
        goal_contacts=tuple(contacts),
        limit_rule=cand.limit_rule,
        initial_set=None,
        verdicts=unverified_verdicts("not verified"),
        solver_stats={"search_seconds": round(seconds, 3), "trials": [t.to_dict() for t in trials]},
        notes={
            "planner": cand.describe(),
            VERIFIER_CONFIG_NOTE: asdict(config),
            # informational: every consumer re-derives the group from the shape
            "symmetry": symmetry_group(shape).to_dict(),
        },
    )
    return replace(cert.with_verification(res))


def volume_mm2_rad(size: SetSize | None) -> float:
    """A set's volume in mm²·rad (0 for none)."""
    return 0.0 if size is None else size.volume * 1e6


def default_planners(
    shape: Shape,
    request: PlanRequest,
    given: Sequence[Candidate] = (),
    ring_options: Any = None,
    goals: Iterable[GoalGrasp] = (),
) -> list[Planner]:
    """The search's planners, cheapest first: the given plans (e.g. a shipped certificate); with a
    requested box (not every orientation), cage-first connections from a start cage of the box to
    the given plans (:class:`certifier.planners.cagefirst.CageFirstPlanner`); funnels
    straight onto their goal grasps, then onto ``goals`` (e.g. a warm start's proposals, drawn one
    by one when the funnel reaches them), then onto the MIP's goal candidates, ring cages onto the
    same goals, then the trajectory MIP. The MIP's goal grasps are searched for only when the funnel
    asks past the goals before them (:class:`certifier.planners.goals.GoalSource`), so the search's
    budget covers them. ``ring_options``: the ring planner's
    :class:`~certifier.planners.ring.RingOptions` (None: its defaults)."""
    from certifier.errors import InfeasibleError
    from certifier.planners import (
        FunnelOptions,
        FunnelPlanner,
        GivenPlans,
        MipPlanner,
        RingPlanner,
        goal_of_plan,
    )
    from certifier.planners.goals import GoalSource

    given_goals = []
    for c in given:
        try:
            given_goals.append(goal_of_plan(shape, c.waypoints, request.finger_radius, c.planner))
        except InfeasibleError:
            continue
    # computed when the funnel first needs them, inside the search's budget (its deadline)
    funnel_options = FunnelOptions()
    source = GoalSource(shape, request.n_fingers, request.finger_radius,
                        itertools.chain(given_goals, goals), max_count=funnel_options.max_goals)
    funnel = FunnelPlanner(source, funnel_options)
    ring = RingPlanner(source) if ring_options is None else RingPlanner(source, ring_options)
    first: list[Planner] = [GivenPlans(list(given))]
    u = request.uncertainty
    if u is not None and not u.all_orientations and given:
        from certifier.planners.cagefirst import CageFirstPlanner

        first.append(CageFirstPlanner(list(given)))
    return [*first, funnel, ring, MipPlanner()]


def search_fingers(
    shape: Shape,
    request: PlanRequest,
    finger_counts: Sequence[int],
    given: Sequence[Candidate] = (),
    options: SearchOptions = SearchOptions(),
    progress: bool = False,
    warm_start: Callable[[Shape, int], Iterable[GoalGrasp]] | None = None,
) -> tuple[int, SearchResult]:
    """:func:`search` with :func:`default_planners` for each finger count in order; returns the first
    count whose certified set contains the request, else the count with the largest certified set.
    ``warm_start(shape, n_fingers)``: goal grasps the funnel tries before the MIP's (lazily)."""
    best: tuple[int, SearchResult] | None = None
    for n in finger_counts:
        req = replace(request, n_fingers=n)
        if progress:
            print(f"N = {n} fingers", flush=True)
        goals = () if warm_start is None else warm_start(shape, n)
        res = search(shape, req, default_planners(shape, req, given, goals=goals), options, progress)
        if res.certified and request.uncertainty is not None and res.satisfied:
            return n, res
        if best is None or _volume(res) > _volume(best[1]):
            best = (n, res)
    assert best is not None
    return best


def _volume(res: SearchResult) -> float:
    return -1.0 if res.best_size is None else res.best_size.volume


__all__ = [
    "SearchOptions",
    "SearchResult",
    "Trial",
    "certificate_of",
    "default_planners",
    "search",
    "search_fingers",
    "volume_mm2_rad",
]
