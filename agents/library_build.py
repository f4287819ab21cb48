"""Build a certificate library for many shapes with the executor (``certgrasp library build``).

Jobs are (shape, N fingers, planning spec). Each shape spec expands to shapes (``irregular:0..199``
and ``random:0..15:6`` are inclusive seed ranges); each shape gets either one explicit spec (a
trajectory-MIP :class:`~agents.plan_library.PlanSpec` or a certified-set
:class:`~agents.plan_library.SearchSpec`) or the plan library's candidate MIP specs
(:data:`agents.plan_library.LIBRARY_SPECS` for library shapes,
:data:`~agents.plan_library.RANDOM_POLYGON_SPECS` otherwise), with N substituted. Candidates are run
in rounds: round k certifies spec k of every (shape, N) that no earlier spec certified (all specs
with ``all_specs``), each attempt one executor task.

Results go to the library directory in the format of :mod:`agents.corpus`: the driver writes every
finished task's record (and certificate) atomically as soon as it arrives, so a stopped build loses
only the tasks that were running. A rerun skips every attempt with a record (``retry_failed`` repeats
those that ended in ``error``, ``timeout`` or ``killed``; ``retry_not_certified`` also those the
search or MIP finished without a certificate, e.g. after a fix of the search or with a larger
budget, the new record replacing the old one) and every certified attempt whose certificate still
loads; a certificate is written only if the independent verifier CERTIFIED it and
it loads back with :func:`agents.plan_library.load_checked`.

With a warm-start model (:attr:`BuildOptions.warm_start`, a search spec only) every task's funnel tries
the model's transferred goal grasps first; the model travels with each task and its digest becomes part
of the spec, so of the plan key.
"""

from __future__ import annotations

import datetime as _dt
import math
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from agents import corpus
from agents.plan_library import (
    LIBRARY_SPECS,
    RANDOM_POLYGON_SPECS,
    PlanSpec,
    SearchSpec,
    load_checked,
    plan_key,
    spec_from_dict,
)
from certifier.errors import FormatError
from certifier.executor import OK, ExecutorConfig, Task, TaskResult, run_tasks
from certifier.geometry import Shape, shape_names
from certifier.geometry.shape import shape_digest
from certifier.jsonio import atomic_write

#: ``PREFIX:A..B[:REST]``: an inclusive range of seeds.
_RANGE = re.compile(r"^(?P<prefix>[A-Za-z]+):(?P<lo>\d+)\.\.(?P<hi>\d+)(?P<rest>(:.*)?)$")
#: Largest number of shapes one range may expand to.
MAX_RANGE = 1_000_000


def expand_shape_specs(specs: Sequence[str]) -> list[str]:
    """Expand seed ranges (``irregular:0..9`` -> ``irregular:0`` ... ``irregular:9``).

    Keeps the order and drops repeats.
    """
    out: list[str] = []
    for spec in specs:
        m = _RANGE.match(spec)
        if m is None:
            out.append(spec)
            continue
        lo, hi = int(m["lo"]), int(m["hi"])
        if hi < lo or hi - lo + 1 > MAX_RANGE:
            raise ValueError(f"bad seed range in {spec!r}: need A..B with A <= B "
                             f"and at most {MAX_RANGE} seeds")
        out += [f"{m['prefix']}:{k}{m['rest']}" for k in range(lo, hi + 1)]
    return list(dict.fromkeys(out))


def load_shape_spec(spec: str) -> Shape:
    """A library name, ``random:SEED[:N]``, ``irregular:SEED`` or a shape JSON file."""
    from scripts.common import load_shape

    return load_shape(spec)


def candidate_specs(shape_spec: str, n_fingers: int, explicit: PlanSpec | SearchSpec | None
                    ) -> tuple[PlanSpec | SearchSpec, ...]:
    """The specs tried for ``shape_spec`` with ``n_fingers`` fingers, in order."""
    if explicit is not None:
        return (replace(explicit, n_fingers=n_fingers),)
    lib = {n.lower(): n for n in shape_names()}.get(shape_spec.lower())
    specs = LIBRARY_SPECS[lib] if lib is not None else RANDOM_POLYGON_SPECS
    return tuple(dict.fromkeys(replace(s, n_fingers=n_fingers) for s in specs))


