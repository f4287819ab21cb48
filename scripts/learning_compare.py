"""The goal-grasp PPO agents in the evaluation harness, against the certified expert, on and beyond
the certified sets (``python -m scripts.learning compare``; its table in docs/learning.md).

``certgrasp evaluate`` runs a learned agent only at the episode length it was trained with (its
observation holds the elapsed fraction of the episode), and the results tables of the README run
200-step episodes. Here every PPO model (``OUT/models/VARIANT/seedK``, the ``MODELS/SHAPE/AGENT``
layout the harness reads with ``--models``) runs in episodes of its own length, and the certified
expert on the same seeded poses in episodes of that length where its plan fits in them, else of
the harness's default length (:func:`expert_episode_steps`): one harness cell per agent, shape and
pose set, each the same as ``certgrasp evaluate --shapes SHAPE --agents AGENT --pose-sets SET
--episode-steps N --models OUT/models/VARIANT/seedK``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

#: The pose sets of the comparison (those of the README's results tables) ...
POSE_SETS = ("certified", "box2", "box5", "all-orientations")
#: ... and episodes per cell: the certified set, every other set (the results tables' budgets).
EPISODES = {"certified": 50}
OTHER_EPISODES = 20
#: Episodes per certified-set cell checked by the episode-level verifier (expert, PPO).
CERTIFY_EPISODES = 3
CERTIFY_EPISODES_LEARNED = 3
COMPARE_FILE = "compare.jsonl"


def expert_episode_steps(certificate: Any, episode_steps: int) -> int:
    """``episode_steps`` where the certified plan fits in them, else the harness's default episode
    length (that of the README's results tables): in episodes of exactly the plan's length the
    expert's last step may come before the hand is at rest, and the episode-level verifier then
    does not certify the episode (the rectangle's and the L's)."""
    from agents.evaluate import EvalConfig
    from grasp_env.config import EnvConfig
    from grasp_env.reference import DEFAULT_SPEED_FRACTION, timed_plan

    needed = timed_plan(np.asarray(certificate.waypoints), EnvConfig().max_step_travel,
                        DEFAULT_SPEED_FRACTION).n_steps
    return int(episode_steps) if needed <= episode_steps else EvalConfig().episode_steps


def _cells(shape: str, cert: Any, agent: str, pose_sets: tuple[str, ...], steps: int, models: Path,
           cache: Path, seed: int) -> dict[str, dict[str, Any]]:
    """pose set -> the harness summary of ``agent`` on it (or ``{"skipped": reason}``); the sets of
    one call share an episode budget (one pool of harness workers); a set whose poses cannot be drawn
    (e.g. none clears the open hand's fingers) is retried alone and skipped with the reason."""
    from agents.evaluate import EvalConfig, evaluate
    from agents.learn.train import TRAIN_ENV_VERSION

    cfg = EvalConfig(  # on the physics the RL runs of scripts.learning train on (TrainSpec's default)
        shapes=(shape,), agents=(agent,), pose_sets=pose_sets, env_version=TRAIN_ENV_VERSION,
        episodes=EPISODES.get(pose_sets[0], OTHER_EPISODES), episode_steps=steps, seed=seed,
        certify_episodes=CERTIFY_EPISODES, certify_episodes_learned=CERTIFY_EPISODES_LEARNED,
        models_dir=str(models), cache_dir=str(cache),
    )
    try:
        res = evaluate(cfg, progress=False, certificates={shape: cert})
    except ValueError as exc:
        if len(pose_sets) == 1:
            return {pose_sets[0]: {"skipped": str(exc)}}
        out: dict[str, dict[str, Any]] = {}
        for one in pose_sets:
            out |= _cells(shape, cert, agent, (one,), steps, models, cache, seed)
        return out
    if res.skipped:
        return {one: {"skipped": res.skipped[0]["reason"]} for one in pose_sets}
    return {
        summary["pose_set"]: {k: (float(v) if isinstance(v, np.floating) else v) for k, v in summary.items()}
        for summary in res.summaries
    }


def compare(out: Path, variants: list[str], seeds: list[int], seed: int = 0) -> list[dict[str, Any]]:
    """Every (variant, seed) model of ``out`` and the expert on :data:`POSE_SETS`; appends the rows
    to ``OUT/compare.jsonl`` (cells cached in ``OUT/compare/cells``) and returns them."""
    from agents.datasets import code_reference
    from agents.evaluate import load_certificate
    from agents.zoo import model_dir
    from scripts.learning import VARIANTS

    rows = []
    code = code_reference()
    for v in variants:
        _, spec = VARIANTS[v]
        cert = load_certificate(spec.shape, None, "largest")
        for k in seeds:
            models = out / "models" / v / f"seed{k}"
            if not (model_dir(models, spec.shape, spec.name) / "model.zip").is_file():
                continue
            trained = json.loads((model_dir(models, spec.shape, spec.name) / "train.json").read_text())
            steps = int(trained["spec"]["episode_steps"])
            groups = [tuple(p for p in POSE_SETS if p in EPISODES),
                      tuple(p for p in POSE_SETS if p not in EPISODES)]
            for agent, n_steps in ((spec.name, steps), ("expert", expert_episode_steps(cert, steps))):
                cells: dict[str, dict[str, Any]] = {}
                cache = out / "compare" / "cells"
                for group in groups:
                    cells |= _cells(spec.shape, cert, agent, group, n_steps, models, cache, seed)
                for pose_set in POSE_SETS:
                    row = {**cells.get(pose_set, {"skipped": "not evaluated"}),
                           "variant": v, "seed": k, "shape": spec.shape, "pose_set": pose_set,
                           "agent": "expert" if agent == "expert" else "ppo", "name": agent,
                           "episode_steps": n_steps, "certificate_digest": cert.digest(), "code": code}
                    print(json.dumps({x: row[x] for x in ("variant", "pose_set", "agent")} | {
                        "success": row.get("success_rate"), "skipped": row.get("skipped")}), flush=True)
                    rows.append(row)
                    with open(out / COMPARE_FILE, "a") as fh:
                        fh.write(json.dumps(row, default=float) + "\n")
    return rows


def _pct(v: float | None) -> str:
    return "–" if v is None or v != v else f"{100 * v:.0f}%"


def compare_table(rows: list[dict[str, Any]]) -> str:
    """Markdown: per shape and pose set, PPO (its seed) and the expert side by side."""
    cells: dict[tuple, dict[str, dict]] = {}
    for r in rows:
        cells.setdefault((r["variant"], r["seed"], r["pose_set"]), {})[r["agent"]] = r
    lines = [
        "| shape | pose set | n | PPO steps | PPO success [95% CI] | expert steps | expert success [95% CI] "
        "| PPO crushed | PPO cage violation / unproven | PPO L1 median mm | expert L1 median mm "
        "| certified PPO / expert (checked) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def success(r: dict) -> str:
        k = round(r["success_rate"] * r["episodes"])
        return f"{k}/{r['episodes']} [{100 * r['success_lo']:.0f}, {100 * r['success_hi']:.0f}]"

    for (_, seed, pose_set), pair in cells.items():
        p, e = pair.get("ppo"), pair.get("expert")
        if p is None or e is None:
            continue
        shape = p["shape"] + ("" if seed == 0 else f" (seed {seed})")
        if "skipped" in p or "skipped" in e:
            lines.append(f"| {shape} | {pose_set} | – | {p['episode_steps']} | not run: "
                         f"{p.get('skipped') or e.get('skipped')} | {e['episode_steps']} | | | | | | |")
            continue
        cert = (f"{_pct(p['certified_share'])} ({p['certified_checked']}) / "
                f"{_pct(e['certified_share'])} ({e['certified_checked']})" if p["certified_checked"]
                or e["certified_checked"] else "–")
        lines.append(
            f"| {shape} | {pose_set} | {p['episodes']} | {p['episode_steps']} | {success(p)} | "
            f"{e['episode_steps']} | {success(e)} | {_pct(p.get('crushed_rate'))} | "
            f"{_pct(p['cage_violation_rate'])} / {_pct(p.get('cage_unproven_rate'))} | "
            f"{1e3 * p['l1_median']:.2f} | {1e3 * e['l1_median']:.2f} | {cert} |"
        )
    return "\n".join(lines)


def where_they_differ(rows: list[dict[str, Any]]) -> str:
    """Sentences naming the cells where PPO's success differs from the expert's beyond both Wilson
    intervals (non-overlapping), and those within them."""
    better, worse, same = [], [], 0
    pairs: dict[tuple, dict[str, dict]] = {}
    for r in rows:
        if "skipped" not in r:
            pairs.setdefault((r["variant"], r["seed"], r["pose_set"]), {})[r["agent"]] = r
    for (_, _, pose_set), pair in pairs.items():
        p, e = pair.get("ppo"), pair.get("expert")
        if p is None or e is None:
            continue
        label = (f"{p['shape']} {pose_set} ({round(p['success_rate'] * p['episodes'])} vs "
                 f"{round(e['success_rate'] * e['episodes'])} of {p['episodes']})")
        if p["success_lo"] > e["success_hi"]:
            better.append(label)
        elif p["success_hi"] < e["success_lo"]:
            worse.append(label)
        else:
            same += 1
    return (f"PPO above the expert beyond both 95 % intervals: {', '.join(better) or 'nowhere'}. "
            f"Below it: {', '.join(worse) or 'nowhere'}. The other {same} cells overlap.")


COMPARE_TEXT = """
### PPO in the evaluation harness, on and beyond the certified sets

`python -m scripts.learning compare` (module `scripts.learning_compare`): the final model of seed
{seeds} of every goal-grasp variant, in the harness of `certgrasp evaluate` (the same seeded initial
poses, success test, cage oracle and episode-level verifier as the README's results tables) at the
episode length it was trained with, and the certified expert on the same poses in episodes of that
length where its certified plan fits in it, else in the results tables' 200-step episodes (an
episode ends on success once the hand is at rest, so the longer limit only lets the plan finish).
Pose sets as in the results tables: `certified`, `box2` and `box5` (the inscribed box scaled 2×
and 5×), `all-orientations`; {n_cert} episodes on the certified set, {n_other} on the others; the
episode-level verifier checks {c_learned} PPO and {c_expert} expert episodes of each certified-set
cell. Code: {code}.

{table}

{differ}
"""


def compare_section(rows: list[dict[str, Any]]) -> str:
    """The generated section of docs/learning.md from the ``compare.jsonl`` rows ("" without rows)."""
    if not rows:
        return ""
    return COMPARE_TEXT.format(
        seeds=", ".join(str(s) for s in sorted({r["seed"] for r in rows})),
        n_cert=EPISODES["certified"], n_other=OTHER_EPISODES, c_learned=CERTIFY_EPISODES_LEARNED,
        c_expert=CERTIFY_EPISODES, code=", ".join(sorted({r.get("code", "?") for r in rows})),
        table=compare_table(rows), differ=where_they_differ(rows),
    )
