"""Every ``certgrasp`` command run end to end at tiny sizes: exit status 0 and the files it promises.

One case per registered command (``CASES``); a command added without a case fails
:func:`test_every_command_has_a_smoke_case`. Commands run in-process through :func:`scripts.cli.main`
(the console script's entry point), writing under ``tmp_path``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from agents.plan_library import shipped_path
from scripts.cli import _command_modules, main

SHIPPED_SQUARE = str(shipped_path("square"))


@dataclass(frozen=True)
class Case:
    """A command line (``{tmp}`` is replaced by the test's directory) and the files it must write."""

    argv: tuple[str, ...]
    files: tuple[str, ...] = ()
    #: Prepares ``tmp`` before the run (e.g. writes an input file).
    setup: Callable[[Path], None] | None = None
    #: Further checks on ``(tmp, stdout)`` after the run.
    check: Callable[[Path, str], None] | None = None
    id: str = field(default="")


def _write_cage(tmp: Path) -> None:
    from certifier.geometry import get_shape
    from certifier.verify.cage_file import write_cage_file

    # four point fingers on the axes, 33 mm from the 6 cm square's centre: a cage
    fingers = np.array([[0.033, 0.0], [0.0, 0.033], [-0.033, 0.0], [0.0, -0.033]])
    write_cage_file(tmp / "cage.json", get_shape("square"), fingers)


def _loads_torch_policy(name: str) -> Callable[[Path, str], None]:
    def check(tmp: Path, _: str) -> None:
        from agents.learn.policy import TorchPolicyAgent

        agent = TorchPolicyAgent.load(tmp / "square" / name / "policy.pt")
        _acts(agent, json.loads((tmp / "square" / name / "train.json").read_text()))

    return check


def _loads_sb3(name: str, algo: str) -> Callable[[Path, str], None]:
    def check(tmp: Path, _: str) -> None:
        from agents.learn.ppo import SB3Agent

        d = tmp / "square" / name
        meta = json.loads((d / "train.json").read_text())
        _acts(SB3Agent.load(d / "model.zip", 4, int(meta["history"]), name, algo), meta)

    return check


def _loads_residual(tmp: Path, _: str) -> None:
    """The zoo rebuilds the residual agent on the expert; it succeeds in the training env's episode."""
    from agents.evaluate import load_certificate
    from agents.learn.train import env_factory
    from agents.zoo import AgentContext, build_agent
    from certifier.geometry import get_shape

    cert = load_certificate("square", None)
    env = env_factory("square", cert, "sparse", 40)()
    ctx = AgentContext(get_shape("square"), "square", cert, env.config, env.config, 0.1, tmp)
    agent = build_agent("ppo-dense-residual", ctx)
    assert agent is not None and agent.scale == 0.2
    _acts(agent, json.loads((tmp / "square" / "ppo-dense-residual" / "train.json").read_text()))


def _acts(agent, meta: dict) -> None:
    """The loaded agent answers an observation of the training environment (on the certificate the
    model records) with a finite action."""
    from agents.learn.train import env_factory, trained_obs_kwargs
    from agents.plan_library import PLAN_CHOICES, library_plan

    (cert,) = [c for c in (library_plan("square", p) for p in PLAN_CHOICES)
               if c.digest() == meta["certificate_digest"]]
    env = env_factory("square", cert, "sparse", 20, **trained_obs_kwargs(meta))()
    obs, _ = env.reset(seed=0)
    agent.reset(0)
    a = agent.act(obs)
    assert a.shape == (4, 2) and np.all(np.isfinite(a)) and meta["env_steps"] > 0


def _evaluates_on_state(tmp: Path, _: str) -> None:
    """A model trained on state observations records them, and the evaluation harness's cell runs it
    on them (a proprio observation would not fit its input)."""
    from agents.evaluate import EvalConfig, run_cell
    from agents.plan_library import library_plan

    name = "ppo-sparse-state"
    meta = json.loads((tmp / "square" / name / "train.json").read_text())
    assert meta["spec"]["obs_type"] == "state"
    _loads_sb3(name, "ppo")(tmp, _)
    cfg = EvalConfig(shapes=("square",), agents=(name,), pose_sets=("certified",), episodes=1,
                     certify_episodes=0, certify_episodes_learned=0, check_cage=False, episode_steps=15,
                     models_dir=str(tmp), cache_dir=None, env_version=meta["spec"]["env_version"])
    records = run_cell(cfg, "square", "certified", name, library_plan("square", "largest"))
    assert records is not None and [r.agent for r in records] == [name] and records[0].length >= 1


def _json_stdout(_: Path, out: str) -> None:
    assert isinstance(json.loads(out), dict)


def _prints_plan(plan: str) -> Callable[[Path, str], None]:
    """The command ran on the square's ``plan`` certificate: it prints that plan and its digest."""
    def check(_: Path, out: str) -> None:
        from agents.plan_library import library_plan

        other = "mip" if plan == "largest" else "largest"
        digest = library_plan("square", plan).digest()[:12]
        other_digest = library_plan("square", other).digest()[:12]
        assert f"{plan} plan, cert" in out and digest in out and other_digest not in out, out

    return check


def _evaluated_plan(plan: str) -> Callable[[Path, str], None]:
    """The evaluation's configuration names ``plan`` and its certified set is that plan's."""
    def check(tmp: Path, _: str) -> None:
        import csv

        from agents.plan_library import library_plan

        assert f'"plan": "{plan}"' in (tmp / "results.md").read_text()
        cert = library_plan("square", plan)
        rows = list(csv.DictReader(open(tmp / "episodes.csv")))
        assert rows and all(cert.initial_set.contains(tuple(float(r[k]) for k in ("x0", "y0", "theta0")))
                            for r in rows), rows[:1]

    return check


def _trained_on(plan: str, name: str) -> Callable[[Path, str], None]:
    """The model records the digest of the ``plan`` certificate it learned from."""
    def check(tmp: Path, _: str) -> None:
        from agents.plan_library import library_plan

        meta = json.loads((tmp / "square" / name / "train.json").read_text())
        assert meta["certificate_digest"] == library_plan("square", plan).digest()

    return check


TRAIN_TINY = ("--shape", "square", "--eval-episodes", "1", "--out", "{tmp}", "--quiet")
IMITATION_TINY = ("--episodes", "2", "--epochs", "1", "--min-updates", "5")

CASES: dict[str, list[Case]] = {
    "bench": [
        Case(("bench", "env", "--steps", "20", "--repeats", "1", "--frames", "1", "--out", "{tmp}"),
             ("bench_env.json", "bench_env.csv"))
    ],
    "cage": [
        Case(("cage", "square", "--fingers", "4", "--time-limit", "30", "--out", "{tmp}/cage.json",
              "--plot", "{tmp}/cage.png"), ("cage.json", "cage.png"))
    ],
    "certify": [
        Case(("certify", "square", "--fingers", "4", "--steps", "2", "--time-limit", "60",
              "--out", "{tmp}/plan.json"), ("plan.json",)),
        # a corpus shape: its own certified goal is the nearest exemplar's, so the first candidate
        # (a funnel onto it) certifies within the budget
        Case(("certify", "irregular:0", "--warm-start", "--budget", "20", "--out", "{tmp}/plan.json"),
             ("plan.json",), check=lambda _, out: "goal=warm-irregular:0" in out, id="warm-start"),
    ],
    "demo": [
        Case(("demo", "--shape", "square", "--certificate", SHIPPED_SQUARE, "--episodes", "2",
              "--animated", "0", "--out", "{tmp}", "--quiet"), ("results.json", "plan.png"))
    ],
    "demos": [
        Case(("demos", "--shape", "square", "--episodes", "1", "--out", "certgrasp/square/smoke-v0",
              "--root", "{tmp}"), ("certgrasp/square/smoke-v0/data/metadata.json",),
             check=lambda _, out: "largest plan" in out),
        Case(("demos", "--shape", "square", "--plan", "mip", "--episodes", "1", "--out",
              "certgrasp/square/smoke-v0", "--root", "{tmp}"),
             ("certgrasp/square/smoke-v0/data/metadata.json",),
             check=lambda _, out: "mip plan" in out, id="mip"),
    ],
    "evaluate": [
        Case(("evaluate", "--shapes", "square", "--agents", "expert", "centroid", "--pose-sets",
              "certified", "--episodes", "2", "--no-certify", "--no-cage", "--models", "{tmp}/models",
              "--out", "{tmp}", "--quiet"), ("summary.csv", "results.md", "cells"),
             check=_evaluated_plan("largest")),
        Case(("evaluate", "--shapes", "square", "--plan", "mip", "--agents", "expert", "--pose-sets",
              "certified", "--episodes", "2", "--no-certify", "--no-cage", "--models", "{tmp}/models",
              "--out", "{tmp}", "--quiet"), ("summary.csv", "results.md", "cells"),
             check=_evaluated_plan("mip"), id="mip"),
    ],
    "library": [
        Case(("library", "build", "--shapes", "square", "--fingers", "3", "--steps", "2",
              "--out", "{tmp}/lib", "--workers", "1"), ("lib/index.jsonl", "lib/records"))
    ],
    "plans": [Case(("plans",), check=lambda _, out: "square" in out)],
    "shape-info": [Case(("shape-info", "square", "--json"), check=_json_stdout)],
    "shapes": [Case(("shapes",), check=lambda _, out: "square" in out)],
    "simulate": [
        Case(("simulate", "square", "--episodes", "2", "--out", "{tmp}/sim.csv"), ("sim.csv",),
             check=_prints_plan("largest")),
        Case(("simulate", "square", "--plan", "mip", "--episodes", "2"), check=_prints_plan("mip"), id="mip"),
    ],
    "train": [
        Case(("train", "--algo", "ppo", "--steps", "2000", "--eval-freq", "1000", *TRAIN_TINY),
             tuple(f"square/ppo-sparse/{f}" for f in ("model.zip", "best_model.zip", "train.json",
                                                       "evaluations.npz", "progress.csv", "checkpoints")),
             check=_loads_sb3("ppo-sparse", "ppo"), id="ppo"),
        Case(("train", "--algo", "sac", "--steps", "300", "--eval-freq", "150", "--episode-steps", "20",
              *TRAIN_TINY), ("square/sac-sparse/model.zip", "square/sac-sparse/evaluations.npz"),
             check=_loads_sb3("sac-sparse", "sac"), id="sac"),
        Case(("train", "--algo", "recurrentppo", "--steps", "1024", "--eval-freq", "1024",
              "--episode-steps", "20", *TRAIN_TINY),
             ("square/recurrentppo-sparse/model.zip", "square/recurrentppo-sparse/evaluations.npz"),
             check=_loads_sb3("recurrentppo-sparse", "recurrentppo"), id="recurrentppo"),
        Case(("train", "--algo", "ppo", "--reward", "dense", "--residual", "0.2", "--steps", "1024",
              "--eval-freq", "1024", "--episode-steps", "40", *TRAIN_TINY),
             ("square/ppo-dense-residual/model.zip",), check=_loads_residual, id="residual"),
        Case(("train", "--algo", "ppo", "--shaping", "1", "--goal-cost", "0.1", "--failure-penalty", "2",
              "--episode-steps", "15", "--hyperparams", "hyperparams/ppo_goal.yml", "--steps", "1024",
              "--eval-freq", "1024", *TRAIN_TINY), ("square/ppo-sparse-shaped-goalcost/model.zip",),
             check=_loads_sb3("ppo-sparse-shaped-goalcost", "ppo"), id="goal-cost"),
        Case(("train", "--algo", "ppo", "--waypoint-cost", "0.1", "--failure-penalty", "10",
              "--failure-penalty-per-step", "0.3", "--episode-steps", "26", "--hyperparams",
              "hyperparams/ppo_goal.yml", "--steps", "1024", "--eval-freq", "1024", *TRAIN_TINY),
             ("square/ppo-sparse-waypoints/model.zip",), check=_loads_sb3("ppo-sparse-waypoints", "ppo"),
             id="waypoint-cost"),
        Case(("train", "--algo", "ppo", "--waypoint-cost", "0.1", "--waypoint-timing", "per-finger",
              "--episode-steps", "25", "--hyperparams", "hyperparams/ppo_goal.yml", "--steps", "1024",
              "--eval-freq", "1024", *TRAIN_TINY), ("square/ppo-sparse-waypoints/model.zip",),
             check=_loads_sb3("ppo-sparse-waypoints", "ppo"), id="waypoint-timing"),
        Case(("train", "--algo", "ppo", "--critic-obs", "state", "--episode-steps", "15", "--hyperparams",
              "hyperparams/ppo_goal.yml", "--steps", "1024", "--eval-freq", "1024", *TRAIN_TINY),
             ("square/ppo-sparse-asym/model.zip",), check=_loads_sb3("ppo-sparse-asym", "ppo"),
             id="asymmetric"),
        Case(("train", "--algo", "ppo", "--obs-type", "state", "--episode-steps", "15", "--hyperparams",
              "hyperparams/ppo_goal.yml", "--steps", "1024", "--eval-freq", "1024", *TRAIN_TINY),
             ("square/ppo-sparse-state/model.zip",), check=_evaluates_on_state, id="state"),
        Case(("train", "--algo", "bc", *IMITATION_TINY, *TRAIN_TINY),
             ("square/bc/policy.pt",), check=_loads_torch_policy("bc"), id="bc"),
        Case(("train", "--algo", "bc", "--plan", "mip", *IMITATION_TINY, *TRAIN_TINY),
             ("square/bc/policy.pt",), check=_trained_on("mip", "bc"), id="bc-mip"),
        Case(("train", "--algo", "dagger", *IMITATION_TINY, "--iterations", "2", *TRAIN_TINY),
             ("square/dagger/policy.pt",), check=_loads_torch_policy("dagger"), id="dagger"),
    ],
    "verify": [
        Case(("verify", SHIPPED_SQUARE, "--wedge-poses", "0", "--plot", "{tmp}/plan.png"), ("plan.png",)),
        Case(("verify", SHIPPED_SQUARE, "--wedge-poses", "0", "--reissue", "{tmp}/re.json"), ("re.json",),
             id="reissue"),
    ],
    "verify-cage": [Case(("verify-cage", "{tmp}/cage.json"), setup=_write_cage)],
}

PARAMS = [
    pytest.param(name, case, id=f"{name}-{case.id}" if case.id else name)
    for name, cases in CASES.items()
    for case in cases
]


def test_every_command_has_a_smoke_case():
    registered = {mod.NAME for mod in _command_modules()}
    assert registered == set(CASES), (
        f"commands without a smoke case: {sorted(registered - set(CASES))}; "
        f"cases for unknown commands: {sorted(set(CASES) - registered)}"
    )


@pytest.mark.parametrize(("name", "case"), PARAMS)
def test_command_runs_end_to_end(name, case, tmp_path, capsys):
    if case.setup is not None:
        case.setup(tmp_path)
    argv = [a.replace("{tmp}", str(tmp_path)) for a in case.argv]
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 0, f"certgrasp {' '.join(argv)} exited {rc}: {err[-2000:]}"
    for f in case.files:
        assert (tmp_path / f).exists(), f"certgrasp {name} did not write {f}"
    if case.check is not None:
        case.check(tmp_path, out)


def test_train_rejects_an_unknown_or_untrainable_observation_type(tmp_path, capsys):
    """``--obs-type`` takes the environment's observation types only, and BC (flat observations)
    refuses pixels with the reason."""
    with pytest.raises(SystemExit) as exc:
        main(["train", "--algo", "ppo", "--obs-type", "sonar", "--out", str(tmp_path)])
    assert exc.value.code == 2 and "invalid choice: 'sonar'" in capsys.readouterr().err
    rc = main(["train", "--algo", "bc", "--obs-type", "pixels", "--shape", "square", "--out", str(tmp_path)])
    assert rc != 0 and "needs an SB3 algorithm" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
