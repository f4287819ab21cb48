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

* ``builds.jsonl``: one line per build invocation (its command, options and code commit), appended
  by :func:`record_build`.

Every file is written atomically (a temporary file in the same directory, then ``os.replace``), so an
interrupted build never leaves a truncated file. :func:`load_records` reads the records (or the index),
:func:`iter_corpus` yields them with their shape and certificate, :func:`datasheet` describes a corpus.

A *dataset* (:func:`pack`, ``certgrasp library pack``) is the citable, versioned form of a library:
``MANIFEST.json`` (:data:`DATASET_FORMAT`: name and version tag, the shape generator and its
parameters, the builds with their commands and code commits, counts, and the SHA-256 of every file),
``index.jsonl`` (every record, the records being the source of truth), ``certificates/<key>.json.gz``
(gzip-compressed, read transparently by :func:`certifier.jsonio.load_json`) and ``DATASHEET.md``.
:func:`iter_corpus` reads both forms; on a dataset it first checks the index against the manifest.
:func:`unpack` (``certgrasp library unpack``) turns a dataset back into a library, to resume or
extend it and pack its next version.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import statistics
import subprocess
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from certifier.errors import FormatError
from certifier.jsonio import atomic_write, gzip_bytes, read_text

#: Format tag and version of a record (bump the version when a field changes meaning).
RECORD_FORMAT = "certgrasp.library-record"
RECORD_VERSION = 1
#: Outcomes of an attempt: the certifier's two and the executor's three failures.
CERTIFIED, NOT_CERTIFIED = "certified", "not_certified"
RECORD_STATUSES = (CERTIFIED, NOT_CERTIFIED, "error", "timeout", "killed")
#: Statuses a rerun does not repeat unless asked to retry failures.
FINAL_STATUSES = (CERTIFIED, NOT_CERTIFIED)
CERT_DIR, RECORD_DIR, INDEX_FILE = "certificates", "records", "index.jsonl"
BUILDS_FILE, MANIFEST_FILE, DATASHEET_FILE = "builds.jsonl", "MANIFEST.json", "DATASHEET.md"
#: The irregular-shape corpus shipped in the repository (a packed dataset; load it with
#: ``iter_corpus(SHIPPED_CORPUS)``).
SHIPPED_CORPUS = Path(__file__).resolve().parent.parent / "data" / "irregular-corpus"
#: Environment variable naming the code commit when the code runs outside a git checkout.
COMMIT_ENV = "CERTGRASP_CODE_COMMIT"
#: Format tag and version of a packed dataset's manifest.
DATASET_FORMAT, DATASET_VERSION = "certgrasp.corpus", 1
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
    if not index.is_file() and (root / f"{INDEX_FILE}.gz").is_file():
        index = root / f"{INDEX_FILE}.gz"
    if not index.is_file():
        raise FormatError(f"{root}: not a certificate library (no {RECORD_DIR}/ and no {INDEX_FILE})")
    out = []
    for i, line in enumerate(read_text(index).splitlines(), start=1):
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
    def shape_spec(self) -> str:
        """How the shape was named to the build (``irregular:SEED``, a library name, a file)."""
        return str(self.record["shape_spec"])

    @property
    def n_fingers(self) -> int:
        """The finger count of the attempt."""
        return int(self.record["n_fingers"])

    @property
    def certified(self) -> bool:
        """Whether the attempt produced a verifier-CERTIFIED certificate."""
        return self.record["status"] == CERTIFIED

    @property
    def failure(self) -> str | None:
        """``status: reason`` of an attempt that certified nothing, None for a certified one."""
        return None if self.certified else f"{self.record['status']}: {self.record['reason']}"

    @property
    def trials(self) -> list[dict[str, Any]]:
        """The search's verified candidates in order (empty for a MIP spec or an executor failure)."""
        return list((self.record.get("search") or {}).get("trials") or [])

    def certificate(self, reverify: bool = False) -> Any:
        """The certificate, or None when not certified.

        Loaded with :func:`agents.plan_library.load_checked`: its content hash, its three CERTIFIED
        verdicts, its shape and its plan key against this record's shape and spec (so a certificate
        can not stand in for another record's); ``reverify`` also re-runs the independent verifier
        on the stored plan and refuses a certificate claiming more than the re-run proves.
        """
        if not self.certified:
            return None
        from agents.plan_library import load_checked, spec_from_dict

        rel = self.record.get("certificate")
        if not isinstance(rel, str) or not rel:
            raise FormatError(f"record {self.record['key']}: certified but names no certificate file")
        try:
            spec = spec_from_dict(dict(self.record["spec"]))
        except (TypeError, ValueError) as exc:
            raise FormatError(f"record {self.record['key']}: malformed spec ({exc})") from exc
        cert = load_checked(self.root / rel, self.shape, spec, reverify)
        if cert.notes.get("plan_key") != self.record["key"]:
            raise FormatError(f"{self.root / rel}: plan key {cert.notes.get('plan_key')!r}, "
                              f"record {self.record['key']!r}")
        return cert


