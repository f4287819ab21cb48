"""Reader and writer of the cage file format ``certgrasp.cage`` (version 1).

``{"format": "certgrasp.cage", "version": 1, "shape": <Shape.to_dict()>, "fingers": [[x, y], ...],
"finger_radius": r, "pose": [x, y, θ], "mip": {...optional solver info...}}``
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from certifier.errors import FormatError, ShapeError
from certifier.geometry import Shape
from certifier.jsonio import atomic_write, load_json

CAGE_FORMAT = "certgrasp.cage"
CAGE_VERSION = 1


@dataclass(frozen=True)
class CageFile:
    """The content of a cage file."""

    shape: Shape
    fingers: np.ndarray
    finger_radius: float = 0.0
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mip: dict[str, Any] = field(default_factory=dict)


def write_cage_file(
    path: str | Path | None,
    shape: Shape,
    fingers: Any,
    finger_radius: float = 0.0,
    pose: Any = (0.0, 0.0, 0.0),
    mip: dict[str, Any] | None = None,
) -> str:
    """Serialise a cage; write it to ``path`` unless None; return the JSON text."""
    data = {
        "format": CAGE_FORMAT,
        "version": CAGE_VERSION,
        "shape": shape.to_dict(),
        "fingers": np.asarray(fingers, dtype=float).reshape(-1, 2).tolist(),
        "finger_radius": float(finger_radius),
        "pose": [float(v) for v in pose],
        "mip": dict(mip or {}),
    }
    text = json.dumps(data, indent=2)
    if path is not None:
        atomic_write(path, text + "\n")
    return text


def read_cage_file(path_or_text: str | Path) -> CageFile:
    """Parse a cage file (path or JSON text); :class:`FormatError` with one readable line otherwise."""
    data, source = load_json(path_or_text, "cage")
    if not isinstance(data, dict):
        raise FormatError(f"{source}: expected a JSON object")
    if data.get("format") != CAGE_FORMAT:
        raise FormatError(f"{source}: format is {data.get('format')!r}, expected {CAGE_FORMAT!r}")
    if data.get("version") != CAGE_VERSION:
        raise FormatError(
            f"{source}: version {data.get('version')!r} is not supported (expected {CAGE_VERSION})"
        )
    for key in ("shape", "fingers"):
        if key not in data:
            raise FormatError(f"{source}: missing field {key!r}")
    try:
        shape = Shape.from_dict(data["shape"])
    except ShapeError as exc:
        raise FormatError(f"{source}: invalid shape ({exc})") from exc
    fingers = _numbers(data["fingers"], source, "fingers")
    if fingers.size and (fingers.ndim != 2 or fingers.shape[1] != 2):
        raise FormatError(f"{source}: 'fingers' must be a list of [x, y] pairs")
    radius = _numbers(data.get("finger_radius", 0.0), source, "finger_radius")
    if radius.ndim != 0 or radius < 0:
        raise FormatError(f"{source}: 'finger_radius' must be one non-negative number")
    pose = _numbers(data.get("pose", [0.0, 0.0, 0.0]), source, "pose")
    if pose.shape != (3,):
        raise FormatError(f"{source}: 'pose' must be [x, y, theta]")
    mip = data.get("mip", {})
    if not isinstance(mip, dict):
        raise FormatError(f"{source}: 'mip' must be an object")
    return CageFile(shape, fingers.reshape(-1, 2), float(radius), tuple(float(v) for v in pose), mip)


def _numbers(value: Any, source: str, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise FormatError(f"{source}: {what!r} must contain numbers") from exc
    if not np.all(np.isfinite(arr)) or any(
        isinstance(v, bool) for v in np.ravel(np.asarray(value, dtype=object))
    ):
        raise FormatError(f"{source}: {what!r} must contain finite numbers")
    if arr.ndim == 0 and not math.isfinite(float(arr)):
        raise FormatError(f"{source}: {what!r} must be finite")
    return arr
