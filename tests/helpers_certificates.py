"""A small real certificate for the agents/oracle/demo tests, built without the MIP.

Four disk fingers close radially onto a form-closure grasp of the 6 cm square (contacts offset
along the sides so that the moments have both signs); the independent verifier certifies the plan
in a few seconds, and the result is cached for the test session.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from certifier.certificate import Certificate, unverified_verdicts
from certifier.geometry import get_shape
from certifier.verify import verify_plan

RADIUS = 0.005
#: Finger centres touching the square's sides (half-size 3 cm) with disks of radius 5 mm.
GRASP = np.array(
    [[0.03 + RADIUS, 0.01], [-0.03 - RADIUS, -0.01], [0.01, 0.03 + RADIUS], [-0.01, -0.03 - RADIUS]]
)
SCALES = (1.12, 1.06, 1.02, 1.0)


@lru_cache(maxsize=1)
def square_certificate() -> Certificate:
    """The verifier-certified closing plan on the square (raises if the verifier does not certify it)."""
    shape = get_shape("square")
    waypoints = np.stack([GRASP * k for k in SCALES])
    result = verify_plan(shape, waypoints, finger_radius=RADIUS)
    cert = Certificate(
        shape=shape,
        n_fingers=4,
        finger_radius=RADIUS,
        waypoints=waypoints,
        theta_schedule=(0.0,) * (len(SCALES) - 1),
        goal_pose=(0.0, 0.0, 0.0),
        goal_contacts=(None,) * 4,
        limit_rule="isolating",
        initial_set=None,
        verdicts=unverified_verdicts("not verified yet"),
        solver_stats={"source": "hand-made closing plan"},
    ).with_verification(result)
    if not cert.is_certified:
        raise AssertionError(f"the hand-made square plan is not certified: {cert.failed_properties()}")
    return cert


def certificate_env(cert: Certificate, **kw):
    """The main environment id set up for ``cert`` (its shape, finger count and radius)."""
    import gymnasium as gym

    import grasp_env  # noqa: F401  (registers the ids)

    kwargs = {
        "shape": cert.shape.to_dict(),
        "n_fingers": cert.n_fingers,
        "finger_radius": cert.finger_radius,
        "open_hand_margin": 0.0,
        **kw,
    }
    return gym.make("grasp_env/SensorlessGrasp-v0", certificate=cert, **kwargs)
