"""The certification pipeline: trajectory MIP → independent verifier → refinement → :class:`Certificate`.

:func:`certify` runs rounds, one small function per stage (``_solve``, ``_verify_escalating``,
``_refinement``, bookkept by ``_Run``): it solves the MIP (feasibility first; optionally improves the
L1 path length under a time limit), hands the plan to :func:`certifier.verify.verify_plan`, and when
the verifier does not
certify all three properties, refines the model with the counterexample (when the reachable set
escapes during the segment the verifier names, that step's loop must persist over a wider
orientation interval; when that is infeasible or no step is named, a no-good cut on the plan's
combinatorics) and re-solves, until certified or the refinement budget is spent.
The result is CERTIFIED only if the verifier said so; a MIP time limit, an infeasible MIP or a
missing verifier give an uncertified result with the reason.

:func:`maximize_theta` bisects the initial orientation uncertainty ``theta0`` (the schedule scaled
with it) for the largest value that still certifies.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from tqdm import tqdm

from certifier.certificate import VERIFIER_CONFIG_NOTE, Certificate, unverified_verdicts
from certifier.geometry import Shape
from certifier.mip.grasp import GraspConfig, GraspPlan, GraspSolveOutcome, solve_grasp
from certifier.mip.solve import SolveResult, SolverOptions


def verifier_config_of(cert: Certificate) -> Any:
    """The ``VerifierConfig`` a certificate's verdicts were obtained with (None: the default one)."""
    return cert.verifier_config()


@dataclass(frozen=True)
class CertifyOptions:
    """Budgets of one certification run."""

    grasp: GraspConfig = GraspConfig()
    solver: SolverOptions = SolverOptions(time_limit=60.0)
    #: Extra seconds for improving the L1 path length after a feasible plan (0: feasibility only).
    improve_seconds: float = 0.0
    #: Re-solves after a verifier rejection.
    max_refinements: int = 3
    #: ``certifier.verify.VerifierConfig`` or None for its defaults.
    verifier_config: Any = None
    #: Factor on the loop-overlap margin after each rejection (1: keep it).
    margin_growth: float = 1.0
    #: Re-verifications of one plan at doubled orientation resolution when the verdicts are only UNKNOWN
    #: (each doubles the previous one; the certificate records the configuration that was used).
    verifier_escalations: int = 1
    #: Poses sampled from a verifier-certified plan's initial set for the adversarial wedge search of
    #: :mod:`certifier.verify.crosscheck` (outward drift); a wedged pose refutes the plan, which is
    #: then cut like any other rejection. 0 switches the search off. The verifier checks wedging only
    #: at the component level (see docs/limitations.md), so this search is on by default; it runs
    #: inside the verifier (``VerifierConfig.wedge_search_poses``) and is stored with the verifier
    #: configuration, so re-verifying a certificate repeats it.
    wedge_search_poses: int = 64
    #: Length (metres) of the adversary's outward drift per model instant in the wedge search.
    wedge_search_drift: float = 2e-5


@dataclass(frozen=True)
class Iteration:
    """One solve + verify round."""

    index: int
    mip_status: str
    build_seconds: float
    solve_seconds: float
    verify_seconds: float
    verdicts: dict[str, str]
    action: str
    reasons: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return dict(self.__dict__)


@dataclass(frozen=True)
class CertifyResult:
    """Outcome of :func:`certify`. ``certified`` is True only with a verifier-confirmed certificate."""

    certified: bool
    reason: str
    certificate: Certificate | None
    iterations: tuple[Iteration, ...] = ()
    seconds: float = 0.0

    @property
    def build_seconds(self) -> float:
        """Total model-building time over all iterations."""
        return sum(i.build_seconds for i in self.iterations)

    @property
    def solve_seconds(self) -> float:
        """Total HiGHS time over all iterations."""
        return sum(i.solve_seconds for i in self.iterations)

    @property
    def verify_seconds(self) -> float:
        """Total verifier time over all iterations."""
        return sum(i.verify_seconds for i in self.iterations)


def _searching_config(options: CertifyOptions) -> Any:
    """The verifier configuration of ``options`` with its adversarial wedge search switched on."""
    from certifier.verify import VerifierConfig

    if options.wedge_search_poses <= 0:
        return options.verifier_config
    return replace(
        options.verifier_config or VerifierConfig(),
        wedge_search_poses=options.wedge_search_poses,
        wedge_search_drift=options.wedge_search_drift,
    )


