"""Reading the project's JSON files (shapes, cages, certificates) from a path or from JSON text."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from certifier.errors import FormatError


def load_json(path_or_text: str | Path, what: str) -> tuple[Any, str]:
    """Parse ``path_or_text`` and return ``(data, source)``; :class:`FormatError` names the problem.

    A :class:`~pathlib.Path`, or a string that does not start with ``{`` or ``[``, is read as a file;
    ``what`` (e.g. ``"shape"``) names the kind of document in the messages, and ``source`` is the
    file name or ``"<what> JSON"``.
    """
    text = str(path_or_text)
    source = f"{what} JSON"
    if isinstance(path_or_text, Path) or not text.lstrip().startswith(("{", "[")):
        path = Path(text)
        if not path.is_file():
            raise FormatError(f"{what} file not found: {path}")
        source = str(path)
        text = path.read_text()
    try:
        return json.loads(text), source
    except json.JSONDecodeError as exc:
        raise FormatError(f"{source}: malformed JSON ({exc})") from exc
