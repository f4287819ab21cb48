"""Physical sanity of the simulated table, fingers and object (numbers in the comments are measured)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # registers the ids
from certifier.geometry.distance import ShapeDistance
from grasp_env.config import GRAVITY, EnvConfig
from grasp_env.env import WAYPOINT_TOL

MAIN, EASY = "grasp_env/SensorlessGrasp-v0", "grasp_env/SensorlessGraspEasy-v0"
#: A first-order form-closure ("pinwheel") grasp of the 6 cm square by 5 mm disks: one finger per
#: face, offset 1 cm so that the four contact normals are not concurrent.
PINWHEEL = np.array([[0.01, 0.035], [-0.035, -0.01], [-0.01, -0.035], [0.035, 0.01]])


def synchronous_action(env: gym.Env, goals: np.ndarray) -> np.ndarray:
    """Delta action moving all fingers toward ``goals`` with one common s (straight segments)."""
    return env.unwrapped.action_toward(goals)


def test_action_toward_follows_a_synchronous_segment_at_the_speed_limit() -> None:
    env = gym.make(EASY)
    _, info = env.reset(seed=0)
    start = info["fingers"]
    goal = start * 0.6 + np.array([0.004, -0.002])
    u = env.unwrapped
    steps = 0
    while steps < 40:
        *_, info = env.step(u.action_toward(goal))
        steps += 1
        s = (info["fingers"] - start) / (goal - start)
        assert np.ptp(s) < 1e-6  # one common parameter s for every finger and coordinate
        if np.abs(info["fingers"] - goal).max() <= WAYPOINT_TOL:
            break
    assert np.abs(info["fingers"] - goal).max() <= WAYPOINT_TOL
    longest = np.linalg.norm(goal - start, axis=1).max()
    assert steps <= math.ceil(longest / u.config.max_step_travel) + 1


@pytest.mark.parametrize("table_model", ["quasi_static", "coulomb"])
@pytest.mark.parametrize("radius", [0.005, 0.0])
def test_no_tunnelling_at_max_speed_and_pushing_moves_the_object(table_model: str, radius: float) -> None:
    env = gym.make(MAIN, n_fingers=1, finger_radius=radius, table_model=table_model)
    _, info = env.reset(seed=0, options={"initial_pose": [0.0, 0.0, 0.0]})
    dist = ShapeDistance(env.unwrapped.shape)
    down = np.array([[0.0, -1.0]], np.float32)  # full speed straight down through the T's stem
    start = info["object_pose"]
    worst = math.inf
    for _ in range(60):
        *_, term, trunc, info = env.step(down)
        finger, pose = info["fingers"], info["object_pose"]
        worst = min(worst, float(dist.signed_distance(pose[None], finger)[0, 0]) - radius)
        assert finger[0, 1] > pose[1], "finger passed the object's centre: it tunnelled"
        if term:
            break
    assert worst > -5e-4, f"penetration {-worst * 1e3:.3f} mm"
    assert start[1] - info["object_pose"][1] > 0.02  # pushed by more than 2 cm


@pytest.mark.parametrize("table_model", ["quasi_static", "coulomb"])
def test_object_stays_still_when_fingers_are_still(table_model: str) -> None:
    env = gym.make(MAIN, table_model=table_model)
    _, info = env.reset(seed=5)
    still = np.zeros(env.action_space.shape, np.float32)
    for _ in range(30):
        *_, info2 = env.step(still)
    np.testing.assert_array_equal(info2["object_pose"], info["object_pose"])


@pytest.mark.parametrize("table_model", ["quasi_static", "coulomb"])
def test_object_comes_to_rest_after_a_push(table_model: str) -> None:
    env = gym.make(MAIN, n_fingers=1, table_model=table_model)
    env.reset(seed=0, options={"initial_pose": [0.0, 0.0, 0.0]})
    for _ in range(15):
        *_, info = env.step(np.array([[0.0, -1.0]], np.float32))
    assert info["n_contacts"] > 0
    still = np.zeros((1, 2), np.float32)
    for _ in range(10):
        *_, info = env.step(still)
    rest = info["object_pose"]
    for _ in range(20):
        *_, info = env.step(still)
    assert np.abs(info["object_pose"] - rest).max() < 1e-6


def test_coulomb_table_friction_stopping_distance() -> None:
    env = gym.make(MAIN, n_fingers=1, table_model="coulomb", table_friction=0.5).unwrapped
    env.reset(seed=0, options={"initial_pose": [0.0, 0.0, 0.0]})
    v = 0.2
    env.scene.body.velocity = (v, 0.0)
    for _ in range(20):
        env.scene.step_raw()
    travelled = env.scene.object_pose[0]
    expected = v * v / (2 * 0.5 * GRAVITY)  # 4.1 mm
    # pymunk integrates positions before applying the friction impulse: at most one extra step of travel
    assert expected - 1e-9 <= travelled <= expected + v * env.config.sim_dt + 1e-9


def test_quasi_static_object_keeps_no_velocity() -> None:
    env = gym.make(MAIN, n_fingers=1).unwrapped
    env.reset(seed=0, options={"initial_pose": [0.0, 0.0, 0.0]})
    env.scene.body.velocity = (0.2, 0.0)
    env.scene.step_raw()
    assert abs(env.scene.object_pose[0]) < 0.2 * env.config.sim_dt + 1e-12
    before = env.scene.object_pose
    env.scene.step_raw()
    np.testing.assert_array_equal(env.scene.object_pose, before)


@pytest.mark.parametrize("table_model, finger_friction", [("quasi_static", 0.0), ("quasi_static", 0.3),
                                                          ("coulomb", 0.0)])
def test_squeeze_converges_to_the_goal_grasp_with_small_penetration(table_model: str,
                                                                    finger_friction: float) -> None:
    env = gym.make(EASY, reward_mode="sparse", table_model=table_model, finger_friction=finger_friction)
    errors, depth = [], 0.0
    for seed in range(6):
        env.reset(seed=seed)
        for _ in range(env.unwrapped.config.episode_steps):
            _, reward, term, trunc, info = env.step(synchronous_action(env, PINWHEEL))
            depth = max(depth, info["penetration"])
            if term or trunc:
                break
        assert term and info["is_success"] and reward == 1.0, info
        errors.append((info["translation_error"], info["rotation_error"]))
    errors = np.array(errors)
    assert errors[:, 0].max() < 5e-4 and errors[:, 1].max() < 0.02
    # measured with 20 substeps: <= 0.25 mm transient (kinematic fingers press ~one substep of travel
    # into the pinched object before the solver pushes it out), ~0.1 mm when success is declared
    assert depth < 3e-4 and info["penetration"] < 2e-4


def test_fingers_that_do_not_immobilise_give_no_success() -> None:
    env = gym.make(EASY)
    _, info = env.reset(seed=0, options={"initial_pose": [0.0, 0.0, 0.0]})
    assert info["translation_error"] == 0.0 and not info["is_success"]  # in tolerance, but free
    # three fingers touching three faces leave the fourth side open: still not immobilised
    three = PINWHEEL.copy()
    three[3] = [0.06, 0.0]
    for _ in range(30):
        *_, info = env.step(synchronous_action(env, three))
    assert info["translation_error"] < EnvConfig().success_translation_tol and not info["is_success"]


def test_speed_limit_and_workspace_clamp() -> None:
    env = gym.make(MAIN)
    env.reset(seed=0)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    prev = u.scene.finger_positions
    for _ in range(100):
        *_, info = env.step(rng.uniform(-3, 3, env.action_space.shape).astype(np.float32))
        moved = np.linalg.norm(info["fingers"] - prev, axis=1)
        assert moved.max() <= u.config.max_step_travel + 1e-12
        assert np.abs(info["fingers"]).max() <= u.config.workspace_half_width - u.config.finger_radius + 1e-12
        prev = info["fingers"]


def test_absolute_mode_reaches_targets_exactly() -> None:
    env = gym.make(MAIN, n_fingers=3, action_mode="absolute")
    env.reset(seed=0)
    u = env.unwrapped
    a = np.array([[0.5, 0.6], [-0.6, -0.5], [0.6, -0.6]], np.float32)
    lim = u.config.workspace_half_width - u.config.finger_radius
    for _ in range(40):
        *_, info = env.step(a)
    np.testing.assert_array_equal(info["fingers"], a.astype(np.float64) * lim)


def test_pushing_the_object_out_of_the_workspace_terminates() -> None:
    env = gym.make(MAIN, n_fingers=1)
    env.reset(seed=0, options={"initial_pose": [0.0, 0.0, 0.0]})
    w = env.unwrapped.config.workspace_half_width
    for _ in range(80):
        _, reward, term, trunc, info = env.step(np.array([[0.0, -1.0]], np.float32))
        if term:
            break
    assert term and not trunc and not info["is_success"] and reward == 0.0
    assert abs(info["object_pose"][1]) > w


def test_truncation_after_episode_steps() -> None:
    env = gym.make(MAIN, episode_steps=5, obs_type="proprio")
    obs, _ = env.reset(seed=0)
    assert obs[-1] == 0.0
    zero = np.zeros(env.action_space.shape, np.float32)
    flags = [env.step(zero)[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    assert env.step(zero)[0][-1] == 1.0  # the elapsed fraction saturates at 1


# ---- penetration guard (issue 14: fingers passed through a pinched object) -------------------------
def _pinch(env: gym.Env, i: int, j: int) -> np.ndarray:
    """Fingers i and j at full speed toward each other's position (through the object), others still."""
    f = env.unwrapped.scene.finger_positions
    a = np.zeros(env.action_space.shape, np.float32)
    for k, other in ((i, j), (j, i)):
        d = f[other] - f[k]
        a[k] = d / np.linalg.norm(d)
    return a


