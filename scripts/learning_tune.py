"""A seeded Optuna sweep of the goal-grasp PPO variant on one shape, the rl-baselines3-zoo way.

``python -m scripts.learning_tune sweep --shape hourglass --trials 16 --steps 65536 --seeds 1000 1001``
samples PPO's hyperparameters (learning rate, rollout length, batch size, gamma, GAE lambda, entropy
coefficient, initial log-std, clip range, network width) and the goal-grasp training environment's
settings (failure penalty, goal cost, shaping, episode steps) with a seeded ``TPESampler``; the first
trial is the untuned setting of ``ppo-goal-SHAPE`` (enqueued), so the sweep's table holds the
baseline at the same budget. Each trial trains one PPO run per training seed through
:func:`agents.learn.ppo.train_ppo` with the environments of
:func:`agents.learn.train.rl_env_factories` (the pipeline of ``certgrasp train``), reports the
periodic evaluations to a ``MedianPruner``, and scores the mean over its seeds of the deterministic
policy's success (plus a tie-break below one success, :func:`objective`) on ``--eval-episodes``
fixed-seed episodes from :data:`TUNE_EVAL_SEED0`, disjoint
from the final-evaluation episodes of ``scripts.learning`` (so a setting confirmed there is tested
on episodes and training seeds the sweep never saw). Every finished trial is appended to
``OUT/trials.jsonl`` (the study record; ``--storage sqlite:///...`` also keeps Optuna's own).

``best`` writes the best trial's PPO arguments as a zoo file (``hyperparams/ppo_goal_tuned_SHAPE.yml``)
and prints the ``scripts.learning run --set`` arguments of its environment settings; ``report``
copies the record into ``docs/data/tune/SHAPE/`` and writes ``docs/bench_tune.md`` from the archive
(with the confirmation runs of ``--confirm TAG``, archived by ``scripts.learning report``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from agents.learn.hyperparams import HYPERPARAMS_DIR
from agents.learn.train import TrainSpec
from certifier.jsonio import atomic_write

#: Reset seeds of the sweep's evaluation episodes (periodic and final); the final evaluation of
#: ``scripts.learning`` uses ``EVAL_SEED0`` = 10 000 000 onwards, these never meet it.
TUNE_EVAL_SEED0 = 20_000_000
#: The zoo entry (of ``hyperparams/ppo_goal.yml``) the sampled PPO arguments replace.
BASE_HYPERPARAMS = HYPERPARAMS_DIR / "ppo_goal.yml"
DEFAULT_OUT = Path("out/tune")
ARCHIVE = Path("docs/data/tune")
DOC = Path("docs/bench_tune.md")
RECORD = "trials.jsonl"
CONFIG = "config.json"
#: An optional hand-written note of an archived sweep (how it was run and stopped), shown under its table.
NOTE = "note.md"
#: Settings trials of ``scripts.learning`` (``--confirm TAG`` reads ``TRIALS/TAG/runs.jsonl``).
LEARNING_ARCHIVE = Path("docs/data/learning_largest")


@dataclass(frozen=True)
class SearchSpace:
    """The sampled ranges: PPO's arguments (rl-baselines3-zoo's ``sample_ppo_params`` style) and the
    goal-grasp environment settings. Every range holds the untuned setting of ``ppo-goal-SHAPE``."""

    learning_rate: tuple[float, float] = (1e-4, 1e-3)  # log-uniform
    n_steps: tuple[int, ...] = (64, 128, 256)  # per environment (8 environments)
    batch_size: tuple[int, ...] = (64, 128, 256, 512)
    gamma: tuple[float, ...] = (0.95, 0.98, 0.99, 0.995)
    gae_lambda: tuple[float, ...] = (0.9, 0.95, 0.98)
    ent_coef: tuple[float, ...] = (0.0, 1e-5, 1e-4, 1e-3, 1e-2)
    log_std_init: tuple[float, float] = (-2.0, 0.0)  # uniform
    clip_range: tuple[float, ...] = (0.1, 0.2, 0.3)
    net_width: tuple[int, ...] = (64, 128, 256)  # two hidden layers, separate policy and value nets
    failure_penalty: tuple[float, float] = (0.5, 10.0)  # uniform
    goal_cost: tuple[float, float] = (0.02, 0.5)  # log-uniform
    shaping: tuple[float, float] = (0.0, 2.0)  # uniform
    #: shape -> (min, max) episode steps; other shapes :attr:`default_episode_steps`. The hourglass's
    #: farthest finger needs 19.8 control steps to its goal position (docs/learning.md).
    episode_steps: dict[str, tuple[int, int]] = field(default_factory=lambda: {"hourglass": (20, 24)})
    default_episode_steps: tuple[int, int] = (13, 20)

    def steps_range(self, shape: str) -> tuple[int, int]:
        """The episode-step range searched on ``shape``."""
        return self.episode_steps.get(shape, self.default_episode_steps)


SPACE = SearchSpace()
#: The keys of a trial's parameters that are TrainSpec fields (the rest are PPO arguments).
ENV_KEYS = ("failure_penalty", "goal_cost", "shaping", "episode_steps")


@dataclass(frozen=True)
class TuneConfig:
    """One sweep: the budget is ``trials`` x ``len(seeds)`` x ``steps`` environment steps at most
    (pruned trials stop early; ``timeout`` seconds stop the sweep after the trial running then)."""

    shape: str = "hourglass"
    trials: int = 16
    steps: int = 65_536
    seeds: tuple[int, ...] = (1000, 1001)
    eval_every: int = 16_384
    periodic_episodes: int = 20
    eval_episodes: int = 50
    sampler_seed: int = 0
    startup_trials: int = 5
    pruner_startup_trials: int = 4
    #: Environment steps of a trial (counted over its seeds) before the pruner may stop it.
    pruner_warmup_steps: int = 32_768
    timeout: float | None = None
    plan: str = "largest"


def baseline_params(shape: str) -> dict[str, Any]:
    """The untuned setting of ``ppo-goal-SHAPE`` as trial parameters (SB3's defaults where
    ``hyperparams/ppo_goal.yml`` sets nothing: gae_lambda 0.95, clip 0.2, 64-wide layers)."""
    from agents.learn.hyperparams import load_hyperparams
    from grasp_env import ENV_ID

    spec = variant_spec(shape)
    hp = load_hyperparams("ppo", ENV_ID, BASE_HYPERPARAMS)
    kw = hp.algo_kwargs
    return {
        "learning_rate": float(kw["learning_rate"]),
        "n_steps": int(kw["n_steps"]),
        "batch_size": int(kw["batch_size"]),
        "gamma": float(kw["gamma"]),
        "gae_lambda": float(kw.get("gae_lambda", 0.95)),
        "ent_coef": float(kw["ent_coef"]),
        "log_std_init": float(hp.policy_kwargs["log_std_init"]),
        "clip_range": float(kw.get("clip_range", 0.2)),
        "net_width": 64,
        "failure_penalty": spec.failure_penalty,
        "goal_cost": spec.goal_cost,
        "shaping": spec.shaping,
        "episode_steps": spec.episode_steps,
    }


def variant_spec(shape: str) -> TrainSpec:
    """The TrainSpec of ``scripts.learning``'s goal-grasp variant on ``shape`` (``ppo-goal`` for the
    square), with its per-shape settings."""
    from scripts.learning import VARIANTS

    name = "ppo-goal" if shape == "square" else f"ppo-goal-{shape}"
    if name not in VARIANTS:
        raise ValueError(f"no goal-grasp variant for shape {shape!r}")
    return VARIANTS[name][1]


def sample_params(trial: Any, shape: str, space: SearchSpace = SPACE) -> dict[str, Any]:
    """Draw one setting from ``space`` through the Optuna ``trial``."""
    lo, hi = space.steps_range(shape)
    return {
        "learning_rate": trial.suggest_float("learning_rate", *space.learning_rate, log=True),
        "n_steps": trial.suggest_categorical("n_steps", space.n_steps),
        "batch_size": trial.suggest_categorical("batch_size", space.batch_size),
        "gamma": trial.suggest_categorical("gamma", space.gamma),
        "gae_lambda": trial.suggest_categorical("gae_lambda", space.gae_lambda),
        "ent_coef": trial.suggest_categorical("ent_coef", space.ent_coef),
        "log_std_init": trial.suggest_float("log_std_init", *space.log_std_init),
        "clip_range": trial.suggest_categorical("clip_range", space.clip_range),
        "net_width": trial.suggest_categorical("net_width", space.net_width),
        "failure_penalty": trial.suggest_float("failure_penalty", *space.failure_penalty),
        "goal_cost": trial.suggest_float("goal_cost", *space.goal_cost, log=True),
        "shaping": trial.suggest_float("shaping", *space.shaping),
        "episode_steps": trial.suggest_int("episode_steps", lo, hi),
    }


def zoo_entry(params: dict[str, Any]) -> dict[str, Any]:
    """The zoo entry of ``params``' PPO arguments: ``hyperparams/ppo_goal.yml``'s with them replaced."""
    import yaml

    from grasp_env import ENV_ID

    entry = dict(yaml.safe_load(BASE_HYPERPARAMS.read_text())[ENV_ID])
    for key in ("learning_rate", "n_steps", "batch_size", "gamma", "gae_lambda", "ent_coef", "clip_range"):
        entry[key] = params[key]
    w = int(params["net_width"])
    entry["policy_kwargs"] = (f"dict(log_std_init={float(params['log_std_init'])!r}, "
                              f"net_arch=[{w}, {w}])")
    return entry


def write_zoo_file(params: dict[str, Any], path: Path, comment: str = "") -> Path:
    """Write ``params``' zoo entry for the environment id to ``path`` (YAML, with ``comment``)."""
    import yaml

    from grasp_env import ENV_ID

    path.parent.mkdir(parents=True, exist_ok=True)
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return atomic_write(path, head + yaml.safe_dump({ENV_ID: zoo_entry(params)}, sort_keys=False))


