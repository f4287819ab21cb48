"""Options and helpers shared by the subcommands (one definition of ``--shape``, ``--seed``, ``--out``)."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from certifier.geometry import DEFAULT_SHAPE, Shape, get_shape

#: Most boundary vertices a shape may have in the commands: the immobilisation tables hold every set
#: of up to four facets (C(24, <=4) = 12 950 sets at 24 vertices, about a minute), and the MIPs and
#: free-space covers grow with them; a 200-vertex polygon would need about 70 million sets.
MAX_SHAPE_VERTICES = 24


def use_file_backend() -> None:
    """Make matplotlib draw to files (Agg) unless the user chose a backend (``MPLBACKEND``); call it
    at a command's entry, before pyplot is imported. Library code never picks the backend."""
    os.environ.setdefault("MPLBACKEND", "Agg")


def load_shape(spec: str, workspace_half_width: float | None = None) -> Shape:
    """A library name (``T``, ``random:3``) or a path to a shape JSON file, centred on its area centroid.

    An off-centre JSON shape is recentred and the offset reported on stderr; a shape with more than
    :data:`MAX_SHAPE_VERTICES` boundary vertices, or one that does not fit well inside the workspace
    (circumradius at least half of ``workspace_half_width``, default the project's workspace), is
    refused (``UserError``).
    """
    from certifier.constants import DEFAULTS
    from certifier.geometry.shape import GEOM_TOL, centring_offset
    from scripts.cli import UserError

    if spec.endswith(".json") or Path(spec).is_file():
        shape = Shape.from_json(Path(spec))
        cx, cy = centring_offset(Path(spec))
        if math.hypot(cx, cy) > GEOM_TOL:
            print(f"note: {spec}: shape re-centred on its area centroid (moved by ({-cx * 1e3:+.4g}, "
                  f"{-cy * 1e3:+.4g}) mm); poses and certificates refer to the centred shape",
              file=sys.stderr)
    else:
        shape = get_shape(spec)
    half = DEFAULTS.workspace_half_width if workspace_half_width is None else workspace_half_width
    if not shape.circumradius < 0.5 * half:
        raise UserError(f"{shape.name}: the shape reaches {shape.circumradius:.4g} m from its centroid; the "
                        f"fingers' workspace is ±{half:g} m, so at most {0.5 * half:g} m is accepted",
                        "coordinates are in metres: scale the shape (e.g. centimetres -> metres)")
    n = len(shape.boundary)
    if n > MAX_SHAPE_VERTICES:
        raise UserError(
            f"{shape.name}: {n} boundary vertices, the commands accept at most {MAX_SHAPE_VERTICES}",
            "simplify the polygon (e.g. shapely's simplify) or use fewer vertices (random:SEED:N)",
        )
    return shape


#: Most fingers the planning commands accept: the goal-grasp candidates and the MIPs grow
#: combinatorially with N (``certify square --fingers 100`` never leaves the candidate enumeration);
#: four suffice for frictionless form closure, and no shipped plan uses more.
MAX_FINGERS = 8


def check_fingers(n: int, minimum: int = 2, option: str = "--fingers") -> None:
    """``UserError`` unless ``minimum <= n <= MAX_FINGERS``."""
    from scripts.cli import UserError

    if not minimum <= n <= MAX_FINGERS:
        raise UserError(f"{option} must be between {minimum} and {MAX_FINGERS}, got {n}",
                        f"e.g. {option} 4 (frictionless form closure needs four contacts)")


def check_range(value: float, option: str, low: float | None = None, high: float | None = None,
                strict_low: bool = False, example: str = "") -> None:
    """``UserError`` unless ``value`` is a finite number in the stated range (one line and a hint)."""
    from scripts.cli import UserError

    bad = not math.isfinite(value) if isinstance(value, float) else False
    if low is not None:
        bad |= value <= low if strict_low else value < low
    if high is not None:
        bad |= value > high
    if bad:
        rng = (f"greater than {low:g}" if strict_low else f"at least {low:g}") if low is not None else ""
        if high is not None:
            rng = f"{rng} and at most {high:g}" if rng else f"at most {high:g}"
        raise UserError(f"{option} must be {rng or 'finite'}, got {value:g}",
                        example or f"see --help for {option}")


