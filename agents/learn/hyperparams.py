"""Hyperparameters as data: ``hyperparams/ALGO.yml`` keyed by environment id (rl-baselines3-zoo layout).

An entry holds the zoo's own keys, ``n_timesteps`` (training budget), ``policy``, ``n_envs`` and
``normalize`` (``VecNormalize``: a bool, a mapping or the zoo's ``"dict(norm_obs=True, ...)"``
string), optionally ``policy_kwargs`` (a mapping or a ``"dict(...)"`` string of literals); every
other key is passed to the stable-baselines3 algorithm. The zoo's wrapper and callback keys are
refused (``certgrasp train`` stacks history with ``--history``).
"""

from __future__ import annotations

import ast
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: The shipped hyperparameter files (repository root, as in rl-baselines3-zoo).
HYPERPARAMS_DIR = Path(__file__).resolve().parents[2] / "hyperparams"
#: Zoo keys this loader does not support.
UNSUPPORTED_KEYS = ("env_wrapper", "frame_stack", "callback", "vec_env_wrapper")


@dataclass(frozen=True)
class Hyperparams:
    """One zoo entry split into its parts."""

    n_timesteps: int
    policy: str = "MlpPolicy"
    n_envs: int = 1
    #: ``None``: no ``VecNormalize``; otherwise its keyword arguments.
    normalize: dict[str, Any] | None = None
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    #: The remaining keys: keyword arguments of the algorithm.
    algo_kwargs: dict[str, Any] = field(default_factory=dict)


def hyperparams_path(algo: str) -> Path:
    """The shipped file of ``algo`` (``hyperparams/ALGO.yml``)."""
    return HYPERPARAMS_DIR / f"{algo}.yml"


def load_hyperparams(algo: str, env_id: str, path: str | Path | None = None) -> Hyperparams:
    """The entry ``env_id`` of ``path`` (default: the shipped ``hyperparams/ALGO.yml``)."""
    entry, where = _read_entry(algo, env_id, path)
    return parse_entry(entry, where)


def _read_entry(algo: str, env_id: str, path: str | Path | None) -> tuple[Any, str]:
    """The raw entry ``env_id`` of ``path`` (default: the shipped ``hyperparams/ALGO.yml``) and where
    it is, for error messages; ``FileNotFoundError`` / ``ValueError`` name a missing file, invalid
    YAML or a missing entry."""
    import yaml

    path = Path(path) if path is not None else hyperparams_path(algo)
    if not path.is_file():
        raise FileNotFoundError(2, "hyperparameter file not found", str(path))
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({exc})") from exc
    if not isinstance(doc, dict) or env_id not in doc:
        known = ", ".join(sorted(doc)) if isinstance(doc, dict) else "none"
        raise ValueError(f"{path}: no hyperparameters for {env_id!r} (entries: {known})")
    return doc[env_id], f"{path}: {env_id}"


def parse_entry(entry: Mapping[str, Any], where: str = "hyperparameters") -> Hyperparams:
    """Split a zoo entry (a mapping) into :class:`Hyperparams`; ``ValueError`` names a bad key."""
    if not isinstance(entry, Mapping):
        raise ValueError(f"{where}: expected a mapping of hyperparameters, got {type(entry).__name__}")
    rest = dict(entry)
    bad = [k for k in UNSUPPORTED_KEYS if k in rest]
    if bad:
        raise ValueError(f"{where}: zoo key(s) {bad} are not supported here (use --history for stacking)")
    if "n_timesteps" not in rest:
        raise ValueError(f"{where}: n_timesteps is missing")
    n_timesteps = int(float(rest.pop("n_timesteps")))
    n_envs = int(rest.pop("n_envs", 1))
    if n_timesteps < 1 or n_envs < 1:
        raise ValueError(f"{where}: n_timesteps and n_envs must be positive")
    normalize = rest.pop("normalize", False)
    if isinstance(normalize, bool):
        normalize = {} if normalize else None
    else:
        normalize = _kwargs(normalize, f"{where}: normalize")
    return Hyperparams(
        n_timesteps=n_timesteps,
        policy=str(rest.pop("policy", "MlpPolicy")),
        n_envs=n_envs,
        normalize=normalize,
        policy_kwargs=_kwargs(rest.pop("policy_kwargs", {}), f"{where}: policy_kwargs"),
        algo_kwargs=rest,
    )


def _kwargs(value: Any, where: str) -> dict[str, Any]:
    """A mapping, or the zoo's ``"dict(key=literal, ...)"`` string, as a dict (no code is evaluated)."""
    if isinstance(value, Mapping):
        return dict(value)
    if isinstance(value, str):
        try:
            call = ast.parse(value.strip(), mode="eval").body
            if isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id == "dict":
                if not call.args:
                    return {kw.arg: ast.literal_eval(kw.value) for kw in call.keywords if kw.arg}
        except (SyntaxError, ValueError):
            pass
    raise ValueError(f"{where}: expected a mapping or 'dict(key=literal, ...)', got {value!r}")


