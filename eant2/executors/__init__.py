"""Executors for the independent CMA-ES jobs of a generation (docs/design.md, "Executors").

Every job of a generation (one CMA-ES run of one child) is independent and carries its own
seed, so its result depends only on the job: the executor only decides where it runs, and
results are identical whichever one is used. An executor is built once per run with the job
function ``fn(context, job) -> result`` and the *context* (the task, i.e. the training data),
and reused across generations. ``make_executor`` builds one by name:

- ``serial``: in this process (``eant2.executors.base``, which also defines the interface and
  the two ways a job fails, ``JobError`` and ``WorkerFaultError``);
- ``processes``: a local pebble process pool with per-job retries and timeouts
  (``eant2.executors.processes``);
- ``ray``: a Ray cluster (``eant2.executors.ray``; Ray is imported only when one is built).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from eant2.executors.base import (
    Executor,
    JobError,
    JobFunction,
    SerialExecutor,
    WorkerFaultError,
)
from eant2.executors.processes import ProcessExecutor, process_context
from eant2.executors.ray import RayExecutor

__all__ = [
    "EXECUTORS",
    "Executor",
    "JobError",
    "ProcessExecutor",
    "RayExecutor",
    "SerialExecutor",
    "WorkerFaultError",
    "make_executor",
    "process_context",
]

EXECUTORS: tuple[str, ...] = ("serial", "processes", "ray")

C = TypeVar("C")
J = TypeVar("J")
R = TypeVar("R")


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
