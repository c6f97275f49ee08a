"""The local process executor: a pebble ``ProcessPool`` with bounded retries per job.

docs/design.md, "Executors": the CMA-ES runs of a generation vary in length, so jobs are
queued and each worker takes the next one when it is free (dynamic load balancing). pebble
(https://pebble.readthedocs.io) tracks which worker runs which job, so a worker that dies or
hangs costs only its own job one attempt, while an exception raised by a job fails the run at
once. How each fault is handled and how workers start: ``ProcessExecutor``.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import signal
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Generic, TypeVar

import pebble
from pebble.pool.process import WORKERS_NAME
from threadpoolctl import threadpool_limits

from eant2.executors.base import JobFunction, WorkerFaultError, job_failed

__all__ = ["ProcessExecutor", "process_context"]

C = TypeVar("C")
J = TypeVar("J")
R = TypeVar("R")

_WORKER: tuple[Callable[[Any, Any], Any], Any] | None = None


def _init_worker(fn: Callable[[Any, Any], Any], context: Any) -> None:
    """Pool initializer: keep the job function and context, one BLAS thread, no SIGINT."""
    global _WORKER
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    threadpool_limits(limits=1)
    _WORKER = (fn, context)


def _run_in_worker(job: Any) -> tuple[bool, Any]:
    """``(True, result)``, or ``(False, exception)`` when the job raised: a job's own error
    comes back as a value, so any exception the future raises is the pool's (a dead or hung
    worker), never mistaken for the job's (a job may raise ``TimeoutError`` itself)."""
    if _WORKER is None:  # pragma: no cover - the initializer always ran
        raise RuntimeError("worker was not initialised")
    fn, context = _WORKER
    try:
        return True, fn(context, job)
    except Exception as exc:
        return False, exc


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
    """A local process pool with bounded retries of jobs whose worker died.

    - A worker that dies fails only its own job (``pebble.ProcessExpired``); pebble starts a
      new worker in its place and the jobs beside it run on undisturbed.
    - With ``job_timeout`` (seconds), a job still running after that long is taken for hung:
      pebble stops its worker alone (SIGTERM, then SIGKILL) and replaces it.

    Either costs the job one attempt and it is queued again; a job that exceeds
    ``max_retries`` fails the run with ``WorkerFaultError`` naming it. An exception raised *by*
    a job is a bug, not a fault: it fails at once (``JobError``). A worker that dies while the
    pool is idle breaks the pool (pebble cannot tell whose fault it was): the pool is rebuilt
    and no job pays.

    Workers are started with the ``forkserver`` method (no thread state of the parent is
    forked). The job function and its context are shipped once per worker through the pool's
    initializer, which also limits BLAS to one thread (threadpoolctl) and leaves Ctrl-C to the
    parent.
    """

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
        self._pool: pebble.ProcessPool | None = None
        self._pools = 0  # pools built so far: names the pool a job was submitted to
        #: How often a worker was replaced (it died or hung) or the pool rebuilt (it broke).
        self.restarts = 0

    def _get_pool(self) -> pebble.ProcessPool:
        if self._pool is not None and not self._pool.active:  # broke while idle
            self._discard_pool()
            self.restarts += 1
        if self._pool is None:
            self._pool = pebble.ProcessPool(
                max_workers=self.n_workers,
                initializer=_init_worker,
                initargs=(self._fn, self._context),
                context=self._mp,
            )
            self._pools += 1
        return self._pool

    def worker_pids(self) -> tuple[int, ...]:
        """Process ids of the live pool workers of this process (public ``multiprocessing``
        API: its children that pebble named as workers; this executor's, unless several
        process executors are open at once). Empty before the first job."""
        if self._pool is None:
            return ()
        children = multiprocessing.active_children()
        return tuple(sorted(p.pid for p in children if p.name == WORKERS_NAME and p.pid))

    def _discard_pool(self) -> None:
        """Stop every worker now (jobs still queued or running are dropped)."""
        if self._pool is not None:
            self._pool.stop()
            self._pool.join()
            self._pool = None

    def map(self, jobs: Sequence[J]) -> list[R]:
        """Run ``jobs``; results in job order (the class docstring for faults)."""
        results: dict[int, R] = {}
        attempts = [0] * len(jobs)
        hung: set[int] = set()  # jobs whose attempts so far ended by timeout
        pending: dict[cf.Future[tuple[bool, Any]], int] = {}
        pool_of: dict[cf.Future[tuple[bool, Any]], int] = {}
        broken: set[int] = set()  # pools that broke during this map

        def submit(index: int) -> None:
            pool = self._get_pool()
            future = pool.schedule(_run_in_worker, args=(jobs[index],), timeout=self.job_timeout)
            pending[future], pool_of[future] = index, self._pools

        def lost(index: int, timed_out: bool) -> None:
            """Job ``index``'s worker died or hung: count an attempt, queue the job again."""
            attempts[index] += 1
            self.restarts += 1
            if timed_out:
                hung.add(index)
            if attempts[index] > self.max_retries:
                what = (
                    f"did not finish within job_timeout={self.job_timeout} s"
                    if index in hung
                    else "its worker process died"
                )
                raise WorkerFaultError(
                    f"{self._describe(jobs[index])}: {what} {attempts[index]} times "
                    f"(max_retries={self.max_retries}); giving up"
                )
            submit(index)

        try:
            for index in range(len(jobs)):
                submit(index)
            while pending:
                done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                for future in sorted(done, key=pending.__getitem__):
                    index, pool = pending.pop(future), pool_of.pop(future)
                    try:
                        ok, value = future.result()
                    except pebble.ProcessExpired:
                        lost(index, timed_out=False)
                    except TimeoutError:  # pebble's: the job ran longer than job_timeout
                        lost(index, timed_out=True)
                    except BrokenProcessPool as exc:  # no job to blame (e.g. a worker that
                        broken.add(pool)  # could not start): rebuild, a bounded number of times
                        if len(broken) > self.max_retries:
                            raise WorkerFaultError(
                                f"{self._describe(jobs[index])}: the process pool broke "
                                f"{len(broken)} times (max_retries={self.max_retries}): {exc}"
                            ) from exc
                        submit(index)
                    except Exception as exc:  # e.g. a result that cannot be pickled
                        raise job_failed(self._describe(jobs[index]), exc) from exc
                    else:
                        if not ok:
                            raise job_failed(self._describe(jobs[index]), value) from value
                        results[index] = value
        except BaseException:  # a failed job, a fault past its limit, Ctrl-C: stop the rest
            self._discard_pool()
            raise
        return [results[i] for i in range(len(jobs))]

    def close(self) -> None:
        self._discard_pool()