def trial_spec(shape: str, params: dict[str, Any], steps: int, seed: int, hyperparams: Path) -> TrainSpec:
    """The variant's TrainSpec with ``params``' environment settings, ``steps``, ``seed`` and the
    zoo file ``hyperparams``."""
    return replace(variant_spec(shape), steps=steps, seed=seed, hyperparams=str(hyperparams),
                   **{k: params[k] for k in ENV_KEYS})


class _PruneOnEval:
    """An SB3 callback factory: after each periodic evaluation, report its success to the trial and
    stop training when the pruner says so (``pruned`` is then set)."""

    def __new__(cls, trial: Any, out: Path, every_calls: int, offset: int):
        """The callback (built here so that SB3 is imported only when a sweep runs)."""
        from stable_baselines3.common.callbacks import BaseCallback

        from agents.learn.ppo import learning_curve

        class PruneOnEval(BaseCallback):
            pruned = False

            def _on_step(self) -> bool:
                if self.n_calls % every_calls:
                    return True
                curve = learning_curve(out)
                if not curve:
                    return True
                trial.report(curve[-1]["eval_success"], offset + int(curve[-1]["timesteps"]))
                if trial.should_prune():
                    self.pruned = True
                    return False
                return True

        return PruneOnEval()


def run_trial(trial: Any, config: TuneConfig, out: Path, params: dict[str, Any] | None = None) -> float:
    """Train ``trial``'s setting on every training seed; the mean final success over them (raises
    ``optuna.TrialPruned`` when the pruner stops a run)."""
    import optuna

    from agents.evaluate import load_certificate
    from agents.learn.hyperparams import load_hyperparams
    from agents.learn.ppo import PPOConfig, train_ppo
    from agents.learn.train import rl_env_factories
    from grasp_env import ENV_ID

    params = params or sample_params(trial, config.shape)
    tdir = out / "runs" / f"trial{trial.number:03d}"
    hp_file = write_zoo_file(params, tdir / "ppo.yml", f"trial {trial.number} of the sweep in {out}")
    hp = load_hyperparams("ppo", ENV_ID, hp_file)
    cert = load_certificate(config.shape, None, config.plan)
    seeds_eval = list(range(TUNE_EVAL_SEED0, TUNE_EVAL_SEED0 + config.eval_episodes))
    successes, closeness, env_steps, t0 = [], [], 0, time.time()
    trial.set_user_attr("params", params)
    for seed in config.seeds:
        spec = trial_spec(config.shape, params, config.steps, seed, hp_file)
        cfg = PPOConfig(hyperparams=hp, total_steps=config.steps, seed=seed, eval_every=config.eval_every,
                        eval_episodes=config.periodic_episodes, eval_seed=TUNE_EVAL_SEED0,
                        checkpoints=1)
        make_train, make_eval = rl_env_factories(spec, cert)
        run_dir = tdir / f"seed{seed}"
        prune = _PruneOnEval(trial, run_dir, max(config.eval_every // hp.n_envs, 1), env_steps)
        agent, _, summary = train_ppo(make_train, int(cert.n_fingers), cfg, run_dir, progress=False,
                                      make_eval_env=make_eval, extra_callbacks=(prune,))
        env_steps += summary["env_steps"]
        trial.set_user_attr("env_steps", env_steps)
        if prune.pruned:
            trial.set_user_attr("successes", successes)
            trial.set_user_attr("seconds", time.time() - t0)
            raise optuna.TrialPruned()
        rate, close = evaluate_closeness(make_eval(), agent, seeds_eval)
        successes.append(rate)
        closeness.append(close)
        trial.set_user_attr("successes", successes)
        trial.set_user_attr("closeness", closeness)
    trial.set_user_attr("seconds", time.time() - t0)
    return objective(successes, closeness)


#: Weight of the closeness tie-break in the objective: below one success in the 50 episodes (0.02),
#: so the objective orders trials by success first; where none succeeds (every trial of a budget
#: too short for the sparse success), by how near the object ends to the goal pose.
CLOSENESS_WEIGHT = 0.01


def objective(successes: list[float], closeness: list[float]) -> float:
    """Mean success over the training seeds + :data:`CLOSENESS_WEIGHT` x their mean closeness."""
    return float(np.mean(successes) + CLOSENESS_WEIGHT * np.mean(closeness))


def evaluate_closeness(env: Any, agent: Any, seeds: list[int]) -> tuple[float, float]:
    """Success rate of ``agent`` over episodes reset with ``seeds`` and their mean closeness
    1 / (1 + e), e = max(translation error / its success tolerance, rotation error / its tolerance)
    at the last step (e <= 1, closeness >= 0.5 where the pose is within the success tolerances)."""
    cfg = env.unwrapped.config
    wins, close = 0, []
    for s in seeds:
        obs, _ = env.reset(seed=s)
        agent.reset(s)
        done, info = False, {}
        while not done:
            obs, _, te, tr, info = env.step(agent.act(obs))
            done = te or tr
        wins += bool(info.get("is_success", False))
        e = max(info["translation_error"] / cfg.success_translation_tol,
                abs(info["rotation_error"]) / cfg.success_rotation_tol)
        close.append(1.0 / (1.0 + e))
    return wins / len(seeds), float(np.mean(close))


def make_study(config: TuneConfig, storage: str | None = None, name: str | None = None) -> Any:
    """The maximising study: seeded TPE sampler, median pruner (``storage``: an Optuna URL or None)."""
    import optuna

    sampler = optuna.samplers.TPESampler(seed=config.sampler_seed, n_startup_trials=config.startup_trials)
    pruner = optuna.pruners.MedianPruner(n_startup_trials=config.pruner_startup_trials,
                                         n_warmup_steps=config.pruner_warmup_steps)
    return optuna.create_study(direction="maximize", sampler=sampler, pruner=pruner, storage=storage,
                               study_name=name or f"ppo-goal-{config.shape}",
                               load_if_exists=storage is not None)


def trial_row(trial: Any) -> dict[str, Any]:
    """The JSON-lines record of a finished Optuna trial."""
    return {
        "trial": trial.number,
        "state": trial.state.name,
        "value": trial.value,
        "successes": trial.user_attrs.get("successes", []),
        "closeness": trial.user_attrs.get("closeness", []),
        "seconds": trial.user_attrs.get("seconds"),
        "env_steps": trial.user_attrs.get("env_steps", 0),
        "params": trial.user_attrs.get("params", trial.params),
        "intermediate": {str(k): v for k, v in sorted(trial.intermediate_values.items())},
    }


def sweep(config: TuneConfig, out: Path, storage: str | None = None) -> Any:
    """Run the sweep of ``config`` into ``out`` (``config.json``, ``trials.jsonl``, ``runs/``)."""
    import optuna

    from agents.learn import single_threaded_torch

    single_threaded_torch()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out.mkdir(parents=True, exist_ok=True)
    if storage is None:  # a new in-memory study: a new record
        (out / RECORD).unlink(missing_ok=True)
    atomic_write(out / CONFIG, json.dumps(asdict(config) | {"space": asdict(SPACE)}, indent=1))
    study = make_study(config, storage)
    study.enqueue_trial(baseline_params(config.shape), user_attrs={"baseline": True})

    def record(study: Any, trial: Any) -> None:
        row = trial_row(trial) | ({"baseline": True} if trial.user_attrs.get("baseline") else {})
        with open(out / RECORD, "a") as fh:
            fh.write(json.dumps(row) + "\n")
        print(json.dumps(row), flush=True)

    study.optimize(lambda t: run_trial(t, config, out), n_trials=config.trials, timeout=config.timeout,
                   callbacks=[record], catch=())
    return study


def read_record(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``trials.jsonl`` (the last row of each trial number)."""
    from scripts.learning_records import read_rows

    rows = {r["trial"]: r for r in read_rows(path)}
    return [rows[k] for k in sorted(rows)]


def best_trial(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The completed trial of the highest objective (the earliest among equals)."""
    done = [r for r in rows if r["state"] == "COMPLETE" and r["value"] is not None]
    if not done:
        raise ValueError("no completed trial in the record")
    return max(done, key=lambda r: (r["value"], -r["trial"]))


def best_command(record_dir: Path, shape: str, zoo: Path) -> str:
    """Write the best trial's zoo file to ``zoo``; return ``scripts.learning run``'s ``--set`` text."""
    best = best_trial(read_record(record_dir / RECORD))
    write_zoo_file(best["params"], zoo, f"PPO arguments of trial {best['trial']} of the Optuna sweep on the "
                   f"{shape}\n(python -m scripts.learning_tune; docs/bench_tune.md), objective "
                   f"{best['value']:.4f}.")
    env = " ".join(f"{k}={round(best['params'][k], 4)}" for k in ENV_KEYS)  # YAML-readable numbers
    return f"--set {env} hyperparams={zoo.as_posix()}"


COLUMNS = (("learning_rate", "lr", "{:.2e}"), ("n_steps", "n_steps", "{}"), ("batch_size", "batch", "{}"),
           ("gamma", "γ", "{}"), ("gae_lambda", "λ", "{}"), ("ent_coef", "ent", "{:g}"),
           ("log_std_init", "log std", "{:.2f}"), ("clip_range", "clip", "{}"), ("net_width", "width", "{}"),
           ("failure_penalty", "fail pen.", "{:.2f}"), ("goal_cost", "goal cost", "{:.3f}"),
           ("shaping", "shaping", "{:.2f}"), ("episode_steps", "ep. steps", "{}"))


def trials_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table of a sweep's trials (parameters, state, per-seed success, objective)."""
    head = ("| trial | state | " + " | ".join(c[1] for c in COLUMNS)
            + " | success per seed | closeness per seed | objective | wall s |")
    lines = [head, "|" + "---|" * (len(COLUMNS) + 6)]
    for r in rows:
        p = r["params"]
        vals = " | ".join(fmt.format(p[k]) for k, _, fmt in COLUMNS)
        per = ", ".join(f"{s:.2f}" for s in r["successes"]) or "–"
        close = ", ".join(f"{c:.3f}" for c in r.get("closeness", [])) or "–"
        obj = "–" if r["value"] is None else f"{r['value']:.4f}"
        name = f"{r['trial']}{' (untuned)' if r.get('baseline') else ''}"
        secs = "–" if r.get("seconds") is None else f"{r['seconds']:.0f}"
        lines.append(f"| {name} | {r['state'].lower()} | {vals} | {per} | {close} | {obj} | {secs} |")
    return "\n".join(lines)


def confirm_section(tag: str, variant: str, archive: Path = LEARNING_ARCHIVE) -> str:
    """The confirmation runs ``trials/TAG`` of the learning archive against the variant's untuned
    runs (pooled success with Wilson intervals), or "" when the trial is not archived."""
    from agents.metrics import wilson_interval
    from scripts.learning_records import read_rows

    tuned = {r["seed"]: r for r in read_rows(archive / "trials" / tag / "runs.jsonl")}
    if not tuned:
        return ""
    base = {r["seed"]: r for r in read_rows(archive / "runs.jsonl") if r["variant"] == variant}
    lines = ["| setting | seeds | success per seed | pooled [95% Wilson] |", "|---|---|---|---|"]
    for label, rows in (("untuned", base), (f"tuned ({tag})", tuned)):
        seeds = sorted(rows)
        ks = [round(rows[s]["final_success"] * rows[s]["episodes"]) for s in seeds]
        n = sum(rows[s]["episodes"] for s in seeds)
        lo, hi = wilson_interval(sum(ks), n)
        lines.append(f"| {label} | {', '.join(map(str, seeds))} | {', '.join(map(str, ks))} | "
                     f"{sum(ks)}/{n} = {100 * sum(ks) / n:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}] |")
    return CONFIRM.format(tag=tag, variant=variant, table="\n".join(lines))


CONFIRM = """
## Confirmation at the variant's budget

`python -m scripts.learning run --variants {variant} --seeds 0 1 2 --set ... --out out/trials/{tag}`
(the best trial's settings, 300 k steps, the variant's final evaluation: 100 episodes from reset seed
10 000 000, training seeds and episodes the sweep never saw), archived in
`docs/data/learning_largest/trials/{tag}/`, against the untuned runs of the same variant:

{table}
"""


def report(archive: Path, doc: Path, confirm: dict[str, str], learning: Path = LEARNING_ARCHIVE) -> str:
    """``doc``'s text from every sweep archived under ``archive/SHAPE/`` (``confirm``: shape -> the
    trial tag of its confirmation runs in the ``learning`` archive of ``scripts.learning``)."""
    parts = [PAGE_HEAD]
    for d in sorted(p for p in archive.glob("*") if (p / RECORD).is_file()):
        cfg = json.loads((d / CONFIG).read_text())
        rows = read_record(d / RECORD)
        states = {s: sum(r["state"] == s for r in rows) for s in ("COMPLETE", "PRUNED")}
        steps = sum(r.get("env_steps", 0) for r in rows)
        wall = sum(r.get("seconds") or 0 for r in rows)
        best = best_trial(rows) if states["COMPLETE"] else None
        parts.append(SWEEP.format(
            shape=d.name, cfg=cfg, n=len(rows), seeds=" ".join(map(str, cfg["seeds"])),
            budget=cfg["trials"] * len(cfg["seeds"]) * cfg["steps"], done=states["COMPLETE"],
            pruned=states["PRUNED"], wall=wall / 60, steps=steps, archive=d.as_posix(),
            best="–" if best is None else f"trial {best['trial']}, objective {best['value']:.4f}",
            table=trials_table(rows)))
        if (d / NOTE).is_file():
            parts.append((d / NOTE).read_text())
        if d.name in confirm:
            variant = "ppo-goal" if d.name == "square" else f"ppo-goal-{d.name}"
            parts.append(confirm_section(confirm[d.name], variant, learning))
    return "\n".join(parts)


PAGE_HEAD = """# Optuna sweeps of the goal-grasp PPO variant

Written by `python -m scripts.learning_tune report` from the study records archived in
`docs/data/tune/SHAPE/` (`config.json`, `trials.jsonl`); what the sweep does:
`scripts/learning_tune.py`'s docstring; the context: docs/learning.md.
"""

SWEEP = """
## {shape}

`python -m scripts.learning_tune sweep --shape {shape} --trials {cfg[trials]} --steps {cfg[steps]}
--seeds {seeds} --eval-every {cfg[eval_every]} --warmup {cfg[pruner_warmup_steps]}`:
seeded `TPESampler` (seed {cfg[sampler_seed]}, {cfg[startup_trials]} random start-up trials, trial 0
the untuned setting), `MedianPruner` ({cfg[pruner_startup_trials]} start-up trials, warm-up
{cfg[pruner_warmup_steps]} steps) on the periodic evaluations ({cfg[periodic_episodes]} episodes every
{cfg[eval_every]} steps). Budget: at most {cfg[trials]} trials × {cfg[steps]} steps × training seeds
{seeds} = {budget} environment steps; ran {n} trials ({done} complete, {pruned} pruned;
{steps} environment steps trained in all), {wall:.0f} min of trial wall time.
Objective: the mean over the training seeds of the final deterministic policy's success on
{cfg[eval_episodes]} episodes reset with seeds from 20 000 000 (the same for every trial), plus
0.01 × their mean closeness 1/(1 + e), e the larger of the final translation and rotation errors in
units of their success tolerances (a tie-break below one success: where no trial succeeds it ranks
them by how near the object ends to the goal pose). Best:
{best}. Per seed: of a pruned trial, its completed seeds only.

{table}
"""


def main(argv: list[str] | None = None) -> int:
    """``sweep``, ``best`` or ``report``."""
    from scripts.common import use_file_backend

    use_file_backend()
    p = argparse.ArgumentParser(prog="python -m scripts.learning_tune", description=__doc__.splitlines()[0])
    p.add_argument("command", choices=("sweep", "best", "report"))
    d = TuneConfig()
    p.add_argument("--shape", default=d.shape)
    p.add_argument("--trials", type=int, default=d.trials)
    p.add_argument("--steps", type=int, default=d.steps, help="environment steps per trial and seed")
    p.add_argument("--seeds", type=int, nargs="+", default=list(d.seeds), help="training seeds per trial")
    p.add_argument("--eval-every", type=int, default=d.eval_every)
    p.add_argument("--eval-episodes", type=int, default=d.eval_episodes)
    p.add_argument("--periodic-episodes", type=int, default=d.periodic_episodes)
    p.add_argument("--sampler-seed", type=int, default=d.sampler_seed)
    p.add_argument("--warmup", type=int, default=d.pruner_warmup_steps, help="pruner warm-up steps")
    p.add_argument("--timeout", type=float, default=None, help="seconds; no new trial starts after it")
    p.add_argument("--out", type=Path, default=None, help=f"default {DEFAULT_OUT}/SHAPE")
    p.add_argument("--storage", default=None, help="an Optuna storage URL (e.g. sqlite:///out/tune/s.db)")
    p.add_argument("--zoo", type=Path, default=None,
                   help="best: the zoo file written (default hyperparams/ppo_goal_tuned_SHAPE.yml)")
    p.add_argument("--archive", type=Path, default=ARCHIVE)
    p.add_argument("--doc", type=Path, default=DOC)
    p.add_argument("--confirm", nargs="+", default=[], metavar="SHAPE=TAG",
                   help="report: confirmation runs archived as docs/data/learning_largest/trials/TAG")
    args = p.parse_args(argv)
    out = args.out or DEFAULT_OUT / args.shape
    if args.command == "sweep":
        if args.trials < 1 or args.steps < 1 or not args.seeds:
            raise SystemExit("--trials and --steps must be positive and --seeds non-empty")
        cfg = TuneConfig(args.shape, args.trials, args.steps, tuple(args.seeds), args.eval_every,
                         args.periodic_episodes, args.eval_episodes, args.sampler_seed,
                         pruner_warmup_steps=args.warmup, timeout=args.timeout)
        sweep(cfg, out, args.storage)
        return 0
    if args.command == "best":
        print(best_command(out, args.shape, args.zoo or Path(f"hyperparams/ppo_goal_tuned_{args.shape}.yml")))
        return 0
    if (out / RECORD).is_file():
        dest = args.archive / args.shape
        dest.mkdir(parents=True, exist_ok=True)
        for name in (CONFIG, RECORD):
            shutil.copyfile(out / name, dest / name)
    confirm = dict(pair.split("=", 1) for pair in args.confirm)
    text = report(args.archive, args.doc, confirm)
    atomic_write(args.doc, text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
