"""Recorded finger trajectories as plans: merging steps that the synchronous-segment semantics allows.

Between control steps every finger moves along a straight segment with one common parameter, which
is exactly the plan semantics of the certifier, so the positions after each control step are
waypoints of a plan. Consecutive segments merge into one when every finger's second displacement
is the same non-negative multiple of its first (within ``tol`` metres of the recorded positions);
steps in which no finger moves are dropped. The result is the same motion with far fewer
waypoints, which keeps the episode-level verification affordable.
"""

from __future__ import annotations

import numpy as np

#: Largest distance (m) between a recorded position and the merged plan's position at that time.
MERGE_TOL = 1e-7


def simplify_trajectory(fingers: np.ndarray, tol: float = MERGE_TOL) -> np.ndarray:
    """Waypoints (K+1, N, 2) describing the recorded trajectory ``fingers`` (T+1, N, 2) within ``tol``."""
    f = np.asarray(fingers, dtype=float)
    if f.ndim != 3 or f.shape[2] != 2 or len(f) < 1:
        raise ValueError(f"fingers must be (T+1, N, 2), got {f.shape}")
    keep = [f[0]]
    seg_start = 0
    for t in range(1, len(f)):
        if np.abs(f[t] - keep[-1]).max() <= tol and t - 1 == seg_start:
            seg_start = t              # nothing moved since the last kept waypoint: drop the step
            continue
        # try extending the current segment (keep[-1] -> f[t]) over the recorded points in between
        a, b = keep[-1], f[t]
        d = b - a
        ok = True
        for k in range(seg_start + 1, t):
            p = f[k]
            # common parameter s from the largest displacement, then check every finger
            i = np.unravel_index(np.argmax(np.abs(d)), d.shape)
            s = (p[i] - a[i]) / d[i] if abs(d[i]) > 0 else 0.0
            if not (-tol <= s <= 1 + tol) or np.abs(a + s * d - p).max() > tol:
                ok = False
                break
        if not ok:
            keep.append(f[t - 1])
            seg_start = t - 1
    if len(keep) == 1 or np.abs(keep[-1] - f[-1]).max() > 0:
        keep.append(f[-1])
    return np.stack(keep)
