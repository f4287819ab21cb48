"""The on-disk format of a certificate library (and corpus): records, certificate files, index, loader.

A library directory holds

* ``certificates/<key>.json``: one certificate per shape and planning spec, keyed by the plan key of
  :func:`agents.plan_library.plan_key` (content addressed); only verifier-CERTIFIED plans, loadable
  with :func:`agents.plan_library.load_checked`;
* ``records/<key>.json``: one :data:`RECORD_FORMAT` record per attempted shape and spec, whatever the
  outcome (``certified``, ``not_certified`` with the certifier's reason, or the executor's ``error``,
  ``timeout`` or ``killed`` with theirs), with the shape itself, the spec, the time and set sizes;
* ``index.jsonl``: every record, one JSON object per line, sorted by shape spec, fingers and spec
  order; rebuilt from ``records/`` by :func:`write_index` (the records are the source of truth).

Every file is written atomically (a temporary file in the same directory, then ``os.replace``), so an
interrupted build never leaves a truncated file. :func:`load_records` reads the records (or the index),
:func:`iter_corpus` yields them with their shape and certificate, :func:`datasheet` describes a corpus.
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from certifier.errors import FormatError
from certifier.jsonio import atomic_write

#: Format tag and version of a record (bump the version when a field changes meaning).
RECORD_FORMAT = "certgrasp.library-record"
RECORD_VERSION = 1
#: Outcomes of an attempt: the certifier's two and the executor's three failures.
CERTIFIED, NOT_CERTIFIED = "certified", "not_certified"
RECORD_STATUSES = (CERTIFIED, NOT_CERTIFIED, "error", "timeout", "killed")
#: Statuses a rerun does not repeat unless asked to retry failures.
FINAL_STATUSES = (CERTIFIED, NOT_CERTIFIED)
CERT_DIR, RECORD_DIR, INDEX_FILE = "certificates", "records", "index.jsonl"
#: The irregular benchmark's request (issue #13 item 7): ±3 mm × ±3 mm × ±20° (metres, radians).
BENCHMARK_REQUEST = (3e-3, 3e-3, 0.3490658503988659)


def certificate_path(root: str | Path, key: str) -> Path:
    """Where the certificate of plan key ``key`` lives in library ``root``."""
    return Path(root) / CERT_DIR / f"{key}.json"


def record_path(root: str | Path, key: str) -> Path:
    """Where the record of plan key ``key`` lives in library ``root``."""
    return Path(root) / RECORD_DIR / f"{key}.json"


def write_record(root: str | Path, record: dict[str, Any]) -> Path:
    """Validate and write one record atomically; returns its path."""
    check_record(record, "record")
    path = record_path(root, record["key"])
    atomic_write(path, json.dumps(record, indent=1, sort_keys=True, allow_nan=False) + "\n")
    return path


def check_record(record: Any, source: str) -> dict[str, Any]:
    """The record if it has this format, version and the required fields, else :class:`FormatError`."""
    if not isinstance(record, dict):
        raise FormatError(f"{source}: a library record must be a JSON object")
    if record.get("format") != RECORD_FORMAT:
        raise FormatError(f"{source}: format {record.get('format')!r}, expected {RECORD_FORMAT!r}")
    if record.get("version") != RECORD_VERSION:
        raise FormatError(f"{source}: record version {record.get('version')!r}, this build reads "
                          f"{RECORD_VERSION}")
    missing = [k for k in ("key", "shape_spec", "n_fingers", "spec", "status", "reason", "seconds")
               if k not in record]
    if missing:
        raise FormatError(f"{source}: record lacks {', '.join(missing)}")
    if record["status"] not in RECORD_STATUSES:
        raise FormatError(f"{source}: unknown status {record['status']!r}")
    return record


def read_record(path: str | Path) -> dict[str, Any]:
    """One record file, checked."""
    try:
        data = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from exc
    return check_record(data, str(path))


def _order(record: dict[str, Any]) -> tuple:
    return (str(record["shape_spec"]), int(record["n_fingers"]), int(record.get("spec_index", 0)),
            str(record["key"]))


def load_records(root: str | Path) -> list[dict[str, Any]]:
    """Every record of library ``root``: from ``records/`` if present, else from ``index.jsonl``.

    Raises :class:`FormatError` for a missing library or a malformed record.
    """
    root = Path(root)
    rec_dir = root / RECORD_DIR
    if rec_dir.is_dir():
        return sorted((read_record(p) for p in rec_dir.glob("*.json")), key=_order)
    index = root / INDEX_FILE
    if not index.is_file():
        raise FormatError(f"{root}: not a certificate library (no {RECORD_DIR}/ and no {INDEX_FILE})")
    out = []
    for i, line in enumerate(index.read_text().splitlines(), start=1):
        if line.strip():
            try:
                out.append(check_record(json.loads(line), f"{index}:{i}"))
            except json.JSONDecodeError as exc:
                raise FormatError(f"{index}:{i}: not valid JSON ({exc.msg})") from exc
    return sorted(out, key=_order)


def write_index(root: str | Path) -> Path:
    """Rebuild ``index.jsonl`` from the records (atomically); returns its path."""
    records = load_records(root)
    lines = [json.dumps(r, sort_keys=True, separators=(",", ":"), allow_nan=False) for r in records]
    path = Path(root) / INDEX_FILE
    atomic_write(path, "".join(line + "\n" for line in lines))
    return path


@dataclass(frozen=True)
class CorpusEntry:
    """One record with its shape; :meth:`certificate` loads (and checks) the certificate if any."""

    root: Path
    record: dict[str, Any]

    @property
    def shape(self) -> Any:
        """The record's shape (:class:`certifier.geometry.Shape`)."""
        from certifier.geometry import Shape

        return Shape.from_dict(self.record["shape"])

    @property
    def certified(self) -> bool:
        """Whether the attempt produced a verifier-CERTIFIED certificate."""
        return self.record["status"] == CERTIFIED

    def certificate(self, reverify: bool = False) -> Any:
        """The certificate (checked: hash, verdicts, plan key), or None when not certified."""
        if not self.certified:
            return None
        from agents.plan_library import load_checked

        return load_checked(self.root / self.record["certificate"], self.shape, None, reverify)


