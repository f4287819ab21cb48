"""Classic baselines: planner properties with known answers, and each agent on a tiny budget in the env."""

import math

import numpy as np
import pytest

from agents.baselines import (
    CentroidAgent,
    ForceClosureAgent,
    ForceClosureConfig,
    GoldbergAgent,
    RandomAgent,
    ferrari_canny_q1,
    squeeze_function,
    squeeze_plan,
)
from agents.baselines.force_closure import primitive_wrenches
from agents.baselines.goldberg import apply_squeeze, diameter_function
from agents.baselines.planned import route_via_circle
from certifier.geometry import get_shape
from grasp_env.env import SensorlessGraspEnv

FAST_FC = ForceClosureConfig(spacing=0.008, exhaustive_limit=3000, random_tuples=500)


def test_q1_frictionless_face_centres_cannot_resist_torque():
    # four frictionless contacts at the face centres of a square: every normal passes through the centre
    pts = np.array([[0.03, 0], [-0.03, 0], [0, 0.03], [0, -0.03]])
    nrm = -pts / 0.03
    assert ferrari_canny_q1(primitive_wrenches(pts, nrm, 0.0, 0.0424)) <= 1e-12
    # a pinwheel turning one way resists only one sense of torque ...
    same = np.array([[0.03, 0.01], [-0.03, -0.01], [-0.01, 0.03], [0.01, -0.03]])
    same_n = np.array([[-1, 0], [1, 0], [0, -1], [0, 1.0]])
    assert ferrari_canny_q1(primitive_wrenches(same, same_n, 0.0, 0.0424)) < 0
    # ... side pairs turning opposite ways resist both: force closure
    pin = np.array([[0.03, 0.01], [-0.03, -0.01], [0.01, 0.03], [-0.01, -0.03]])
    pin_n = np.array([[-1, 0], [1, 0], [0, -1], [0, 1.0]])
    assert ferrari_canny_q1(primitive_wrenches(pin, pin_n, 0.0, 0.0424)) > 0.05
    # friction enlarges the wrench hull, so quality cannot drop
    assert (
        ferrari_canny_q1(primitive_wrenches(pin, pin_n, 0.5, 0.0424))
        >= ferrari_canny_q1(primitive_wrenches(pin, pin_n, 0.0, 0.0424)) - 1e-12
    )


def test_diameter_function_of_rectangle():
    rect = get_shape("rectangle")
    x0, y0, x1, y1 = rect.bounds
    d = diameter_function(rect, np.array([0.0, math.pi / 2]))
    assert d == pytest.approx([x1 - x0, y1 - y0])
    assert np.all(diameter_function(rect, np.linspace(0, math.pi, 50)) >= min(x1 - x0, y1 - y0) - 1e-12)


@pytest.mark.parametrize("name", ["rectangle", "L"])
def test_squeeze_plan_orients_all_orientations_alike(name):
    shape = get_shape(name)
    s = squeeze_function(shape)
    plan = squeeze_plan(shape, -math.pi / 2, math.pi / 2)
    th = np.linspace(-math.pi / 2, math.pi / 2, 400)
    for a in plan:
        th = apply_squeeze(s, a, th)
    spread = np.ptp(np.unwrap(2 * np.mod(th, math.pi)) / 2)
    assert spread < 1e-2, f"{name}: plan {np.degrees(plan)} leaves orientations spread by {spread} rad"


def test_squeeze_plan_small_uncertainty_reaches_goal():
    shape = get_shape("T")
    s = squeeze_function(shape)
    plan = squeeze_plan(shape, -0.1, 0.1, goal_theta=0.0)
    th = np.linspace(-0.1, 0.1, 101)
    for a in plan:
        th = apply_squeeze(s, a, th)
    assert np.allclose(np.mod(th + math.pi / 2, math.pi) - math.pi / 2, 0.0, atol=2e-3)


def test_route_via_circle_stays_on_circle():
    start = np.array([[0.1, 0.0], [0.0, 0.1]])
    tgt = np.array([[0.0, -0.05], [-0.05, 0.0]])
    wp = route_via_circle(start, tgt, 0.1)
    assert np.allclose(np.linalg.norm(np.stack(wp[1:]), axis=2), 0.1)
    assert np.allclose(np.arctan2(wp[-1][:, 1], wp[-1][:, 0]), np.arctan2(tgt[:, 1], tgt[:, 0]))


def _run(env, agent, seed, steps):
    obs, info = env.reset(seed=seed)
    agent.reset(seed)
    for _ in range(steps):
        obs, _, te, tr, info = env.step(agent.act(obs))
        if te or tr:
            break
    return info


@pytest.mark.parametrize("kind", ["centroid", "force_closure", "goldberg"])
def test_planned_baselines_reach_their_last_waypoint(kind):
    env = SensorlessGraspEnv(shape="T", n_fingers=3, episode_steps=150)
    cfg = env.config
    agent = {
        "centroid": lambda: CentroidAgent(env.shape, cfg),
        "force_closure": lambda: ForceClosureAgent(env.shape, cfg, FAST_FC),
        "goldberg": lambda: GoldbergAgent(env.shape, cfg, 0.1),
    }[kind]()
    info = _run(env, agent, 0, 150)
    # fingers are kinematic: unless the episode ended early on success, or the crush guard stopped a
    # plan that squeezes the object (the centroid plan pinches the T), they end on its last waypoint
    if info["crushed"]:
        assert info["penetration"] <= cfg.crush_penetration
    elif not info["is_success"]:
        assert np.abs(info["fingers"] - agent.waypoints[-1]).max() < 1e-6
    assert info["n_contacts"] >= 1  # the plan does reach the object
    assert agent.waypoints.shape[1:] == (3, 2)


def test_force_closure_contacts_lie_on_the_boundary_with_positive_quality():
    shape = get_shape("T")
    env = SensorlessGraspEnv(shape="T")
    agent = ForceClosureAgent(shape, env.config, FAST_FC)
    g = agent.grasp
    assert g.quality > 0
    assert np.all(shape.polygon.exterior.distance(__import__("shapely").points(g.points)) < 1e-9)


def test_random_agent_is_seeded():
    a, b = RandomAgent(3), RandomAgent(3)
    a.reset(7)
    b.reset(7)
    assert np.array_equal(a.act(None), b.act(None))
    act = a.act(None)
    assert act.shape == (3, 2) and act.dtype == np.float32 and np.all(np.abs(act) <= 1)
