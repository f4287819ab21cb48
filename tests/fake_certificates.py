"""A duck-typed certificate for harness tests (NOT a verified plan: it only exercises the plumbing)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from shapely.geometry import box

from certifier.geometry import get_shape
from certifier.pose_set import PoseBox, PoseSlice, SlicedPoseSet


@dataclass(frozen=True)
class FakeCertificate:
    """Exactly the certificate fields the environment, the expert and the harness read."""

    shape: Any
    n_fingers: int
    finger_radius: float
    waypoints: Any
    initial_set: Any
    goal_pose: tuple = (0.0, 0.0, 0.0)
    is_certified: bool = True

    def digest(self) -> str:
        """A content hash of the fields (as :meth:`certifier.certificate.Certificate.digest` names one)."""
        import hashlib
        import json

        from certifier.geometry.shape import shape_digest

        text = json.dumps([shape_digest(self.shape), self.n_fingers, self.finger_radius,
                           np.asarray(self.waypoints, float).tolist(), self.initial_set.to_dict(),
                           list(self.goal_pose)], sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def square_pinwheel() -> FakeCertificate:
    """A four-finger pinwheel squeeze of the 6 cm square from a ±2 mm, ±0.03 rad set."""
    start = np.array([[0.01, 0.07], [-0.07, 0.01], [-0.01, -0.07], [0.07, -0.01]])
    goal = np.array([[0.01, 0.0345], [-0.0345, 0.01], [-0.01, -0.0345], [0.0345, -0.01]])
    init = SlicedPoseSet(
        (PoseSlice(-0.03, 0.03, box(-0.002, -0.002, 0.002, 0.002)),), PoseBox((0.002, 0.002, 0.03))
    )
    return FakeCertificate(get_shape("square"), 4, 0.005, np.stack([start, goal]), init)