def iter_corpus(root: str | Path, status: str | None = None) -> Iterator[CorpusEntry]:
    """The entries of library ``root`` in index order (only those with ``status`` if given)."""
    for rec in load_records(root):
        if status is None or rec["status"] == status:
            yield CorpusEntry(Path(root), rec)


# ------------------------------------------------------------------------------------------------
# summaries


def _quantiles(values: Sequence[float]) -> str:
    """``min / median / p90 / max`` of ``values`` (``-`` when empty)."""
    if not values:
        return "-"
    v = sorted(values)
    p90 = v[min(len(v) - 1, int(round(0.9 * (len(v) - 1))))]
    return f"{v[0]:.3g} / {statistics.median(v):.3g} / {p90:.3g} / {v[-1]:.3g}"


def summary_table(records: Sequence[dict[str, Any]]) -> str:
    """Markdown: per finger count, the share of shapes certified, set sizes and times (see the header)."""
    by_n: dict[int, list[dict[str, Any]]] = {}
    for r in records:
        by_n.setdefault(int(r["n_fingers"]), []).append(r)
    lines = [
        "| N | shapes | certified | failures (status: count) | θ range ° | box x mm | box θ ° | "
        "volume mm²·rad | seconds per attempt |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for n, rows in sorted(by_n.items()):
        groups: dict[str, list[dict[str, Any]]] = {}
        for r in rows:
            groups.setdefault(str(r["shape_spec"]), []).append(r)
        best = [next((r for r in g if r["status"] == CERTIFIED), None) for g in groups.values()]
        sets = [b["set"] for b in best if b is not None and b.get("set")]
        boxes = [s["box_half_widths"] for s in sets if s.get("box_half_widths")]
        failures: dict[str, int] = {}
        for g, b in zip(groups.values(), best, strict=True):
            if b is None:
                last = g[-1]["status"]
                failures[last] = failures.get(last, 0) + 1
        n_cert = sum(b is not None for b in best)
        fail = ", ".join(f"{k}: {v}" for k, v in sorted(failures.items())) or "-"
        lines.append(
            f"| {n} | {len(groups)} | {n_cert} ({100.0 * n_cert / len(groups):.0f} %) | {fail} | "
            f"{_quantiles([s['theta_width_deg'] for s in sets])} | "
            f"{_quantiles([b[0] * 1e3 for b in boxes])} | "
            f"{_quantiles([b[2] * 57.29577951308232 for b in boxes])} | "
            f"{_quantiles([s['volume'] * 1e6 for s in sets])} | "
            f"{_quantiles([float(r['seconds']) for r in rows])} |"
        )
    lines.append("")
    lines.append("Cells with four numbers are min / median / p90 / max over the certified shapes (set sizes) "
                 "or over all attempts (seconds). θ range = width of the certified orientations; box = "
                 "half-widths of the inscribed box of the certified initial set.")
    return "\n".join(lines)


def failure_reasons(records: Sequence[dict[str, Any]], limit: int = 10) -> list[tuple[str, int]]:
    """The most frequent failure reasons (status: first 80 characters) with their counts."""
    counts: dict[str, int] = {}
    for r in records:
        if r["status"] != CERTIFIED:
            text = f"{r['status']}: {' '.join(str(r['reason']).split())[:80]}"
            counts[text] = counts.get(text, 0) + 1
    return sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))[:limit]


def datasheet(root: str | Path, title: str = "Certificate library") -> str:
    """A markdown datasheet of library ``root``: contents, generator, outcomes, set sizes, format."""
    records = load_records(root)
    shapes = sorted({str(r["shape_spec"]) for r in records})
    n_cert = sum(r["status"] == CERTIFIED for r in records)
    versions = sorted({str(r.get("software", {}).get("certgrasp", "?")) for r in records})
    lines = [
        f"# {title}",
        "",
        f"{len(shapes)} shapes, {len(records)} attempts (shape × fingers × planning spec), "
        f"{n_cert} certificates. Record format `{RECORD_FORMAT}` version {RECORD_VERSION}; "
        f"built with certgrasp {', '.join(versions)}.",
        "",
        "## Contents",
        "",
        f"- `{CERT_DIR}/<key>.json`: verifier-CERTIFIED certificates (all three verdicts CERTIFIED), "
        "keyed by the plan key (hash of the shape geometry and the planning options).",
        f"- `{RECORD_DIR}/<key>.json` and `{INDEX_FILE}`: one record per attempt with the shape, the "
        "spec, the outcome and its reason, the time and the certified set's sizes.",
        "- Shapes: `irregular:SEED` are drawn by `certifier.geometry.irregular` (unions of 2-3 overlapping "
        "random convex polygons, 3-8 cm across, generator stated in its docstring); `random:SEED:N` by "
        "`certifier.geometry.library.random_polygon`; other names are library shapes.",
        "- Load with `agents.corpus.iter_corpus(DIR)`; each entry's `certificate()` re-checks the file.",
        "",
        "## Outcomes and set sizes",
        "",
        summary_table(records),
        "",
        "## Most frequent failure reasons",
        "",
    ]
    reasons = failure_reasons(records)
    lines += [f"- {count} × {text}" for text, count in reasons] or ["- none"]
    return "\n".join(lines) + "\n"
