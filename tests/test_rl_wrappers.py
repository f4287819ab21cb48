"""The RL aids of agents.learn.wrappers: curriculum scaling, residual expert, shaping, goal-grasp cost,
failure penalty."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from agents.expert import CertifiedExpert
from agents.learn.train import env_factory
from agents.learn.wrappers import (
    CurriculumCallback,
    FailurePenalty,
    GoalGraspCost,
    GoalGraspShaping,
    ResidualAgent,
    ResidualExpert,
    ScaledInitialSet,
)
from agents.plan_library import get_plan


@pytest.fixture(scope="module")
def cert():
    return get_plan("square")


def _make(cert, reward="dense", steps=30):
    return env_factory("square", cert, reward, steps)()


def test_scaled_initial_set_shrinks_towards_the_nominal_pose_deterministically(cert):
    base = _make(cert)
    _, info = base.reset(seed=3)
    drawn = np.asarray(info["object_pose"])
    env = ScaledInitialSet(_make(cert), 0.5)
    _, info = env.reset(seed=3)
    assert np.allclose(info["object_pose"], 0.5 * drawn, atol=1e-9)
    env.set_scale(0.0)
    _, info = env.reset(seed=4)
    assert np.allclose(info["object_pose"], 0.0, atol=1e-9)
    env.set_scale(1.0)
    _, a = env.reset(seed=5)
    _, b = base.reset(seed=5)
    assert np.array_equal(a["object_pose"], b["object_pose"])
    with pytest.raises(ValueError, match="scale"):
        env.set_scale(-1.0)


def test_residual_of_zero_is_the_expert(cert):
    env = _make(cert, "sparse")
    expert = CertifiedExpert(cert, env.config)
    res = ResidualExpert(_make(cert, "sparse"), expert, 0.2)
    o1, _ = env.reset(seed=1)
    o2, _ = res.reset(seed=1)
    for _ in range(25):
        o1, _, te1, tr1, i1 = env.step(expert.act(o1))
        o2, _, te2, tr2, i2 = res.step(np.zeros((4, 2), np.float32))
        assert np.array_equal(o1, o2)
        if te1 or tr1:
            break
    assert (te1, tr1) == (te2, tr2) and i1["is_success"] and i2["is_success"]

    class Zero:
        def reset(self, seed=None):
            pass

        def act(self, obs):
            return np.zeros((4, 2), np.float32)

    agent = ResidualAgent(Zero(), expert, 0.2)
    obs, _ = env.reset(seed=2)
    assert np.array_equal(agent.act(obs), expert.act(obs))
    with pytest.raises(ValueError, match="residual scale"):
        ResidualExpert(env, expert, 0.0)


def test_shaping_telescopes_to_the_potential_difference(cert):
    gamma = 1.0  # with gamma 1 the summed shaping is exactly Phi(last) - Phi(first)
    goal = np.asarray(cert.waypoints, float)[-1]
    env = GoalGraspShaping(_make(cert), goal, 1.0, gamma)
    _, info = env.reset(seed=0)
    unit = env.unwrapped.config.max_step_travel
    phi0 = -np.linalg.norm(info["fingers"] - goal, axis=1).mean() / unit
    expert = CertifiedExpert(cert, env.unwrapped.config)
    obs, total = env.reset(seed=0)[0], 0.0
    done = False
    while not done:  # the whole plan (it first moves the fingers away from the goal grasp, then onto it)
        obs, _, te, tr, info = env.step(expert.act(obs))
        total += info["shaping"]
        done = te or tr
    phi = -np.linalg.norm(info["fingers"] - goal, axis=1).mean() / unit
    assert total == pytest.approx(phi - phi0, abs=1e-9) and total > 0  # the expert closes in


@pytest.mark.parametrize("per_step", [0.0, 0.5])
def test_failure_penalty_only_on_a_failed_termination(cert, per_step):
    env = FailurePenalty(_make(cert, "sparse"), 2.0, per_step)
    _, info = env.reset(seed=0)
    rewards, te = [], False
    for _ in range(30):  # every finger straight at the centre: the crush guard ends the episode
        f = np.asarray(info["fingers"])
        _, r, te, tr, info = env.step((-f / np.linalg.norm(f, axis=1, keepdims=True)).astype(np.float32))
        rewards.append(r)
        if te or tr:
            break
    left = 30 - len(rewards)  # the episode's 30 steps less those taken
    assert te and info["crushed"] and not info["is_success"] and left > 0
    assert rewards[-1] == pytest.approx(-2.0 - per_step * left)
    assert all(r == 0.0 for r in rewards[:-1])
    with pytest.raises(ValueError, match="failure penalty"):
        FailurePenalty(_make(cert, "sparse"), 1.0, -0.1)


def test_curriculum_callback_validates_its_range():
    with pytest.raises(ValueError, match="curriculum"):
        CurriculumCallback(1.5, 100)
    cb = CurriculumCallback(0.0, 100, 0.5)
    assert cb.ramp == 50 and cb.scale == 0.0


def test_goal_grasp_cost_is_the_distance_paid_every_step_and_vanishes_at_the_goal(cert):
    goal = np.asarray(cert.waypoints, float)[-1]
    env = GoalGraspCost(_make(cert, "sparse"), goal, 0.5)
    plain = _make(cert, "sparse")
    unit = plain.config.max_step_travel
    expert = CertifiedExpert(cert, plain.config)
    obs, _ = env.reset(seed=0)
    plain.reset(seed=0)
    done, costs = False, []
    while not done:
        a = expert.act(obs)
        obs, r, te, tr, info = env.step(a)
        _, r0, *_ = plain.step(a)
        d = np.linalg.norm(info["fingers"] - goal, axis=1).mean() / unit
        assert info["goal_cost"] == pytest.approx(0.5 * d) and r == pytest.approx(r0 - 0.5 * d)
        costs.append(info["goal_cost"])
        done = te or tr
    assert info["is_success"] and costs[0] > 0.1 and costs[-1] < 1e-6  # the plan ends on the goal grasp
    with pytest.raises(ValueError, match="goal-grasp cost"):
        GoalGraspCost(plain, goal, 0.0)


def test_train_spec_applies_the_goal_cost_in_training_only(cert):
    from agents.learn.train import TrainSpec, rl_env_factories

    spec = TrainSpec("ppo", "square", shaping=1.0, goal_cost=0.1, failure_penalty=2.0, episode_steps=15)
    assert spec.name == "ppo-sparse-shaped-goalcost"
    make_train, make_eval = rl_env_factories(spec, cert)
    train, layers = make_train(), []
    while isinstance(train, gym.Wrapper):
        layers.append(type(train).__name__)
        train = train.env
    assert layers[:3] == ["GoalGraspCost", "GoalGraspShaping", "FailurePenalty"]
    assert not isinstance(make_eval(), GoalGraspCost)


def test_waypoint_cost_follows_the_certified_reference_and_is_zero_for_the_expert(cert):
    from agents.learn.train import TrainSpec, rl_env_factories
    from agents.learn.wrappers import plan_schedule

    plain = _make(cert, "sparse")
    schedule = plan_schedule(cert, plain.config.max_step_travel)
    assert schedule.ndim == 3 and np.allclose(schedule[0], cert.waypoints[0])
    assert np.allclose(schedule[-1], cert.waypoints[-1])
    spec = TrainSpec("ppo", "square", waypoint_cost=0.2, failure_penalty=2.0, episode_steps=30)
    assert spec.name == "ppo-sparse-waypoints"
    env = rl_env_factories(spec, cert)[0]()
    expert = CertifiedExpert(cert, plain.config)
    unit = plain.config.max_step_travel
    obs, _ = env.reset(seed=0)
    done, k, costs = False, 0, []
    while not done:
        obs, r, te, tr, info = env.step(expert.act(obs))
        k += 1
        target = schedule[min(k, len(schedule) - 1)]
        d = np.linalg.norm(info["fingers"] - target, axis=1).mean() / unit
        assert info["goal_cost"] == pytest.approx(0.2 * d)
        costs.append(info["goal_cost"])
        done = te or tr
    # the expert ends on its reference's goal (in contact the fingers lag behind the reference)
    assert info["is_success"] and costs[-1] < 1e-3
    held = np.zeros((cert.n_fingers, 2), np.float32)  # holding still falls behind the reference
    obs, _ = env.reset(seed=0)
    lag = [env.step(held)[4]["goal_cost"] for _ in range(3)]
    k = np.arange(1, 4)
    expected = [0.2 * np.linalg.norm(schedule[i] - schedule[0], axis=1).mean() / unit for i in k]
    assert lag == pytest.approx(expected) and lag[2] > lag[0] > 0
    with pytest.raises(ValueError, match="targets"):
        GoalGraspCost(plain, np.zeros((2, 3)), 0.1)


def test_route_schedule_moves_every_finger_along_its_own_waypoints_at_the_expert_speed():
    from agents.learn.wrappers import plan_schedule, route_schedule
    from grasp_env.reference import DEFAULT_SPEED_FRACTION

    cert = get_plan("U")  # a plan whose fingers travel routes of very different lengths
    step = 0.005
    sched = route_schedule(cert, step)
    wp = np.asarray(cert.waypoints, float)
    assert np.allclose(sched[0], wp[0]) and np.allclose(sched[-1], wp[-1])
    travel = np.linalg.norm(np.diff(sched, axis=0), axis=2)
    assert travel.max() <= DEFAULT_SPEED_FRACTION * step + 1e-12
    lengths = np.linalg.norm(np.diff(wp, axis=0), axis=2).sum(axis=0)
    assert len(sched) - 1 == int(np.ceil(lengths.max() / (DEFAULT_SPEED_FRACTION * step)))
    # each finger arrives after ceil(its route's length / speed) steps and holds: the shorter ones
    # earlier
    v = DEFAULT_SPEED_FRACTION * step
    arrived = [int(np.argmax(np.all(np.isclose(sched[:, n], wp[-1, n], atol=1e-12), axis=1)))
               for n in range(wp.shape[1])]
    assert arrived == [int(np.ceil(x / v)) for x in lengths]
    short = int(np.argmin(lengths))
    assert np.allclose(sched[-3:, short], wp[-1, short])
    # every target lies on its finger's polyline
    for n in range(wp.shape[1]):
        a, b = wp[:-1, n], wp[1:, n]
        ab = b - a
        t = np.clip(np.einsum("ksd,sd->ks", sched[:, n, None] - a, ab)
                    / np.maximum((ab ** 2).sum(1), 1e-30), 0, 1)
        gap = np.linalg.norm(sched[:, n, None] - (a + t[..., None] * ab), axis=2).min(axis=1)
        assert gap.max() < 1e-9
    # the fingers do not wait for each other: shorter than the certified plan's synchronised timing
    assert len(sched) < len(plan_schedule(cert, step))
    with pytest.raises(ValueError, match="max_step_travel"):
        route_schedule(cert, 0.0)


def test_waypoint_timing_per_finger_charges_the_distance_to_the_route_schedule(cert):
    from agents.learn.train import TrainSpec, rl_env_factories
    from agents.learn.wrappers import route_schedule, waypoint_schedule

    spec = TrainSpec("ppo", "square", waypoint_cost=0.2, waypoint_timing="per-finger", episode_steps=20)
    env = rl_env_factories(spec, cert)[0]()
    unit = env.unwrapped.config.max_step_travel
    schedule = route_schedule(cert, unit)
    assert np.array_equal(waypoint_schedule(cert, unit, "per-finger"), schedule)
    env.reset(seed=0)
    held = np.zeros((cert.n_fingers, 2), np.float32)
    lag = [env.step(held)[4]["goal_cost"] for _ in range(3)]
    expected = [0.2 * np.linalg.norm(schedule[i] - schedule[0], axis=1).mean() / unit for i in (1, 2, 3)]
    assert lag == pytest.approx(expected)
    with pytest.raises(ValueError, match="unknown waypoint timing"):
        waypoint_schedule(cert, unit, "fast")
    with pytest.raises(ValueError, match="unknown waypoint_timing"):
        TrainSpec("ppo", "square", waypoint_cost=0.2, waypoint_timing="fast")
    with pytest.raises(ValueError, match="needs a waypoint_cost"):
        TrainSpec("ppo", "square", waypoint_timing="per-finger")


def test_the_cli_offers_every_waypoint_timing():
    import argparse

    from agents.learn.wrappers import WAYPOINT_TIMINGS
    from scripts.commands import train as train_command

    parser = argparse.ArgumentParser()
    train_command.add_arguments(parser)
    actions = {a.dest: a for a in parser._actions}
    assert tuple(actions["waypoint_timing"].choices) == WAYPOINT_TIMINGS
