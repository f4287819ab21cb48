"""Episode-level certification of the expert's final squeeze on the largest plans (issue #15, item 3).

The expert reads its fingers from float32 proprioception, so in a form-closure squeeze the recorded
fingers sit a nanometre or two off the certified grasp: at the goal some finger is then more than the
verifier's 1e-9 m tolerance inside the object, while a pose a fraction of a nanometre and some ten
nanoradians away is free. The crush proof's last-resort refinement
(:mod:`certifier.verify.witness_refine`) finds such poses; every one is still checked exactly, so a
recording that squeezes the object by more than the tolerance stays uncertified.
"""

from __future__ import annotations

import numpy as np
import pytest

from agents.plan_library import expert_env, library_plan
from certifier.geometry import get_shape
from certifier.trajectory import certify_trajectory, contact_goal
from certifier.verify import finger_clearances
from certifier.verify.cage import PENETRATION_TOL
from certifier.verify.witness_refine import refine_pose
from grasp_env.config import EnvConfig

SQUARE = get_shape("square")  # sides at +-3 cm
RADIUS = 0.005
#: Disk fingers of a form-closure grasp of the square, touching it at the goal.
GRASP = np.array([[0.035, 0.01], [-0.035, -0.01], [0.01, 0.035], [-0.01, -0.035]])


def _rigid(fingers: np.ndarray, dx: float, dy: float, dth: float) -> np.ndarray:
    c, s = np.cos(dth), np.sin(dth)
    return fingers @ np.array([[c, s], [-s, c]]) + np.array([dx, dy])


def test_refine_pose_finds_the_pocket_of_a_grasp_a_few_nanometres_off():
    fingers = _rigid(GRASP, 2e-9, -1.5e-9, 4e-8)  # the grasp of the object at (2 nm, -1.5 nm, 40 nrad)
    at_goal = finger_clearances(SQUARE, fingers, RADIUS, np.zeros((1, 3))).min()
    assert at_goal < -PENETRATION_TOL  # the goal itself is no witness
    pose, clearance = refine_pose(SQUARE, RADIUS, fingers, fingers, (0.0, 0.0, 0.0))
    assert clearance >= -0.1 * PENETRATION_TOL
    assert finger_clearances(SQUARE, fingers, RADIUS, np.array([pose])).min() == pytest.approx(clearance)
    np.testing.assert_allclose(pose, (2e-9, -1.5e-9, 4e-8), atol=5e-10)


def test_refine_pose_cannot_free_a_squeeze_deeper_than_the_tolerance():
    fingers = GRASP.copy()
    fingers[0, 0] -= 8e-9  # the +x finger 8 nm inside: every pose leaves some finger ~2 nm deep
    _, clearance = refine_pose(SQUARE, RADIUS, fingers, fingers, (0.0, 0.0, 0.0))
    assert clearance < -PENETRATION_TOL


def _expert_recording(name: str, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Fingers (T+1, N, 2) and initial pose of one expert episode of the largest plan of ``name``."""
    env, expert = expert_env(name)
    obs, info = env.reset(seed=seed)
    fingers, pose, done = [info["fingers"].copy()], np.asarray(info["object_pose"], float), False
    while not done:
        obs, _, term, trunc, info = env.step(expert.act(obs))
        fingers.append(info["fingers"].copy())
        done = term or trunc
    env.close()
    assert info["is_success"]
    return np.stack(fingers), pose


def _certify(name: str, fingers: np.ndarray, pose: np.ndarray):
    cfg = EnvConfig()
    return certify_trajectory(
        library_plan(name).shape,
        fingers,
        library_plan(name).finger_radius,
        goal=cfg.goal_pose,
        initial_pose=pose,
        tolerances=(cfg.success_translation_tol, cfg.success_rotation_tol),
    )


@pytest.fixture(scope="module")
def triangle() -> tuple[np.ndarray, np.ndarray]:
    return _expert_recording("triangle")


def test_the_triangle_experts_recorded_squeeze_is_certified(triangle):
    # before the refinement: invariance UNKNOWN ("no exactly collision-free pose found ... segment 4")
    verdict = _certify("triangle", *triangle)
    assert verdict.certified, verdict.reason


def test_the_same_squeeze_pressed_a_few_nanometres_deeper_is_refused(triangle):
    fingers, pose = triangle
    shape, r = library_plan("triangle").shape, library_plan("triangle").finger_radius
    pressed = fingers.copy()
    k = len(fingers) - 4  # a knot of the final slide, all four fingers on the object
    pressed[k, 3, 1] += 6e-9  # the finger on the bottom facet 6 nm further up, into the object
    _, best = refine_pose(shape, r, pressed[k], pressed[k], (0.0, 0.0, 0.0))
    assert best < -PENETRATION_TOL  # no pose near the goal is free at that instant
    verdict = _certify("triangle", pressed, pose)
    assert not verdict.certified
    assert verdict.verdicts()["invariance"] in ("UNKNOWN", "REFUTED"), verdict.reason


#: The final fingers (m) the expert recorded (float32 proprioception, episode seed 0) on the cross's
#: grown MIP plan, its largest-set certificate until the ray ring replaced it: one finger in a
#: reflex corner 1.03 nm inside the cross at the goal.
CROSS_RECORDED_FINAL = np.array([
    [0.020000001023444382, -0.0440000021620748], [-0.020000000540054075, 0.01999999974842988],
    [0.04400000039104256, -0.02000000080082443], [0.019999998973411558, -0.03950000161296583],
])


def test_contact_goal_clears_a_finger_in_the_crosss_reflex_corner():
    # contact_goal's central slopes alone left the goal unmoved (convergence REFUTED), the
    # one-sided refinement moves it < 1 nm
    fingers = CROSS_RECORDED_FINAL
    shape, r = get_shape("cross"), RADIUS
    goal = np.zeros(3)
    assert finger_clearances(shape, fingers, r, goal[None]).min() < -PENETRATION_TOL
    moved = contact_goal(shape, fingers, r, goal)
    assert moved is not None
    assert finger_clearances(shape, fingers, r, moved[None]).min() >= -PENETRATION_TOL / 2
    assert np.abs(moved - goal).max() <= 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("name", ["L", "I-beam", "U", "cross"])
def test_the_experts_recorded_squeeze_is_certified(name):
    from helpers_squeeze import deepest_squeeze

    fingers, pose = _expert_recording(name)
    depth, _ = deepest_squeeze(library_plan(name).shape, library_plan(name).finger_radius, fingers)
    assert depth >= -PENETRATION_TOL  # a pose within the tolerance exists at every squeeze step
    verdict = _certify(name, fingers, pose)
    assert verdict.certified, verdict.reason


@pytest.mark.slow
def test_the_rectangle_experts_recording_squeezes_deeper_than_the_tolerance():
    # float32 proprioception leaves the rectangle's two x fingers 4.4 nm closer than the object is
    # wide at one recorded step of the final slide: no pose is free there, so no certificate
    from helpers_squeeze import deepest_squeeze

    fingers, pose = _expert_recording("rectangle")
    plan = library_plan("rectangle")
    depth, _ = deepest_squeeze(plan.shape, plan.finger_radius, fingers)
    assert depth < -PENETRATION_TOL
    assert not _certify("rectangle", fingers, pose).certified
