"""Limits on one verification: a deterministic work count and a wall-clock deadline.

A :class:`VerificationLimit` bounds one :func:`certifier.verify.verify_plan` call (or any block of
verifier work run inside :func:`metered`). It is *not* a property of a certificate: a verification
that finishes within its limit does exactly the same work, and returns exactly the same result
(verdicts, details, digests), as one without a limit; one that reaches the limit stops and answers
UNKNOWN with a reason naming the limit and the stage it was in, never CERTIFIED. So the limit is
an argument of the call, not a field of :class:`certifier.verify.types.VerifierConfig` (which is
stored in certificates and hashed into their digests).

Two bounds, both checked cooperatively (no threads, no signals) wherever the verifier's long loops
:func:`charge` a unit of work:

* ``work``: a budget of work units, the weighted count of the expensive steps (:class:`WorkCosts`:
  orientation slices built, flood-fill expansions, crush-proof witness tests, exact path samples,
  observability cells, wedge-search motion steps). It depends on the plan and the configuration
  only, never on the machine's speed, so a search limited by it gives the same results anywhere.
* ``seconds``: a wall-clock deadline, the guard against what the counts miss (a single slow
  geometric operation between two charges cannot be interrupted; the check follows it).

When a bound is reached, :class:`LimitReached` is raised from the loop that charged; the caller of
:func:`metered` (``verify_plan``) turns it into an UNKNOWN verdict. Nothing partial survives: the
exception unwinds every stage, so no verdict is built from an interrupted computation.
"""

from __future__ import annotations

import contextvars
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, fields


@dataclass(frozen=True)
class WorkCosts:
    """Work units charged per step of the verifier's long loops (one unit ~ one slice built)."""

    #: One orientation slice of a :class:`certifier.verify.cspace.SliceSpace` built (a shapely
    #: union and difference of the finger C-obstacles).
    slice: float = 1.0
    #: One node expanded by a flood fill (its neighbour tests).
    flood_step: float = 0.5
    #: One candidate witness pose tested by the crush proof over a sub-span (exact clearances).
    crush_witness: float = 0.5
    #: One exact free region built to propose crush witnesses (a shapely difference and an
    #: inscribed-circle search).
    crush_pole: float = 2.0
    #: One trust-region step of the crush proof's last-resort witness refinement
    #: (:mod:`certifier.verify.witness_refine`: seven piece-clearance evaluations and a small LP).
    crush_refine: float = 1.0
    #: One pose proposal step of the crush refutation's entry path search
    #: (:mod:`certifier.verify.crush_entry`: seven static clearance evaluations of a Nelder-Mead run).
    crush_entry: float = 1.0
    #: One pose evaluated by an exact path check (:func:`certifier.verify.exact.check_path`).
    path_sample: float = 0.001
    #: One cell evaluated by the observability branch and bound.
    observability_cell: float = 0.001
    #: One surviving cell's distance to the goal modulo symmetry (a Python-level loop).
    observability_distance: float = 0.05
    #: One model instant of the adversarial wedge search (the finger step, the reachable-set checks).
    wedge_instant: float = 8.0
    #: One sampled pose moved at one instant of the wedge search (the pose-change QPs).
    wedge_step: float = 0.05
    #: One polygon intersection of the certified initial set's inscribed box search.
    box_overlay: float = 0.5
    #: One square half-size bisection of that search (30 ``covers`` tests).
    box_fit: float = 7.0


COSTS = WorkCosts()
KINDS = tuple(f.name for f in fields(WorkCosts))


