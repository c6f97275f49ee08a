"""Executors for the independent CMA-ES jobs of a generation (docs/design.md, "Executors").

Every job of a generation (one CMA-ES run of one child) carries its own seed, so the executor
only decides where it runs and results are identical whichever one is used. ``make_executor``
builds one by name: ``serial`` (in this process, ``eant2.executors.base``, which also defines
the interface and the two ways a job fails), ``processes`` (a local pebble pool with per-job
retries and timeouts, ``eant2.executors.processes``) or ``ray`` (a Ray cluster,
``eant2.executors.ray``; Ray is imported only when one is built). ``ExecutionParams`` holds
these choices apart from an algorithm's parameters, since they never change a result.
"""

from __future__ import annotations

import dataclasses
import math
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
    "ExecutionParams",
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


@dataclasses.dataclass(frozen=True)
class ExecutionParams:
    """Where an algorithm's jobs run; never what they compute (docs/design.md, "Executors").

    ``executor``: one of ``EXECUTORS``; ``n_workers``: the pool's processes, or a local Ray's
    CPUs; ``ray_address``: an existing Ray cluster (``"auto"`` for one started with
    ``ray start``; None starts a local Ray); ``max_job_retries``: how often a job whose worker
    died is run again before the run fails; ``job_timeout_seconds`` (``processes`` only): a job
    still running after this long (worker start-up included) is taken for hung and retried.
    """

    executor: str = "serial"
    n_workers: int = 2
    ray_address: str | None = None
    max_job_retries: int = 2
    job_timeout_seconds: float | None = None

    def __post_init__(self) -> None:
        if self.executor not in EXECUTORS:
            raise ValueError(
                f"ExecutionParams.executor must be one of {', '.join(EXECUTORS)}; "
                f"got {self.executor!r}"
            )
        for name, low in (("n_workers", 1), ("max_job_retries", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(
                    f"ExecutionParams.{name} must be an integer >= {low}, got {value!r}"
                )
        timeout = self.job_timeout_seconds
        if timeout is not None:
            number = isinstance(timeout, int | float) and not isinstance(timeout, bool)
            if not (number and math.isfinite(timeout) and timeout > 0):
                raise ValueError(
                    "ExecutionParams.job_timeout_seconds must be a finite number > 0, "
                    f"got {timeout!r}"
                )
            if self.executor != "processes":
                raise ValueError(
                    "ExecutionParams.job_timeout_seconds applies to executor=processes only, "
                    f"got executor={self.executor!r}"
                )
        if self.ray_address is not None and not isinstance(self.ray_address, str):
            raise ValueError(
                f"ExecutionParams.ray_address must be None or a string, got {self.ray_address!r}"
            )

    def build(
        self, fn: JobFunction[C, J, R], context: C, describe: Callable[[J], str] = repr
    ) -> Executor[J, R]:
        """The executor these settings name, running ``fn(context, job)``."""
        return make_executor(
            self.executor,
            fn,
            context,
            n_workers=self.n_workers,
            ray_address=self.ray_address,
            max_retries=self.max_job_retries,
            describe=describe,
            job_timeout=self.job_timeout_seconds,
        )
