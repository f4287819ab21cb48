"""Options and helpers shared by the subcommands (one definition of ``--shape``, ``--seed``, ``--out``)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from certifier.geometry import DEFAULT_SHAPE, Shape, get_shape


def load_shape(spec: str) -> Shape:
    """A library name (``T``, ``random:3``) or a path to a shape JSON file."""
    if spec.endswith(".json") or Path(spec).is_file():
        return Shape.from_json(Path(spec))
    return get_shape(spec)


def add_shape_argument(parser: argparse.ArgumentParser, positional: bool = False) -> None:
    """``SHAPE`` (positional) or ``--shape``: a library name or a shape JSON file."""
    help_ = ("library shape name (see 'certgrasp shapes'), random:SEED[:N], irregular:SEED, "
             "or a shape JSON file")
    if positional:
        parser.add_argument("shape", metavar="SHAPE", help=help_)
    else:
        parser.add_argument("--shape", default=DEFAULT_SHAPE, help=f"{help_} (default: {DEFAULT_SHAPE})")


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