def _verify(shape: Shape, plan: GraspPlan, radius: float, config: Any) -> tuple[Any | None, str]:
    """Run the independent verifier; ``(None, reason)`` when it is not available."""
    try:
        from certifier.verify import verify_plan
    except ImportError as exc:
        return None, f"independent verifier unavailable ({exc}); plan not certified"
    kwargs = {} if config is None else {"config": config}
    return verify_plan(shape, plan.waypoints, finger_radius=radius, goal=(0.0, 0.0, 0.0), **kwargs), ""


def _finer(plan_result: Any | None, config: Any) -> Any | None:
    """A doubled-resolution verifier config when nothing is REFUTED and something is UNKNOWN, else None."""
    if plan_result is None or not plan_result.is_inconclusive:
        return None
    from certifier.verify import VerifierConfig

    return (config or VerifierConfig()).finer()


def _blamed_step(plan_result: Any, n_steps: int) -> int | None:
    """The step a failing property's details name (keys 'step' or 'waypoint'), if any."""
    for prop in (plan_result.invariance, plan_result.convergence, plan_result.observability):
        if prop.verdict.value == "CERTIFIED":
            continue
        for key in ("step", "waypoint"):
            v = (prop.details or {}).get(key)
            if isinstance(v, int) and 0 <= v < n_steps:
                return v
            if isinstance(v, int) and v == n_steps:
                return n_steps - 1
    return None


def _certificate(
    shape: Shape, cfg: GraspConfig, plan: GraspPlan, stats: dict, plan_result: Any | None, reason: str
) -> Certificate:
    """The certificate of ``plan``: the verifier's verdicts and initial set, or unverified with ``reason``."""
    cert = Certificate(
        shape=shape,
        n_fingers=cfg.n_fingers,
        finger_radius=cfg.finger_radius,
        waypoints=plan.waypoints,
        theta_schedule=plan.theta_schedule,
        goal_pose=(0.0, 0.0, 0.0),
        goal_contacts=plan.goal_contacts,
        limit_rule=cfg.limit_rule,
        initial_set=None,
        verdicts=unverified_verdicts(reason),
        solver_stats=stats,
    )
    return cert if plan_result is None else cert.with_verification(plan_result)


def _solve(shape: Shape, cfg: GraspConfig, options: CertifyOptions, goal_cache: dict) -> GraspSolveOutcome:
    """Solve the MIP for ``cfg``; with ``options.improve_seconds``, the L1-improved plan when one is
    found (its result carrying the build and solve seconds of both solves)."""
    out = solve_grasp(shape, cfg, options.solver, goal_cache)
    if not (out.result.has_solution and options.improve_seconds > 0 and cfg.objective == "none"):
        return out
    better = solve_grasp(
        shape,
        replace(cfg, objective="l1"),
        replace(options.solver, time_limit=options.improve_seconds),
        goal_cache,
    )
    if not better.result.has_solution:
        return out
    combined = replace(
        better.result,
        build_seconds=better.result.build_seconds + out.result.build_seconds,
        solve_seconds=better.result.solve_seconds + out.result.solve_seconds,
    )
    return replace(better, result=combined)


def _round_certificate(
    shape: Shape, cfg: GraspConfig, k: int, out: GraspSolveOutcome, plan_result: Any | None, missing: str,
    used: Any,
) -> Certificate:
    """The certificate of round ``k``'s plan with its solver statistics, the verdicts and the verifier
    configuration they hold at (``used``; None: the default one)."""
    stats = {
        **out.result.to_dict(),
        "n_regions": out.model.n_regions,
        "goal_candidates": len(out.model.candidates),
        "iteration": k,
    }
    cert = _certificate(shape, cfg, out.plan, stats, plan_result, missing)
    if used is None:
        return cert
    # the verdicts hold at this resolution: re-verify with the same config
    return replace(cert, notes={**cert.notes, VERIFIER_CONFIG_NOTE: asdict(used)})


def _unsolved_reason(out: GraspSolveOutcome, first: bool) -> str:
    """Why a round without a plan ends the run (``first``: no refinement cut has been added yet)."""
    if out.result.status != "infeasible":
        return f"uncertified: {out.reason}"
    if not first:
        return "not certified: refinement cuts exhausted the MIP's feasible set (" + out.reason + ")"
    return f"not certifiable: {out.reason}"


def _verify_escalating(
    shape: Shape, plan: GraspPlan, radius: float, options: CertifyOptions
) -> tuple[Any | None, str, Any]:
    """Verify ``plan``, re-verifying at doubled orientation resolution while the verdicts are only
    inconclusive (up to ``options.verifier_escalations`` times).

    Returns ``(plan_result, reason_if_missing, config_used)``; ``plan_result`` is None when the
    verifier is not available.
    """
    used = _searching_config(options)
    plan_result, missing = _verify(shape, plan, radius, used)
    for _ in range(options.verifier_escalations):
        finer = _finer(plan_result, used)
        if finer is None:
            break
        used = finer
        plan_result, missing = _verify(shape, plan, radius, used)
    return plan_result, missing, used


