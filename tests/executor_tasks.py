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


def relabelled_certified(shape: dict, spec: dict) -> dict:
    """A library-build task body answering "certified" at once, for format tests only: the shipped
    cross MIP certificate (a small file) relabelled with this shape and the plan key of (shape,
    spec) (its verdicts are the cross's, so it is no certificate of this shape; the checked loader
    accepts it because it re-runs no verifier). Shapes named ``*-1`` are answered "not certified"
    instead. The search summary is made up: two trials, the second certified at 2.5 s."""
    from dataclasses import replace

    from agents.plan_library import PLANS_DIR, plan_key, spec_from_dict
    from certifier.certificate import Certificate
    from certifier.geometry import Shape

    trials = [{"candidate": "funnel(a)", "certified": False, "seconds": 1.0, "elapsed": 1.0, "volume": None,
               "reason": "invariance REFUTED: the object can escape at the first waypoint"},
              {"candidate": "funnel(b)", "certified": True, "seconds": 1.5, "elapsed": 2.5,
               "volume": 1e-6, "reason": "certified"}]
    if shape["name"].endswith("-1"):
        return {"certified": False, "reason": "no certified plan among 1 candidates", "seconds": 1.0,
                "certificate": None, "search": {"satisfied": False, "wall_seconds": 4.0, "setup_seconds": 3.0,
                                                "first_certificate_seconds": None, "trials": trials[:1]}}
    s = Shape.from_dict(shape)
    cert = Certificate.from_json(PLANS_DIR / "cross.json")
    sp = spec_from_dict(spec)
    cert = replace(cert, shape=s, n_fingers=sp.n_fingers,
                   notes={**cert.notes, "plan_key": plan_key(s, sp), "plan_spec": sp.key_fields(),
                          "planner": "funnel(b)"})
    return {"certified": True, "reason": "largest certified set found", "seconds": 3.0,
            "certificate": cert.to_json(),
            "search": {"satisfied": False, "wall_seconds": 6.0, "setup_seconds": 2.0,
                       "first_certificate_seconds": 4.5, "trials": trials}}
