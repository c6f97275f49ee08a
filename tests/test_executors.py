"""Executors return the same results in job order; the process pool ships its context once per
worker, limits BLAS, and survives (bounded) worker deaths without hanging."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import joblib
import pytest
from threadpoolctl import threadpool_info

from eant2.executors import (
    EXECUTORS,
    ExecutionParams,
    JobError,
    ProcessExecutor,
    SerialExecutor,
    WorkerFaultError,
    make_executor,
)

pytestmark = pytest.mark.timeout(120)


def affine(context: dict[str, int], job: int) -> int:
    return context["scale"] * job + context["offset"]


def where(context: object, job: int) -> tuple[int, int, int]:
    """(pid, id of the context object, largest BLAS thread count) seen by the worker."""
    threads = max((lib["num_threads"] for lib in threadpool_info()), default=1)
    time.sleep(0.02)
    return os.getpid(), id(context), threads


def fail_on_three(context: object, job: int) -> int:
    if job == 3:
        raise ArithmeticError("three is not allowed")
    return job


def time_out_on_three(context: object, job: int) -> int:
    if job == 3:
        raise TimeoutError("the job's own timeout")
    return job


def die_on_three(context: object, job: int) -> int:
    if job == 3:
        os.kill(os.getpid(), signal.SIGKILL)
    return job


def die_once(context: Path, job: int) -> int:
    """Kill the own worker the first time job 2 runs (the marker file remembers it)."""
    marker = context / "died"
    if job == 2 and not marker.exists():
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return 10 * job


def sleep_job(context: float, job: int) -> int:
    time.sleep(context)
    return job * job


def gated_job(folder: str, job: int) -> int:
    """Job 0 leaves ``started-<its worker's pid>`` in ``folder`` and waits there until the file
    ``release`` exists (at most 60 s): a worker that is certainly in the middle of a job."""
    if job == 0:
        root = Path(folder)
        (root / f"started-{os.getpid()}").touch()
        deadline = time.monotonic() + 60
        while not (root / "release").exists() and time.monotonic() < deadline:
            time.sleep(0.01)
    return job * job


CONTEXT = {"scale": 3, "offset": 1}


def test_serial_and_processes_agree_in_job_order() -> None:
    jobs = list(range(17))
    expected = [3 * j + 1 for j in jobs]
    serial = make_executor("serial", affine, CONTEXT)
    processes = make_executor("processes", affine, CONTEXT, n_workers=2)
    try:
        assert serial.map(jobs) == expected
        assert processes.map(jobs) == expected
        assert processes.map(jobs[::-1]) == expected[::-1]  # the pool is reused
    finally:
        processes.close()


def test_context_shipped_once_per_worker_and_one_blas_thread() -> None:
    executor = ProcessExecutor(where, CONTEXT, n_workers=2)
    try:
        seen = executor.map(list(range(12))) + executor.map(list(range(6)))
    finally:
        executor.close()
    by_worker: dict[int, set[int]] = {}
    for pid, context_id, threads in seen:
        by_worker.setdefault(pid, set()).add(context_id)
        assert threads == 1
    assert os.getpid() not in by_worker
    assert 1 <= len(by_worker) <= 2
    assert all(len(ids) == 1 for ids in by_worker.values())  # one context object per worker


@pytest.mark.parametrize("kind", ["serial", "processes"])
def test_a_job_exception_fails_at_once_naming_the_job(kind: str) -> None:
    executor = make_executor(
        kind, fail_on_three, None, n_workers=2, describe=lambda j: f"job number {j}"
    )
    try:
        with pytest.raises(JobError, match=r"job number 3 failed: ArithmeticError\('three"):
            executor.map(list(range(6)))
    finally:
        executor.close()


def interrupted_on_two(context: object, job: int) -> int:
    from pipelines.signals import Interrupted

    if job == 2:  # what the run's signal handler raises in this process's main thread
        raise Interrupted(signal.SIGINT)
    return job


def test_a_signal_passes_the_serial_executor_unwrapped() -> None:
    """A stop is not a job's error: it reaches the run loop, which saves and ends KILLED.

    The paper sweep found it: wrapped in JobError, a stopped EANT2 run ended FAILED."""
    from pipelines.signals import Interrupted

    assert not issubclass(Interrupted, Exception)  # no ``except Exception`` catches it
    executor = make_executor("serial", interrupted_on_two, None)
    with pytest.raises(Interrupted) as raised:
        executor.map([0, 1, 2, 3])
    assert raised.value.signum == signal.SIGINT


def test_a_timeout_raised_by_the_job_itself_is_its_error_not_a_hang() -> None:
    executor = ProcessExecutor(
        time_out_on_three, None, n_workers=2, job_timeout=30.0, describe=lambda j: f"job {j}"
    )
    try:
        with pytest.raises(JobError, match=r"^job 3 failed: TimeoutError\("):
            executor.map(list(range(6)))
    finally:
        executor.close()
    assert executor.restarts == 0


def test_a_job_that_keeps_killing_its_worker_fails_the_run_with_its_name() -> None:
    executor = ProcessExecutor(
        die_on_three, None, n_workers=2, max_retries=2, describe=lambda j: f"job number {j}"
    )
    started = time.monotonic()
    try:
        with pytest.raises(
            WorkerFaultError, match=r"job number 3: its worker process died 3 times"
        ):
            executor.map(list(range(6)))
        assert executor.map([0, 1]) == [0, 1]  # the executor is usable afterwards
    finally:
        executor.close()
    assert time.monotonic() - started < 60


def die_on_three_others_slow(context: object, job: int) -> int:
    if job == 3:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.5)  # still running when job 3 takes the pool down
    return job


def test_a_neighbour_of_a_dying_job_is_never_blamed() -> None:
    """Both in-flight jobs fail with the broken pool; only the one that dies alone is named."""
    executor = ProcessExecutor(
        die_on_three_others_slow, None, n_workers=2, max_retries=0, describe=lambda j: f"job {j}"
    )
    try:
        with pytest.raises(WorkerFaultError, match=r"^job 3: its worker process died 1 times"):
            executor.map([3, 4])
        assert executor.map([4, 5]) == [4, 5]
    finally:
        executor.close()


def test_a_worker_that_dies_once_is_retried(tmp_path: Path) -> None:
    executor = ProcessExecutor(die_once, tmp_path, n_workers=2, max_retries=1)
    try:
        assert executor.map(list(range(8))) == [10 * j for j in range(8)]
    finally:
        executor.close()
    assert executor.restarts == 1 and (tmp_path / "died").exists()


def test_a_worker_killed_from_outside_mid_job_is_replaced(tmp_path: Path) -> None:
    # the worker is killed while it holds job 0 (not while it starts up, which a loaded
    # machine makes slow: pebble replaces an idle worker silently, and nothing is lost)
    executor = ProcessExecutor(gated_job, str(tmp_path), n_workers=2, max_retries=2)
    jobs = list(range(10))
    results: list[Any] = []
    runner = threading.Thread(target=lambda: results.append(executor.map(jobs)))
    try:
        runner.start()
        deadline = time.monotonic() + 60
        while not (started := list(tmp_path.glob("started-*"))) and time.monotonic() < deadline:
            time.sleep(0.01)
        (marker,) = started
        pid = int(marker.name.removeprefix("started-"))
        assert pid in executor.worker_pids()
        os.kill(pid, signal.SIGKILL)
        (tmp_path / "release").touch()  # for job 0's second attempt
        runner.join(timeout=60)
    finally:
        executor.close()
    assert not runner.is_alive()
    assert results == [[j * j for j in jobs]]
    assert executor.restarts == 1


def test_unknown_executor_and_missing_ray_are_clear(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(
        ValueError, match="executor 'dask' unknown; allowed: serial, processes, ray"
    ):
        make_executor("dask", affine, CONTEXT)
    with pytest.raises(ValueError, match="n_workers must be >= 1, got 0"):
        make_executor("processes", affine, CONTEXT, n_workers=0)
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ImportError, match=r"executor 'ray' needs Ray.*pip install 'eant2\[ray\]'"):
        make_executor("ray", affine, CONTEXT)


def _pool_inside_a_joblib_worker(start_method: str) -> tuple[str | None, list[int]]:
    """What a job of ``hydra/launcher=joblib`` does: start a process pool in a loky worker."""
    import multiprocessing

    # A fresh loky worker's default; a reused one may have been reset by an earlier job.
    multiprocessing.set_start_method("loky", force=True)
    before = multiprocessing.get_start_method(allow_none=True)
    executor = ProcessExecutor(affine, CONTEXT, n_workers=1, start_method=start_method)
    try:
        return before, executor.map([1, 2])
    finally:
        executor.close()


@pytest.mark.parametrize("start_method", ["forkserver", "spawn"])
def test_process_pools_start_inside_a_joblib_worker(start_method: str) -> None:
    done = joblib.Parallel(n_jobs=2, backend="loky")(  # n_jobs=1 would run in this process
        [joblib.delayed(_pool_inside_a_joblib_worker)(start_method) for _ in range(2)]
    )
    for before, results in done:
        assert before == "loky"  # the trap: a child would try to restore this start method
        assert results == [affine(CONTEXT, 1), affine(CONTEXT, 2)]


def hang_on_three(context: Path, job: int) -> int:
    """Job 3 hangs on its first ``context / 'hangs'`` attempts (a marker file per attempt)."""
    if job == 3:
        marker = context / f"attempt-{len(list(context.glob('attempt-*')))}"
        marker.touch()
        if len(list(context.glob("attempt-*"))) <= int((context / "hangs").read_text()):
            time.sleep(3600)
    time.sleep(0.3)
    return job


@pytest.mark.parametrize("hangs", [1, 5])
@pytest.mark.slow
def test_a_hung_job_is_killed_after_its_timeout_and_retried(tmp_path: Path, hangs: int) -> None:
    (tmp_path / "hangs").write_text(str(hangs))
    # Jobs take 0.3 s; the timeout is generous because a retried job's timer includes the start-up
    # of the fresh workers, seconds on a loaded 2-core machine.
    timeout = 5.0
    executor = ProcessExecutor(
        hang_on_three,
        tmp_path,
        n_workers=2,
        max_retries=1,
        job_timeout=timeout,
        describe=lambda j: f"job {j}",
    )
    try:
        assert executor.map([0, 1]) == [0, 1]  # the workers are up before the clock starts
        started = time.monotonic()
        if hangs == 1:  # hangs once, then finishes: the run goes on, nobody else pays
            assert executor.map(list(range(6))) == list(range(6))
            assert executor.restarts == 1
        else:  # hangs every time: named after max_retries + 1 timeouts
            with pytest.raises(
                WorkerFaultError,
                match=rf"^job 3: did not finish within job_timeout={timeout} s 2 times",
            ):
                executor.map(list(range(6)))
        elapsed = time.monotonic() - started
        assert executor.map([7, 8]) == [7, 8]  # usable afterwards
    finally:
        executor.close()
    timeouts = 1 if hangs == 1 else 2
    assert timeouts * timeout <= elapsed < timeouts * timeout + 60  # killed at its time, no hang


def test_a_job_timeout_is_refused_where_it_can_not_act() -> None:
    with pytest.raises(ValueError, match="job_timeout applies to the processes executor only"):
        make_executor("serial", affine, CONTEXT, job_timeout=5.0)
    with pytest.raises(ValueError, match="job_timeout must be None or > 0 seconds"):
        ProcessExecutor(affine, CONTEXT, n_workers=1, job_timeout=0.0)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("executor", "threads", "executor must be one of serial, processes, ray; got 'threads'"),
        ("n_workers", 0, "n_workers must be an integer >= 1, got 0"),
        ("n_workers", True, "n_workers must be an integer >= 1, got True"),
        ("max_job_retries", -1, "max_job_retries must be an integer >= 0"),
        ("job_timeout_seconds", 0.0, "job_timeout_seconds must be a finite number > 0"),
        ("job_timeout_seconds", float("inf"), "job_timeout_seconds must be a finite number > 0"),
        (
            "job_timeout_seconds",
            60.0,
            "job_timeout_seconds applies to executor=processes only, got executor='serial'",
        ),
        ("ray_address", 6379, "ray_address must be None or a string, got 6379"),
    ],
)
def test_bad_execution_settings_name_the_field(field: str, value: Any, match: str) -> None:
    with pytest.raises(ValueError, match=rf"^ExecutionParams\.{match}") as info:
        ExecutionParams(**{field: value})
    assert "\n" not in str(info.value)


def test_execution_params_build_the_executor_they_name() -> None:
    assert ExecutionParams().executor == EXECUTORS[0] == "serial"
    serial = ExecutionParams().build(affine, CONTEXT)
    assert isinstance(serial, SerialExecutor) and serial.map([1, 2]) == [4, 7]
    settings = ExecutionParams("processes", n_workers=1, max_job_retries=0, job_timeout_seconds=9)
    pool = settings.build(affine, CONTEXT)
    assert isinstance(pool, ProcessExecutor)
    assert (pool.n_workers, pool.max_retries, pool.job_timeout) == (1, 0, 9)
    assert pool.worker_pids() == ()  # building one starts no process
    pool.close()
