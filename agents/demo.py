"""The main job (``certgrasp demo``): certificate → independent verification → simulation → comparison.

:func:`run_demo` does, in order and with every number computed in the run:

1. **Certificate.** The plan library's shipped certificate for the shape and finger count
   (``DemoConfig.plan``: the largest certified set shipped, by default, else the MIP plan), or a
   new one from :func:`certifier.certify.certify` (MIP → verifier → refinement, with a progress bar)
   when none is shipped. No certificate → :class:`certifier.errors.InfeasibleError`.
2. **Verification.** The independent verifier re-checks the plan (:meth:`Certificate.reverify`);
   unless all three properties are CERTIFIED the demo stops with a :class:`FormatError`.
3. **Initial poses.** ``episodes`` poses drawn from the certified initial set with
   ``numpy.random.default_rng(seed)``, each accepted by both environments (clear of both finger
   starts); the same poses (and reset seeds) for every method.
4. **Rollouts.** The certified expert (:class:`agents.expert.CertifiedExpert`, started at the
   certificate's first waypoints) and the force-closure baseline
   (:class:`agents.baselines.ForceClosureAgent`, started from the open hand around the same
   initial set) in ``grasp_env/SensorlessGrasp-v1``, one episode per pose.
5. **Outputs** in ``out_dir``: ``certificate.json``, ``plan.png`` (Fig. 3-8 style: sampled initial
   poses in grey, the goal, the finger paths), ``cspace.png`` (shape, initial set, C-space slices
   with the loop), ``funnel.png`` (the enclosed free component at θ = 0 at every waypoint),
   ``errors.png`` (Fig. 3-10 style final-pose comparison), ``rollouts.gif``
   (several simultaneous rollouts of each method overlaid) and ``results.json``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from agents.metrics import pose_l1_error, wilson_interval
from agents.rollouts import Rollout, run_rollouts
from certifier.certificate import Certificate
from certifier.constants import DEFAULTS
from certifier.errors import FormatError, InfeasibleError
from certifier.geometry import DEFAULT_SHAPE, Shape, get_shape, shape_names
from certifier.geometry.symmetry import symmetry_group
from certifier.jsonio import atomic_write
from grasp_env import LATEST_ENV_ID

#: The demo runs on the newcomer's default id (the current physics).
ENV_ID = LATEST_ENV_ID
#: Name of each compared method in tables and figures, in display order.
EXPERT, BASELINE = "certified", "force-closure"


@dataclass(frozen=True)
class DemoConfig:
    """Options of :func:`run_demo` (sizes of the run, budgets, output)."""

    #: Finger count; None: whatever the shipped certificate has (4 fingers when certifying).
    n_fingers: int | None = None
    episodes: int = 50
    seed: int = 0
    #: Rollouts of each method overlaid in the animation (0: no animation).
    animated_rollouts: int = 8
    #: Draw every k-th control step in the animation.
    animation_stride: int = 2
    #: Grey initial poses drawn in the plan figure.
    plotted_poses: int = 30
    #: HiGHS time limit (s) per MIP solve when no certificate is shipped.
    certify_time_limit: float = 120.0
    finger_radius: float = DEFAULTS.finger_radius
    #: Control steps per episode (the environment truncates after this many).
    episode_steps: int = 200
    #: Which shipped certificate of a library shape: ``"largest"`` (the largest certified set,
    #: ``agents/plans/largest/``; the MIP plan if none ships) or ``"mip"`` (``agents/plans/``).
    plan: str = "largest"
    #: Ignore the shipped certificate and certify from scratch.
    recertify: bool = False
    #: Path of a certificate JSON file to use instead of the shipped one (checked like any other).
    certificate: str | None = None

    def __post_init__(self) -> None:
        if self.n_fingers is not None and (not isinstance(self.n_fingers, int) or self.n_fingers < 2):
            raise ValueError(f"n_fingers must be an integer >= 2, got {self.n_fingers!r}")
        if not isinstance(self.episodes, int) or self.episodes < 1:
            raise ValueError(f"episodes must be a positive integer, got {self.episodes!r}")
        for name in ("animated_rollouts", "plotted_poses"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.animation_stride < 1 or self.episode_steps < 1:
            raise ValueError("animation_stride and episode_steps must be >= 1")
        if not self.certify_time_limit > 0:
            raise ValueError(f"certify_time_limit must be positive, got {self.certify_time_limit}")
        from agents.plan_library import check_plan_choice

        check_plan_choice(self.plan)


@dataclass(frozen=True)
class MethodSummary:
    """Aggregate results of one method over the demo's episodes (errors in metres and radians)."""

    name: str
    episodes: int
    successes: int
    success_ci: tuple[float, float]
    l1_median: float
    l1_max: float
    translation_median: float
    rotation_median: float
    translation_max: float
    rotation_max: float
    mean_steps: float

    @property
    def success_rate(self) -> float:
        """Fraction of successful episodes."""
        return self.successes / self.episodes


