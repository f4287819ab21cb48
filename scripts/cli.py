"""The ``certgrasp`` command line: one subcommand per module in :mod:`scripts.commands`.

Each command module defines ``NAME``, ``HELP`` and ``add_arguments(parser)`` / ``run(args) -> int``.
Errors the user can fix (bad shape, malformed file, infeasible request) are printed as one line
plus a hint, with exit status 2; they never surface as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

import scripts.commands as commands_pkg
from scripts.common import use_file_backend

EPILOG = "Run 'certgrasp COMMAND --help' for a command's options and examples."


class UserError(Exception):
    """An error in the user's input, reported as one line with a hint."""

    def __init__(self, message: str, hint: str = "") -> None:
        super().__init__(message)
        self.hint = hint


def _command_modules() -> list:
    mods = []
    for info in sorted(pkgutil.iter_modules(commands_pkg.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mods.append(importlib.import_module(f"{commands_pkg.__name__}.{info.name}"))
    return mods


def _version() -> str:
    """The installed package's version (``pyproject.toml``)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("certgrasp")
    except PackageNotFoundError:  # pragma: no cover - running from a checkout without installing
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="certgrasp",
        description="Certified sensorless grasping: shapes, cages, certified plans, simulation.",
        epilog=EPILOG,
    )
    parser.add_argument("--version", action="version", version=f"certgrasp {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for mod in _command_modules():
        p = sub.add_parser(
            mod.NAME, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP),
            epilog=getattr(mod, "EXAMPLES", None), formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``certgrasp`` console script."""
    from certifier.errors import FormatError, InfeasibleError, ShapeError

    use_file_backend()  # the commands save figures, never open windows
    parser = build_parser()
    args = parser.parse_args(argv)
    args._argv = list(sys.argv[1:] if argv is None else argv)  # the command line, for build logs
    if not getattr(args, "_run", None):
        parser.print_help()
        return 0
    usage_hint = f"run 'certgrasp {args.command} --help' for the options and examples"
    try:
        return int(args._run(args) or 0)
    except UserError as exc:
        _report(str(exc), exc.hint or usage_hint)
    except ShapeError as exc:
        _report(str(exc), "check the polygon, or run 'certgrasp shapes' for the built-in names")
    except FormatError as exc:
        hint = ("check the path" if "not found" in str(exc)
                else "the file is malformed or was modified; regenerate it")
        _report(str(exc), hint)
    except InfeasibleError as exc:
        _report(str(exc), "relax the request (more fingers, smaller uncertainty, larger workspace)")
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        _report(f"{exc.strerror}: {exc.filename}", "check the path")
    except ValueError as exc:  # invalid option values rejected by the library's own checks
        _report(str(exc), usage_hint)
    except KeyboardInterrupt:
        _report("interrupted", "")
        return 130
    return 2


def _report(message: str, hint: str) -> None:
    print(f"certgrasp: error: {message}", file=sys.stderr)
    if hint:
        print(f"hint: {hint}", file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    # Re-import so that ``python -m scripts.cli`` and the commands share one ``UserError`` class.
    from scripts.cli import main as _main

    sys.exit(_main())
