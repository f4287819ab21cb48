"""The environment's success test against the shipped certificates (issue #7).

Every completed certified plan must pass the success test by construction: each shipped
certificate's verified final error bound must lie inside the environment's default tolerances.
And the tolerances must be tighter than the certified initial sets, so that pinning the object
where it lies does not count as success. The episode must not end on a success reached while the
hand is still moving (the expert's recorded trajectory is then the whole plan).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.metrics import share_within_tolerance
from agents.plan_library import LARGEST_DIR, PLANS_DIR, expert_env, get_plan, library_plan
from certifier.geometry.distance import ShapeDistance
from certifier.trajectory import certify_trajectory
from grasp_env.config import EnvConfig
from grasp_env.rewards import SuccessTest, probe_directions

SHIPPED = sorted(p.stem for p in PLANS_DIR.glob("*.json"))
#: The largest-set certificates (the default plans of grasp_env/SensorlessGraspCertified-v0 and the demo).
LARGEST = sorted(p.stem for p in LARGEST_DIR.glob("*.json"))
#: Certified-set poses sampled per certificate to check that the tolerance does not contain the set.
SAMPLES = 2000


def test_the_registered_environments_shapes_have_shipped_certificates() -> None:
    # the square (SensorlessGraspEasy-v0) and the T (SensorlessGrasp-v0); the checks below are not vacuous
    assert {"square", "T"} <= set(SHIPPED), SHIPPED


@pytest.mark.parametrize("name, plan", [(n, "mip") for n in SHIPPED] + [(n, "largest") for n in LARGEST])
def test_shipped_final_error_bound_is_inside_the_success_tolerance(name: str, plan: str) -> None:
    cfg = EnvConfig()
    cert = library_plan(name, plan)
    assert cert.final_error_bound is not None, f"{name}: the certificate has no verified final error bound"
    xy, th = cert.final_error_bound
    assert xy <= cfg.success_translation_tol, (
        f"{name}: verified final translation bound {xy * 1e3:.3f} mm exceeds the success tolerance "
        f"{cfg.success_translation_tol * 1e3:.3f} mm"
    )
    assert th <= cfg.success_rotation_tol, (
        f"{name}: verified final rotation bound {th:.4f} rad exceeds the success tolerance "
        f"{cfg.success_rotation_tol:.4f} rad"
    )


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_goal_grasp_touches_the_object_and_passes_the_probe(name: str) -> None:
    # The success test asks for an immobilised object. A goal grasp whose fingers stand off the
    # object leaves it a small cage to rattle in instead: the withdrawn 6-step triangle plan,
    # planned against a 16-gon disk dilation that lies 0.087 mm outside the true offset of the
    # triangle's slanted edges, left three of its four fingers 0.087 mm off the object; the
    # object came to rest in a 0.18 x 0.16 mm x 0.017 rad cage and failed the probe in 13 of
    # 200 episodes (docs/triangle_plan.md). Measured on the shipped plans: every gap <= 1e-7 mm,
    # probe margin (worst direction) 0.48-0.91 mm, the triangle 0.73 mm, against the required 0.2 mm.
    cfg = EnvConfig()
    cert = get_plan(name)
    dist = ShapeDistance(cert.shape)
    fingers = np.asarray(cert.waypoints[-1], dtype=float)
    goal = np.asarray(cert.goal_pose, dtype=float)
    gaps = dist.signed_distance(goal[None], fingers)[0] - cert.finger_radius
    assert np.abs(gaps).max() <= 1e-6, f"{name}: goal fingers stand off the object by {gaps * 1e3} mm"
    assert SuccessTest(dist, cfg).immobilised(goal, fingers), f"{name}: the goal grasp fails the probe"


def test_a_goal_grasp_with_slack_fails_the_probe_where_the_object_rests() -> None:
    # the cause of the withdrawn triangle plan's failures (fixture with its final fingers): at a
    # rest pose measured in simulation (0.04 mm, 0.25 deg from the goal) only one finger touches
    # and the 0.03 rad probe rotation pushes no finger deeper than 0.199 mm (< 0.2 mm)
    from certifier.geometry import get_shape

    shape = get_shape("triangle")
    fingers = np.array(SLACK_TRIANGLE_FINGERS)
    dist, cfg = ShapeDistance(shape), EnvConfig()
    gaps = dist.signed_distance(np.zeros((1, 3)), fingers)[0] - 0.005
    np.testing.assert_allclose(gaps, [8.7e-5, 8.7e-5, 0.0, 8.7e-5], atol=1e-6)
    test = SuccessTest(dist, cfg)
    assert test.immobilised(np.zeros(3), fingers)  # at the exact goal the probe still passes
    assert not test.immobilised(np.array([-3.83e-5, -1.7e-6, 0.00429]), fingers)
    # the same fingers moved onto the object (along the outward edge normals) pass with margin
    c = math.sqrt(3) / 2
    normals = np.array([[c, 0.5], [-c, 0.5], [0.0, -1.0], [c, 0.5]])
    tight = fingers - gaps[:, None] * normals
    assert test.immobilised(np.zeros(3), tight)


#: Final waypoints of the withdrawn 6-step triangle plan (out/rebuild2/triangle.json), metres.
SLACK_TRIANGLE_FINGERS = (
    (0.03627214, -0.00646308),
    (-0.02432215, 0.0142349),
    (0.0, -0.02809401),
    (0.01834716, 0.02458389),
)


@pytest.mark.parametrize("name", SHIPPED)
def test_most_certified_initial_poses_are_outside_the_success_tolerance(name: str) -> None:
    cfg = EnvConfig()
    cert = get_plan(name)
    poses = cert.initial_set.sample(np.random.default_rng(0), SAMPLES)
    tol = (cfg.success_translation_tol, cfg.success_rotation_tol)
    share = share_within_tolerance(poses, cert.goal_pose, *tol)
    # measured: 0.1-1.6 % on the other shapes, 30 % on the rectangle (its set is only 1.1 mm wide)
    assert share < 0.5, f"{name}: {100 * share:.0f}% of the certified set already counts as at the goal"


def _expert_episode(name: str, seed: int, **env_kwargs) -> tuple[list[dict], list[bool], np.ndarray, object]:
    env, expert = expert_env(name, plan="mip", **env_kwargs)  # the MIP plans this file tests
    obs, info = env.reset(seed=seed)
    infos, terminated = [info], [False]
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(expert.act(obs))
        infos.append(info)
        terminated.append(term)
        done = term or trunc
    env.close()
    return infos, terminated, np.stack([i["fingers"] for i in infos]), expert


def test_success_while_the_hand_moves_does_not_end_the_episode() -> None:
    # measured: on the square the object passes the tolerance a few steps before the plan ends
    infos, terminated, fingers, expert = _expert_episode("square", seed=0)
    cert, rest = get_plan("square"), EnvConfig().rest_step_travel
    step_moves = np.linalg.norm(np.diff(fingers, axis=0), axis=2).max(axis=1)
    moving = [i + 1 for i, d in enumerate(step_moves) if d > rest]
    early = [i for i in moving if infos[i]["is_success"]]
    assert early, "expected a success while the fingers still move (the case this rule is for)"
    assert not any(terminated[i] for i in moving)
    assert terminated[-1] and infos[-1]["is_success"]
    np.testing.assert_allclose(fingers[-1], cert.waypoints[-1], atol=1e-9)  # the whole plan ran
    assert len(infos) - 1 == moving[-1] + 1  # and it ended at the first step at rest


def test_success_rest_steps_records_a_hold() -> None:
    short, _, f_short, _ = _expert_episode("square", seed=0)
    held, terminated, f_held, _ = _expert_episode("square", seed=0, success_rest_steps=5)
    assert len(held) == len(short) + 4 and terminated[-1] and not any(terminated[:-1])
    assert all(i["is_success"] for i in held[-5:])
    np.testing.assert_array_equal(f_held[: len(f_short)], f_short)  # the same plan, then the hold
    assert np.abs(np.diff(f_held[-6:], axis=0)).max() <= EnvConfig().rest_step_travel


def test_rest_speed_is_validated() -> None:
    with pytest.raises(ValueError, match="success_rest_speed"):
        EnvConfig.from_kwargs(success_rest_speed=-1.0)
    with pytest.raises(ValueError, match="success_rest_speed"):
        EnvConfig.from_kwargs(success_rest_speed=math.nan)
    with pytest.raises(ValueError, match="success_rest_steps"):
        EnvConfig.from_kwargs(success_rest_steps=0)


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_episode_oracle_certifies_the_expert_on_every_shipped_shape(name: str) -> None:
    from helpers_squeeze import deepest_squeeze

    from certifier.verify.cage import PENETRATION_TOL

    cfg = EnvConfig()
    infos, _, fingers, _ = _expert_episode(name, seed=1)
    assert infos[-1]["is_success"]
    # the oracle's defaults, as evaluate and CertifierOracle run it
    verdict = certify_trajectory(
        get_plan(name).shape,
        fingers,
        get_plan(name).finger_radius,
        goal=cfg.goal_pose,
        initial_pose=infos[0]["object_pose"],
        tolerances=(cfg.success_translation_tol, cfg.success_rotation_tol),
    )
    # float32 proprioception leaves the recorded fingers a nanometre or two off the plan: where that
    # squeezes the object deeper than the verifier's tolerance at some step (measured at seed 1: the
    # rectangle 1.18 nm, the U 1.31 nm), no certificate is possible; otherwise there must be one
    depth, step = deepest_squeeze(get_plan(name).shape, get_plan(name).finger_radius, fingers)
    if depth < -PENETRATION_TOL:
        assert not verdict.certified, f"certified although step {step} squeezes by {-depth:.3g} m"
    else:
        assert verdict.certified, verdict.reason


def test_probe_directions_are_26_distinct_unit_vectors() -> None:
    u = probe_directions()
    assert u.shape == (26, 3)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0)
    assert len({tuple(np.round(v, 9)) for v in u}) == 26