def _refinement(
    cfg: GraspConfig, plan: GraspPlan, plan_result: Any, options: CertifyOptions
) -> tuple[GraspConfig, str, tuple | None]:
    """The next MIP configuration after a rejected plan: ``(config, action, fallback)``.

    When invariance fails during a step the verifier names, that step's loop must persist over a
    wider orientation interval, and ``fallback`` is the no-good cut on the whole plan to use should
    the tightened step be infeasible; otherwise the whole plan is cut (``fallback`` None). With
    ``options.margin_growth`` the loop-overlap margin grows as well.
    """
    step = _blamed_step(plan_result, cfg.n_steps)
    comb = plan.combinatorics
    whole = tuple(x for t in sorted(comb) for x in comb[t])
    if step is not None and plan_result.invariance.verdict.value != "CERTIFIED":
        # the reachable set leaves the loop's orientation range during segment `step`: make that
        # step's loop persist over a wider orientation interval (a tighter step), re-solve
        widen = list(cfg.loop_widen or (0.0,) * cfg.n_steps)
        extra = max(cfg.thetas[step], math.radians(2.0))
        widen[step] += extra
        new_cfg = replace(cfg, loop_widen=tuple(widen))
        action = f"loop of step {step} widened by {math.degrees(extra):.2f} deg"
        fallback: tuple | None = whole
    else:
        new_cfg = replace(cfg, nogoods=cfg.nogoods + (whole,))
        action = "no-good cut on the whole plan"
        fallback = None
    grow = options.margin_growth
    if grow != 1.0:
        new_cfg = replace(new_cfg, loop_margin=grow * cfg.loop_margin)
        action += f", loop margin {cfg.loop_margin:g} -> {grow * cfg.loop_margin:g}"
    return new_cfg, action, fallback


#: The action of a round whose tightened step made the MIP infeasible.
UNDO_ACTION = "tightened step infeasible: undone, no-good cut on the whole plan instead"


class _Run:
    """The state of one :func:`certify` run, one method per stage of a round (solve, verify, refine).

    ``cfg`` is the MIP configuration of the next round, ``prev_cfg`` the one before the last
    refinement and ``fallback`` the whole-plan no-good cut that replaces a tightened step should it
    make the MIP infeasible.
    """

    def __init__(self, shape: Shape, options: CertifyOptions, goal_cache: dict) -> None:
        """Start from ``options.grasp`` with no rounds."""
        self.shape, self.options, self.goal_cache = shape, options, goal_cache
        self.cfg = self.prev_cfg = options.grasp
        self.fallback: tuple | None = None
        self.iterations: list[Iteration] = []
        self.last_cert: Certificate | None = None
        self.reason = ""

    def rounds(self, bar: tqdm) -> None:
        """Solve, verify and refine until certified, stopped or out of refinements."""
        for k in range(self.options.max_refinements + 1):
            out = _solve(self.shape, self.cfg, self.options, self.goal_cache)
            if not out.result.has_solution:
                if out.result.status == "infeasible" and self.fallback is not None:
                    self._undo_tightening(k, out.result)
                    continue
                self._record(k, out.result, 0.0, {}, "stop")
                self.reason = _unsolved_reason(out, first=k == 0)
                return
            if self._verify(k, out):
                return
            bar.update(1)

    def _record(self, k: int, res: SolveResult, v_seconds: float, verdicts: dict, action: str,
                reasons: dict | None = None) -> None:
        """Append round ``k`` to the iterations."""
        self.iterations.append(Iteration(k, res.status, res.build_seconds, res.solve_seconds, v_seconds,
                                         verdicts, action, {} if reasons is None else reasons))

    def _undo_tightening(self, k: int, res: SolveResult) -> None:
        """The tightened step removed every plan: undo it and cut the whole previous plan instead."""
        self.cfg = replace(self.prev_cfg, nogoods=self.prev_cfg.nogoods + (self.fallback,))
        self.fallback = None
        self._record(k, res, 0.0, {}, UNDO_ACTION)

    def _verify(self, k: int, out: GraspSolveOutcome) -> bool:
        """Verify round ``k``'s plan and keep its certificate; refine the MIP when it is rejected.

        True when the run ends here (certified, or no verifier).
        """
        res, cfg = out.result, self.cfg
        t_v = time.perf_counter()
        plan_result, missing, used = _verify_escalating(self.shape, out.plan, cfg.finger_radius, self.options)
        v_seconds = time.perf_counter() - t_v
        cert = self.last_cert = _round_certificate(self.shape, cfg, k, out, plan_result, missing, used)
        verdicts = {p: v["verdict"] for p, v in cert.verdicts.items()}
        if plan_result is None:
            self._record(k, res, v_seconds, verdicts, "stop")
            self.reason = missing
            return True
        if cert.is_certified:
            self._record(k, res, v_seconds, verdicts, "certified")
            self.reason = "certified by the independent verifier"
            return True
        new_cfg, action, self.fallback = _refinement(cfg, out.plan, plan_result, self.options)
        self._record(k, res, v_seconds, verdicts, action, cert.failed_properties())
        self.reason = "not certified: " + "; ".join(f"{p} {v}" for p, v in cert.failed_properties().items())
        self.prev_cfg, self.cfg = cfg, new_cfg
        return False

    def result(self, seconds: float) -> CertifyResult:
        """The outcome: the last certificate with every round in its solver statistics."""
        cert = self.last_cert
        if cert is not None:
            cert = replace(
                cert, solver_stats={**cert.solver_stats, "iterations": [i.to_dict() for i in self.iterations]}
            )
        certified = cert is not None and cert.is_certified
        reason = self.reason
        if not certified and self.iterations and self.iterations[-1].action not in ("stop", "certified"):
            reason += f" (after {len(self.iterations)} iterations, refinement budget exhausted)"
        return CertifyResult(certified, reason, cert, tuple(self.iterations), seconds)


