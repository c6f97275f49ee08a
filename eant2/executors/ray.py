"""The Ray executor: the CMA-ES jobs of a generation as tasks on a Ray cluster.

Connected by address (``"auto"`` for one started with ``ray start``) or started locally with
``num_cpus = n_workers``. The context (the task's training data) is put into the object store
once and cached per worker process; Ray retries tasks whose worker died (``max_retries``) and
balances them over the cluster. Ray is an optional extra (``pip install 'eant2[ray]'``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Generic, TypeVar

from threadpoolctl import threadpool_limits

from eant2.executors.base import JobFunction, WorkerFaultError, job_failed

__all__ = ["RayExecutor"]

C = TypeVar("C")
J = TypeVar("J")
R = TypeVar("R")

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
                raise job_failed(self._describe(job), exc.cause) from exc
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