def spec_dict(spec: PlanSpec | SearchSpec) -> dict[str, Any]:
    """Every field of ``spec`` (budget included) tagged with its planner: what a task receives."""
    return {"planner": spec.planner, **asdict(spec)}


def certify_task(shape: dict[str, Any], spec: dict[str, Any],
                 warm_start: dict[str, Any] | None = None) -> dict[str, Any]:
    """The executor task: certify ``shape`` (a shape dict) with ``spec`` (the fields of a
    :class:`PlanSpec`, or of a :class:`SearchSpec` tagged ``planner: search``); ``warm_start``: the
    dict of the warm-start model a search spec names (it travels with the task, so a cluster's
    workers need no file of it).

    Returns ``{"certified", "reason", "seconds", "certificate", "search"}``, the certificate as JSON
    text only when the independent verifier CERTIFIED the plan; ``search`` (None for a MIP spec) is
    :func:`search_summary` of a certified-set search.
    """
    t0 = time.perf_counter()
    plan_spec = spec_from_dict(spec)
    if warm_start is None:
        res = plan_spec.build(Shape.from_dict(shape))
    else:
        from certifier.planners.warmstart import WarmStartModel

        res = plan_spec.build(Shape.from_dict(shape), warm_start=WarmStartModel.from_dict(warm_start))
    wall = time.perf_counter() - t0
    text = res.certificate.to_json() if res.certified else None
    return {"certified": bool(res.certified), "reason": str(res.reason), "seconds": float(res.seconds),
            "certificate": text, "search": search_summary(res, wall)}


#: Characters of a trial's failure reason kept in a record.
TRIAL_REASON_CHARS = 240


def search_summary(res: Any, wall_seconds: float) -> dict[str, Any] | None:
    """What a record keeps of a certified-set search (None for a result without trials).

    ``wall_seconds`` is the task's whole build (goal grasps and planner construction, which run
    before the search's clock starts, included); ``setup_seconds`` is that part, so the wall-clock
    time to the first verified certificate is ``setup_seconds`` plus the first certified trial's
    ``elapsed`` (``first_certificate_seconds``, None when none certified). Each trial keeps its
    candidate, whether it certified, its verification time, its ``elapsed`` since the search
    started, its set volume in m²·rad (certified), its reason (truncated), the verification limit
    that stopped it (``"time"``, ``"work"``, ``""``: none) and the work units it spent.
    """
    trials = getattr(res, "trials", None)
    if trials is None:
        return None
    setup = max(0.0, wall_seconds - float(res.seconds))
    first = next((t.elapsed for t in trials if t.size is not None), None)
    return {
        "satisfied": bool(getattr(res, "satisfied", False)) and bool(res.certified),
        "wall_seconds": round(wall_seconds, 3),
        "setup_seconds": round(setup, 3),
        "first_certificate_seconds": None if first is None else round(setup + first, 3),
        "trials": [
            {"candidate": t.candidate, "certified": t.size is not None, "seconds": round(t.seconds, 3),
             "elapsed": round(t.elapsed, 3), "volume": None if t.size is None else t.size.volume,
             "reason": " ".join(str(t.reason).split())[:TRIAL_REASON_CHARS],
             "limit": t.limit, "work": round(t.work, 1)}
            for t in trials
        ],
    }


@dataclass(frozen=True)
class Job:
    """One attempt: a shape (by its spec) with N fingers and one planning spec."""

    shape_spec: str
    shape: Shape
    n_fingers: int
    spec: PlanSpec | SearchSpec
    spec_index: int

    @property
    def key(self) -> str:
        """The plan key (content address of the result)."""
        return plan_key(self.shape, self.spec)


@dataclass(frozen=True)
class BuildOptions:
    """What to build: finger counts, one explicit spec or the candidates, rerun policy."""

    fingers: tuple[int, ...] = (4,)
    #: One spec for every shape (its n_fingers replaced); None: the plan library's candidates.
    spec: PlanSpec | SearchSpec | None = None
    all_specs: bool = False
    retry_failed: bool = False
    #: Also repeat attempts recorded as ``not_certified`` (the new record replaces the old one).
    retry_not_certified: bool = False
    #: Finger counts in the given order, each only for the shapes no earlier count certified (a
    #: corpus's "certified with N <= k" at the cost of the larger counts on the failures only).
    escalate: bool = False
    #: A :class:`~certifier.planners.warmstart.WarmStartModel` whose goal grasps the search's funnel
    #: tries first (needs a :class:`SearchSpec`; its digest becomes part of the plan key).
    warm_start: Any = None


