"""Executors for the independent CMA-ES jobs of a generation (DESIGN.md, "EANT2"; issue 8).

Every job of a generation (one CMA-ES run of one child) is independent and carries its own
seed, so its result depends only on the job: the executor only decides where it runs, and
results are identical whichever one is used. An executor is built once per run with the job
function ``fn(context, job) -> result`` and the *context* (the task, i.e. the training data),
and reused across generations:

- ``serial``: in this process;
- ``processes``: a local pool (``concurrent.futures.ProcessPoolExecutor``, ``forkserver``
  start method so no thread state of the parent is forked). The context is shipped once per
  worker through the pool's initializer, which also limits BLAS to one thread (threadpoolctl)
  and leaves Ctrl-C to the parent. At most one job per worker is in flight, so runs of unequal
  length balance dynamically and a dead worker's job is known. A worker that dies (the pool
  breaks) costs the in-flight jobs one attempt: the pool is recreated and unfinished jobs are
  resubmitted; a job that exceeds ``max_retries`` fails the run with ``WorkerFaultError``
  naming the job. An exception raised *by* a job is a bug, not a fault: it fails at once
  (``JobError``). With ``job_timeout`` (seconds), a job still running after that long is taken
  for hung: the workers are killed, the job counts an attempt as if its worker had died, and
  the jobs in flight beside it are re-run at no cost to them.
- ``ray``: a Ray cluster, connected by address (``"auto"`` for one started with ``ray start``)
  or started locally with ``num_cpus = n_workers``. The context is put into the object store
  once and cached per worker; Ray retries tasks whose worker died (``max_retries``). Ray is an
  optional extra (``pip install 'eant2[ray]'``).

All three run jobs with one BLAS thread: faster for pycma's small matrices, and the same
floating-point results everywhere.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
import time
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Generic, Protocol, TypeVar

from threadpoolctl import threadpool_limits

C = TypeVar("C")
J = TypeVar("J")
R = TypeVar("R")
J_contra = TypeVar("J_contra", contravariant=True)
JobFunction = Callable[[C, J], R]

EXECUTORS: tuple[str, ...] = ("serial", "processes", "ray")


class JobError(RuntimeError):
    """A job raised an exception (the message names the job)."""


class WorkerFaultError(RuntimeError):
    """A job's worker died more often than allowed (the message names the job)."""


class Executor(Protocol[J_contra, R]):
    """Runs a batch of jobs and returns their results in job order."""

    def map(self, jobs: Sequence[J_contra]) -> list[R]: ...

    def close(self) -> None: ...


class SerialExecutor(Generic[C, J, R]):
    """Runs the jobs one after the other in this process, with one BLAS thread."""

    def __init__(
        self, fn: JobFunction[C, J, R], context: C, describe: Callable[[J], str] = repr
    ) -> None:
        self._fn, self._context, self._describe = fn, context, describe

    def map(self, jobs: Sequence[J]) -> list[R]:
        with threadpool_limits(limits=1):
            results = []
            for job in jobs:
                try:
                    results.append(self._fn(self._context, job))
                except Exception as exc:
                    raise JobError(f"{self._describe(job)} failed: {exc!r}") from exc
            return results

    def close(self) -> None:
        pass


# --- processes ---------------------------------------------------------------------------

_WORKER: tuple[Callable[[Any, Any], Any], Any] | None = None


def _init_worker(fn: Callable[[Any, Any], Any], context: Any) -> None:
    """Pool initializer: keep the job function and context, one BLAS thread, no SIGINT."""
    global _WORKER
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    threadpool_limits(limits=1)
    _WORKER = (fn, context)


def _run_in_worker(job: Any) -> Any:
    if _WORKER is None:  # pragma: no cover - the initializer always ran
        raise RuntimeError("worker was not initialised")
    fn, context = _WORKER
    return fn(context, job)


def process_context(method: str) -> multiprocessing.context.BaseContext:
    """The multiprocessing context ``method`` (``spawn``/``forkserver``/``fork``), usable here.

    A child started by ``spawn`` or ``forkserver`` restores its parent's *default* start method.
    Inside a joblib (loky) worker, which is where every job of ``hydra/launcher=joblib`` runs,
    that default is ``loky``, a method plain multiprocessing does not know: the child dies with
    "cannot find context for 'loky'" and the pool breaks. In such a process the default is reset
    to ``method`` first (a process-wide setting, and the only one that works here).
    """
    if multiprocessing.get_start_method(allow_none=True) not in (
        None,
        *multiprocessing.get_all_start_methods(),
    ):
        multiprocessing.set_start_method(method, force=True)
    return multiprocessing.get_context(method)


