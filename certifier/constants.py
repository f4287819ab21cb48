"""Defaults shared by the certifier, the environment and the CLI (one place for each number)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Defaults:
    """Default parameters, SI units (metres, radians)."""

    #: Radius of the disk fingers in simulation; certificates plan against the object dilated by it.
    finger_radius: float = 0.005
    #: Half-width of the square workspace centred on the nominal object pose.
    workspace_half_width: float = 0.15
    #: Number of fingers when a caller does not say. Four: frictionless first-order form closure needs
    #: four contact normals, and no library shape is certifiable with three (see the README).
    n_fingers: int = 4
    #: Candidates a reproducible certified-set search (no wall-clock budget) verifies per shape and
    #: finger count, as in a library build's search spec.
    search_candidates: int = 60
    #: Work units (:class:`certifier.verify.limits.WorkCosts`, about one orientation slice each) one
    #: candidate's verification may use inside the certified-set search before it counts as UNKNOWN:
    #: about three times what the most expensive shipped plan measured needs with the wedge search
    #: (the work column of docs/bench_verify_limits.md, ``python -m scripts.bench.verify``).
    search_candidate_work: float = 300_000.0
    #: Wall-clock seconds one candidate's verification may take inside the search: the guard against
    #: what the work count misses, above what the work limit takes on a loaded machine (the search
    #: also clips it to what is left of its budget).
    search_candidate_seconds: float = 600.0


DEFAULTS = Defaults()
