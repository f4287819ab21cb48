"""The run records behind docs/learning.md, archived in git so that the page survives its runs.

``python -m scripts.learning report`` first merges the small records of ``--out`` (the JSON-lines
tables, the diagnosis, and per run the ``EvalCallback``'s ``evaluations.npz`` and ``train.json``;
never a model) into the archive directory (``docs/data/learning_largest/``), then writes the page
from the archive alone, so that ``report --out NOWHERE`` regenerates it from a fresh clone. The
archive keeps the layout of ``--out`` (``models/VARIANT/seedK/SHAPE/AGENT/``), so the report reads
both the same way.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from certifier.jsonio import atomic_write

#: JSON-lines record files -> the fields that identify one row (a later row with the same key wins).
RECORD_KEYS: dict[str, tuple[str, ...]] = {
    "runs.jsonl": ("variant", "seed"),
    "expert.jsonl": ("variant",),
    "plain.jsonl": ("variant", "seed"),
    "cross.jsonl": ("agent", "condition"),
    "compare.jsonl": ("variant", "seed", "agent", "pose_set"),
    "straight.jsonl": ("variant",),
    "entropy.jsonl": ("variant", "model"),
    "critic.jsonl": ("variant", "model"),
    "noise.jsonl": ("variant", "std"),
    "sac_probe.jsonl": ("run", "variant", "model"),
    "physics.jsonl": ("variant", "seed", "trained_on", "evaluated_on"),
    "approach.jsonl": ("variant", "seed", "settings"),
}
#: Text records copied as they are (the newest replaces the archived one).
TEXT_FILES = ("diagnosis.md",)
#: Files of one run directory that are archived (small: no model, no checkpoint, no event log).
RUN_FILES = ("evaluations.npz", "train.json")


def check_trained_on(model: Path, meta: dict, digest: str, shipped: str) -> None:
    """``ValueError`` when ``model`` (a run directory's ``model.zip``, ``meta`` its ``train.json``)
    was trained on another certificate than ``digest``, the ``shipped`` plan (e.g. "largest plan
    of the square"): its episodes would start elsewhere, and its rows would name the wrong one."""
    trained = meta.get("certificate_digest")
    if trained != digest:
        raise ValueError(f"{model} was trained on certificate {str(trained)[:12]}, not on the "
                         f"shipped {shipped} ({digest[:12]})")


def merge_rows(old: list[dict], new: list[dict], key: tuple[str, ...]) -> list[dict]:
    """``old`` then ``new`` rows, one per ``key`` (a row of ``new`` replaces the ``old`` row with its
    key in place; new keys are appended in their order)."""
    merged: dict[tuple, dict] = {}
    for row in [*old, *new]:
        merged[tuple(row.get(k) for k in key)] = row
    return list(merged.values())


def read_rows(path: Path) -> list[dict]:
    """The rows of a JSON-lines file ([] when it does not exist)."""
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def write_rows(path: Path, rows: list[dict]) -> Path:
    """Write ``rows`` as a JSON-lines file at ``path``, atomically; returns the path."""
    return atomic_write(path, "".join(json.dumps(r) + "\n" for r in rows))


def run_dirs(out: Path) -> list[Path]:
    """The run directories ``models/VARIANT/seedK/SHAPE/AGENT`` of ``out`` that its ``runs.jsonl``
    names (a directory left by an interrupted run is not archived)."""
    named = {(r["variant"], f"seed{r['seed']}") for r in read_rows(out / "runs.jsonl")}
    dirs = []
    for d in sorted((out / "models").glob("*/seed*/*/*")):
        rel = d.relative_to(out / "models").parts
        if d.is_dir() and (rel[0], rel[1]) in named:
            dirs.append(d)
    return dirs


def archive_records(out: Path, archive: Path) -> list[Path]:
    """Merge the records of ``out`` into ``archive`` (see the module docstring); returns the files
    written. ``ValueError`` when ``out`` and ``archive`` are the same directory."""
    if out.resolve() == archive.resolve():
        raise ValueError(f"the run directory and the archive are the same: {out}")
    written: list[Path] = []
    archive.mkdir(parents=True, exist_ok=True)
    for name, key in RECORD_KEYS.items():
        new = read_rows(out / name)
        if not new:
            continue
        rows = merge_rows(read_rows(archive / name), new, key)
        written.append(write_rows(archive / name, rows))
    for name in TEXT_FILES:
        if (out / name).is_file():
            shutil.copyfile(out / name, archive / name)
            written.append(archive / name)
    dirs = run_dirs(out)
    for seed_dir in {archive / d.relative_to(out).parent.parent for d in dirs}:
        shutil.rmtree(seed_dir, ignore_errors=True)  # a re-run replaces the archived one
    for d in dirs:
        target = archive / d.relative_to(out)
        target.mkdir(parents=True, exist_ok=True)
        for name in RUN_FILES:
            if (d / name).is_file():
                shutil.copyfile(d / name, target / name)
                written.append(target / name)
    return written