class ProcessExecutor(Generic[C, J, R]):
    """A local process pool with bounded retries of jobs whose worker died (module docstring)."""

    def __init__(
        self,
        fn: JobFunction[C, J, R],
        context: C,
        n_workers: int,
        max_retries: int = 2,
        describe: Callable[[J], str] = repr,
        start_method: str = "forkserver",
        job_timeout: float | None = None,
    ) -> None:
        if n_workers < 1:
            raise ValueError(f"n_workers must be >= 1, got {n_workers}")
        if job_timeout is not None and not job_timeout > 0:
            raise ValueError(f"job_timeout must be None or > 0 seconds, got {job_timeout!r}")
        self._fn, self._context, self._describe = fn, context, describe
        self.n_workers, self.max_retries, self.job_timeout = n_workers, max_retries, job_timeout
        self._mp = process_context(start_method)
        self._pool: cf.ProcessPoolExecutor | None = None
        #: How often the pool was recreated after a worker died.
        self.restarts = 0

    def _get_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = cf.ProcessPoolExecutor(
                max_workers=self.n_workers,
                mp_context=self._mp,
                initializer=_init_worker,
                initargs=(self._fn, self._context),
            )
        return self._pool

    def worker_pids(self) -> tuple[int, ...]:
        """Process ids of the live workers (empty before the first job)."""
        if self._pool is None:
            return ()
        processes = getattr(self._pool, "_processes", None) or {}
        return tuple(sorted(pid for pid, p in processes.items() if p.is_alive()))

    def _discard_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def _kill_workers(self) -> None:
        """SIGKILL every worker (a hung job can not be stopped any other way): the pool breaks."""
        for pid in self.worker_pids():
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:  # it ended by itself meanwhile
                pass

    def map(self, jobs: Sequence[J]) -> list[R]:
        """Run ``jobs``; results in job order.

        A worker that dies breaks the whole pool, and every job in flight fails with it, so
        the culprit is known only if it ran alone. Jobs in flight together when the pool broke
        become *suspects*: each is re-run alone, and only a death while a job runs alone counts
        as one of its attempts. An innocent job is never blamed (nor given up) for a neighbour.
        """
        results: dict[int, R] = {}
        attempts = [0] * len(jobs)
        todo = deque(range(len(jobs)))
        running: dict[cf.Future[R], int] = {}
        started: dict[cf.Future[R], float] = {}
        suspects: set[int] = set()
        hung: set[int] = set()  # jobs whose attempts so far ended by timeout

        def lost(index: int) -> None:
            """The worker running job ``index`` (alone) died: count an attempt, queue it again."""
            attempts[index] += 1
            if attempts[index] > self.max_retries:
                self._discard_pool()
                what = (
                    f"did not finish within job_timeout={self.job_timeout} s"
                    if index in hung
                    else "its worker process died"
                )
                raise WorkerFaultError(
                    f"{self._describe(jobs[index])}: {what} {attempts[index]} times "
                    f"(max_retries={self.max_retries}); giving up"
                )
            todo.appendleft(index)

        def wait_for_some() -> tuple[set[cf.Future[R]], list[int]]:
            """Finished futures, or (after a timeout) the overdue jobs, whose workers are killed."""
            if self.job_timeout is None:
                done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                return done, []
            while True:
                deadline = min(started[f] for f in running) + self.job_timeout
                timeout = max(0.0, deadline - time.monotonic())
                done, _ = cf.wait(running, timeout=timeout, return_when=cf.FIRST_COMPLETED)
                if done:
                    return done, []
                now = time.monotonic()
                overdue = [i for f, i in running.items() if now - started[f] >= self.job_timeout]
                if overdue:
                    self._kill_workers()
                    return set(), overdue

        def may_submit() -> bool:
            if not todo or len(running) >= self.n_workers:
                return False
            if any(i in suspects for i in running.values()):
                return False  # a suspect runs alone
            return not (todo[0] in suspects and running)

        while todo or running:
            broken = False
            overdue: list[int] = []
            while may_submit() and not broken:
                index = todo.popleft()
                try:
                    future = self._get_pool().submit(_run_in_worker, jobs[index])
                except BrokenProcessPool:  # a worker died while the pool was idle
                    broken = True
                    lost(index)
                else:
                    running[future], started[future] = index, time.monotonic()
            if not broken:
                done, overdue = wait_for_some()
                broken = bool(overdue) or any(
                    isinstance(f.exception(), BrokenProcessPool) for f in done
                )
            if broken:  # every in-flight job fails with the pool: collect what finished
                cf.wait(running, timeout=60.0)
                done = set(running)
            casualties: list[int] = []
            for future in sorted(done, key=running.__getitem__):
                index = running.pop(future)
                started.pop(future, None)
                exc = future.exception() if future.done() else BrokenProcessPool()
                if exc is None:
                    results[index] = future.result()
                    suspects.discard(index)
                elif isinstance(exc, BrokenProcessPool):
                    casualties.append(index)
                else:
                    self._discard_pool()
                    raise JobError(f"{self._describe(jobs[index])} failed: {exc!r}") from exc
            if overdue:  # the culprits are known: only they pay an attempt
                hung.update(overdue)
                innocent = [i for i in casualties if i not in overdue]
                todo.extendleft(reversed(innocent))
                for index in overdue:
                    if index in casualties:
                        lost(index)
            elif len(casualties) == 1:
                lost(casualties[0])
            else:  # culprit unknown: run each alone next
                suspects.update(casualties)
                todo.extendleft(reversed(casualties))
            if broken:
                self._discard_pool()
                self.restarts += 1
        return [results[i] for i in range(len(jobs))]

    def close(self) -> None:
        self._discard_pool()


