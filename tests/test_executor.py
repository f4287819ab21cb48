"""certifier.executor, local process-pool backend: results, failures, time-outs, killed workers."""

from __future__ import annotations

import executor_tasks as T
import pytest

from certifier.executor import ERROR, KILLED, OK, TIMEOUT, ExecutorConfig, ExecutorError, Task, run_tasks


def _run(tasks, **kw):
    cfg = ExecutorConfig(progress=False, **kw)
    return {r.key: r for r in run_tasks(tasks, cfg)}


def test_results_of_every_task_are_returned():
    out = _run([Task(f"t{i}", T.square, (i,)) for i in range(6)], workers=2)
    assert {k: r.value for k, r in out.items()} == {f"t{i}": i * i for i in range(6)}
    assert all(r.status == OK and r.attempts == 1 and r.reason == "" for r in out.values())


def test_raise_timeout_and_killed_worker_are_recorded_and_the_rest_finish(tmp_path):
    tasks = [
        Task("ok", T.square, (3,)),
        Task("raises", T.fail, ("boom",)),
        Task("slow", T.sleep, (600,)),
        Task("dies", T.die),
        Task("dies-once", T.die_once, (str(tmp_path / "marker"),)),
        Task("after", T.sleep, (0.01,)),
    ]
    # a limit far above a worker's start-up on a loaded machine (at 8 s a replacement worker that
    # had not yet started the dying task was timed out under a load of 10)
    out = _run(tasks, workers=2, time_limit=20.0)
    assert set(out) == {t.key for t in tasks}
    assert out["ok"].value == 9 and out["after"].status == OK
    assert out["raises"].status == ERROR and out["raises"].reason == "ValueError: boom"
    assert out["slow"].status == TIMEOUT and "time limit of 20 s" in out["slow"].reason
    assert out["dies"].status == KILLED and out["dies"].attempts == 2 and "worker died" in out["dies"].reason
    assert out["dies-once"].status == OK and out["dies-once"].value == "survived"
    assert out["dies-once"].attempts == 2  # retried once after its worker was killed


def test_no_retry_when_kill_retries_is_zero(tmp_path):
    out = _run([Task("x", T.die_once, (str(tmp_path / "m"),))], workers=1, kill_retries=0)
    assert out["x"].status == KILLED and out["x"].attempts == 1, out["x"].reason


class _BreakingPool:
    """A stand-in for pebble's pool whose first ``breaks`` scheduled tasks are aborted with
    ``BrokenProcessPool`` (what pebble does when a worker dies before it records the task)."""

    made: list[_BreakingPool] = []
    breaks = 1

    def __init__(self, **_: object) -> None:
        self.stopped = False
        _BreakingPool.made.append(self)

    def schedule(self, fn, args=(), kwargs=None, timeout=None):  # noqa: ANN001, ANN201 - pebble's API
        from concurrent.futures import Future
        from concurrent.futures.process import BrokenProcessPool

        fut: Future = Future()
        if _BreakingPool.breaks > 0:
            _BreakingPool.breaks -= 1
            fut.set_exception(BrokenProcessPool("All workers expired"))
        else:
            fut.set_result(fn(*args, **(kwargs or {})))
        return fut

    def stop(self) -> None:
        self.stopped = True

    def close(self) -> None:
        pass

    def join(self) -> None:
        pass


@pytest.mark.parametrize("retries", [0, 1])
def test_a_broken_pool_is_replaced_and_its_aborted_tasks_count_as_worker_deaths(monkeypatch, retries):
    import pebble

    monkeypatch.setattr(pebble, "ProcessPool", _BreakingPool)
    _BreakingPool.made, _BreakingPool.breaks = [], 1
    out = _run([Task("a", T.square, (2,)), Task("b", T.square, (3,))], workers=2, kill_retries=retries)
    assert out["b"].status == OK and out["b"].value == 9 and out["b"].attempts == 1
    if retries:  # "a" ran again in a fresh pool
        assert out["a"].status == OK and out["a"].value == 4 and out["a"].attempts == 2
    else:
        assert out["a"].status == KILLED and "worker pool broken" in out["a"].reason
    assert len(_BreakingPool.made) == 2 and _BreakingPool.made[0].stopped


@pytest.mark.parametrize("kwargs, message", [
    ({"backend": "spark"}, "unknown backend"),
    ({"workers": 0}, "positive integer"),
    ({"time_limit": -1.0}, "positive number"),
    ({"address": "auto"}, "needs --backend ray"),
])
def test_bad_configuration_is_a_clear_error(kwargs, message):
    with pytest.raises(ExecutorError, match=message):
        ExecutorConfig(**kwargs)


def test_duplicate_keys_are_refused():
    with pytest.raises(ExecutorError, match="unique"):
        list(run_tasks([Task("a", T.square, (1,)), Task("a", T.square, (2,))],
                       ExecutorConfig(progress=False)))


def test_an_unreachable_ray_head_is_a_clear_error_not_a_hang():
    from certifier.executor import _check_reachable

    with pytest.raises(ExecutorError, match="cannot reach a Ray head at 127.0.0.1:9"):
        _check_reachable("127.0.0.1:9")  # the discard port: nothing listens
    _check_reachable("auto")  # left to ray.init
