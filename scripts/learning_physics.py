"""The RL models on the physics of both environment versions (``python -m scripts.learning physics``;
its table in docs/learning.md).

``scripts.learning`` trains on ``TrainSpec.env_version`` (default
:data:`agents.learn.train.TRAIN_ENV_VERSION`), while ``certgrasp evaluate``, BC and DAgger and the
default env ids use the latest version (docs/bench_fidelity.md says what differs). The harness runs
a model only at the version it was trained on (:func:`agents.zoo.model_unavailable`); this measures
what the other version does to the same models without retraining. Every model of
``MODELS/VARIANT/seedK/SHAPE/AGENT/`` runs on the final-evaluation episodes of its run (the fixed
seeds from :data:`agents.learn.train.EVAL_SEED0`, its episode length and observation, deterministic
policy) once per version of :data:`VERSIONS`, and the certified expert beside it on the same
episodes; the rows also keep the run's recorded final success (``train.json``), so that the table
can show that the re-measured figure on the trained version is the recorded one.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

#: The record file (one row per variant, seed and evaluated version).
PHYSICS_FILE = "physics.jsonl"
#: The versions every model is evaluated on.
VERSIONS = ("v0", "v1")


def model_paths(models: Path, variant: str, spec: Any) -> list[Path]:
    """The ``model.zip`` of every seed of ``variant`` under ``models`` (seed order)."""
    found = (models / variant).glob(f"seed*/{spec.shape}/{spec.name}/model.zip")
    return sorted(found, key=lambda p: int(p.parts[-4][4:]))


def physics_rows(models: Path, variants: dict[str, Any], plan: str = "largest",
                 versions: tuple[str, ...] = VERSIONS) -> list[dict[str, Any]]:
    """One row per model of ``variants`` (name -> TrainSpec) under ``models`` and version of
    ``versions``, on as many final-evaluation episodes as its run's final evaluation had (see the
    module docstring). ``ValueError`` for a model trained on another certificate than the shape's
    shipped ``plan`` (its episodes would start elsewhere)."""
    from agents.evaluate import load_certificate
    from agents.learn.ppo import SB3Agent
    from agents.learn.rollout import episode_ends
    from agents.learn.train import EVAL_SEED0, env_factory, trained_env_version
    from scripts.learning import expert_success
    from scripts.learning_records import check_trained_on

    rows = []
    for variant, base in variants.items():
        cert = load_certificate(base.shape, None, plan)
        experts: dict[tuple[str, int, int], int] = {}
        for model in model_paths(models, variant, base):
            meta, digest = json.loads((model.parent / "train.json").read_text()), cert.digest()
            check_trained_on(model, meta, digest, f"{plan} plan of the {base.shape}")
            steps, episodes = int(meta["spec"]["episode_steps"]), int(meta["spec"]["eval_episodes"])
            seeds = list(range(EVAL_SEED0, EVAL_SEED0 + episodes))
            agent = SB3Agent.load(model, int(cert.n_fingers), base.history, variant, base.algo)
            for version in versions:
                spec = replace(base, episode_steps=steps, env_version=version)
                env = env_factory(spec.shape, cert, "sparse", steps, **spec.env_kwargs)()
                ends = episode_ends(env, agent, seeds)
                env.close()
                if (version, steps, episodes) not in experts:
                    experts[version, steps, episodes] = expert_success(spec, episodes, plan)
                rows.append({
                    "variant": variant, "seed": int(model.parts[-4][4:]),
                    "trained_on": trained_env_version(meta), "evaluated_on": version, **ends,
                    "episodes": episodes, "expert_successes": experts[version, steps, episodes],
                    "recorded_success": round(float(meta["final_eval_success"]) * episodes),
                    "episode_steps": steps, "certificate_digest": digest,
                })
    return rows


def _interval(k: int, n: int) -> tuple[float, float]:
    from agents.metrics import wilson_interval

    return wilson_interval(k, n)


def _pooled(k: int, n: int) -> str:
    lo, hi = _interval(k, n)
    return f"{k}/{n} = {100 * k / n:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]"


def physics_table(rows: list[dict[str, Any]], archived: dict[str, dict] | None = None) -> str:
    """The markdown section of ``physics.jsonl`` rows ("" without rows): per variant and trained
    version, the pooled success on each evaluated version, whether the other version's rate lies
    in the trained version's 95 % Wilson interval, how its failures end, the expert on both, and
    per seed whether the re-measured success on the trained version equals the run's recorded one
    and the archived run's (``archived``: ``variant/seed`` -> run row)."""
    if not rows:
        return ""
    archived = archived or {}
    groups: dict[tuple[str, str], dict[str, list[dict]]] = {}
    for r in rows:
        groups.setdefault((r["variant"], r["trained_on"]), {}).setdefault(r["evaluated_on"], []).append(r)
    versions = sorted({r["evaluated_on"] for r in rows})
    head = ("| variant | trained on | seeds | " + " | ".join(f"on {v}: success pooled [95% Wilson]"
                                                          for v in versions)
            + " | other version inside the trained one's interval | other version: per seed, crushed, "
            "timed out | expert " + ", ".join(versions) + " | trained version re-measured = recorded "
            "(= archived run) |")
    lines = [head, "|" + "---|" * (6 + len(versions))]
    for (variant, trained), by_version in groups.items():
        seeds = sorted({r["seed"] for rs in by_version.values() for r in rs})
        counts = {v: (sum(r["successes"] for r in rs), sum(r["episodes"] for r in rs))
                  for v, rs in by_version.items()}
        cells = [_pooled(*counts[v]) if v in counts else "–" for v in versions]
        own = counts.get(trained)
        inside, other = [], []
        for v, rs in by_version.items():
            if v == trained:
                continue
            k, n = counts[v]
            if own is not None:
                lo, hi = _interval(*own)
                inside.append(f"{v}: {'yes' if lo <= k / n <= hi else 'no'}")
            per_seed = ", ".join(f"{r['successes']}" for r in sorted(rs, key=lambda r: r["seed"]))
            other.append(f"{v}: {per_seed}/{rs[0]['episodes']}; {sum(r['crushed'] for r in rs)}, "
                         f"{sum(r['timed_out'] for r in rs)}")
        expert = ", ".join(f"{by_version[v][0]['expert_successes']}/{by_version[v][0]['episodes']}"
                           if v in by_version else "–" for v in versions)
        same = []
        for r in sorted(by_version.get(trained, []), key=lambda r: r["seed"]):
            run = archived.get(f"{variant}/{r['seed']}")
            recorded = r["successes"] == r["recorded_success"]
            match = "–" if run is None else (
                "yes" if round(run["final_success"] * run["episodes"]) == r["successes"] else "no")
            same.append(f"{r['seed']}: {'yes' if recorded else 'no'} ({match})")
        lines.append(f"| {variant} | {trained} | {len(seeds)} | " + " | ".join(cells)
                     + f" | {'; '.join(inside) or '–'} | {'; '.join(other) or '–'} | {expert} | "
                     f"{', '.join(same) or '–'} |")
    return PHYSICS_TEXT.format(table="\n".join(lines), n=rows[0]["episodes"])


PHYSICS_TEXT = """
### The RL models on the other physics version

`python -m scripts.learning physics` (module `scripts.learning_physics`): every final model of a
variant, without retraining, on its run's {n} final-evaluation episodes (the same fixed seeds, its
episode length, deterministic policy) on the physics of each environment version, and the certified
expert on the same episodes. The runs of the tables above trained and were evaluated on the
version of their "physics" column; `certgrasp evaluate`, BC and DAgger and the default env ids use
`-v1`, whose substep growth after a shortened step is bounded (docs/bench_fidelity.md). "Inside the
interval": the other version's pooled rate lies within the 95 % Wilson interval of the trained
version's. The last column, per seed: whether the model's success re-measured here on its trained
version equals its run's recorded final evaluation (`train.json`) and, in brackets, the archived
run's of the tables above (a model re-trained with the archived settings, training being
deterministic per seed, is the archived run's model when it does; "–": no archived run).

{table}
"""