def check_writable(path: str | Path | None, option: str = "--out", directory: bool = False) -> None:
    """``UserError`` unless ``path`` can be written: checked before any long computation.

    A file path needs an existing, writable parent directory; with ``directory`` the path itself is
    a directory that is created if missing (its nearest existing ancestor must be writable).
    """
    if path is None:
        return
    from scripts.cli import UserError

    p = Path(path)
    target = p if directory else p.parent
    probe = target
    while not probe.exists() and probe != probe.parent:
        if not directory:
            raise UserError(f"{option} {path}: the directory {target} does not exist",
                            f"create it first (mkdir -p {target}) or choose another {option}")
        probe = probe.parent
    if p.is_dir() and not directory:
        raise UserError(f"{option} {path}: is a directory", f"give a file name for {option}")
    if not probe.is_dir() or not os.access(probe, os.W_OK):
        raise UserError(f"{option} {path}: {probe} is not a writable directory", f"choose another {option}")


def add_shape_argument(parser: argparse.ArgumentParser, positional: bool = False) -> None:
    """``SHAPE`` (positional) or ``--shape``: a library name or a shape JSON file."""
    help_ = ("library shape name (see 'certgrasp shapes'), random:SEED[:N], irregular:SEED, "
             "or a shape JSON file")
    if positional:
        parser.add_argument("shape", metavar="SHAPE", help=help_)
    else:
        parser.add_argument("--shape", default=DEFAULT_SHAPE, help=f"{help_} (default: {DEFAULT_SHAPE})")


def add_plan_argument(parser: argparse.ArgumentParser, what: str = "") -> None:
    """``--plan largest|mip``: which shipped certificate of a library shape the command uses
    (:func:`agents.plan_library.library_plan`); ``what`` adds a sentence to the help."""
    from agents.plan_library import PLAN_CHOICES

    parser.add_argument(
        "--plan", choices=PLAN_CHOICES, default=PLAN_CHOICES[0],
        help="which shipped certificate of a library shape: 'largest' (the largest certified set, "
             "agents/plans/largest/) or 'mip' (the trajectory MIP's plan, agents/plans/; for other "
             f"shapes a cached or newly certified MIP plan){what} (default: {PLAN_CHOICES[0]})")


def add_env_version_argument(parser: argparse.ArgumentParser, default: str, what: str = "") -> None:
    """``--env-version v0|v1``: the environment version whose physics the command runs
    (:data:`grasp_env.PHYSICS_VERSIONS`; an unknown version is an argparse error); ``what`` adds a
    sentence to the help."""
    from grasp_env import PHYSICS_VERSIONS

    parser.add_argument(
        "--env-version", choices=sorted(PHYSICS_VERSIONS), default=default,
        help="environment version whose physics every episode runs on ('v1': the current physics, "
             f"'v0': the earlier one, docs/environment.md#versions){what} (default: {default})")


def add_seed_argument(parser: argparse.ArgumentParser, default: int = 0) -> None:
    """``--seed``: the seed of every random draw of the command."""
    parser.add_argument("--seed", type=int, default=default, help=f"random seed (default: {default})")


def add_out_argument(
    parser: argparse.ArgumentParser, default: str | None = None, what: str = "output"
) -> None:
    """``--out``: where the command writes its files."""
    parser.add_argument(
        "--out", default=default, help=f"{what} path" + (f" (default: {default})" if default else "")
    )


def add_warm_start_argument(parser: argparse.ArgumentParser) -> None:
    """``--warm-start [CORPUS_OR_MODEL]``: transferred goal grasps (:func:`warm_start_model`)."""
    parser.add_argument(
        "--warm-start", nargs="?", const="corpus", default=None, metavar="CORPUS_OR_MODEL",
        help="search: the funnel first tries goal grasps transferred from the most similar certified "
        "shapes of a corpus directory or a warm-start model JSON (written by agents.warmstart.save_model; "
        "no value: the shipped irregular-shape corpus); the MIP's goal grasps remain the fallback",
    )