def _exact_penetration(env: gym.Env, info: dict) -> np.ndarray:
    sd = ShapeDistance(env.unwrapped.shape).signed_distance(info["object_pose"][None], info["fingers"])[0]
    return env.unwrapped.config.finger_radius - sd


@pytest.mark.parametrize("version", ["v0", "v1"])
@pytest.mark.parametrize("shape", ["square", "T"])
def test_a_pinch_ends_in_a_crush_with_bounded_penetration(shape: str, version: str) -> None:
    env = gym.make(grasp_env.versioned(MAIN, version), shape=shape, n_fingers=2)
    cfg = env.unwrapped.config
    _, info = env.reset(seed=3)
    crushed_at = None
    for t in range(60):
        _, reward, term, trunc, info = env.step(_pinch(env, 0, 1))
        pen = _exact_penetration(env, info)
        assert pen.max() <= cfg.crush_penetration, f"step {t}: {pen.max() * 1e3:.3f} mm"
        assert pen.max() < cfg.finger_radius  # no finger centre inside the object
        if info["crushed"]:
            crushed_at = t
            break
    assert crushed_at is not None and term and not info["is_success"] and reward == 0.0
    assert info["penetration"] == pytest.approx(max(pen.max(), 0.0), abs=1e-12)  # info is exact
    # ignoring the termination and squeezing on cannot push a finger deeper
    for _ in range(20):
        *_, info = env.step(_pinch(env, 0, 1))
        assert info["crushed"] and _exact_penetration(env, info).max() <= cfg.crush_penetration
    # moving the fingers apart again is allowed
    *_, info = env.step(-_pinch(env, 0, 1))
    assert not info["crushed"]