@dataclass
class BuildReport:
    """What a build did: the records of the requested jobs, tasks run, attempts skipped."""

    records: list[dict[str, Any]] = field(default_factory=list)
    ran: int = 0
    skipped: int = 0

    def table(self) -> str:
        """The summary table (:func:`agents.corpus.summary_table`)."""
        return corpus.summary_table(self.records)




def set_sizes(cert: Any) -> dict[str, Any] | None:
    """θ range, inscribed box and volume of a certificate's certified initial set, and its figures
    against the irregular benchmark's request :data:`agents.corpus.BENCHMARK_REQUEST` (±x × ±y × ±θ):
    whether it contains it, the largest ±θ (degrees) held at ±x and the largest ±t (mm) held at ±θ
    (None: not even at θ = 0, resp. t = 0)."""
    from certifier.uncertainty import Uncertainty, max_rotation_at, max_translation_at

    s = cert.initial_set
    if s is None:
        return None
    lo, hi = s.theta_range
    box = s.inscribed_box
    req = corpus.BENCHMARK_REQUEST
    rot = max_rotation_at(s, req[0])
    trans = max_translation_at(s, req[2])
    return {
        "theta_range": [lo, hi],
        "theta_width_deg": math.degrees(hi - lo),
        "box_half_widths": None if box is None else list(box.half_widths),
        "volume": float(sum(max(sl.measure, 0.0) for sl in s.slices)),
        "contains_request": bool(Uncertainty(req).contained_in(s)),
        "theta_at_request_xy_deg": None if rot is None else math.degrees(rot),
        "xy_at_request_theta_mm": None if trans is None else trans * 1e3,
    }


def _record(job: Job, status: str, reason: str, seconds: float, attempts: int,
            cert_rel: str | None, sizes: dict[str, Any] | None,
            search: dict[str, Any] | None = None) -> dict[str, Any]:
    software = corpus.code_version()
    budget = job.spec.budget()
    return {
        "format": corpus.RECORD_FORMAT,
        "version": corpus.RECORD_VERSION,
        "key": job.key,
        "shape_spec": job.shape_spec,
        "shape_name": job.shape.name,
        "shape_digest": shape_digest(job.shape),
        "shape": job.shape.to_dict(),
        "n_fingers": job.n_fingers,
        "spec": job.spec.key_fields(),
        "budget": budget,
        "spec_index": job.spec_index,
        "status": status,
        "reason": reason,
        "seconds": round(float(seconds), 3),
        "attempts": attempts,
        "certificate": cert_rel,
        "set": sizes,
        "search": search,
        "finished_at": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "software": software,
    }


def _existing(root: Path, job: Job, retry_failed: bool, retry_not_certified: bool = False
              ) -> dict[str, Any] | None:
    """The stored record of ``job`` if it counts as done (see the module docstring), else None."""
    path = corpus.record_path(root, job.key)
    if not path.is_file():
        return None
    try:
        rec = corpus.read_record(path)
        if rec["status"] == corpus.CERTIFIED:
            load_checked(root / rec["certificate"], job.shape, job.spec)
    except FormatError:
        return None  # corrupt or missing certificate: redo the attempt
    if retry_failed and rec["status"] not in corpus.FINAL_STATUSES:
        return None
    if retry_not_certified and rec["status"] == corpus.NOT_CERTIFIED:
        return None
    return rec


def _store(root: Path, job: Job, result: TaskResult) -> dict[str, Any]:
    """Write the record (and certificate) of one finished task; returns the record."""
    if result.status != OK:
        rec = _record(job, result.status, result.reason, result.seconds, result.attempts, None, None)
    else:
        out = result.value
        if out.get("certified") and out.get("certificate"):
            dest = corpus.certificate_path(root, job.key)
            atomic_write(dest, out["certificate"] + "\n")
            try:
                cert = load_checked(dest, job.shape, job.spec)
            except FormatError as exc:
                dest.unlink(missing_ok=True)
                rec = _record(job, "error", f"certificate did not load back: {exc}", result.seconds,
                              result.attempts, None, None)
            else:
                rec = _record(job, corpus.CERTIFIED, out["reason"], out["seconds"], result.attempts,
                              str(dest.relative_to(root)), set_sizes(cert), out.get("search"))
        else:
            rec = _record(job, corpus.NOT_CERTIFIED, out["reason"], out["seconds"], result.attempts,
                          None, None, out.get("search"))
    corpus.write_record(root, rec)
    return rec


