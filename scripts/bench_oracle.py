"""Benchmark of the certifier oracle: per-step cost against the physics step, and agreement with the verifier.

    python -m scripts.bench_oracle --shape square --episodes 5 --states 60 --seed 0

Per-step costs are medians of CPU time (``time.process_time``, all threads of this process; robust to a shared
machine) and wall time: the environment step with the sparse reward (physics + success test), the
certificate-mode oracle on the expert's own episodes (certificate fast path + free-area slice), and
the band cage check alone on states off the certified trajectory. The agreement table compares the
band check's caged flag with :func:`certifier.verify.verify_cage` on collision-free sampled states
(scaled, jittered goal hands around random poses); a (caged=True, REFUTED) entry would be an
optimistic error.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _clock() -> tuple[float, float]:
    return time.process_time(), time.perf_counter()


def _median_ms(samples: list[tuple[float, float]]) -> tuple[float, float]:
    a = np.array(samples)
    return float(np.median(a[:, 0]) * 1e3), float(np.median(a[:, 1]) * 1e3)


def sampled_states(shape, waypoints, radius, n, rng):
    """Collision-free (pose, fingers): alternately a point of the plan's finger path jittered by 1 mm,
    and the goal hand scaled by 1..1.35 and jittered by 2 mm; poses within 4 mm and 0.3 rad."""
    from certifier.verify import finger_clearances

    w = np.asarray(waypoints, dtype=float)
    out = []
    while len(out) < n:
        if len(out) % 2 == 0:
            t = rng.integers(len(w) - 1)
            s = rng.uniform()
            fingers = (1 - s) * w[t] + s * w[t + 1] + rng.normal(0, 0.001, w[0].shape)
        else:
            fingers = w[-1] * rng.uniform(1.0, 1.35) + rng.normal(0, 0.002, w[0].shape)
        pose = np.array([*rng.uniform(-0.004, 0.004, 2), rng.uniform(-0.3, 0.3)])
        if finger_clearances(shape, fingers, radius, pose).min() > 1e-4:
            out.append((pose, fingers))
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table."""
    from agents.plan_library import expert_env
    from certifier.verify import verify_cage
    from grasp_env.cage_check import BandCage
    from grasp_env.oracle import CertifierOracle

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shape", default="square")
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--states", type=int, default=60)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)

    env, expert = expert_env(args.shape)
    cert = expert.certificate
    physics = []
    for ep in range(args.episodes):
        obs, _ = env.reset(seed=args.seed + ep)
        done = False
        while not done:
            a = expert.act(obs)
            c0, w0 = _clock()
            obs, _, term, trunc, _ = env.step(a)
            c1, w1 = _clock()
            physics.append((c1 - c0, w1 - w0))
            done = term or trunc
    oracle = CertifierOracle()
    env2, _ = expert_env(args.shape, reward_mode="certificate", reward_oracle=oracle)
    inner = env2.unwrapped
    fast = []
    for ep in range(args.episodes):
        obs, info = env2.reset(seed=args.seed + ep)
        done = False
        k = 0
        while not done:
            obs, _, term, trunc, info = env2.step(expert.act(obs))
            k += 1
            c0, w0 = _clock()
            oracle.reward(info["object_pose"], info["fingers"], k)
            c1, w1 = _clock()
            fast.append((c1 - c0, w1 - w0))
            done = term or trunc
    del inner
    band = BandCage(cert.shape, cert.finger_radius)
    rng = np.random.default_rng(args.seed)
    states = sampled_states(cert.shape, cert.waypoints, cert.finger_radius, args.states, rng)
    band_t, table = [], {}
    for pose, fingers in states:
        c0, w0 = _clock()
        flag = band.check(pose, fingers).caged
        c1, w1 = _clock()
        band_t.append((c1 - c0, w1 - w0))
        verdict = verify_cage(cert.shape, fingers, cert.finger_radius, pose).verdict.value
        table[(flag, verdict)] = table.get((flag, verdict), 0) + 1
    print(f"shape {args.shape}, {len(physics)} physics steps, {len(fast)} oracle steps, {len(states)} states")
    for label, s in (
        ("env step (physics + success test)", physics),
        ("oracle, certificate path", fast),
        ("band cage check (off-trajectory)", band_t),
    ):
        cpu, wall = _median_ms(s)
        print(f"  {label:<36} median {cpu:7.3f} ms CPU, {wall:7.3f} ms wall")
    print(
        "  agreement with verify_cage (oracle caged flag, verifier verdict): "
        + ", ".join(f"({f}, {v}): {n}" for (f, v), n in sorted(table.items(), key=str))
    )
    optimistic = table.get((True, "REFUTED"), 0)
    print(f"  optimistic disagreements (caged=True but REFUTED): {optimistic}")
    return 0 if optimistic == 0 else 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