def warm_start_model(value: str) -> object:
    """The :class:`~certifier.planners.warmstart.WarmStartModel` of a ``--warm-start`` value ('corpus':
    the shipped corpus); prints what it loaded. :class:`~certifier.errors.FormatError` names a bad source."""
    from agents.corpus import SHIPPED_CORPUS
    from agents.warmstart import load_model

    source = SHIPPED_CORPUS if value == "corpus" else value
    model = load_model(source)
    print(f"warm start: {len(model.exemplars)} certified shapes from {source}")
    return model


def add_executor_arguments(parser: argparse.ArgumentParser, task_time_limit: float | None = None) -> None:
    """``--backend``, ``--workers``, ``--address``, ``--task-time-limit``: how a batch runs.

    See :mod:`certifier.executor`.
    """
    g = parser.add_argument_group("execution (local process pool or Ray)")
    g.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local process pool (default) or Ray (pip install -e '.[ray]')")
    g.add_argument("--workers", type=int, default=None,
                   help="worker processes (local; default 1) or tasks in flight (ray; default: its CPUs)")
    g.add_argument("--address", default=None,
                   help="ray only: 'auto' or HOST:PORT of a running cluster "
                        "(default: start a local instance)")
    g.add_argument("--task-time-limit", type=float, default=task_time_limit,
                   help="wall-clock seconds per task; its worker is killed past it "
                        f"(default: {task_time_limit if task_time_limit else 'none'})")


def executor_config(args: argparse.Namespace, desc: str = "tasks") -> object:
    """The :class:`certifier.executor.ExecutorConfig` of the options of :func:`add_executor_arguments`."""
    from certifier.executor import ExecutorConfig

    workers = args.workers if args.workers is not None else (1 if args.backend == "local" else None)
    return ExecutorConfig(backend=args.backend, workers=workers, address=args.address,
                          time_limit=args.task_time_limit, desc=desc)


def degrees(lo: float, hi: float, lo_open: bool = False, hi_open: bool = False):
    """An argparse ``type`` for an angle given in degrees within ``lo .. hi`` (the error answers in
    degrees, like the option); the value stays in degrees."""
    interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an angle in degrees, got {text!r}") from None
        below = value <= lo if lo_open else value < lo
        above = value >= hi if hi_open else value > hi
        if not math.isfinite(value) or below or above:
            raise argparse.ArgumentTypeError(f"must be in {interval} degrees, got {text}")
        return value

    return parse


def finger_pair(text: str) -> tuple[int, int]:
    """``A,B``: two finger indices."""
    try:
        a, b = (int(v) for v in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"expected two comma-separated finger indices, got {text!r}"
        ) from exc
    return a, b


class _JawAction(argparse.Action):
    """``--jaw A,B`` (repeatable); the old ``--jaw A B`` is accepted with a deprecation message."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        if len(values) == 2 and all(v.lstrip("-").isdigit() for v in values):
            pair = (int(values[0]), int(values[1]))
            print(f"certgrasp: warning: '--jaw {values[0]} {values[1]}' is deprecated, "
                  f"write '--jaw {values[0]},{values[1]}'", file=sys.stderr)
        else:
            try:
                pair = finger_pair(values[0]) if len(values) == 1 else finger_pair(" ".join(values))
            except argparse.ArgumentTypeError as exc:
                parser.error(f"argument --jaw: {exc}")
        items = list(getattr(namespace, self.dest) or [])
        items.append(pair)
        setattr(namespace, self.dest, items)


def add_jaw_argument(parser: argparse.ArgumentParser, help_: str) -> None:
    """``--jaw A,B`` (repeatable): fingers A and B form a parallel jaw; one syntax for every command."""
    parser.add_argument("--jaw", action=_JawAction, nargs="+", default=[], metavar="A,B", help=help_)