def build_library(
    shape_specs: Sequence[str],
    out: str | Path,
    options: BuildOptions = BuildOptions(),
    executor: ExecutorConfig | None = None,
    task_fn: Callable[[dict[str, Any], dict[str, Any]], dict[str, Any]] = certify_task,
    command: str | None = None,
    log_build: bool = True,
) -> BuildReport:
    """Build (or resume) the library in ``out``; see the module docstring. ``task_fn`` is the task body;
    ``command`` (the command line, if any) goes into the build log ``builds.jsonl``
    (:func:`agents.corpus.record_build`) with the options and the code commit (``log_build``: write
    that line; the finger counts of an escalating build are its parts and log nothing)."""
    root = Path(out)
    executor = executor or ExecutorConfig()
    specs = expand_shape_specs(shape_specs)
    if not specs:
        raise ValueError("no shapes given")
    if not options.fingers or any(n < 2 for n in options.fingers):
        raise ValueError(f"finger counts must be integers >= 2, got {list(options.fingers)}")
    warm = options.warm_start
    if warm is not None:
        if not isinstance(options.spec, SearchSpec):
            raise ValueError("a warm start needs the certified-set search (a SearchSpec), "
                             "not the trajectory MIP's specs")
        options = replace(options, spec=replace(options.spec, warm_start=warm.digest()))
    shapes = {s: load_shape_spec(s) for s in specs}
    if log_build:
        corpus.record_build(root, {
            "command": command,
            "shape_specs": list(shape_specs),
            "fingers": list(options.fingers),
            "spec": None if options.spec is None else spec_dict(options.spec),
            "all_specs": options.all_specs,
            "retry_failed": options.retry_failed,
            "retry_not_certified": options.retry_not_certified,
            "escalate": options.escalate,
            "warm_start": None if warm is None else {"digest": warm.digest(),
                                                     "exemplars": len(warm.exemplars)},
            "executor": {"backend": executor.backend, "workers": executor.workers,
                         "task_time_limit": executor.time_limit},
        })
    if options.escalate and len(options.fingers) > 1:
        report = BuildReport()
        todo_specs = list(specs)
        for n in options.fingers:
            if not todo_specs:
                break
            part = build_library(todo_specs, root, replace(options, fingers=(n,), escalate=False),
                                 executor, task_fn, command, log_build=False)
            report.records += part.records
            report.ran += part.ran
            report.skipped += part.skipped
            certified = {r["shape_spec"] for r in part.records if r["status"] == corpus.CERTIFIED}
            todo_specs = [x for x in todo_specs if x not in certified]
        return report
    groups = {(s, n): candidate_specs(s, n, options.spec) for s in specs for n in options.fingers}
    report = BuildReport()
    done: dict[tuple[str, int], list[dict[str, Any]]] = {g: [] for g in groups}
    rounds = max(len(v) for v in groups.values())
    for k in range(rounds):
        todo: dict[str, list[Job]] = {}
        for (s, n), cands in groups.items():
            if k >= len(cands):
                continue
            if not options.all_specs and any(r["status"] == corpus.CERTIFIED for r in done[(s, n)]):
                continue
            job = Job(s, shapes[s], n, cands[k], k)
            rec = _existing(root, job, options.retry_failed, options.retry_not_certified)
            if rec is not None:
                done[(s, n)].append(rec)
                report.skipped += 1
            else:
                todo.setdefault(job.key, []).append(job)
        if not todo:
            continue
        extra = () if warm is None else (warm.to_dict(),)
        tasks = [Task(key, task_fn, (jobs[0].shape.to_dict(), spec_dict(jobs[0].spec), *extra))
                 for key, jobs in todo.items()]
        desc = "library build" + (f" (spec {k + 1}/{rounds})" if rounds > 1 else "")
        for result in run_tasks(tasks, replace(executor, desc=desc)):
            jobs = todo[result.key]
            rec = _store(root, jobs[0], result)
            for job in jobs:  # two specs naming the same geometry share the attempt
                done[(job.shape_spec, job.n_fingers)].append(rec)
            report.ran += 1
    report.records = [r for g in groups for r in done[g]]
    corpus.write_index(root)
    return report
