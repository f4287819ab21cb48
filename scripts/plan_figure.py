"""The Fig. 3-8 style picture of a certificate: sampled initial poses in grey, goal, finger paths."""

from __future__ import annotations

import numpy as np


def plan_figure(cert, path: str, n_poses: int = 40, seed: int = 0) -> str:
    """Draw ``cert`` with ``n_poses`` initial poses sampled (seeded) from its certified initial set."""
    from certifier.plotting import plot_plan, save

    poses = None
    if cert.initial_set is not None:
        poses = cert.initial_set.sample(np.random.default_rng(seed), n_poses)
    status = "certified" if cert.is_certified else "NOT certified"
    ax = plot_plan(
        cert.shape,
        cert.waypoints,
        poses,
        goal=cert.goal_pose,
        finger_radius=cert.finger_radius,
        title=f"{cert.shape.name}, N={cert.n_fingers}, T={cert.n_steps} ({status})",
    )
    return save(ax, path)