@dataclass
class DemoResult:
    """Everything :func:`run_demo` computed, with the files it wrote."""

    shape: Shape
    certificate: Certificate
    certificate_source: str
    verdicts: dict[str, str]
    initial_poses: np.ndarray
    rollouts: dict[str, list[Rollout]]
    summaries: dict[str, MethodSummary]
    final_error_bound: tuple[float, float] | None
    timings: dict[str, float]
    #: Seconds per control step of the simulated episodes.
    control_dt: float = 0.1
    files: dict[str, Path] = field(default_factory=dict)

    def table(self) -> str:
        """The compact comparison table printed by ``certgrasp demo``."""
        head = (f"{'method':<14} {'success':>8} {'95% CI':>13} {'L1 median':>10} {'L1 max':>9} "
                f"{'dxy median':>10} {'dθ median':>9} {'steps':>6}")
        lines = [head, "-" * len(head)]
        for s in self.summaries.values():
            lo, hi = s.success_ci
            lines.append(f"{s.name:<14} {s.successes:>3}/{s.episodes:<4} {f'[{lo:.2f}, {hi:.2f}]':>13} "
                         f"{s.l1_median * 1e3:>7.2f} mm {s.l1_max * 1e3:>6.2f} mm "
                         f"{s.translation_median * 1e3:>7.2f} mm {math.degrees(s.rotation_median):>7.2f}° "
                         f"{s.mean_steps:>6.1f}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no trajectories)."""
        return {
            "shape": self.shape.name, "n_fingers": self.certificate.n_fingers,
            "finger_radius": self.certificate.finger_radius,
            "certificate_source": self.certificate_source, "certificate_digest": self.certificate.digest(),
            "verdicts": self.verdicts,
            "final_error_bound": None if self.final_error_bound is None else list(self.final_error_bound),
            "episodes": int(len(self.initial_poses)),
            "methods": {k: {**asdict(v), "success_rate": v.success_rate} for k, v in self.summaries.items()},
            "l1_definition": "|dx| + |dy| + r |dtheta|, r = circumradius of the shape",
            "timings_seconds": self.timings,
            "files": {k: str(v) for k, v in self.files.items()},
        }


# ------------------------------------------------------------------------------------------
# 1-2. certificate and verification
def default_demo_shape() -> str:
    """The library's default shape if the plan library ships its certificate, else the first shipped one.

    So that ``certgrasp demo`` on a fresh clone never has to solve a MIP; the library default when
    nothing is shipped (the demo then certifies it).
    """
    from agents import plan_library as lib

    names = [DEFAULT_SHAPE] + [n for n in shape_names() if n != DEFAULT_SHAPE]
    shipped = [n for n in names if lib.shipped_path(n).is_file()]
    return shipped[0] if shipped else DEFAULT_SHAPE


def obtain_certificate(shape: Shape, config: DemoConfig, progress: bool = True,
                       log: Callable[[str], None] = print) -> tuple[Certificate, str]:
    """The certificate the demo runs, with a sentence saying where it came from.

    ``config.certificate`` (a file) if given; else the plan library's shipped certificate of a
    library shape (``config.plan``: the largest certified set, then the MIP plan; the first whose
    finger count and radius match the request, unless ``recertify``);
    else a cached or newly certified plan for the first of :func:`candidate_specs` that certifies
    (:func:`agents.plan_library.build_plan`: MIP → verifier → refinement, with a progress bar; the
    result is cached). :class:`InfeasibleError` when no plan certifies; :class:`FormatError` for a
    bad file.
    """
    from agents import plan_library as lib

    if config.certificate is not None:
        cert = lib.load_checked(Path(config.certificate), shape)
        _check_match(cert, config, f"{config.certificate}")
        return cert, f"certificate file {config.certificate}"
    in_library = shape.name in shape_names() and get_shape(shape.name) == shape
    if in_library and not config.recertify:
        for path, what in shipped_candidates(shape.name, config.plan):
            cert = lib.load_checked(path, shape)
            if _matches(cert, config):
                where = path.relative_to(lib.PLANS_DIR.parent.parent)  # agents/plans/...
                return cert, f"shipped {what} certificate {where} of the plan library"
    specs = candidate_specs(shape, config, in_library)
    for spec in specs:
        cached = lib.cached_path(shape, spec)
        if cached.is_file() and not config.recertify:
            return lib.load_checked(cached, shape, spec), f"cached certificate {cached}"
    log(f"no shipped or cached certificate for {shape.name!r} with {specs[0].n_fingers} fingers: certifying "
        f"(up to {len(specs)} planning option(s), MIP time limit {config.certify_time_limit:g} s per solve)")
    t = time.perf_counter()
    reasons = []
    for spec in specs:
        res = lib.build_plan(shape, spec, progress=progress)
        if res.certified and res.certificate is not None:
            cached = lib.cached_path(shape, spec)
            cached.parent.mkdir(parents=True, exist_ok=True)
            res.certificate.to_json(cached)
            return res.certificate, (f"certified in this run ({time.perf_counter() - t:.1f} s), cached as "
                                     f"{cached}")
        reasons.append((f"theta0={math.degrees(spec.theta0):.3g} deg, {spec.n_steps} steps", res.reason))
    raise InfeasibleError(f"no certificate for {shape.name!r} with {specs[0].n_fingers} fingers: "
                          + _grouped(reasons))


def shipped_candidates(name: str, plan: str) -> list[tuple[Path, str]]:
    """The shipped certificate files of library shape ``name`` in the order the demo tries them, each
    with what it is: for ``plan="largest"`` the largest-set one, then the MIP one; for ``"mip"`` the
    MIP one only."""
    from agents import plan_library as lib

    files = [(lib.LARGEST_DIR / f"{name}.json", "largest-set")] if plan == "largest" else []
    files.append((lib.shipped_path(name), "MIP"))
    return [(p, what) for p, what in files if p.is_file()]


def _grouped(reasons: list[tuple[str, str]]) -> str:
    """Failure reasons with identical texts merged: 'reason (options a; b)' joined by ' | '."""
    by_reason: dict[str, list[str]] = {}
    for option, reason in reasons:
        by_reason.setdefault(reason, []).append(option)
    if len(by_reason) == 1:
        (reason, options), = by_reason.items()
        return f"{reason} (all {len(options)} planning option(s))"
    return " | ".join(f"{reason} ({'; '.join(options)})" for reason, options in by_reason.items())


def candidate_specs(shape: Shape, config: DemoConfig, in_library: bool) -> list[Any]:
    """Planning options to try, in order: the plan library's candidates of a library shape (else its
    default), with the requested finger count, finger radius and MIP time limit."""
    from agents import plan_library as lib

    base = lib.LIBRARY_SPECS.get(shape.name, (lib.PlanSpec(),)) if in_library else (lib.PlanSpec(),)
    return [replace(s, n_fingers=config.n_fingers or s.n_fingers, finger_radius=config.finger_radius,
                    time_limit=config.certify_time_limit) for s in base]


def _matches(cert: Certificate, config: DemoConfig) -> bool:
    return ((config.n_fingers is None or cert.n_fingers == config.n_fingers)
            and abs(cert.finger_radius - config.finger_radius) <= 1e-12)


def _check_match(cert: Certificate, config: DemoConfig, what: str) -> None:
    if not _matches(cert, config):
        raise ValueError(f"{what} has {cert.n_fingers} fingers of radius {cert.finger_radius} m; the demo "
                         f"asks for {config.n_fingers or 'any number of'} fingers of radius "
                         f"{config.finger_radius} m")


def verify_certificate(cert: Certificate) -> tuple[dict[str, str], Any]:
    """Re-run the independent verifier; :class:`FormatError` unless all three properties are CERTIFIED
    and the stored initial set and error bound are within what the re-run proves."""
    result = cert.reverify()  # compares the stored claims with the re-run (FormatError on a mismatch)
    verdicts = {name: v["verdict"] for name, v in result.verdicts().items()}
    if not all(v == "CERTIFIED" for v in verdicts.values()) or result.initial_set is None:
        failed = "; ".join(f"{k} {v}: {result.verdicts()[k].get('reason', '')}"
                           for k, v in verdicts.items() if v != "CERTIFIED")
        raise FormatError("the independent verifier does not confirm the certificate "
                          f"({failed or 'no initial set'})")
    return verdicts, result


# ------------------------------------------------------------------------------------------
# 3-4. poses and rollouts
def env_kwargs(cert: Certificate, config: DemoConfig) -> dict[str, Any]:
    """Environment options shared by all methods (the initial set sizes the baseline's open hand)."""
    return {"shape": cert.shape.to_dict(), "n_fingers": cert.n_fingers, "finger_radius": cert.finger_radius,
            "init_pose_set": cert.initial_set.to_dict(), "episode_steps": config.episode_steps}


def summarise_method(name: str, rollouts: list[Rollout], shape: Shape,
                     goal: tuple[float, float, float]) -> MethodSummary:
    """Success count with its Wilson interval and final-pose error statistics."""
    n = len(rollouts)
    k = sum(r.success for r in rollouts)
    sym = symmetry_group(shape)
    l1 = np.array([pose_l1_error(r.final_pose, goal, shape.circumradius, sym) for r in rollouts])
    dxy = np.array([sym.distance(r.final_pose, goal)[0] for r in rollouts])
    dth = np.array([abs(r.final_info["rotation_error"]) for r in rollouts])
    steps = float(np.mean([r.n_steps for r in rollouts]))
    return MethodSummary(name, n, k, wilson_interval(k, n), float(np.median(l1)), float(l1.max()),
                         float(np.median(dxy)), float(np.median(dth)), float(dxy.max()), float(dth.max()),
                         steps)


# ------------------------------------------------------------------------------------------
# 5. figures
def write_figures(result: DemoResult, out_dir: Path, config: DemoConfig,
                  progress: bool = False) -> dict[str, Path]:
    """Plan, C-space, error and animation files of a demo result."""
    import matplotlib.pyplot as plt

    from agents.animation import AnimationStyle, animate_rollouts
    from certifier.plotting import plot_plan, plot_shape, save
    from certifier.plotting_extra import (
        plot_cspace_loop,
        plot_final_errors,
        plot_initial_set_stack,
        plot_plan_cspace,
    )

    shape, cert = result.shape, result.certificate
    files: dict[str, Path] = {}
    poses = result.initial_poses[: config.plotted_poses]
    ax = plot_plan(shape, cert.waypoints, initial_poses=poses, finger_radius=cert.finger_radius,
                   title=f"{shape.name}: certified plan, {len(poses)} sampled initial poses")
    files["plan"] = Path(save(ax, str(out_dir / "plan.png")))

    fig = plt.figure(figsize=(13, 8.4))
    plot_shape(shape, box_half_width=DEFAULTS.workspace_half_width, ax=fig.add_subplot(2, 3, 1))
    plot_initial_set_stack(cert.initial_set, ax=fig.add_subplot(2, 3, 2, projection="3d"), shape=shape)
    fingers0 = cert.waypoints[0]
    th0 = float(cert.theta_schedule[0]) if cert.theta_schedule else 0.0
    ax = plot_cspace_loop(shape, fingers0, 0.0, cert.finger_radius, fig.add_subplot(2, 3, 3))
    ax.set_title("C-space at waypoint 0, θ = 0: finger C-obstacles,\nloop of overlaps (dark)", fontsize=9)
    for k, theta in enumerate((0.0, -th0, th0)):
        ax = plot_cspace_loop(shape, fingers0, theta, cert.finger_radius, fig.add_subplot(2, 3, 4 + k),
                              zoom=True)
        ax.set_title(f"waypoint 0, θ = {math.degrees(theta):+.1f}°, zoomed on the pose (yellow: free)",
                     fontsize=9)
    files["cspace"] = Path(save(fig, str(out_dir / "cspace.png")))
    fig = plot_plan_cspace(shape, cert.waypoints, cert.theta_schedule, cert.finger_radius,
                           orientations=(0.0,), zoom=True)
    fig.suptitle("the funnel: the object's free component at θ = 0 at every waypoint (zoomed)", fontsize=10)
    files["funnel"] = Path(save(fig, str(out_dir / "funnel.png")))

    goal = cert.goal_pose
    finals = {name: np.array([r.final_pose for r in rs]) for name, rs in result.rollouts.items()}
    sym = symmetry_group(shape)
    errors = {name: np.array([pose_l1_error(r.final_pose, goal, shape.circumradius, sym) for r in rs])
              for name, rs in result.rollouts.items()}
    success = {name: np.array([r.success for r in rs]) for name, rs in result.rollouts.items()}
    label = f"L1 final-pose error [mm] (|dx|+|dy|+{shape.circumradius * 100:.2g} cm·|dθ|)"
    fig = plot_final_errors(finals, errors, goal, success, error_label=label)
    files["errors"] = Path(save(fig, str(out_dir / "errors.png")))

    k = min(config.animated_rollouts, len(result.initial_poses))
    if k > 0:
        panels = [(f"{name}: {k} rollouts overlaid", rs[:k]) for name, rs in result.rollouts.items()]
        files["animation"] = animate_rollouts(
            shape, panels, out_dir / "rollouts.gif", finger_radius=cert.finger_radius, goal=goal,
            control_dt=result.control_dt, style=AnimationStyle(stride=config.animation_stride),
            progress=progress)
    return files


# ------------------------------------------------------------------------------------------
def run_demo(shape: Shape, config: DemoConfig = DemoConfig(), out_dir: str | Path | None = "out/demo",
             progress: bool = True, log: Callable[[str], None] = print) -> DemoResult:
    """The whole main job (see the module docstring); ``out_dir=None`` writes no files."""
    import gymnasium as gym

    import grasp_env  # noqa: F401  (registers the environments)
    from agents.baselines import ForceClosureAgent
    from agents.evaluate import draw_poses
    from agents.expert import CertifiedExpert

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    cert, source = obtain_certificate(shape, config, progress, log)
    timings["certificate"] = time.perf_counter() - t0
    log(f"certificate: {source}")

    t = time.perf_counter()
    verdicts, plan_result = verify_certificate(cert)
    cert = cert.with_verification(plan_result)  # from here on only the re-verified set and bound
    timings["verify"] = time.perf_counter() - t
    box = cert.initial_set.inscribed_box
    log("verifier: " + ", ".join(f"{k} {v}" for k, v in verdicts.items()) + f" ({timings['verify']:.1f} s)")
    lo, hi = cert.initial_set.theta_range
    log(f"certified initial set: {len(cert.initial_set.slices)} slices, θ in [{math.degrees(lo):.1f}°, "
        f"{math.degrees(hi):.1f}°]" + (f"; inscribed box ±{box.half_widths[0] * 1e3:.2f} mm × "
                                       f"±{box.half_widths[1] * 1e3:.2f} mm × "
                                       f"±{math.degrees(box.half_widths[2]):.1f}°" if box else ""))

    kwargs = env_kwargs(cert, config)

    def make_expert_env() -> Any:
        return gym.make(ENV_ID, certificate=cert, **kwargs)

    def make_baseline_env() -> Any:
        return gym.make(ENV_ID, **kwargs)

    env_e, env_b = make_expert_env(), make_baseline_env()
    expert = CertifiedExpert(cert, env_e)
    control_dt = env_e.unwrapped.config.control_dt
    baseline = ForceClosureAgent(shape, env_b.unwrapped.config)
    t = time.perf_counter()
    rng = np.random.default_rng(config.seed)
    poses = draw_poses([env_e.unwrapped, env_b.unwrapped], cert.initial_set, config.episodes, rng)
    env_e.close()
    env_b.close()
    rollouts = {
        EXPERT: run_rollouts(make_expert_env, expert, poses, config.seed, desc=EXPERT, progress=progress),
        BASELINE: run_rollouts(make_baseline_env, baseline, poses, config.seed, desc=BASELINE,
                               progress=progress),
    }
    timings["rollouts"] = time.perf_counter() - t
    goal = cert.goal_pose
    summaries = {name: summarise_method(name, rs, shape, goal) for name, rs in rollouts.items()}
    result = DemoResult(shape, cert, source, verdicts, poses, rollouts, summaries,
                        plan_result.final_error_bound, timings, control_dt)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        result.files["certificate"] = out / "certificate.json"
        cert.to_json(result.files["certificate"])
        result.files.update(write_figures(result, out, config, progress))
        timings["figures"] = time.perf_counter() - t
        result.files["results"] = out / "results.json"
        timings["total"] = time.perf_counter() - t0
        atomic_write(result.files["results"], json.dumps(result.to_dict(), indent=1) + "\n")
    timings["total"] = time.perf_counter() - t0
    return result
