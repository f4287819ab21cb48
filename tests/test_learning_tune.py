"""scripts.learning_tune: the seeded Optuna sweep at a tiny budget, its record, best setting and page."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

optuna = pytest.importorskip("optuna")

from agents.learn.hyperparams import load_hyperparams, parse_settings  # noqa: E402
from grasp_env import ENV_ID  # noqa: E402
from scripts import learning_tune as tune  # noqa: E402


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> Path:
    """Two trials of a few hundred steps on the square (one training seed, two episodes)."""
    out = tmp_path_factory.mktemp("tune") / "square"
    assert tune.main(["sweep", "--shape", "square", "--trials", "2", "--steps", "256", "--seeds", "0",
                      "--eval-every", "256", "--eval-episodes", "2", "--periodic-episodes", "1",
                      "--out", str(out)]) == 0
    return out


def _in_space(params: dict, shape: str) -> bool:
    s = tune.SPACE
    lo, hi = s.steps_range(shape)
    return (s.learning_rate[0] <= params["learning_rate"] <= s.learning_rate[1]
            and params["n_steps"] in s.n_steps and params["batch_size"] in s.batch_size
            and params["gamma"] in s.gamma and params["gae_lambda"] in s.gae_lambda
            and params["ent_coef"] in s.ent_coef and params["clip_range"] in s.clip_range
            and params["net_width"] in s.net_width
            and s.log_std_init[0] <= params["log_std_init"] <= s.log_std_init[1]
            and s.failure_penalty[0] <= params["failure_penalty"] <= s.failure_penalty[1]
            and s.goal_cost[0] <= params["goal_cost"] <= s.goal_cost[1]
            and s.shaping[0] <= params["shaping"] <= s.shaping[1] and lo <= params["episode_steps"] <= hi)


def test_sweep_writes_its_record(swept):
    rows = tune.read_record(swept / tune.RECORD)
    assert [r["trial"] for r in rows] == [0, 1]
    assert rows[0].get("baseline") and rows[0]["params"] == tune.baseline_params("square")
    assert rows[1]["params"] != rows[0]["params"]
    for r in rows:
        assert r["state"] == "COMPLETE" and 0.0 <= r["value"] <= 1.0 + tune.CLOSENESS_WEIGHT
        assert r["value"] == pytest.approx(tune.objective(r["successes"], r["closeness"]))
        assert len(r["closeness"]) == 1 and 0.0 < r["closeness"][0] <= 1.0
        assert len(r["successes"]) == 1 and r["env_steps"] >= 256 and r["intermediate"]
        assert _in_space(r["params"], "square")
        hp = load_hyperparams("ppo", ENV_ID, swept / "runs" / f"trial{r['trial']:03d}" / "ppo.yml")
        assert hp.algo_kwargs["n_steps"] == r["params"]["n_steps"]
        assert hp.policy_kwargs["net_arch"] == [r["params"]["net_width"]] * 2
    cfg = json.loads((swept / tune.CONFIG).read_text())
    assert cfg["trials"] == 2 and cfg["steps"] == 256 and cfg["seeds"] == [0]


def test_best_and_report(swept, tmp_path):
    zoo = tmp_path / "best.yml"
    text = tune.best_command(swept, "square", zoo)
    settings = parse_settings(text.removeprefix("--set ").split())
    best = tune.best_trial(tune.read_record(swept / tune.RECORD))
    assert settings["episode_steps"] == best["params"]["episode_steps"]
    hp = load_hyperparams("ppo", ENV_ID, settings["hyperparams"])
    assert hp.algo_kwargs["gamma"] == best["params"]["gamma"]
    doc = tmp_path / "bench_tune.md"
    assert tune.main(["report", "--shape", "square", "--out", str(swept), "--archive",
                      str(tmp_path / "archive"), "--doc", str(doc)]) == 0
    page = doc.read_text()
    assert "| 0 (untuned) | complete |" in page and "| 1 | complete |" in page
    assert "2 trials × 256 steps × training seeds 0 = 512 environment steps" in " ".join(page.split())


def test_sampler_is_seeded_and_baselines_lie_in_the_space():
    def draws(seed: int) -> list[dict]:
        study = tune.make_study(tune.TuneConfig(shape="U", sampler_seed=seed))
        study.optimize(lambda t: len(tune.sample_params(t, "U")) * 0.0, n_trials=3)
        return [t.params for t in study.trials]

    assert draws(3) == draws(3) and draws(3) != draws(4)
    for shape in ("hourglass", "U", "square"):
        assert _in_space(tune.baseline_params(shape), shape)
    with pytest.raises(ValueError, match="no goal-grasp variant"):
        tune.variant_spec("nonagon")


def test_one_success_in_the_episodes_outweighs_any_closeness():
    assert tune.objective([1 / 50], [0.0]) > tune.objective([0.0], [1.0])
    assert tune.objective([0.0], [0.4]) > tune.objective([0.0], [0.3])


def test_best_trial_needs_a_completed_trial():
    with pytest.raises(ValueError, match="no completed trial"):
        tune.best_trial([{"trial": 0, "state": "PRUNED", "value": None}])


def test_report_shows_the_note_and_the_confirmation(swept, tmp_path):
    archive, learning = tmp_path / "archive", tmp_path / "learning"
    (archive / "square").mkdir(parents=True)
    for name in (tune.CONFIG, tune.RECORD):
        (archive / "square" / name).write_text((swept / name).read_text())
    (archive / "square" / tune.NOTE).write_text("Stopped by hand.\n")
    (learning / "trials" / "sq-tuned").mkdir(parents=True)

    def rows(variant: str, ks: list[int]) -> str:
        return "".join(json.dumps({"variant": variant, "seed": s, "final_success": k / 100, "episodes": 100})
                       + "\n" for s, k in enumerate(ks))

    (learning / "runs.jsonl").write_text(rows("ppo-goal", [10, 0, 5]) + rows("ppo-goal-T", [99, 99, 99]))
    (learning / "trials" / "sq-tuned" / "runs.jsonl").write_text(rows("ppo-goal", [50, 40, 30]))
    page = tune.report(archive, tmp_path / "doc.md", {"square": "sq-tuned"}, learning)
    assert "Stopped by hand." in page
    section = tune.confirm_section("sq-tuned", "ppo-goal", learning)
    assert section in page and "| untuned | 0, 1, 2 | 10, 0, 5 | 15/300 = 5% [3, 8] |" in section
    assert "| tuned (sq-tuned) | 0, 1, 2 | 50, 40, 30 | 120/300 = 40% [35, 46] |" in section
    assert tune.confirm_section("absent", "ppo-goal", learning) == ""
