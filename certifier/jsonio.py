"""Reading the project's JSON files (shapes, cages, certificates) from a path or from JSON text, and
writing any file atomically (:func:`atomic_write`, :func:`atomic_open`, :func:`atomic_write_csv`)."""

from __future__ import annotations

import contextlib
import csv
import gzip
import json
import os
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from certifier.errors import FormatError


def load_json(path_or_text: str | Path, what: str) -> tuple[Any, str]:
    """Parse ``path_or_text`` and return ``(data, source)``; :class:`FormatError` names the problem.

    A :class:`~pathlib.Path`, or a string that does not start with ``{`` or ``[``, is read as a file
    (gzip-compressed when its name ends in ``.gz``); ``what`` (e.g. ``"shape"``) names the kind of
    document in the messages, and ``source`` is the file name or ``"<what> JSON"``.
    """
    text = str(path_or_text)
    source = f"{what} JSON"
    if isinstance(path_or_text, Path) or not text.lstrip().startswith(("{", "[")):
        path = Path(text)
        if not path.is_file():
            raise FormatError(f"{what} file not found: {path}")
        source = str(path)
        text = read_text(path)
    try:
        return json.loads(text), source
    except json.JSONDecodeError as exc:
        raise FormatError(f"{source}: malformed JSON ({exc})") from exc


def read_text(path: str | Path) -> str:
    """The UTF-8 text of ``path``, decompressed when its name ends in ``.gz``; a corrupt gzip
    stream is a :class:`FormatError`."""
    path = Path(path)
    if path.suffix != ".gz":
        return path.read_text()
    try:
        return gzip.decompress(path.read_bytes()).decode()
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise FormatError(f"{path}: not a readable gzip file ({exc})") from exc


def gzip_bytes(text: str) -> bytes:
    """``text`` gzip-compressed reproducibly (no file name, time stamp 0), for files kept in git."""
    return gzip.compress(text.encode(), compresslevel=9, mtime=0)


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path`` for writing; on success it replaces ``path`` at once.

    The temporary file lives in the same directory (so :func:`os.replace` is an atomic rename on
    POSIX and Windows), is flushed and fsynced before the rename, and is removed if the block
    raises. A reader therefore sees the old file or the complete new one, never a partial file.
    Missing parent directories are created. ``mode`` is ``"w"`` or ``"wb"``; ``kwargs`` go to
    :func:`open` (e.g. ``newline=""``).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes whole files: mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` (text or bytes) to ``path`` atomically (see :func:`atomic_open`); returns the path."""
    with atomic_open(path, "wb" if isinstance(data, bytes) else "w") as fh:
        fh.write(data)
    return Path(path)


def atomic_write_csv(
    path: str | Path, rows: Sequence[Mapping[str, Any]], fieldnames: Sequence[str] | None = None,
    extrasaction: str = "raise",
) -> Path:
    """Write ``rows`` as a CSV with a header to ``path`` atomically (see :func:`atomic_open`).

    ``fieldnames`` default to the keys of the first row; ``extrasaction`` is
    :class:`csv.DictWriter`'s (``"ignore"`` drops keys outside ``fieldnames``). Returns the path.
    """
    if fieldnames is None:
        if not rows:
            raise ValueError(f"{path}: no rows and no field names to write")
        fieldnames = list(rows[0])
    with atomic_open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(fieldnames), extrasaction=extrasaction)
        writer.writeheader()
        writer.writerows(rows)
    return Path(path)