# --- ray ---------------------------------------------------------------------------------

_RAY_CONTEXTS: dict[bytes, Any] = {}


def _ray_job(fn: Callable[[Any, Any], Any], boxed_context: list[Any], job: Any) -> Any:
    """A Ray task: fetch the context once per worker process (the ref is boxed so Ray does not
    resolve it on every call), run the job with one BLAS thread."""
    import ray

    ref = boxed_context[0]
    key = ref.binary()
    if key not in _RAY_CONTEXTS:
        threadpool_limits(limits=1)
        _RAY_CONTEXTS.clear()
        _RAY_CONTEXTS[key] = ray.get(ref)
    return fn(_RAY_CONTEXTS[key], job)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ImportError(
            "executor 'ray' needs Ray, which is not installed: pip install 'eant2[ray]' "
            "(or choose executor=serial|processes)"
        ) from None
    return ray


class RayExecutor(Generic[C, J, R]):
    """Ray tasks on an existing cluster (``address``) or a local one with ``n_workers`` CPUs."""

    def __init__(
        self,
        fn: JobFunction[C, J, R],
        context: C,
        n_workers: int,
        address: str | None = None,
        max_retries: int = 2,
        describe: Callable[[J], str] = repr,
    ) -> None:
        ray = self._ray = _import_ray()
        self._owns_ray = False
        if not ray.is_initialized():
            if address:
                ray.init(address=address, logging_level="WARNING")
            else:
                ray.init(
                    num_cpus=n_workers,
                    include_dashboard=False,
                    logging_level="WARNING",
                    object_store_memory=128 * 1024**2,
                )
            self._owns_ray = True
        self._fn, self._describe = fn, describe
        self._context_ref = ray.put(context)
        self._remote = ray.remote(num_cpus=1, max_retries=max_retries)(_ray_job)
        self.max_retries = max_retries

    def map(self, jobs: Sequence[J]) -> list[R]:
        ray = self._ray
        refs = [self._remote.remote(self._fn, [self._context_ref], job) for job in jobs]
        results: list[R] = []
        for job, ref in zip(jobs, refs, strict=True):
            try:
                results.append(ray.get(ref))
            except ray.exceptions.RayTaskError as exc:
                for other in refs[len(results) :]:
                    ray.cancel(other)
                raise JobError(f"{self._describe(job)} failed: {exc.cause!r}") from exc
            except ray.exceptions.RayError as exc:
                for other in refs[len(results) :]:
                    ray.cancel(other)
                raise WorkerFaultError(
                    f"{self._describe(job)}: Ray could not run it "
                    f"(max_retries={self.max_retries}): {type(exc).__name__}"
                ) from exc
        return results

    def close(self) -> None:
        if self._owns_ray and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns_ray = False


def make_executor(
    kind: str,
    fn: JobFunction[C, J, R],
    context: C,
    *,
    n_workers: int = 2,
    ray_address: str | None = None,
    max_retries: int = 2,
    describe: Callable[[J], str] = repr,
    job_timeout: float | None = None,
) -> Executor[J, R]:
    """The executor named ``kind`` (one of ``EXECUTORS``) running ``fn(context, job)``.

    ``job_timeout`` is for ``processes`` only: a serial job can not be stopped from within its
    own process, and Ray has its own limits.
    """
    if job_timeout is not None and kind != "processes":
        raise ValueError(f"job_timeout applies to the processes executor only, not {kind!r}")
    if kind == "serial":
        return SerialExecutor(fn, context, describe)
    if kind == "processes":
        return ProcessExecutor(
            fn, context, n_workers, max_retries, describe, job_timeout=job_timeout
        )
    if kind == "ray":
        return RayExecutor(fn, context, n_workers, ray_address, max_retries, describe)
    raise ValueError(f"executor {kind!r} unknown; allowed: {', '.join(EXECUTORS)}")