#: Keys of an imitation entry (``hyperparams/bc.yml``, ``hyperparams/dagger.yml``) and the
#: :class:`agents.learn.bc.BCConfig` field each sets; DAgger's entries may also set ``beta``.
IMITATION_KEYS = {
    "history": "history",
    "hidden": "hidden",
    "min_updates": "min_updates",
    "batch_size": "batch_size",
    "learning_rate": "lr",
    "normalize": "normalize",
    "action": "action",
}
DAGGER_KEYS = ("beta",)


def load_imitation_hyperparams(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """The entry ``env_id`` of ``path`` (default: the shipped ``hyperparams/ALGO.yml``, ALGO bc or
    dagger) as keyword arguments: :class:`~agents.learn.bc.BCConfig` fields, plus ``beta`` for DAgger.

    The budgets (demonstrations, iterations, epochs) are not part of it: ``certgrasp train`` flags.
    ``ValueError`` names an unknown key or a malformed value.
    """
    if algo not in ("bc", "dagger"):
        raise ValueError(f"imitation hyperparameters are for bc or dagger, not {algo!r}")
    entry, where = _read_entry(algo, env_id, path)
    if not isinstance(entry, Mapping):
        raise ValueError(f"{where}: expected a mapping of hyperparameters, got {type(entry).__name__}")
    allowed = set(IMITATION_KEYS) | (set(DAGGER_KEYS) if algo == "dagger" else set())
    bad = sorted(set(entry) - allowed)
    if bad:
        raise ValueError(f"{where}: unknown key(s) {bad}; allowed: {sorted(allowed)}")
    out: dict[str, Any] = {}
    for key, value in entry.items():
        if key == "hidden":
            if not isinstance(value, list | tuple) or not all(isinstance(h, int) for h in value):
                raise ValueError(f"{where}: hidden must be a list of layer widths, got {value!r}")
            value = tuple(value)
        elif key in ("learning_rate", "beta"):
            value = float(value)
        out[IMITATION_KEYS.get(key, key)] = value
    return out


#: Fields of :class:`agents.learn.train.TrainSpec` a per-shape settings file may set, and their types.
SHAPE_SETTING_TYPES: dict[str, type] = {
    "episode_steps": int,
    "steps": int,
    "eval_freq": int,
    "goal_cost": float,
    "waypoint_cost": float,
    "waypoint_timing": str,
    "failure_penalty": float,
    "failure_penalty_per_step": float,
    "shaping": float,
    "hyperparams": str,
    "critic_obs": str,
    "env_version": str,
}


def check_settings(entry: Any, where: str) -> dict[str, Any]:
    """``entry`` (a mapping of :data:`SHAPE_SETTING_TYPES` fields) checked and typed; ``ValueError``
    names an unknown field or a value of the wrong type or sign."""
    import math

    if not isinstance(entry, Mapping):
        raise ValueError(f"{where}: expected a mapping of settings, got {type(entry).__name__}")
    bad = sorted(set(entry) - set(SHAPE_SETTING_TYPES))
    if bad:
        raise ValueError(f"{where}: unknown setting(s) {bad}; allowed: {sorted(SHAPE_SETTING_TYPES)}")
    settings: dict[str, Any] = {}
    for key, value in entry.items():
        kind = SHAPE_SETTING_TYPES[key]
        if kind is int and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise ValueError(f"{where}: {key} must be a positive integer, got {value!r}")
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                    value) or value < 0:
                raise ValueError(f"{where}: {key} must be a finite number >= 0, got {value!r}")
            value = float(value)
        if kind is str and not isinstance(value, str):
            raise ValueError(f"{where}: {key} must be a string, got {value!r}")
        settings[key] = value
    return settings


def parse_settings(pairs: list[str]) -> dict[str, Any]:
    """``["KEY=VALUE", ...]`` (values in YAML syntax) as checked settings (:func:`check_settings`)."""
    import yaml

    entry = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep:
            raise ValueError(f"expected KEY=VALUE, got {pair!r}")
        entry[key.strip()] = yaml.safe_load(value)
    return check_settings(entry, "--set")


def load_shape_settings(path: str | Path) -> dict[str, dict[str, Any]]:
    """Per-shape overrides of a training variant: ``{shape: {field: value}}`` from the YAML ``path``
    (top-level keys shape names, values mappings of :data:`SHAPE_SETTING_TYPES` fields; an empty
    file is no override). ``FileNotFoundError`` / ``ValueError`` name a missing file, invalid YAML,
    an unknown field or a value of the wrong type or sign."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(2, "per-shape settings file not found", str(path))
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({exc})") from exc
    if not isinstance(doc, Mapping):
        raise ValueError(f"{path}: expected a mapping of shape names, got {type(doc).__name__}")
    return {str(shape): check_settings(entry, f"{path}: {shape}") for shape, entry in doc.items()}
