"""What the evaluation's cage-violation column flags (issue #15): per-step oracle flags and the verifier.

Replays the first episodes of an evaluation ``certified`` cell (same poses and seeds as
``agents.evaluate``, the shape's largest-set plan) for the given agents, takes the oracle's caged
flag at the evaluation's stride (``EvalConfig.cage_stride``) and, for every state the oracle leaves
unproven, asks the independent verifier (:func:`certifier.verify.verify_cage`) with the fingers
thinned by the state's penetration plus :data:`THIN_MARGIN` (a cage of thinner fingers at the same
centres is a cage of the real ones; the verifier does not judge poses in collision). Also runs the
band check on the expert's states, to show which of them the off-trajectory check could prove.

    PYTHONPATH=$PWD python -m research.cage_column rectangle --agents expert bc dagger --episodes 10
"""

from __future__ import annotations

import argparse
from collections import Counter
from typing import Any

import numpy as np

#: Extra thinning (m) of the fingers beyond the state's penetration for the verifier's cage check.
THIN_MARGIN = 1e-6


def replay(shape_name: str, agents: list[str], episodes: int, models_dir: str) -> list[dict[str, Any]]:
    """Per-step rows (step, pose, fingers, offset from the reference, oracle flag, by certificate)."""
    from agents.evaluate import EvalConfig, _cell_inputs, load_certificate
    from agents.zoo import build_agent, start_of
    from grasp_env.oracle import CertifierOracle

    cfg = EvalConfig(shapes=(shape_name,), agents=tuple(agents), pose_sets=("certified",),
                     episodes=50, seed=0, models_dir=models_dir)
    cert = load_certificate(shape_name, None, cfg.plan)
    inputs = _cell_inputs(cfg, shape_name, "certified", cert)
    out = []
    for name in agents:
        agent = build_agent(name, inputs.ctx)
        if agent is None:
            raise SystemExit(f"no trained model of {name} for {shape_name} under {models_dir}")
        env = inputs.envs[start_of(name)]
        oracle = CertifierOracle()
        for i in range(episodes):
            obs, info = env.reset(seed=inputs.seeds[i], options={"initial_pose": inputs.poses[i].tolist()})
            agent.reset(inputs.seeds[i])
            oracle.reset(cert, env.shape, env.config)
            rows: list[dict[str, Any]] = []

            def record(info: dict[str, Any], step: int, rows: list = rows, oracle: Any = oracle) -> None:
                pose = np.asarray(info["object_pose"], float)
                fingers = np.asarray(info["fingers"], float)
                caged, _, by_cert = oracle.caged(pose, fingers, step)
                offset = float(np.abs(fingers - oracle._plan.position(step)).max())
                rows.append(dict(step=step, pose=pose, fingers=fingers, offset=offset, caged=caged,
                                 by_cert=by_cert))

            record(info, 0)
            step, done = 0, False
            while not done:
                obs, _, terminated, truncated, info = env.step(agent.act(obs))
                step += 1
                done = terminated or truncated
                if step % cfg.cage_stride == 0 or done:
                    record(info, step)
            out.append(dict(agent=name, episode=i, success=bool(info["is_success"]), rows=rows))
    return out


def tally(shape_name: str, episodes: list[dict[str, Any]]) -> str:
    """The report: flagged episodes, the verifier's verdicts on unproven states, band check on the expert."""
    from agents.evaluate import EvalConfig, cage_unproven, load_certificate
    from certifier.verify import finger_clearances, verify_cage
    from grasp_env.cage_check import BandCage
    from grasp_env.oracle import OracleConfig

    cert = load_certificate(shape_name, None, EvalConfig().plan)
    band = BandCage(cert.shape, cert.finger_radius, OracleConfig().band)
    flagged, count, verdicts, expert_band = Counter(), Counter(), Counter(), Counter()
    first_off: dict[str, set] = {}
    for ep in episodes:
        a, rows = ep["agent"], ep["rows"]
        count[a] += 1
        flagged[a] += int(bool(cage_unproven([r["caged"] for r in rows])))  # the oracle flags alone
        off = next(((r["step"], round(r["offset"] * 1e3, 3)) for r in rows if not r["by_cert"]), None)
        first_off.setdefault(a, set()).add(off)
        for r in rows:
            if a == "expert":
                expert_band[(r["step"], band.check(r["pose"], r["fingers"]).caged)] += 1
            if r["caged"]:
                continue
            gap = float(finger_clearances(cert.shape, r["fingers"], cert.finger_radius, r["pose"]).min())
            radius = cert.finger_radius - max(0.0, -gap) - THIN_MARGIN
            res = verify_cage(cert.shape, r["fingers"], radius, r["pose"])
            verdicts[(a, r["step"], res.verdict.value)] += 1
    lines = [f"{shape_name}: episodes {dict(count)}, flagged by the oracle alone {dict(flagged)}",
             f"first checked step off the certificate (step, max offset mm): {first_off}",
             f"verifier on the oracle's unproven states (agent, step, verdict): {sorted(verdicts.items())}",
             f"band check on the expert's states (step, proven): {sorted(expert_band.items())}"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("shape")
    ap.add_argument("--agents", nargs="+", default=["expert", "bc", "dagger"])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--models-dir", default="out/models")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    print(tally(args.shape, replay(args.shape, args.agents, args.episodes, args.models_dir)))


if __name__ == "__main__":
    main()
