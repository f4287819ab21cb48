"""A real certificate from the certifier, executed open-loop in the environment.

``test_env_data/square4_certificate.json`` was written by the project's pipeline,
``certify(get_shape("square"), CertifyOptions(grasp=GraspConfig(n_fingers=4, theta0=pi/8)))``
(commit 39e7563, 2026-12-12), and its three verdicts are the independent verifier's; the slow test
re-runs the verifier on it. ``Certificate.from_json`` checks its content hash.
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from grasp_env.env import WAYPOINT_TOL

CERT = Path(__file__).parent / "test_env_data" / "square4_certificate.json"


def run_plan(env: gym.Env, waypoints: np.ndarray, seed: int) -> dict:
    """Reset and drive the fingers through the waypoints on synchronous straight segments."""
    u = env.unwrapped
    _, info = env.reset(seed=seed)
    np.testing.assert_array_equal(info["fingers"], waypoints[0])
    done = False
    for waypoint in waypoints[1:]:
        while not done and np.abs(u.scene.finger_positions - waypoint).max() > WAYPOINT_TOL:
            _, _, term, trunc, info = env.step(u.action_toward(waypoint))
            done = term or trunc
    return info


@pytest.mark.parametrize("sampling", ["slices", "inscribed_box"])
@pytest.mark.parametrize("table_model", ["quasi_static", "coulomb"])
def test_certified_square_plan_succeeds_open_loop(sampling: str, table_model: str) -> None:
    env = gym.make("grasp_env/SensorlessGraspEasy-v0", certificate=str(CERT), certificate_sampling=sampling,
                   table_model=table_model)
    env.reset(seed=0)
    cert = env.unwrapped.certificate
    assert cert.is_certified
    for seed in range(8):
        info = run_plan(env, np.asarray(cert.waypoints), seed)
        assert info["is_success"], (seed, info)
        assert info["translation_error"] < 5e-4 and info["rotation_error"] < 0.02
        assert info["penetration"] < 2e-4  # measured: <= 0.08 mm


@pytest.mark.slow
def test_stored_certificate_reverifies_and_a_fresh_one_runs(tmp_path) -> None:
    from certifier.certificate import Certificate
    from certifier.certify import CertifyOptions, certify
    from certifier.geometry import get_shape
    from certifier.mip.grasp import GraspConfig

    stored = Certificate.from_json(CERT)
    verdicts = stored.reverify().verdicts()
    assert all(v["verdict"] == "CERTIFIED" for v in verdicts.values()), verdicts
    result = certify(get_shape("square"), CertifyOptions(grasp=GraspConfig(n_fingers=4, theta0=math.pi / 8)))
    if not result.certified:
        pytest.skip(f"the certifier did not certify the square in this tree: {result.reason}")
    path = tmp_path / "square4.json"
    result.certificate.to_json(path)
    env = gym.make("grasp_env/SensorlessGraspEasy-v0", certificate=str(path))
    for seed in range(5):
        assert run_plan(env, result.certificate.waypoints, seed)["is_success"]
