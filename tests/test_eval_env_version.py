"""The evaluation's environment version (issues #13/#15): it reaches the environments, it is part of
every cell's cache key and of the results' provenance, learned agents run only at the version they
were trained on, and the command lines accept only known versions."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest
from fake_certificates import square_pinwheel

from agents.evaluate import EvalConfig, _cell_inputs, _cell_key, evaluate
from grasp_env import LATEST_VERSION, PHYSICS_VERSIONS, version_of


def test_the_default_is_the_latest_version_and_a_bad_one_is_refused():
    assert EvalConfig().env_version == LATEST_VERSION == "v1"
    with pytest.raises(ValueError, match="unknown environment version 'v9'"):
        EvalConfig(env_version="v9")


@pytest.mark.parametrize("version", sorted(PHYSICS_VERSIONS))
def test_the_version_reaches_every_environment_of_a_cell(version):
    cfg = EvalConfig(shapes=("square",), episodes=1, cache_dir=None, env_version=version)
    inputs = _cell_inputs(cfg, "square", "box2", square_pinwheel())
    try:
        physics = PHYSICS_VERSIONS[version].overrides()
        for env in inputs.envs.values():
            assert {k: getattr(env.config, k) for k in physics} == physics
            assert version_of(env.config) == version
        assert version_of(inputs.ctx.cert_config) == version == version_of(inputs.ctx.open_config)
    finally:
        inputs.close()


def test_cache_keys_differ_between_versions():
    cert = square_pinwheel()
    keys = {}
    for version in PHYSICS_VERSIONS:
        cfg = EvalConfig(shapes=("square",), episodes=2, cache_dir=None, env_version=version)
        inputs = _cell_inputs(cfg, "square", "certified", cert)
        try:
            keys[version] = _cell_key(cfg, "expert", "square", "certified", cert, inputs.poses, inputs.seeds,
                                      inputs.cert_cfg)
            # the version label alone changes the key too (same poses, seeds and configuration)
            other = replace(cfg, env_version="v0" if version == "v1" else "v1")
            assert _cell_key(other, "expert", "square", "certified", cert, inputs.poses, inputs.seeds,
                             inputs.cert_cfg) != keys[version]
        finally:
            inputs.close()
    assert len(set(keys.values())) == len(PHYSICS_VERSIONS)


def _model(models, name: str, cert, version: str | None) -> None:
    spec = {"episode_steps": 40} | ({} if version is None else {"env_version": version})
    (models / "square" / name).mkdir(parents=True)
    (models / "square" / name / "train.json").write_text(
        json.dumps({"certificate_digest": cert.digest(), "spec": spec}))


def test_learned_agents_run_only_at_their_training_version(tmp_path):
    """A model trained on -v0 (its train.json says so, or predates the field) is skipped in a -v1
    evaluation with the reason, and the other way round; no cell is run or cached for it."""
    from agents.zoo import model_unavailable

    cert = square_pinwheel()
    models = tmp_path / "models"
    _model(models, "bc", cert, None)  # trained before versions were recorded: -v0
    _model(models, "dagger", cert, "v1")
    cfg = EvalConfig(shapes=("square",), agents=("expert", "bc", "dagger"), pose_sets=("certified",),
                     episodes=1, certify_episodes=0, check_cage=False, episode_steps=40,
                     models_dir=str(models), cache_dir=str(tmp_path / "cells"), env_version="v1")
    inputs = _cell_inputs(cfg, "square", "certified", cert)
    try:
        assert model_unavailable("dagger", inputs.ctx) is None  # same version, certificate, length
        reason = model_unavailable("bc", inputs.ctx)
        assert reason is not None and "trained on the -v0 physics, evaluated on the -v1 physics" in reason
        assert "--env-version v0" in reason
    finally:
        inputs.close()
    v0 = replace(cfg, env_version="v0", agents=("expert", "dagger"))
    res = evaluate(v0, progress=False, certificates={"square": cert})
    (skipped,) = res.skipped
    assert skipped["agent"] == "dagger" and "trained on the -v1 physics" in skipped["reason"]
    assert len(list((tmp_path / "cells").glob("*.pkl"))) == 1  # the expert's cell only


def test_training_specs_carry_the_version():
    from agents.learn.train import TRAIN_ENV_VERSION, TrainSpec, trained_env_version
    from scripts.train_all import dataset_id_for

    assert TRAIN_ENV_VERSION == "v0" and TrainSpec("bc", "square").env_kwargs == {}
    assert TrainSpec("bc", "square", env_version="v1").env_kwargs == PHYSICS_VERSIONS["v1"].overrides()
    with pytest.raises(ValueError, match="unknown environment version"):
        TrainSpec("bc", "square", env_version="v7")
    assert trained_env_version({"spec": {}}) == "v0" and trained_env_version({"spec": {"env_version": "v1"}})
    cert = square_pinwheel()
    v0, v1 = (dataset_id_for("square", cert, v) for v in ("v0", "v1"))
    assert v0 == f"certgrasp/square/expert-{cert.digest()[:12]}-hold10-v0"  # the id before versions
    assert v1 != v0 and "envv1" in v1


@pytest.mark.parametrize("command", ["evaluate", "train"])
def test_the_cli_flag_parses_and_refuses_a_bad_value(command, capsys):
    import argparse
    import importlib

    module = importlib.import_module(f"scripts.commands.{command}")
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    base = ["--algo", "bc"] if command == "train" else []
    assert parser.parse_args(base + ["--env-version", "v0"]).env_version == "v0"
    default = "v1" if command == "evaluate" else "v0"
    assert parser.parse_args(base).env_version == default
    with pytest.raises(SystemExit):
        parser.parse_args(base + ["--env-version", "v2"])
    assert "invalid choice: 'v2'" in capsys.readouterr().err


def test_the_report_names_the_version_and_refuses_to_mix_two(tmp_path):
    from dataclasses import asdict

    from scripts.results_report import Run, combined, command_of, provenance

    cfg = asdict(EvalConfig(shapes=("square",)))
    assert "--env-version v1 --out out/x" in command_of(cfg, "out/x")
    old = {k: v for k, v in cfg.items() if k != "env_version"}  # a run written before the field
    assert "--env-version v0" in command_of(old, "out/x")
    row = {"agent": "expert", "shape": "square", "pose_set": "certified"}
    runs = [Run(tmp_path / "a", [row], cfg, "code", "wall", []),
            Run(tmp_path / "b", [{**row, "pose_set": "box2"}], old, "code", "wall", [])]
    with pytest.raises(SystemExit, match="environment versions"):
        combined(runs)
    assert "(environment -v1)" in provenance(runs[:1])
