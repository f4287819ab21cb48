"""Why a learned agent fails on a shape's certified set: a few episodes replayed, step by step.

    .venv/bin/python -m scripts.imitation_diag --shapes rectangle cross --agents bc dagger --episodes 3

Runs each agent from the first ``--episodes`` initial poses of the evaluation's ``certified`` cell
(the same seeded poses as ``certgrasp evaluate``, :func:`agents.evaluate._cell_inputs`) and prints
one markdown row per episode: success, steps, whether the crush guard ended it, the deepest finger
penetration and the object's translation / rotation error at the end, the largest distance of the
fingers from the certified reference trajectory and the first step it exceeds 1 mm, and the
fastest finger's speed over the last step. Light: a few episodes per cell.
"""

from __future__ import annotations

import argparse

import numpy as np

#: Distance (m) from the certified reference at which a finger counts as off it.
OFF_REFERENCE = 1e-3


def diagnose(shape: str, agent_name: str, episodes: int, models: str, plan: str) -> list[str]:
    """The markdown rows of ``episodes`` episodes of ``agent_name`` on ``shape``."""
    from agents.evaluate import EvalConfig, _cell_inputs, load_certificate, run_episode
    from agents.zoo import build_agent, model_unavailable

    cert = load_certificate(shape, None, plan)
    cfg = EvalConfig(shapes=(shape,), plan=plan, episodes=episodes, models_dir=models, cache_dir=None)
    inputs = _cell_inputs(cfg, shape, "certified", cert)
    try:
        reason = model_unavailable(agent_name, inputs.ctx)
        if reason is not None:
            return [f"| {agent_name} | {shape} | {reason} |"]
        agent = build_agent(agent_name, inputs.ctx)
        env = inputs.envs["certificate"]
        rows = []
        for pose, seed in zip(inputs.poses, inputs.seeds, strict=True):
            info, fingers, _, _ = run_episode(env, agent, seed, pose)
            dev = np.linalg.norm(fingers - inputs.reference[: len(fingers)], axis=-1).max(axis=1)
            off = int(np.argmax(dev > OFF_REFERENCE)) if (dev > OFF_REFERENCE).any() else None
            speed = np.linalg.norm(fingers[-1] - fingers[-2], axis=-1).max() / env.config.control_dt
            rows.append(
                f"| {agent_name} | {shape} | {bool(info['is_success'])} | {len(fingers) - 1} | "
                f"{bool(info.get('crushed', False))} | {1e3 * info['penetration']:.2f} | "
                f"{1e3 * info['translation_error']:.2f} / {np.degrees(info['rotation_error']):.2f} | "
                f"{1e3 * dev.max():.2f} | {'–' if off is None else off} | {1e3 * speed:.1f} |")
        return rows
    finally:
        inputs.close()


def main(argv: list[str] | None = None) -> int:
    """Entry point: prints the table."""
    from agents.plan_library import PLAN_CHOICES

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", nargs="+", required=True)
    ap.add_argument("--agents", nargs="+", default=["bc", "dagger"])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--models", default="out/models")
    ap.add_argument("--plan", choices=PLAN_CHOICES, default=PLAN_CHOICES[0])
    args = ap.parse_args(argv)
    if args.episodes < 1:
        raise SystemExit("--episodes must be at least 1")
    print("| agent | shape | success | steps | crushed | penetration mm | final error mm / ° | "
          "largest distance from the certified trajectory mm | first step > 1 mm off | "
          "last-step speed mm/s |")
    print("|" + "---|" * 10)
    for shape in args.shapes:
        for agent in args.agents:
            print("\n".join(diagnose(shape, agent, args.episodes, args.models, args.plan)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