@pytest.mark.parametrize("version", ["v0", "v1"])
@pytest.mark.parametrize("shape", ["square", "T"])
@pytest.mark.parametrize("policy", ["random", "squeeze", "pinch"])
def test_seeded_random_and_adversarial_actions_never_pass_through(shape: str, policy: str,
                                                                   version: str) -> None:
    from scripts.bench.physics import run_policy

    tally = run_policy(shape, policy, 2000 if policy == "random" else 400, seed=1,
                       env_id=grasp_env.versioned(MAIN, version))
    assert tally.pass_throughs == 0
    assert tally.max_penetration <= EnvConfig().crush_penetration
    if policy != "random":
        assert tally.crushed > 0  # the adversaries do pinch the object


def test_guarded_scene_accepts_any_target_jump() -> None:
    """A direct scene call may jump a finger far through the object: the guard stops it at the surface."""
    env = gym.make(MAIN, shape="square", n_fingers=2).unwrapped
    env.reset(seed=0, options={"initial_pose": [0.0, 0.0, 0.0]})
    env.scene.move_fingers([[-0.05, 0.0], [0.05, 0.0]])
    crushed = env.scene.move_fingers([[0.05, 0.0], [-0.05, 0.0]])  # each through the object
    assert crushed and env.scene.crushed
    assert np.all(env.scene.finger_positions[:, 0] * [1, -1] < -0.03)  # both still outside
    assert env.scene.penetration() <= env.config.crush_penetration


def test_pinch_replay_is_bit_identical() -> None:
    from gymnasium.utils.env_checker import data_equivalence

    def run() -> list:
        env = gym.make(MAIN, shape="square", n_fingers=2)
        out = [env.reset(seed=3)]
        for _ in range(40):
            out.append(env.step(_pinch(env, 0, 1)))
            if out[-1][2]:
                out.append(env.reset(seed=4))
        return out

    a, b = run(), run()
    assert any(s[-1]["crushed"] for s in a if len(s) == 5)
    assert data_equivalence(a, b, exact=True)
