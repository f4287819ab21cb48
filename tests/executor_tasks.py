"""Module-level task functions for the executor tests (importable by worker processes)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path


def square(x: int) -> int:
    """x squared."""
    return x * x


def fail(message: str) -> None:
    """Raise ValueError(message)."""
    raise ValueError(message)


def sleep(seconds: float) -> float:
    """Sleep, then return the time slept."""
    time.sleep(seconds)
    return seconds


def die() -> None:
    """Kill the worker process running this task (every attempt)."""
    os.kill(os.getpid(), signal.SIGKILL)


def die_once(marker: str) -> str:
    """Kill the worker the first time (creating ``marker``), return "survived" on the retry."""
    path = Path(marker)
    if not path.exists():
        path.write_text("died once\n")
        os.kill(os.getpid(), signal.SIGKILL)
    return "survived"


def with_tqdm(n: int) -> int:
    """Iterate a (disabled) tqdm bar: creates tqdm's multiprocessing lock in the worker."""
    from tqdm import tqdm

    return sum(1 for _ in tqdm(range(n), disable=False))


def fake_certify(shape: dict, spec: dict) -> dict:
    """A library-build task body without the certifier: behaviour chosen by the shape name.

    ``*-1`` raises, ``*-2`` sleeps past any test time limit, ``*-3`` kills its worker, anything else
    is reported "not certified" with a reason naming the shape and finger count.
    """
    name = shape["name"]
    if name.endswith("-1"):
        raise RuntimeError(f"planner crashed on {name}")
    if name.endswith("-2"):
        time.sleep(600)
    if name.endswith("-3"):
        die()
    return {"certified": False, "reason": f"fake: {name} N={spec['n_fingers']}", "seconds": 0.0,
            "certificate": None}


def real_or_fake(shape: dict, spec: dict) -> dict:
    """The real certifier for the library shapes (names without a seed), :func:`fake_certify` otherwise."""
    from agents.library_build import certify_task

    if "-" not in shape["name"]:
        return certify_task(shape, spec)
    return fake_certify(shape, spec)


def square_record(shape: dict, spec: dict) -> dict:
    """A library-build task body that always answers "not certified" at once."""
    return {"certified": False, "reason": "retried", "seconds": 0.0, "certificate": None}
