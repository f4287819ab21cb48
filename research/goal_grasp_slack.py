"""Does a certificate's goal grasp immobilise the object? Gaps of the goal fingers and probe margins.

For a certificate file: each goal finger's gap to the object at the goal pose (signed distance minus
the finger radius; 0 = touching), the number of collision-free poses on a grid around the goal (1 =
only the goal: the fingers leave no slack), and the probe margin: the largest extra finger
penetration in the worst of the environment's 26 probe directions (``grasp_env.rewards``; the
success test needs ``probe_penetration``, 0.2 mm). With ``--episodes CSV`` (the per-episode table of
``certgrasp simulate --out``) the same margin and the largest finger gap at every episode's final
pose, split by success (the fingers are at the last waypoint when the hand is at rest).

    python -m research.goal_grasp_slack agents/plans/triangle.json --episodes out/triangle.csv
"""

from __future__ import annotations

import argparse
import csv

import numpy as np

#: Pose grid around the goal for the free-pose count: half-widths (m, m, rad) and points per axis.
GRID_HALF = (6e-4, 6e-4, 0.03)
GRID_POINTS = (61, 61, 121)


def probe_margin(
    dist, config, pose: np.ndarray, fingers: np.ndarray, radius: float
) -> tuple[float, np.ndarray]:
    """Worst-direction extra penetration (m) of the probe at ``pose`` and that direction."""
    from grasp_env.rewards import probe_directions

    u = probe_directions()
    scale = np.array([config.probe_translation, config.probe_translation, config.probe_rotation])
    now = np.maximum(radius - dist.signed_distance(pose[None], fingers)[0], 0.0)
    deeper = (radius - dist.signed_distance(pose[None] + u * scale, fingers) - now[None]).max(axis=1)
    k = int(deeper.argmin())
    return float(deeper[k]), u[k]


def main(argv: list[str] | None = None) -> int:
    """Print the goal-grasp report."""
    from certifier.certificate import Certificate
    from certifier.geometry.distance import ShapeDistance
    from grasp_env.config import EnvConfig

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("certificate")
    p.add_argument("--episodes", help="per-episode CSV of certgrasp simulate --out")
    args = p.parse_args(argv)
    cert = Certificate.from_json(args.certificate, require_certified=False)
    cfg, r = EnvConfig(), cert.finger_radius
    dist = ShapeDistance(cert.shape)
    fingers = np.asarray(cert.waypoints[-1], dtype=float)
    goal = np.asarray(cert.goal_pose, dtype=float)
    gaps = dist.signed_distance(goal[None], fingers)[0] - r
    print(f"{args.certificate}: goal finger gaps (mm): " + ", ".join(f"{1e3 * g:.4f}" for g in gaps))
    axes = [np.linspace(c - h, c + h, n) for c, h, n in zip(goal, GRID_HALF, GRID_POINTS, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    free = grid[dist.signed_distance(grid, fingers).min(axis=1) - r >= -1e-9]
    line = f"collision-free grid poses around the goal: {len(free)} of {len(grid)}"
    if len(free) > 1:
        lo, hi = free.min(axis=0), free.max(axis=0)
        line += (f" (x {1e3 * lo[0]:.3f}..{1e3 * hi[0]:.3f} mm, y {1e3 * lo[1]:.3f}..{1e3 * hi[1]:.3f} mm, "
                 f"theta {lo[2]:.4f}..{hi[2]:.4f} rad)")
    print(line)
    m, u = probe_margin(dist, cfg, goal, fingers, r)
    print(f"probe margin at the goal: {1e3 * m:.4f} mm (needs {1e3 * cfg.probe_penetration:.3f} mm), "
          f"worst direction {np.round(u, 3).tolist()}")
    if args.episodes:
        with open(args.episodes, newline="") as fh:
            rows = list(csv.DictReader(fh))
        for label, want in (("successes", "True"), ("failures", "False")):
            sel = [row for row in rows if row["success"] == want]
            if not sel:
                print(f"{label}: none")
                continue
            poses = np.array([[float(row[k]) for k in ("x", "y", "theta")] for row in sel])
            margins = np.array([probe_margin(dist, cfg, q, fingers, r)[0] for q in poses])
            widest = (dist.signed_distance(poses, fingers) - r).max(axis=1)
            steps = sorted({int(row["steps"]) for row in sel})
            print(f"{label} {len(sel)}: probe margin {1e3 * margins.min():.4f}.."
                  f"{1e3 * margins.max():.4f} mm, largest finger gap {1e3 * widest.min():.3f}.."
                  f"{1e3 * widest.max():.3f} mm, steps {steps}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
