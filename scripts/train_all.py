"""Train every learned agent of the comparison with the budgets below, then write a summary.

Run from the repository root (it takes a while; everything single-threaded, progress bars on):

    .venv/bin/python -m scripts.train_all --jobs main           # PPO-dense 1M steps on the square
    .venv/bin/python -m scripts.train_all --jobs rest           # the other PPO variants, BC, DAgger
    .venv/bin/python -m scripts.train_all --budget smoke        # a seconds-long check of the script
    .venv/bin/python -m scripts.train_all --jobs rest --agents bc dagger --shapes all   # every library shape
    .venv/bin/python -m scripts.train_all --jobs rest --agents bc dagger --shapes all --env-version v1

``--env-version`` is the environment version every job trains on (default ``v0``, the recorded
RL runs'; the README's BC and DAgger learn on ``v1``, the version ``certgrasp evaluate`` runs by
default, which runs a model only on the version it was trained on). ``--plan`` picks the shipped
certificate every agent learns from (``largest``, the default: the
largest certified set; ``mip``: the trajectory MIP's plan; :func:`agents.plan_library.library_plan`).

Each job writes ``MODELS/SHAPE/NAME/`` (see :mod:`agents.zoo`); ``MODELS/train_summary.md``
collects wall time, environment steps and final success of every trained agent found there.
BC learns from a Minari dataset of expert demonstrations recorded first (``agents.datasets``); each
demonstration ends with the expert holding still for ``DEMO_HOLD_STEPS`` steps at the goal, since an
episode ends only on success with the hand at rest (without the hold, hardly any sample showed the
stop, and BC kept its fingers moving after the plan and never succeeded; docs/train_summary.md).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import MISSING, fields, replace
from pathlib import Path
from typing import Any

from agents.learn.train import DEMO_HOLD_STEPS, TRAIN_ENV_VERSION, TrainSpec, imitation_configs, train_agent
from agents.plan_library import PLAN_CHOICES
from certifier.jsonio import atomic_write
from scripts.common import add_env_version_argument

#: Shape of the PPO runs, and the shapes of the cheap imitation learners (overridable on the command line).
PPO_SHAPE = "square"
IMITATION_SHAPES = ("square", "rectangle", "T")


def jobs(budget: str, ppo_shape: str = PPO_SHAPE, shapes: tuple[str, ...] = IMITATION_SHAPES) -> dict:
    """The training jobs of a budget: ``main`` (the 1M-step PPO run) and ``rest``."""
    if budget == "full":
        return {
            "main": [TrainSpec("ppo", ppo_shape, reward="dense", steps=1_000_000)],
            "rest": [
                TrainSpec("ppo", ppo_shape, reward="sparse", steps=150_000),
                TrainSpec("ppo", ppo_shape, reward="tracking", steps=150_000),
                TrainSpec("ppo", ppo_shape, reward="dense", history=4, steps=150_000),
                # the certifier oracle makes every step costlier (docs/bench_oracle.md): a smaller budget
                TrainSpec("ppo", ppo_shape, reward="certificate", steps=50_000),
            ]
            + [TrainSpec("bc", s, episodes=200, epochs=30) for s in shapes]
            + [TrainSpec("dagger", s, episodes=100, iterations=5, epochs=30) for s in shapes],
        }
    if budget == "smoke":
        return {
            "main": [TrainSpec("ppo", ppo_shape, reward="dense", steps=2048, eval_episodes=2)],
            "rest": [
                TrainSpec("bc", ppo_shape, episodes=2, epochs=2, eval_episodes=2),
                TrainSpec("dagger", ppo_shape, episodes=2, iterations=2, epochs=2, eval_episodes=2),
            ],
        }
    raise ValueError(f"unknown budget {budget!r}; use full or smoke")


def dataset_id_for(shape: str, certificate: Any, env_version: str = TRAIN_ENV_VERSION) -> str:
    """Minari id of the demonstrations of ``certificate`` on the physics of ``env_version``: the shape,
    the certificate's content hash and (but for ``-v0``, whose ids predate versions) the environment
    version, so demonstrations of another plan (or of a re-issued one) or physics are never reused."""
    physics = "" if env_version == "v0" else f"-env{env_version}"
    return f"certgrasp/{shape.lower()}/expert-{certificate.digest()[:12]}-hold{DEMO_HOLD_STEPS}{physics}-v0"


def record_dataset(shape: str, certificate: Any, episodes: int, root: Path, seed: int,
                   env_version: str = TRAIN_ENV_VERSION) -> str:
    """Record (once) the Minari dataset of expert demonstrations BC learns from, in the environment
    of ``env_version``; returns its id."""
    from agents.datasets import load_dataset, record_demos
    from grasp_env import ENV_ID, versioned

    dataset_id = dataset_id_for(shape, certificate, env_version)
    try:
        load_dataset(dataset_id, root)
        return dataset_id
    except Exception:  # noqa: BLE001 - any failure to open means: record it
        pass
    record_demos(
        certificate,
        dataset_id,
        episodes,
        seed=seed,
        root=root,
        env_kwargs={"success_rest_steps": DEMO_HOLD_STEPS},
        progress=True,
        env_id=versioned(ENV_ID, env_version),
    )
    return dataset_id


def _field_defaults() -> dict[str, Any]:
    """The default of every :class:`TrainSpec` field that has one."""
    return {f.name: f.default for f in fields(TrainSpec) if f.default is not MISSING}


def already_trained(models: Path, spec: TrainSpec, certificate: Any) -> bool:
    """Whether ``MODELS/SHAPE/NAME/train.json`` records exactly ``spec`` trained on ``certificate``."""
    from dataclasses import asdict

    from agents.zoo import model_dir

    path = model_dir(models, spec.shape, spec.name) / "train.json"
    if not path.is_file():
        return False
    meta = json.loads(path.read_text())
    # a field added to TrainSpec after the model was trained: that run had the field's default
    stored = json.dumps({**_field_defaults(), **(meta.get("spec") or {})}, sort_keys=True)
    same_spec = stored == json.dumps(asdict(spec), sort_keys=True, default=str)
    same_learner = True
    if spec.algo in ("bc", "dagger"):  # the learner settings of the hyperparameter file, too
        cfg, beta = imitation_configs(spec)
        learner = asdict(cfg) | ({"beta": beta} if spec.algo == "dagger" else {})
        same_learner = meta.get("learner") == json.loads(json.dumps(learner))
    return same_spec and same_learner and meta.get("certificate_digest") == certificate.digest()


def summary_table(models: Path) -> str:
    """Markdown table of every ``train.json`` under ``models``."""
    from agents.learn.train import trained_env_version

    rows = ["| agent | shape | certificate | env version | env steps | wall time s "
            "| final success (episodes) |",
            "|---|---|---|---|---|---|---|"]
    for meta_path in sorted(models.glob("*/*/train.json")):
        m = json.loads(meta_path.read_text())
        rows.append(
            f"| {m['agent']} | {meta_path.parent.parent.name} | "
            f"{str(m.get('certificate_digest', '–'))[:12]} | -{trained_env_version(m)} | "
            f"{m['env_steps']} | "
            f"{m['wall_seconds']:.0f} | {100 * m['final_eval_success']:.0f}% ({m['eval_episodes']}) |"
        )
    return "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the selected jobs."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--budget", choices=("full", "smoke"), default="full")
    p.add_argument("--ppo-shape", default=PPO_SHAPE, help=f"shape of the PPO runs (default: {PPO_SHAPE})")
    p.add_argument("--shapes", nargs="+", default=list(IMITATION_SHAPES),
                   help="shapes of BC and DAgger ('all': every library shape)")
    p.add_argument("--plan", choices=PLAN_CHOICES, default=PLAN_CHOICES[0],
                   help=f"shipped certificate the agents learn from (default: {PLAN_CHOICES[0]})")
    p.add_argument("--jobs", choices=("main", "rest", "all"), default="all")
    p.add_argument("--agents", nargs="+", default=None, help="only these agents (e.g. bc dagger)")
    p.add_argument("--models", default="out/models")
    p.add_argument("--datasets", default="out/datasets", help="Minari datasets root")
    p.add_argument("--seed", type=int, default=0)
    add_env_version_argument(p, TRAIN_ENV_VERSION, "; the BC demonstrations are recorded on it too")
    p.add_argument("--resume", action="store_true",
                   help="skip jobs whose train.json records the same spec and certificate "
                        "(a cut run resumes)")
    args = p.parse_args(argv)
    from agents.plan_library import library_plan
    from certifier.geometry import shape_names

    models = Path(args.models)
    shapes = tuple(shape_names()) if args.shapes == ["all"] else tuple(args.shapes)
    selected = jobs(args.budget, args.ppo_shape, shapes)
    specs = [spec for part in ("main", "rest") if args.jobs in (part, "all") for spec in selected[part]]
    if args.agents:
        specs = [spec for spec in specs if spec.name in args.agents]
    log = models / "train_log.jsonl"
    models.mkdir(parents=True, exist_ok=True)
    for spec in specs:
        spec = replace(spec, seed=args.seed, env_version=args.env_version)
        t0 = time.time()
        cert = library_plan(spec.shape, args.plan, solve=True)
        if args.resume and already_trained(models, spec, cert):
            print(f"{spec.name} {spec.shape}: trained on this certificate already (--resume), skipped",
                  flush=True)
            continue
        dataset = (
            record_dataset(spec.shape, cert, spec.episodes, Path(args.datasets), args.seed, spec.env_version)
            if spec.algo == "bc"
            else None
        )
        s = train_agent(spec, cert, models, dataset=dataset, dataset_root=args.datasets)
        s["job_seconds"] = time.time() - t0
        with open(log, "a") as fh:
            fh.write(json.dumps({k: v for k, v in s.items() if k != "config"}, default=float) + "\n")
        print(
            f"{s['agent']} {spec.shape}: {s['env_steps']} steps, {s['wall_seconds']:.0f} s, "
            f"success {100 * s['final_eval_success']:.0f}%",
            flush=True,
        )
    atomic_write(models / "train_summary.md", summary_table(models))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
