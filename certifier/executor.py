"""One executor for the heavy, embarrassingly parallel jobs: a local process pool or Ray.

Submit a list of :class:`Task` (a picklable top-level function with its arguments) and iterate over
:class:`TaskResult` as the tasks finish (:func:`run_tasks`). Every task ends in exactly one result:

* ``ok`` with the function's return value;
* ``error`` when the function raised (the reason names the exception and its message);
* ``timeout`` when it ran longer than the per-task time limit (its worker process is killed);
* ``killed`` when its worker process died twice (a worker that dies, e.g. by a signal or the
  out-of-memory killer, has its task retried ``kill_retries`` times, once by default; a worker
  that dies before the pool recorded its task breaks pebble's pool, which aborts every pending
  task: the pool is replaced and each aborted task counts as a worker death of its own).

Backends (:class:`ExecutorConfig`):

* ``local`` (default): a pool of ``workers`` processes started with the ``spawn`` method (safe with
  threaded solvers), via :mod:`pebble`, which kills the worker of a task that exceeds its time limit
  (measured from the moment the task starts in its worker) and replaces dead workers.
* ``ray``: Ray tasks (``pip install -e ".[ray]"``). ``address`` ``None`` starts a local Ray instance
  with ``workers`` CPUs (or reuses the one this process already initialised); ``"auto"`` or
  ``"HOST:PORT"`` connects to a running cluster, whose nodes must have this package installed. At
  most ``workers`` tasks (default: the cluster's CPU count) are in flight; a task's time limit is
  measured from the moment it starts in its worker (it reports the start before running), and a
  task past its limit is cancelled with ``force=True``, which kills its worker.

Results carry the task's ``seconds``: its run time in the worker when it returned or raised, the
limit when it timed out, the wall time since its last submission when its worker died.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import re
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, field
from typing import Any

#: Accepted backend names.
BACKENDS = ("local", "ray")
#: Result statuses.
OK, ERROR, TIMEOUT, KILLED = "ok", "error", "timeout", "killed"
STATUSES = (OK, ERROR, TIMEOUT, KILLED)
#: Start method of the local pool's worker processes.
START_METHOD = "spawn"
#: Longest failure reason kept (characters).
MAX_REASON = 500
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


class ExecutorError(ValueError):
    """Bad executor configuration or an unavailable backend (one-line message)."""


@dataclass(frozen=True)
class ExecutorConfig:
    """How to run a batch: backend, parallelism, per-task time limit, retries, progress bar."""

    backend: str = "local"
    #: Worker processes (local) or tasks in flight (ray; None: the cluster's CPU count).
    workers: int | None = 1
    #: Ray only: None (a local instance), "auto" or "HOST:PORT".
    address: str | None = None
    #: Per-task wall-clock limit in seconds (None: no limit).
    time_limit: float | None = None
    #: How often a task whose worker died is submitted again.
    kill_retries: int = 1
    progress: bool = True
    desc: str = "tasks"

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ExecutorError(f"unknown backend {self.backend!r}; choose one of {', '.join(BACKENDS)}")
        if self.workers is not None and (
            isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1
        ):
            raise ExecutorError(f"workers must be a positive integer, got {self.workers!r}")
        if self.backend == "local" and self.workers is None:
            raise ExecutorError("the local backend needs a number of workers")
        if self.address is not None and self.backend != "ray":
            raise ExecutorError("--address needs --backend ray")
        if self.time_limit is not None and not (self.time_limit > 0 and math.isfinite(self.time_limit)):
            raise ExecutorError(f"the per-task time limit must be a positive number of seconds, "
                                f"got {self.time_limit!r}")
        if self.kill_retries < 0:
            raise ExecutorError(f"kill_retries must be >= 0, got {self.kill_retries!r}")


@dataclass(frozen=True)
class Task:
    """One unit of work: ``fn(*args, **kwargs)``; ``fn`` must be importable (a module-level function)."""

    key: str
    fn: Callable[..., Any]
    args: tuple = ()
    kwargs: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class TaskResult:
    """How one task ended (see the module docstring for the statuses)."""

    key: str
    status: str
    value: Any = None
    reason: str = ""
    seconds: float = 0.0
    attempts: int = 1

    @property
    def ok(self) -> bool:
        """Whether the function returned."""
        return self.status == OK


def _timed_call(fn: Callable[..., Any], args: tuple, kwargs: dict) -> tuple[str, Any, float]:
    """Run ``fn`` in the worker: ``("ok", value, seconds)`` or ``("error", reason, seconds)``."""
    t0 = time.perf_counter()
    try:
        value = fn(*args, **kwargs)
    except Exception as exc:  # the task's own failure, reported, never raised across the boundary
        return ERROR, _describe(exc), time.perf_counter() - t0
    return OK, value, time.perf_counter() - t0


def _describe(exc: BaseException) -> str:
    """``"ExceptionType: message"`` on one line (terminal colour codes removed, at most 500 characters)."""
    text = " ".join(_ANSI.sub("", str(exc)).split())
    if len(text) > MAX_REASON:
        text = text[: MAX_REASON - 3] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _finished(task: Task, outcome: tuple[str, Any, float], attempts: int) -> TaskResult:
    status, payload, secs = outcome
    if status == OK:
        return TaskResult(task.key, OK, payload, "", secs, attempts)
    return TaskResult(task.key, ERROR, None, payload, secs, attempts)


def _timed_out(task: Task, limit: float, attempts: int) -> TaskResult:
    return TaskResult(task.key, TIMEOUT, None, f"time limit of {limit:g} s exceeded (worker killed)",
                      limit, attempts)


def _killed(task: Task, why: str, secs: float, attempts: int) -> TaskResult:
    return TaskResult(task.key, KILLED, None, f"worker died ({why}) on all {attempts} attempt(s)",
                      secs, attempts)


def run_tasks(tasks: Sequence[Task], config: ExecutorConfig = ExecutorConfig()) -> Iterator[TaskResult]:
    """Run ``tasks`` with ``config``; yield one :class:`TaskResult` per task as it finishes.

    Keys must be unique. A tqdm bar (with ETA) counts finished tasks and shows the failures so far.
    Stopping the iteration early (or Ctrl-C) stops the workers; finished results were already yielded.
    """
    from tqdm import tqdm

    tasks = list(tasks)
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise ExecutorError("task keys must be unique")
    runner = _run_local if config.backend == "local" else _run_ray
    failed = 0
    with tqdm(total=len(tasks), desc=config.desc, unit="task", disable=not config.progress,
              dynamic_ncols=True) as bar:
        for result in runner(tasks, config):
            failed += not result.ok
            bar.update(1)
            if failed:
                bar.set_postfix_str(f"{failed} failed")
            yield result


def _run_local(tasks: list[Task], config: ExecutorConfig) -> Iterator[TaskResult]:
    """The pebble process-pool backend.

    A worker that dies while its task runs expires that task (``ProcessExpired``). One that dies
    before the pool has recorded which task it took (a race under load) breaks the whole pool
    (``BrokenProcessPool``: every pending task is aborted): then a fresh pool takes the aborted
    tasks, each as a worker death of its own (retried up to ``kill_retries`` times).
    """
    from concurrent.futures.process import BrokenProcessPool

    from pebble import ProcessExpired, ProcessPool

    if not tasks:
        return
    workers = min(int(config.workers or 1), len(tasks))

    def new_pool() -> Any:
        return ProcessPool(max_workers=workers, context=multiprocessing.get_context(START_METHOD))

    pool = new_pool()
    pending: dict[Any, tuple[Task, int, float]] = {}

    def submit(task: Task, attempt: int) -> None:
        fut = pool.schedule(_timed_call, args=(task.fn, tuple(task.args), dict(task.kwargs)),
                            timeout=config.time_limit)
        pending[fut] = (task, attempt, time.perf_counter())

    def died(task: Task, attempt: int, t0: float, why: str) -> TaskResult | None:
        """Resubmit a task whose worker died, or its ``killed`` result once out of retries."""
        if attempt <= config.kill_retries:
            submit(task, attempt + 1)
            return None
        return _killed(task, why, time.perf_counter() - t0, attempt)

    def settle(futures: Any, aborted: list[tuple[Task, int, float]],
               broken: bool = False) -> Iterator[TaskResult]:
        """The results of finished futures; the tasks a broken pool aborted go to ``aborted`` (and,
        once the pool is ``broken``, those whose worker died: they are resubmitted to the next)."""
        for fut in futures:
            task, attempt, t0 = pending.pop(fut)
            try:
                outcome = fut.result()
            except TimeoutError:
                yield _timed_out(task, float(config.time_limit or 0.0), attempt)
            except ProcessExpired as exc:
                if broken:
                    aborted.append((task, attempt, t0))
                    continue
                result = died(task, attempt, t0, f"exit code {exc.exitcode}")
                if result is not None:
                    yield result
            except BrokenProcessPool:
                aborted.append((task, attempt, t0))
            except Exception as exc:  # e.g. an argument or a result that cannot be pickled
                yield TaskResult(task.key, ERROR, None, _describe(exc), time.perf_counter() - t0, attempt)
            else:
                yield _finished(task, outcome, attempt)

    try:
        for t in tasks:
            submit(t, 1)
        while pending:
            aborted: list[tuple[Task, int, float]] = []
            done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            yield from settle(done, aborted)
            if aborted:  # the pool is broken and aborts every other pending task too
                done, _ = wait(list(pending))
                yield from settle(done, aborted, broken=True)
                pool.stop()
                pool.join()
                pool = new_pool()
                why = "worker pool broken: a worker died before the pool recorded its task"
                for task, attempt, t0 in aborted:
                    result = died(task, attempt, t0, why)
                    if result is not None:
                        yield result
        pool.close()
    finally:
        if pending:
            pool.stop()
        pool.join()


def ray_module() -> Any:
    """The ``ray`` module, or :class:`ExecutorError` saying how to install it."""
    try:
        import ray
    except ImportError as exc:
        raise ExecutorError('the ray backend needs Ray: pip install -e ".[ray]"') from exc
    return ray


#: ``ray.init`` options: no dashboard, worker output not echoed (it would break the progress bar).
_QUIET_RAY: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "logging_level": "WARNING"}


def local_ray_options(num_cpus: int) -> dict[str, Any]:
    """``ray.init`` keyword arguments of a local instance with ``num_cpus`` CPUs.

    Its workers import from this process's module path (on a cluster the nodes install the package).
    """
    path = os.pathsep.join(p for p in sys.path if p)
    return {**_QUIET_RAY, "num_cpus": int(num_cpus), "runtime_env": {"env_vars": {"PYTHONPATH": path}}}


#: Seconds to wait for a TCP connection to a ``HOST:PORT`` Ray address before giving up.
CONNECT_TIMEOUT = 10.0


def _check_reachable(address: str) -> None:
    """For ``HOST:PORT``: fail fast with :class:`ExecutorError` when nothing listens there.

    (``ray.init`` itself keeps retrying an unreachable head for minutes.)
    """
    import socket

    host, sep, port = address.rpartition(":")
    if not sep or "/" in address or not port.isdigit():
        return  # "auto", "ray://..." and other forms: left to ray.init
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT).close()
    except OSError as exc:
        raise ExecutorError(f"cannot reach a Ray head at {address}: {_describe(exc)}; start one with "
                            "'ray start --head' or check the address") from exc


def _ray_init(ray: Any, config: ExecutorConfig) -> bool:
    """Connect to or start Ray unless already initialised; True when this call started it."""
    if ray.is_initialized():
        return False
    if config.address is None:
        kwargs = local_ray_options(config.workers or os.cpu_count() or 1)
    else:
        _check_reachable(config.address)
        kwargs = {**_QUIET_RAY, "address": config.address}
    try:
        ray.init(**kwargs)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise ExecutorError(f"cannot start or reach Ray at {config.address or 'a local instance'}: "
                            f"{_describe(exc)}") from exc
    return True


STARTED = "started"


def _streamed_call(fn: Callable[..., Any], args: tuple, kwargs: dict) -> Iterator[Any]:
    """The Ray task body: first a start marker (the driver starts the task's clock), then the outcome."""
    yield STARTED
    yield _timed_call(fn, args, kwargs)


def _run_ray(tasks: list[Task], config: ExecutorConfig) -> Iterator[TaskResult]:
    """The Ray backend (at most ``workers`` tasks in flight; cancellation kills a timed-out worker)."""
    ray = ray_module()
    from ray import exceptions as rex

    if not tasks:
        return
    started = _ray_init(ray, config)
    cap = config.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
    remote = ray.remote(num_returns="streaming", max_retries=0)(_streamed_call)
    queue: deque[tuple[Task, int]] = deque((t, 1) for t in tasks)
    #: generator -> (task, attempt, submitted at, started at or None)
    running: dict[Any, tuple[Task, int, float, float | None]] = {}
    limit = config.time_limit
    crashed = (rex.WorkerCrashedError, rex.NodeDiedError, rex.OutOfMemoryError, rex.LocalRayletDiedError)
    try:
        while queue or running:
            while queue and len(running) < cap:
                task, attempt = queue.popleft()
                gen = remote.remote(task.fn, tuple(task.args), dict(task.kwargs))
                running[gen] = (task, attempt, time.perf_counter(), None)
            wait_for = None
            clocks = [t1 for *_, t1 in running.values() if t1 is not None]
            if limit is not None and clocks:
                wait_for = max(0.0, min(clocks) + limit - time.perf_counter())
            ready, _ = ray.wait(list(running), num_returns=1, timeout=wait_for)
            for gen in ready:
                task, attempt, t0, t1 = running.pop(gen)
                try:
                    item = ray.get(next(gen))
                except crashed as exc:
                    if attempt <= config.kill_retries:
                        queue.appendleft((task, attempt + 1))
                    else:
                        yield _killed(task, type(exc).__name__, time.perf_counter() - t0, attempt)
                except (rex.RayError, StopIteration) as exc:
                    yield TaskResult(task.key, ERROR, None, _describe(exc), time.perf_counter() - t0, attempt)
                else:
                    if item == STARTED:
                        running[gen] = (task, attempt, t0, time.perf_counter())
                    else:
                        yield _finished(task, item, attempt)
            if limit is not None:
                now = time.perf_counter()
                for gen in [g for g, (*_, t1) in running.items() if t1 is not None and now - t1 > limit]:
                    task, attempt, _, _ = running.pop(gen)
                    ray.cancel(gen, force=True)
                    yield _timed_out(task, limit, attempt)
    finally:
        for gen in running:
            ray.cancel(gen, force=True)
        if started:
            ray.shutdown()
