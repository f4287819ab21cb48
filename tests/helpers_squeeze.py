"""How deep a recorded finger trajectory squeezes the object near the goal (for the episode tests).

At each recorded step whose fingers all lie within ``NEAR`` of the object at the goal (or a
symmetric copy), the best smallest finger clearance over object poses near it, found by the crush
proof's own refinement (:func:`certifier.verify.witness_refine.refine_pose`, a local search). Below
``-PENETRATION_TOL`` no pose there is free up to the verifier's tolerance (as far as that search
sees), so the recording cannot be certified.
"""

from __future__ import annotations

import numpy as np

from certifier.geometry.symmetry import symmetry_group
from certifier.verify import finger_clearances
from certifier.verify.witness_refine import refine_pose

#: Largest clearance (m) of the farthest finger for a step to count as a squeeze.
NEAR = 2e-4


def deepest_squeeze(shape, finger_radius: float, fingers: np.ndarray) -> tuple[float, int | None]:
    """(smallest best clearance in metres, its step) over the squeeze steps; (inf, None) if none."""
    sym = symmetry_group(shape)
    goals = [tuple(float(v) for v in sym.rotate_pose((0.0, 0.0, 0.0), a)) for a in sym.angles]
    worst, where = float("inf"), None
    for k, f in enumerate(np.asarray(fingers, dtype=float)):
        starts = [g for g in goals
                  if finger_clearances(shape, f, finger_radius, np.array([g]))[0].max() <= NEAR]
        if not starts:
            continue
        best = max(refine_pose(shape, finger_radius, f, f, g)[1] for g in starts)
        if best < worst:
            worst, where = best, k
    return worst, where