def iter_corpus(root: str | Path, status: str | None = None) -> Iterator[CorpusEntry]:
    """The entries of library or dataset ``root`` in index order (only those with ``status`` if
    given). A dataset's index is first checked against the SHA-256 in its manifest
    (:func:`check_manifest`); each entry's :meth:`CorpusEntry.certificate` checks its file."""
    root = Path(root)
    if (root / MANIFEST_FILE).is_file() and not (root / RECORD_DIR).is_dir():
        check_manifest(root, certificates=False)
    for rec in load_records(root):
        if status is None or rec["status"] == status:
            yield CorpusEntry(root, rec)


# ------------------------------------------------------------------------------------------------
# provenance and the packed dataset


def code_version() -> dict[str, Any]:
    """The certgrasp package version and, in a git checkout, its commit and whether the work tree
    had uncommitted changes (None outside a checkout, unless :data:`COMMIT_ENV` names the commit
    of an exported copy, e.g. ``git archive`` on cluster nodes: then ``dirty`` is None)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        pkg = version("certgrasp")
    except PackageNotFoundError:  # pragma: no cover - running from a plain checkout
        pkg = "unknown"
    repo = Path(__file__).resolve().parent.parent

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True,
                                 timeout=10, check=True)
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip()

    commit = git("rev-parse", "HEAD")
    dirty = None if commit is None else bool(git("status", "--porcelain", "--untracked-files=no"))
    if commit is None and os.environ.get(COMMIT_ENV):
        commit = os.environ[COMMIT_ENV]
    return {"certgrasp": pkg, "commit": commit, "dirty": dirty}


def record_build(root: str | Path, entry: dict[str, Any]) -> Path:
    """Append one build invocation (``entry`` plus the time and :func:`code_version`) to
    ``root/builds.jsonl`` (rewritten atomically); returns its path."""
    path = Path(root) / BUILDS_FILE
    old = read_text(path) if path.is_file() else ""
    line = json.dumps({"started_at": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
                       **entry, "code": code_version()}, sort_keys=True, allow_nan=False)
    atomic_write(path, old + line + "\n")
    return path


def load_builds(root: str | Path) -> list[dict[str, Any]]:
    """The build invocations of ``root`` (its ``builds.jsonl``, or a dataset manifest's ``builds``)."""
    root = Path(root)
    if (root / BUILDS_FILE).is_file():
        out = []
        for i, line in enumerate(read_text(root / BUILDS_FILE).splitlines(), start=1):
            if line.strip():
                try:
                    out.append(json.loads(line))
                except json.JSONDecodeError as exc:
                    raise FormatError(f"{root / BUILDS_FILE}:{i}: not valid JSON ({exc.msg})") from exc
        return out
    manifest = load_manifest(root)
    return list(manifest.get("builds", [])) if manifest else []


def generator_description(shape_specs: Sequence[str]) -> list[dict[str, Any]]:
    """The generators behind ``shape_specs``: for ``irregular:SEED`` the function and every
    parameter of :mod:`certifier.geometry.irregular`, for ``random:SEED[:N]`` the library's
    random polygon, and library names as such."""
    from certifier.geometry import irregular

    prefixes = sorted({str(s).split(":")[0] if ":" in str(s) else "library" for s in shape_specs})
    out = []
    for pre in prefixes:
        if pre == "irregular":
            params = {name: getattr(irregular, name) for name in (
                "SIZE_RANGE", "PARTS_RANGE", "VERTICES_RANGE", "MAX_PART_ANGLE", "MIN_EDGE_FRACTION",
                "MIN_OVERLAP", "MIN_GAIN", "MIN_EDGE", "GRID", "MAX_ATTEMPTS")}
            out.append({"spec": "irregular:SEED", "function": "certifier.geometry.irregular.irregular_shape",
                        "rng": "numpy.random.default_rng(SEED)",
                        "description": irregular.__doc__.strip().splitlines()[0].rstrip("."),
                        "parameters": {k: list(v) if isinstance(v, tuple) else v for k, v in params.items()}})
        elif pre == "random":
            out.append({"spec": "random:SEED[:N]", "function": "certifier.geometry.library.random_polygon"})
        else:
            out.append({"spec": pre, "function": "certifier.geometry.get_shape / a shape JSON file"})
    return out


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_manifest(root: str | Path) -> dict[str, Any] | None:
    """A dataset's manifest (checked format and version), None when ``root`` has none."""
    path = Path(root) / MANIFEST_FILE
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from exc
    if not isinstance(doc, dict) or doc.get("format") != DATASET_FORMAT:
        raise FormatError(f"{path}: format {doc.get('format') if isinstance(doc, dict) else None!r}, "
                          f"expected {DATASET_FORMAT!r}")
    if doc.get("version") != DATASET_VERSION:
        raise FormatError(
            f"{path}: dataset version {doc.get('version')!r}, this build reads {DATASET_VERSION}"
        )
    if not isinstance(doc.get("files"), dict):
        raise FormatError(f"{path}: manifest lacks its 'files' digests")
    return doc


def check_manifest(root: str | Path, certificates: bool = True) -> dict[str, Any]:
    """Check a dataset's files against its manifest's SHA-256 digests (the index always, the
    certificate files with ``certificates``); returns the manifest, :class:`FormatError` otherwise."""
    root = Path(root)
    manifest = load_manifest(root)
    if manifest is None:
        raise FormatError(f"{root}: no {MANIFEST_FILE} (not a packed dataset)")
    for rel, digest in sorted(manifest["files"].items()):
        if not certificates and rel.startswith(CERT_DIR + "/"):
            continue
        path = root / rel
        if not path.is_file():
            raise FormatError(f"{root}: {rel} is listed in the manifest but missing")
        if _sha256(path) != digest:
            raise FormatError(f"{path}: SHA-256 differs from the manifest (modified or corrupted)")
    return manifest


def pack(src: str | Path, dest: str | Path, name: str, dataset_version: str,
         title: str | None = None) -> dict[str, Any]:
    """Write library ``src`` as the dataset ``dest`` (module docstring); returns the manifest.

    Every certified record's certificate is loaded with the checked loader first (a certificate that
    does not load stops the pack with :class:`FormatError`), then stored gzip-compressed; ``dest``
    is replaced file by file (stale certificates are removed).
    """
    src, dest = Path(src), Path(dest)
    if src.resolve() == dest.resolve():
        raise ValueError("pack needs a destination other than the library itself")
    records = load_records(src)
    if not records:
        raise FormatError(f"{src}: the library has no records")
    keep: set[str] = set()
    out = []
    for rec in records:
        rec = dict(rec)
        if rec["status"] == CERTIFIED:
            entry = CorpusEntry(src, rec)
            entry.certificate()  # checked before it is packed
            rel = f"{CERT_DIR}/{rec['key']}.json.gz"
            atomic_write(dest / rel, gzip_bytes(read_text(src / rec["certificate"])))
            rec["certificate"] = rel
            keep.add(rel)
        out.append(rec)
    for stale in (dest / CERT_DIR).glob("*.json.gz") if (dest / CERT_DIR).is_dir() else ():
        if f"{CERT_DIR}/{stale.name}" not in keep:
            stale.unlink()
    lines = [json.dumps(r, sort_keys=True, separators=(",", ":"), allow_nan=False) for r in out]
    atomic_write(dest / INDEX_FILE, "".join(line + "\n" for line in lines))
    files = {rel: _sha256(dest / rel) for rel in [INDEX_FILE, *sorted(keep)]}
    shapes = sorted({str(r["shape_spec"]) for r in out})
    manifest = {
        "format": DATASET_FORMAT,
        "version": DATASET_VERSION,
        "name": name,
        "dataset_version": dataset_version,
        "title": title or name,
        "packed_at": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "packed_with": code_version(),
        "record_format": RECORD_FORMAT,
        "record_version": RECORD_VERSION,
        "generators": generator_description(shapes),
        "builds": load_builds(src),
        "counts": {"shapes": len(shapes), "attempts": len(out),
                   "certificates": sum(r["status"] == CERTIFIED for r in out)},
        "files": files,
    }
    atomic_write(dest / MANIFEST_FILE, json.dumps(manifest, indent=1, sort_keys=True, allow_nan=False) + "\n")
    atomic_write(dest / DATASHEET_FILE, datasheet(dest, manifest["title"]))
    return manifest


def unpack(src: str | Path, dest: str | Path, command: str | None = None) -> int:
    """Write dataset ``src`` back as a library directory ``dest`` (records, plain certificates, the
    builds of its manifest as ``builds.jsonl`` plus one line for this step), so that
    ``certgrasp library build --out DEST`` resumes or extends it and :func:`pack` writes its next
    version; returns the number of records. The dataset is checked first (every file against its
    manifest, every certificate with the checked loader); ``dest`` must not hold a library yet."""
    src, dest = Path(src), Path(dest)
    manifest = check_manifest(src)
    if (dest / RECORD_DIR).is_dir() or (dest / BUILDS_FILE).is_file():
        raise FileExistsError(f"{dest}: already holds a library; unpack into a new directory")
    records = load_records(src)
    for rec in records:
        rec = dict(rec)
        if rec["status"] == CERTIFIED:
            CorpusEntry(src, rec).certificate()  # checked before it is unpacked
            rel = certificate_path(dest, rec["key"]).relative_to(dest)
            atomic_write(dest / rel, read_text(src / rec["certificate"]))
            rec["certificate"] = str(rel)
        write_record(dest, rec)
    builds = "".join(json.dumps(b, sort_keys=True, allow_nan=False) + "\n" for b in manifest["builds"])
    atomic_write(dest / BUILDS_FILE, builds)
    record_build(dest, {"command": command, "unpacked_from": {
        "name": manifest["name"], "dataset_version": manifest["dataset_version"],
        "index_sha256": manifest["files"][INDEX_FILE]}})
    write_index(dest)
    return len(records)


# ------------------------------------------------------------------------------------------------
# summaries


def quantile(values: Sequence[float], q: float) -> float | None:
    """The q-quantile of ``values`` by nearest rank (the smallest value with at least a share ``q``
    of the values at or below it), None for none."""
    v = sorted(values)
    return None if not v else v[min(len(v) - 1, max(0, math.ceil(q * len(v)) - 1))]


def _quantiles(values: Sequence[float]) -> str:
    """``min / median / p90 / max`` of ``values`` (``-`` when empty)."""
    if not values:
        return "-"
    v = sorted(values)
    return f"{v[0]:.3g} / {statistics.median(v):.3g} / {quantile(v, 0.9):.3g} / {v[-1]:.3g}"


#: Failure conditions a trial's reason is sorted into (:func:`failure_kind`), in report order.
FAILURE_KINDS = ("escape", "crush", "wedge", "convergence", "observability", "other")


def failure_kind(reason: str) -> str:
    """The condition a verifier failure summary names first: an escape at the first waypoint or
    during the plan, a proven crush (no collision-free pose remains), a possible wedge (a reachable
    part vanishes or the wedge search jams: UNKNOWN), else convergence, observability or other."""
    r = reason.lower()
    inv = r.split("; convergence")[0] if r.startswith("invariance") else ""
    if "escape" in inv:
        return "escape"
    if "no collision-free pose remains" in inv or ("refuted" in inv and "crush" in inv):
        return "crush"
    if inv and ("wedge" in inv or "vanishes" in inv or "crush" in inv):
        return "wedge"
    if "convergence" in r:
        return "convergence"
    if "observability" in r:
        return "observability"
    return "other"


def irregular_failure_kind(reason: str) -> str:
    """A short name for why a search certified nothing (from the search's reason; a reason
    ``timeout: …``, ``error: …`` or ``killed: …`` is the executor's)."""
    r = reason.lower()
    for status in ("timeout", "error", "killed"):
        if r.startswith(status + ":"):
            return status
    if "no goal grasp for the funnel" in r:
        if "reached its deadline" in r:
            return "goal-grasp search out of time"
        if "is observable" in r:
            return "no observable form-closure goal grasp"
        return "no form-closure goal grasp"
    if "possible wedge" in r or "may wedge" in r:
        return "possible wedge (UNKNOWN)"
    if "can escape" in r:
        return "escape (REFUTED)"
    if "observability" in r:
        return "observability not certified"
    if "convergence" in r:
        return "convergence not certified"
    return "other"


def attempt_failure_kind(record: dict[str, Any]) -> str:
    """Why an attempt certified nothing: the executor's status (``timeout``, ``error``, ``killed``)
    or, for ``not_certified``, :func:`irregular_failure_kind` of its reason."""
    if record["status"] != NOT_CERTIFIED:
        return str(record["status"])
    return irregular_failure_kind(str(record["reason"]))


def attempt_wall_seconds(record: dict[str, Any]) -> float:
    """Wall-clock seconds of an attempt: the search's whole task (goal grasps included) when
    recorded, else the record's seconds (an executor failure: the time until it was stopped)."""
    wall = (record.get("search") or {}).get("wall_seconds")
    return float(record["seconds"] if wall is None else wall)


def time_split(record: dict[str, Any]) -> tuple[float, float, float, float, int] | None:
    """How a certified search's time to its first certificate splits: (set-up seconds before the
    search's clock, seconds from its start to the end of the last refuted candidate before the
    first certified one, the verification seconds of those refuted candidates, the first certified
    candidate's verification seconds, its 1-based position); None without the search's trials."""
    search = record.get("search") or {}
    trials = search.get("trials") or []
    k = next((i for i, t in enumerate(trials) if t.get("certified")), None)
    if k is None or search.get("setup_seconds") is None:
        return None
    first = trials[k]
    before = float(first["elapsed"]) - float(first["seconds"])
    refuted = sum(float(t["seconds"]) for t in trials[:k])
    return float(search["setup_seconds"]), before, refuted, float(first["seconds"]), k + 1


@dataclass(frozen=True)
class ShapeOutcome:
    """One shape over its finger counts: its attempts (by N), the best certified one (largest
    volume) and the wall-clock seconds to its first verified certificate."""

    shape_spec: str
    records: tuple[dict[str, Any], ...]

    @property
    def best(self) -> dict[str, Any] | None:
        """The certified attempt with the largest set (None: none certified)."""
        cert = [r for r in self.records if r["status"] == CERTIFIED]
        return max(cert, key=lambda r: (r.get("set") or {}).get("volume", 0.0), default=None)

    def certified_with(self, n_max: int) -> bool:
        """Whether an attempt with at most ``n_max`` fingers certified."""
        return any(r["status"] == CERTIFIED and int(r["n_fingers"]) <= n_max for r in self.records)

    def tried_with(self, n: int) -> bool:
        """Whether the shape was attempted with ``n`` fingers."""
        return any(int(r["n_fingers"]) == n for r in self.records)

    @property
    def first_certificate_seconds(self) -> float | None:
        """Finger counts in increasing order: the whole wall time of the attempts before the first
        certified one plus its time to its first certified verification (None: none certified or
        the time not recorded)."""
        spent = 0.0
        for r in self.records:
            if r["status"] == CERTIFIED:
                first = (r.get("search") or {}).get("first_certificate_seconds")
                return None if first is None else spent + float(first)
            spent += attempt_wall_seconds(r)
        return None

    @property
    def contains_request(self) -> bool:
        """Whether a certified set contains :data:`BENCHMARK_REQUEST`."""
        return any(r["status"] == CERTIFIED and (r.get("set") or {}).get("contains_request")
                   for r in self.records)


def shape_outcomes(records: Sequence[dict[str, Any]]) -> list[ShapeOutcome]:
    """The records grouped per shape (shapes in index order, attempts by N and spec order)."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in sorted(records, key=_order):
        groups.setdefault(str(r["shape_spec"]), []).append(r)
    return [ShapeOutcome(s, tuple(g)) for s, g in groups.items()]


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
            f"{_quantiles([math.degrees(b[2]) for b in boxes])} | "
            f"{_quantiles([s['volume'] * 1e6 for s in sets])} | "
            f"{_quantiles([attempt_wall_seconds(r) for r in rows])} |"
        )
    lines.append("")
    lines.append("Cells with four numbers are min / median / p90 / max over the certified shapes (set sizes) "
                 "or over all attempts (wall-clock seconds per attempt). θ range = width of the certified "
                 "orientations; box = half-widths of the inscribed box of the certified initial set.")
    return "\n".join(lines)


def failure_reasons(records: Sequence[dict[str, Any]], limit: int = 10) -> list[tuple[str, int]]:
    """The most frequent failure reasons (status: first 80 characters) with their counts."""
    counts: dict[str, int] = {}
    for r in records:
        if r["status"] != CERTIFIED:
            text = f"{r['status']}: {' '.join(str(r['reason']).split())[:80]}"
            counts[text] = counts.get(text, 0) + 1
    return sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))[:limit]


def _tally(items: Sequence[str]) -> str:
    counts: dict[str, int] = {}
    for k in items:
        counts[k] = counts.get(k, 0) + 1
    return ", ".join(f"{k}: {v}" for k, v in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))) or "none"


def _dist(values: Sequence[float], fmt: str = ".3g") -> str:
    """``min / p10 / median / p90 / max (n)`` of ``values``."""
    if not values:
        return "– (none)"
    qs = [min(values), quantile(values, 0.1), statistics.median(values), quantile(values, 0.9), max(values)]
    return " / ".join(format(q, fmt) for q in qs) + f" ({len(values)})"


def planned_shapes(builds: Sequence[dict[str, Any]]) -> list[str]:
    """Every shape spec the builds asked for (seed ranges expanded, in order, without repeats)."""
    from agents.library_build import expand_shape_specs

    return expand_shape_specs([s for b in builds for s in b.get("shape_specs", [])])


def datasheet(root: str | Path, title: str = "Certificate library") -> str:
    """A markdown datasheet of library or dataset ``root``, every figure computed from its records:
    provenance (manifest and builds), size (of the shapes planned), certified share per N and with
    N ≤ k, the share containing :data:`BENCHMARK_REQUEST`, set-size and time-to-first-certificate
    distributions, failures tallied, the format and how to load it."""
    root = Path(root)
    records = load_records(root)
    manifest = load_manifest(root)
    builds = load_builds(root)
    outcomes = shape_outcomes(records)
    shapes = [o.shape_spec for o in outcomes]
    planned = planned_shapes(builds)
    n_cert = sum(r["status"] == CERTIFIED for r in records)
    counts = sorted({int(r["n_fingers"]) for r in records})
    commits = sorted({str((b.get("code") or {}).get("commit") or "?")[:12] for b in builds})
    lines = [f"# {title}", ""]
    if manifest is not None:
        lines += [f"Dataset **`{manifest['name']}`**, version **`{manifest['dataset_version']}`** "
                  f"(`{DATASET_FORMAT}` format {DATASET_VERSION}, packed {manifest['packed_at']}); "
                  f"integrity: `{MANIFEST_FILE}` lists the SHA-256 of every file.", ""]
    missing = [s for s in planned if s not in set(shapes)]
    size = (f"**{len(shapes)} of the {len(planned)} planned shapes**" if planned and missing
            else f"**{len(shapes)} shapes**")
    lines += [
        f"{size}, {len(records)} attempts (shape × fingers × planning spec), {n_cert} certificates. "
        f"Record format `{RECORD_FORMAT}` version {RECORD_VERSION}; code commit(s) of the builds: "
        f"{', '.join(f'`{c}`' for c in commits) or 'not recorded'}.",
        "",
    ]
    if missing:
        lines += [f"Not yet built: {len(missing)} shapes ({', '.join(missing[:5])}"
                  f"{', …' if len(missing) > 5 else ''}).", ""]
    lines += ["## How it was built", ""]
    for b in builds:
        note = f" ({b['note']})" if b.get("note") else ""
        code = b.get("code") or {}
        dirty = " (uncommitted changes)" if code.get("dirty") else ""
        lines.append(f"- {b.get('started_at', '?')}: `{b.get('command', '?')}` at commit "
                     f"`{str(code.get('commit') or '?')[:12]}`{dirty}{note}")
    if not builds:
        lines.append("- no build log (`builds.jsonl`) in this library")
    specs = sorted({json.dumps(r["spec"], sort_keys=True) for r in records})
    budgets = sorted({json.dumps(r.get("budget"), sort_keys=True) for r in records})
    lines += ["", f"Planning specs (hashed into the plan key): {'; '.join(f'`{x}`' for x in specs)}. "
              f"Budgets (not hashed): {'; '.join(f'`{x}`' for x in budgets)}. "
              "The search (`certifier.search`) judges every candidate with the independent verifier; "
              "a record is `certified` only with all three verdicts CERTIFIED, and its certificate "
              "loaded back with the checked loader.", ""]
    for g in generator_description(shapes):
        lines.append(f"- Shapes `{g['spec']}`: `{g['function']}`"
                     + (f" ({g['description']}, drawn from `{g['rng']}`; parameters "
                        + ", ".join(f"`{k}` = {v}" for k, v in g["parameters"].items()) + ")"
                        if "parameters" in g else ""))
    # ---- outcomes
    n_shapes = len(outcomes)
    lines += ["", "## Outcomes", ""]
    for k in counts:
        tried = [o for o in outcomes if o.tried_with(k)]
        cert_k = [o for o in tried if any(r["status"] == CERTIFIED and int(r["n_fingers"]) == k
                                          for r in o.records)]
        upto = sum(o.certified_with(k) for o in outcomes)
        share = 100.0 * upto / max(n_shapes, 1)
        lines.append(f"- **Certified with N ≤ {k}: {upto}/{n_shapes} ({share:.1f} %)**; "
                     f"with N = {k}: {len(cert_k)} of the {len(tried)} shapes tried with {k} fingers.")
    sat = sum(o.contains_request for o in outcomes)
    req = BENCHMARK_REQUEST
    lines.append(f"- **Certified set containing ±{req[0] * 1e3:g} mm × ±{req[1] * 1e3:g} mm × "
                 f"±{math.degrees(req[2]):g}°: {sat}/{n_shapes}**.")
    times = [t for o in outcomes if (t := o.first_certificate_seconds) is not None]
    lines.append("- **Wall-clock seconds to the first verified certificate** (goal grasps included; the "
                 "whole time of smaller finger counts that certified nothing added), min / p10 / median / "
                 f"p90 / max (shapes): {_dist(times, '.0f')}.")
    split = [time_split(r) for o in outcomes for r in o.records[:1]
             if r["status"] == CERTIFIED and time_split(r) is not None]
    if split:
        lines.append(
            "- **Where that time goes** (shapes certified by their first attempt, median s): goal grasps and "
            f"planner set-up before the search {statistics.median(x[0] for x in split):.1f}, planning and "
            f"verifying the candidates refuted before the first certified one "
            f"{statistics.median(x[1] for x in split):.1f} (verification alone "
            f"{statistics.median(x[2] for x in split):.1f}), the first certified candidate's verification "
            f"{statistics.median(x[3] for x in split):.1f}; its position in the search's order: "
            f"{_dist([x[4] for x in split], '.0f')}. A warm start that only reorders the candidates can "
            "save at most the middle part.")
    best = [b for o in outcomes if (b := o.best) is not None and b.get("set")]
    sets = [b["set"] for b in best]
    boxes = [s["box_half_widths"] for s in sets if s.get("box_half_widths")]
    lines += [
        "",
        "Set sizes of each certified shape's largest certified initial set, min / p10 / median / p90 / "
        "max (shapes):",
        "",
        f"- θ range width (°): {_dist([s['theta_width_deg'] for s in sets], '.1f')}",
        f"- inscribed box, translation half-width (mm): {_dist([b[0] * 1e3 for b in boxes], '.2f')}",
        f"- inscribed box, rotation half-width (°): {_dist([math.degrees(b[2]) for b in boxes], '.1f')}",
        f"- volume (mm²·rad): {_dist([s['volume'] * 1e6 for s in sets])}",
        f"- largest ±θ held at ±{req[0] * 1e3:g} mm (°; 0 where ±{req[0] * 1e3:g} mm is not held even at "
        f"θ = 0): {_dist([s.get('theta_at_request_xy_deg') or 0.0 for s in sets], '.1f')}",
        f"- largest ±t held at ±{math.degrees(req[2]):g}° (mm; 0 where θ = ±{math.degrees(req[2]):g}° is "
        f"not held even at t = 0): {_dist([s.get('xy_at_request_theta_mm') or 0.0 for s in sets], '.2f')}",
        "",
        "## Failures",
        "",
        f"- Shapes certified with no finger count, by the last attempt's reason: "
        f"{_tally([attempt_failure_kind(o.records[-1]) for o in outcomes if o.best is None])}.",
        f"- Attempts that certified nothing, by reason: "
        f"{_tally([attempt_failure_kind(r) for r in records if r['status'] != CERTIFIED])}.",
    ]
    trials = [t for r in records for t in ((r.get("search") or {}).get("trials") or [])]
    if trials:
        n_certified = sum(bool(t.get("certified")) for t in trials)
        failed = [failure_kind(str(t.get("reason", ""))) for t in trials if not t.get("certified")]
        lines.append(f"- Verified candidates: {len(trials)} ({n_certified} certified); the others by the "
                     f"condition the verifier failed first: {_tally(failed)}.")
    lines += ["", "Most frequent failure reasons (status: first 80 characters):", ""]
    lines += [f"- {count} × {text}" for text, count in failure_reasons(records)] or ["- none"]
    lines += [
        "",
        "## Per finger count",
        "",
        summary_table(records),
        "",
        "## Contents and format",
        "",
        f"- `{CERT_DIR}/<key>.json{'.gz' if manifest is not None else ''}`: verifier-CERTIFIED certificates "
        "(all three verdicts CERTIFIED, the certified initial set, the search's trials), keyed by the plan "
        "key (hash of the shape geometry and the planning options).",
        f"- `{INDEX_FILE}`{f' (and `{RECORD_DIR}/<key>.json`)' if manifest is None else ''}: one record per "
        "attempt: the shape itself (`shape`, convex parts in metres) and its spec, N, the spec, the status "
        "(`certified`, `not_certified`, or the executor's `timeout`, `error`, `killed`) and reason, the "
        "set's sizes (`set`), and for the search `search`: wall and setup seconds, the time to the "
        "first verified certificate, whether the request was met, and every verified candidate with "
        "its verdict, `elapsed` seconds and set volume (reasons truncated).",
        "- Load it from a checkout: `from agents.corpus import iter_corpus; for e in iter_corpus(DIR): "
        "e.shape, e.record, e.failure, e.certificate()`; `certificate()` uses the checked loader (content "
        "hash, verdicts, shape and plan key against the record), `certificate(reverify=True)` re-runs the "
        "independent verifier.",
        "",
        "## Intended use and limits",
        "",
        "- A benchmark of certified sensorless grasping on seeded irregular shapes, and training data for "
        "learned warm starts (which candidates certified for which shapes, with times).",
        "- Times are wall-clock seconds on the machine and load of the builds (see How it was built); the "
        "search stops at its budget, so a shape not certified here may certify with a larger budget, and "
        "a `timeout` record (the task's time limit) says nothing about the shape.",
        "- Certificates hold for the verifier's model (planar, quasi-static, frictionless disk fingers; "
        "the wedge check inside a component is sampled, not proved: docs/crush_proof.md).",
    ]
    return "\n".join(lines) + "\n"
