"""What an executor is: the interface, how a job fails, and the serial reference executor.

docs/design.md, "Executors": the CMA-ES runs of one generation are independent jobs
``fn(context, job) -> result``; the *context* (the task, i.e. the training data) is given once,
when the executor is built, and reused across generations. Every job carries its own seed, so
an executor decides only where a job runs, and ``SerialExecutor`` is the reference every other
executor must equal, result for result. All executors run jobs with one BLAS thread (faster for
pycma's small matrices, and the same floating-point results everywhere). The two failures are
kept apart because they call for opposite responses: ``JobError`` and ``WorkerFaultError``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Generic, Protocol, TypeVar

from threadpoolctl import threadpool_limits

__all__ = ["Executor", "JobError", "JobFunction", "SerialExecutor", "WorkerFaultError"]

C = TypeVar("C")
J = TypeVar("J")
R = TypeVar("R")
J_contra = TypeVar("J_contra", contravariant=True)
JobFunction = Callable[[C, J], R]


class JobError(RuntimeError):
    """A job raised an exception: a bug in the job (or its input), so it fails the run at once;
    retrying would raise it again. The message is one line naming the job (``describe(job)``)."""


class WorkerFaultError(RuntimeError):
    """A job's worker died (or, with a timeout, hung) more often than the executor's
    ``max_retries`` allow. A single death is a fault of the machine, not of the job, and costs
    the job one attempt. The message is one line naming the job (``describe(job)``)."""


class Executor(Protocol[J_contra, R]):
    """Runs a batch of jobs and returns their results in job order."""

    def map(self, jobs: Sequence[J_contra]) -> list[R]: ...

    def close(self) -> None: ...


def job_failed(describe: str, exc: BaseException) -> JobError:
    """The ``JobError`` of a job (described by ``describe``) that raised ``exc``."""
    return JobError(f"{describe} failed: {exc!r}")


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
                    raise job_failed(self._describe(job), exc) from exc
            return results

    def close(self) -> None:
        pass
