"""The certifier oracle: conservative caged flag (checked against the independent verifier), the
certificate and tracking rewards, and the episode-level oracle on good and known-bad trajectories."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from helpers_certificates import certificate_env

import grasp_env  # noqa: F401
from agents.expert import CertifiedExpert
from certifier.trajectory import certify_trajectory, compress_trajectory
from certifier.verify import Verdict, finger_clearances, verify_cage
from grasp_env.cage_check import BandCage
from grasp_env.oracle import TERM_KEYS_CERTIFICATE, CertifierOracle, CertifyEpisode
from grasp_env.rewards import OracleUnavailableError

ENV = "grasp_env/SensorlessGrasp-v0"



make_env = certificate_env


def sampled_states(cert, n, seed):
    """Collision-free (pose, fingers) states around the plan: scaled and jittered hands, random poses."""
    rng = np.random.default_rng(seed)
    goal = cert.waypoints[-1]
    out = []
    while len(out) < n:
        fingers = goal * rng.uniform(1.0, 1.35) + rng.normal(0, 0.002, goal.shape)
        pose = np.array([*rng.uniform(-0.004, 0.004, 2), rng.uniform(-0.3, 0.3)])
        if finger_clearances(cert.shape, fingers, cert.finger_radius, pose).min() > 1e-4:
            out.append((pose, fingers))
    return out


def test_caged_flag_is_never_optimistic_against_the_verifier(cert):
    band = BandCage(cert.shape, cert.finger_radius)
    table = {}
    for pose, fingers in sampled_states(cert, 24, seed=5):
        flag = band.check(pose, fingers).caged
        verdict = verify_cage(cert.shape, fingers, cert.finger_radius, pose).verdict
        table[(flag, verdict)] = table.get((flag, verdict), 0) + 1
    assert table.get((True, Verdict.REFUTED), 0) == 0, table  # never optimistic
    assert table.get((True, Verdict.CERTIFIED), 0) >= 3, table  # and not vacuous
    assert table.get((False, Verdict.REFUTED), 0) >= 3, table
    agree = table.get((True, Verdict.CERTIFIED), 0) + table.get((False, Verdict.REFUTED), 0)
    assert agree >= 0.6 * sum(table.values()), table


def test_certificate_reward_along_the_expert_episode(cert):
    env = make_env(cert, reward_mode="certificate", reward_oracle=CertifierOracle())
    expert = CertifiedExpert(cert, env)
    obs, info = env.reset(seed=0)
    terms = [info["reward_terms"]]
    done = False
    while not done:
        obs, reward, term, trunc, info = env.step(expert.act(obs))
        terms.append(info["reward_terms"])
        done = term or trunc
    assert all(tuple(sorted(t)) == tuple(sorted(TERM_KEYS_CERTIFICATE)) for t in terms)
    assert all(t["caged"] == 1.0 and t["certificate_path"] == 1.0 for t in terms)
    areas = [t["free_area_mm2"] for t in terms]
    assert areas[-1] < 0.5 * areas[0]  # the free space contracts
    assert terms[-1]["contraction"] > 0.5
    assert info["is_success"] and terms[-1]["goal_grasp"] == 1.0 and reward > 10.0
    assert sum(t["goal_grasp"] for t in terms[:-2]) == 0


def test_leaving_the_certified_trajectory_falls_back_to_the_band_check(cert):
    oracle = CertifierOracle()
    env = make_env(cert, reward_mode="certificate", reward_oracle=oracle)
    env.reset(seed=0)
    _, _, _, _, info = env.step(-np.ones((4, 2)))  # every finger moves away: no longer the plan
    assert info["reward_terms"]["certificate_path"] == 0.0


def test_tracking_reward(cert):
    env = make_env(cert, reward_mode="tracking", reward_oracle=CertifierOracle())
    expert = CertifiedExpert(cert, env)
    obs, _ = env.reset(seed=0)
    obs, reward, *_ = env.step(expert.act(obs))
    assert -1e-6 < reward <= 0.0
    env.reset(seed=0)
    _, r1, *_ = env.step(np.zeros((4, 2)))
    _, r2, _, _, info = env.step(np.zeros((4, 2)))
    assert r2 < r1 < 0 and info["reward_terms"]["tracking_error"] > 0.002
    with pytest.raises(OracleUnavailableError, match="certificate"):
        gym.make(
            "grasp_env/SensorlessGraspEasy-v0", reward_mode="tracking", reward_oracle=CertifierOracle()
        ).reset()


def test_compress_drops_only_motionless_steps():
    w = np.array([[[0.0, 0.0]], [[1.0, 0.0]], [[1.0, 0.0]], [[2.0, 0.0]], [[2.0, 1e-9]]])
    # the last recorded position always ends the plan, exactly (tests/test_trajectory.py)
    np.testing.assert_array_equal(compress_trajectory(w), w[[0, 1, 3, 4]])
    with pytest.raises(ValueError, match="shape"):
        compress_trajectory(np.zeros((3, 2)))


def test_episode_oracle_certifies_the_expert_and_rejects_known_failures(cert):
    env = CertifyEpisode(make_env(cert))
    expert = CertifiedExpert(cert, env)
    obs, info = env.reset(seed=4)
    assert info["certified"] is False
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(expert.act(obs))
        done = term or trunc
    assert info["certified"] is True, info["certification"]
    traj = np.stack(env._traj)
    pose0 = env._initial
    cfg = env.unwrapped.config
    tol = (cfg.success_translation_tol, cfg.success_rotation_tol)
    open_hand = np.repeat(traj[:1], 5, axis=0)  # never closes
    v = certify_trajectory(cert.shape, open_hand, cert.finger_radius, initial_pose=pose0, tolerances=tol)
    assert not v.certified and "observability REFUTED" in v.reason
    v = certify_trajectory(cert.shape, traj[:, :3], cert.finger_radius, initial_pose=pose0, tolerances=tol)
    assert not v.certified and v.plan.invariance.verdict is Verdict.REFUTED  # a finger removed


def test_oracle_is_the_default_for_oracle_reward_modes(cert):
    env = make_env(cert, reward_mode="certificate")
    _, info = env.reset(seed=0)
    assert isinstance(env.unwrapped._oracle, CertifierOracle) and info["reward_terms"]["caged"] == 1.0
    assert make_env(cert, reward_mode="tracking").reset(seed=0)[1]["reward_terms"]["tracking_error"] == 0.0
    with pytest.raises(OracleUnavailableError, match="needs a certificate"):
        gym.make(ENV, reward_mode="tracking")


def test_off_trajectory_caged_flag_is_never_optimistic(cert):
    """Fingers drifting off the plan (expert + correlated noise): every caged step the verifier can
    judge is certified or undecided, never refuted; and the off-trajectory proofs are not vacuous."""
    from scripts.bench.oracle import motion_actions

    env = make_env(cert, reward_mode="certificate", reward_oracle=CertifierOracle())
    expert = CertifiedExpert(cert, env)
    rng = np.random.default_rng(3)
    verdicts, off = {}, 0
    for seed in range(2):
        obs, info = env.reset(seed=seed)
        noise = np.zeros((4, 2))
        for _ in range(25):
            action, noise = motion_actions("agent", expert, obs, 4, rng, noise)
            obs, _, term, trunc, info = env.step(action)
            t = info["reward_terms"]
            pose, fingers = info["object_pose"], info["fingers"]
            if not t["certificate_path"]:
                off += 1
                if t["caged"] and finger_clearances(cert.shape, fingers, cert.finger_radius, pose).min() > 0:
                    v = verify_cage(cert.shape, fingers, cert.finger_radius, pose).verdict
                    verdicts[v] = verdicts.get(v, 0) + 1
            if term or trunc:
                break
    assert off >= 20
    assert verdicts.get(Verdict.REFUTED, 0) == 0, verdicts
    assert verdicts.get(Verdict.CERTIFIED, 0) >= 3, verdicts


def test_contraction_is_monotone_on_the_T_expert():
    """On the shipped T certificate the free area shrinks at every step and the contraction rises."""
    from agents.plan_library import expert_env

    env, expert = expert_env("T", plan="mip", reward_mode="certificate")
    obs, info = env.reset(seed=0)
    terms, done = [info["reward_terms"]], False
    while not done:
        obs, _, term, trunc, info = env.step(expert.act(obs))
        terms.append(info["reward_terms"])
        done = term or trunc
    areas = np.array([t["free_area_mm2"] for t in terms])
    contraction = np.array([t["contraction"] for t in terms])
    assert all(t["caged"] == 1.0 and t["certificate_path"] == 1.0 for t in terms)
    assert np.all(np.diff(areas) <= 1e-9), areas
    assert np.all(np.diff(contraction) >= -1e-12) and contraction[-1] > 0.9, contraction
    assert terms[-1]["goal_grasp"] == 1.0


def test_four_contact_form_closure_matches_the_lp():
    """The oracle's closed-form four-contact test gives the LP's answer on random and degenerate sets."""
    from certifier.geometry.immobilize import is_form_closure
    from grasp_env.oracle import form_closure

    rng = np.random.default_rng(0)
    sides = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    agree, positive = 0, 0
    for k in range(400):
        if k % 2:  # contacts on the sides of a square, outward normals
            side = rng.integers(0, 4, 4)
            normals = sides[side]
            along = rng.uniform(-0.03, 0.03, 4)
            points = 0.03 * normals + along[:, None] * normals[:, ::-1] * [1, -1]
        else:  # arbitrary contacts
            points = rng.uniform(-0.05, 0.05, (4, 2))
            a = rng.uniform(-np.pi, np.pi, 4)
            normals = np.column_stack([np.cos(a), np.sin(a)])
        if k % 50 == 0:
            normals[1] = normals[0]  # a repeated normal
        got, want = form_closure(points, normals), is_form_closure(points, normals)
        assert got == want, (points, normals)
        agree += 1
        positive += want
    assert agree == 400 and 20 <= positive <= 380


def test_many_contact_form_closure_matches_the_lp():
    """Five to eight contacts: the decisive half-space test gives the LP's answer (ties go to the LP)."""
    from certifier.geometry.immobilize import is_form_closure
    from grasp_env.oracle import form_closure

    rng = np.random.default_rng(1)
    sides = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    positive = 0
    for k in range(400):
        n = 5 + k % 4
        if k % 2:
            normals = sides[rng.integers(0, 4, n)]
            along = rng.uniform(-0.03, 0.03, n)
            points = 0.03 * normals + along[:, None] * normals[:, ::-1] * [1, -1]
        else:
            points = rng.uniform(-0.05, 0.05, (n, 2))
            a = rng.uniform(-np.pi, np.pi, n)
            normals = np.column_stack([np.cos(a), np.sin(a)])
        if k % 25 == 0:
            normals[1], points[1] = normals[0], points[0]  # a repeated contact
        want = is_form_closure(points, normals)
        assert form_closure(points, normals) == want, (points, normals)
        positive += want
    assert 40 <= positive <= 360