@dataclass(frozen=True)
class VerificationLimit:
    """Bounds on one verification; ``math.inf`` for either means none."""

    #: Wall-clock seconds from the start of the verification.
    seconds: float = math.inf
    #: Work units (:class:`WorkCosts`).
    work: float = math.inf

    def __post_init__(self) -> None:
        for name in ("seconds", "work"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or not v > 0:
                raise ValueError(f"VerificationLimit: {name} must be positive or math.inf, got {v!r}")

    @property
    def unlimited(self) -> bool:
        """True when neither bound is finite."""
        return math.isinf(self.seconds) and math.isinf(self.work)

    def describe(self) -> str:
        """'120 s, 400000 work units' (the finite bounds), or 'none'."""
        parts = ([] if math.isinf(self.seconds) else [f"{self.seconds:.3g} s"]) + (
            [] if math.isinf(self.work) else [f"{self.work:.6g} work units"]
        )
        return ", ".join(parts) or "none"


NO_LIMIT = VerificationLimit()


class LimitReached(Exception):  # noqa: N818 - a control-flow signal, not an error of the input
    """A bound of a :class:`VerificationLimit` was reached; ``reason`` names it and the stage.

    Deliberately not a ``ValueError``/``RuntimeError``: no generic handler inside the verifier may
    swallow it and carry on with a partial computation.
    """

    def __init__(self, reason: str, kind: str, meter: Meter) -> None:
        super().__init__(reason)
        self.reason = reason
        self.kind = kind  # "time" or "work"
        self.details = meter.to_dict()


class Meter:
    """The work done and the time spent by one metered verification, against its limit."""

    def __init__(self, limit: VerificationLimit, parent: Meter | None = None) -> None:
        self.limit = limit
        self.parent = parent  # an enclosing block's meter: charged too, so its bounds still hold
        self.start = time.perf_counter()
        self.deadline = self.start + limit.seconds
        self.counts: dict[str, int] = dict.fromkeys(KINDS, 0)
        self.work = 0.0
        self.stage = "the verification"

    def charge(self, kind: str, n: int = 1) -> None:
        """Count ``n`` steps of ``kind``; raise :class:`LimitReached` past either bound."""
        self.counts[kind] += n
        self.work += getattr(COSTS, kind) * n
        if self.work > self.limit.work:
            raise LimitReached(
                f"verification work limit of {self.limit.work:.6g} units reached in {self.stage} "
                f"({self._count_text()})",
                "work",
                self,
            )
        if time.perf_counter() > self.deadline:
            raise LimitReached(
                f"verification time limit of {self.limit.seconds:.3g} s reached in {self.stage}",
                "time",
                self,
            )
        if self.parent is not None:
            self.parent.charge(kind, n)

    def _count_text(self) -> str:
        return ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in self.counts.items() if v)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready: the limit, the stage, the work units and counts, the seconds spent."""
        return {
            "seconds_limit": None if math.isinf(self.limit.seconds) else self.limit.seconds,
            "work_limit": None if math.isinf(self.limit.work) else self.limit.work,
            "stage": self.stage,
            "work": round(self.work, 3),
            "counts": {k: v for k, v in self.counts.items() if v},
            "seconds": round(time.perf_counter() - self.start, 3),
        }


_ACTIVE: contextvars.ContextVar[Meter | None] = contextvars.ContextVar("certifier_verify_meter", default=None)


def charge(kind: str, n: int = 1) -> None:
    """Charge ``n`` steps of ``kind`` (a :class:`WorkCosts` field) to the active meter, if any.

    Called from the verifier's long loops; without an active meter (no limit) it does nothing.
    """
    meter = _ACTIVE.get()
    if meter is not None:
        meter.charge(kind, n)


def set_stage(text: str) -> None:
    """Name the stage the active meter is in (for the reason of a reached limit); no-op without one."""
    meter = _ACTIVE.get()
    if meter is not None:
        meter.stage = text


def active_meter() -> Meter | None:
    """The meter of the innermost :func:`metered` block, if any."""
    return _ACTIVE.get()


@contextmanager
def metered(limit: VerificationLimit | None = None) -> Iterator[Meter]:
    """Run the block under its own meter with ``limit`` (None: none, only counting the work); the
    meter also charges an enclosing block's meter, so the enclosing bounds still hold inside."""
    meter = Meter(limit or NO_LIMIT, _ACTIVE.get())
    token = _ACTIVE.set(meter)
    try:
        yield meter
    finally:
        _ACTIVE.reset(token)


__all__ = [
    "COSTS",
    "KINDS",
    "NO_LIMIT",
    "LimitReached",
    "Meter",
    "VerificationLimit",
    "WorkCosts",
    "active_meter",
    "charge",
    "metered",
    "set_stage",
]