def certify(
    shape: Shape,
    options: CertifyOptions = CertifyOptions(),
    progress: bool = False,
    goal_cache: dict | None = None,
) -> CertifyResult:
    """Plan, verify and refine until certified or out of budget. Never labels an unverified plan certified.

    ``goal_cache``: a caller-owned dict reusing screened goal grasps across calls (one is made per call).
    """
    goal_cache = {} if goal_cache is None else goal_cache
    t_start = time.perf_counter()
    run = _Run(shape, options, goal_cache)
    bar = tqdm(total=options.max_refinements + 1, desc=f"certify {shape.name}", disable=not progress)
    run.rounds(bar)
    bar.close()
    return run.result(time.perf_counter() - t_start)


@dataclass(frozen=True)
class MaximizeResult:
    """Outcome of :func:`maximize_theta`: the largest certified theta0 and every trial."""

    best_theta0: float | None
    best: CertifyResult | None
    trials: tuple[tuple[float, bool, str], ...] = field(default_factory=tuple)


def maximize_theta(
    shape: Shape,
    options: CertifyOptions = CertifyOptions(),
    lo: float = math.radians(2.0),
    hi: float = math.radians(45.0),
    tol: float = math.radians(1.0),
    progress: bool = False,
) -> MaximizeResult:
    """The largest certified theta0 in [lo, hi] (schedule scaled with theta0).

    Descends geometrically (factor 0.7) from ``hi`` to the first certified value, then bisects between
    it and the smallest failing value above it to ``tol`` (assumes certifiability is monotone between
    those two). Each trial is a full :func:`certify` run, so every reported value is verifier-confirmed.
    """
    if not (0 < lo < hi < math.pi / 2):
        raise ValueError(f"need 0 < lo < hi < pi/2, got lo={lo}, hi={hi}")
    trials: list[tuple[float, bool, str]] = []
    best: CertifyResult | None = None
    best_theta: float | None = None
    cache: dict = {}

    def attempt(theta: float) -> bool:
        nonlocal best, best_theta
        r = certify(
            shape,
            replace(options, grasp=replace(options.grasp, theta0=theta, schedule=None)),
            goal_cache=cache,
        )
        trials.append((theta, r.certified, r.reason))
        if r.certified and (best_theta is None or theta > best_theta):
            best, best_theta = r, theta
        return r.certified

    with tqdm(desc=f"maximize theta0 {shape.name}", disable=not progress) as bar:
        # descend geometrically from hi until a value certifies (very small values can fail too: the
        # verifier's orientation resolution bounds the smallest pinch it can confirm), then bisect
        above, theta = None, hi
        while theta >= lo and not attempt(theta):
            above, theta = theta, theta * 0.7
            bar.update(1)
        if best_theta is None:
            return MaximizeResult(None, None, tuple(trials))
        a, b = best_theta, above
        while b is not None and b - a > tol:
            mid = 0.5 * (a + b)
            if attempt(mid):
                a = mid
            else:
                b = mid
            bar.update(1)
    return MaximizeResult(best_theta, best, tuple(trials))
