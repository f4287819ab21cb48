"""Fit, save and load a warm-start model (:mod:`certifier.planners.warmstart`) from a corpus.

:func:`fit` reads the certified records of a library or dataset (``agents.corpus.iter_corpus``),
loads each certificate with the checked loader, and keeps per shape and finger count one exemplar:
the shape's descriptor, its certified plan's goal contacts and the funnel back-off named in its
planner note. :func:`load_model` accepts a corpus directory (fitted on the spot) or a model JSON file
written by :func:`save_model` (atomically). :func:`warm_start` is the hook of
:func:`certifier.search.search_fingers`.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from certifier.errors import FormatError
from certifier.jsonio import atomic_write, read_text
from certifier.planners.warmstart import WarmStartModel, WarmStartOptions, exemplar_of

#: The funnel's back-off in a planner note such as ``funnel(goal=mip-goal-0, backoff_mm=4)``.
_BACKOFF = re.compile(r"\bbackoff_mm=([0-9.]+(?:e-?[0-9]+)?)")


def plan_backoff(planner_note: str) -> float | None:
    """The funnel back-off (metres) named in a certificate's planner note, None if it names none."""
    m = _BACKOFF.search(str(planner_note))
    return None if m is None else float(m.group(1)) * 1e-3


def fit(root: str | Path, include: Callable[[str], bool] | None = None) -> WarmStartModel:
    """The model of the certified attempts of corpus ``root`` (only shape specs with
    ``include(spec)`` true, if given), exemplars in index order. Raises :class:`FormatError` for a
    corpus that fails its checks or has no certified attempt left."""
    from agents.corpus import CERTIFIED, iter_corpus

    exemplars = []
    for entry in iter_corpus(root, status=CERTIFIED):
        if include is not None and not include(entry.shape_spec):
            continue
        cert = entry.certificate()
        exemplars.append(exemplar_of(entry.shape_spec, entry.shape, cert.n_fingers, cert.finger_radius,
                                     cert.goal_contacts, plan_backoff(cert.notes.get("planner", ""))))
    if not exemplars:
        raise FormatError(f"{root}: no certified attempt to fit a warm-start model on")
    return WarmStartModel(tuple(exemplars))


def seed_range(lo: int, hi: int) -> Callable[[str], bool]:
    """``include`` for :func:`fit`: the shapes ``irregular:SEED`` with ``lo <= SEED <= hi``."""

    def include(spec: str) -> bool:
        pre, _, seed = spec.partition(":")
        return pre == "irregular" and seed.isdigit() and lo <= int(seed) <= hi

    return include


def save_model(model: WarmStartModel, path: str | Path) -> Path:
    """Write ``model`` as JSON (atomically); returns the path."""
    path = Path(path)
    atomic_write(path, json.dumps(model.to_dict(), sort_keys=True, allow_nan=False) + "\n")
    return path


def load_model(path: str | Path) -> WarmStartModel:
    """A model from a model JSON file (:func:`save_model`) or fitted on a corpus directory."""
    path = Path(path)
    if path.is_dir():
        return fit(path)
    if not path.is_file():
        raise FormatError(f"{path}: neither a corpus directory nor a warm-start model file")
    try:
        data = json.loads(read_text(path))
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: not valid JSON ({exc.msg})") from exc
    return WarmStartModel.from_dict(data, str(path))


def warm_start(model: WarmStartModel, radius: float, options: WarmStartOptions | None = None
               ) -> Callable[[Any, int], Iterable[Any]]:
    """The ``warm_start`` hook of :func:`certifier.search.search_fingers`: the model's lazy, screened
    proposals for the shape and finger count."""

    opts = WarmStartOptions() if options is None else options

    def hook(shape: Any, n_fingers: int) -> Iterable[Any]:
        return model.proposals(shape, n_fingers, radius, opts)

    return hook
