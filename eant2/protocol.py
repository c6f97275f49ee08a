"""The one protocol every method implements, and the registry that names them.

Every method (EANT2, NEAT, the Image Jacobian, no movement) is an ``Algorithm`` (``init``,
``step``, ``best``) built from a frozen, checked *params* dataclass, so the pipeline, the
tracking and the report treat all methods alike. The ``Registry`` maps a name to the method,
its params type (from which the pipeline derives config schemas), the classes its state holds
(the only ones its checkpoint may name) and whether it takes execution settings; it refuses
duplicate names. Which methods exist is decided by whoever composes them
(``pipelines.methods``): docs/design.md, "The Algorithm protocol and the registry".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any, Generic, Protocol, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Controller = Callable[[FloatArray], FloatArray]
Metrics = dict[str, float]

#: Per-generation metric names shared by every method (docs/design.md, "Tracking").
#: ``wall_time_s`` is added by the pipeline, not by the algorithms.
METRIC_NAMES: tuple[str, ...] = (
    "best_fitness",
    "mean_fitness",
    "best_size",
    "best_hidden",
    "test_fitness",
    "evaluations",
)


@runtime_checkable
class Task(Protocol):
    """A batch-evaluated control task (the visual-servoing benchmark is the one we ship).

    ``inputs``/``test_inputs``: ``(n_tasks, n_inputs)``; ``fitness``/``test_fitness`` take moves
    ``(..., n_tasks, n_outputs)`` and return ``(...)``: higher is better, 0 is perfect, always
    finite.
    """

    @property
    def n_inputs(self) -> int: ...

    @property
    def n_outputs(self) -> int: ...

    @property
    def inputs(self) -> FloatArray: ...

    @property
    def test_inputs(self) -> FloatArray: ...

    def fitness(self, moves: FloatArray) -> FloatArray: ...

    def test_fitness(self, moves: FloatArray) -> FloatArray: ...


S = TypeVar("S")


class Algorithm(Protocol[S]):
    """One method, one generation at a time (docs/design.md, "The Algorithm protocol and the
    registry")."""

    def init(self, task: Task, rng: np.random.Generator) -> S: ...

    def step(self, state: S) -> tuple[S, Metrics]: ...

    def best(self, state: S) -> Controller: ...


P = TypeVar("P")


@dataclasses.dataclass(frozen=True)
class Entry(Generic[P]):
    """A registered method: its name, its params dataclass, the factory taking the params,
    ``state_classes``: every class its state (``init``/``step``) holds, the task's aside, and
    ``execution``: whether the factory also takes ``execution=`` (an
    ``eant2.executors.ExecutionParams``: where its jobs run, kept out of its params)."""

    name: str
    params: type[P]
    factory: Callable[..., Algorithm[Any]]
    state_classes: tuple[type, ...] = ()
    execution: bool = False

    def create(self, params: P, execution: Any = None) -> Algorithm[Any]:
        """The algorithm of ``params``, its jobs run as ``execution`` says (None: its default;
        an algorithm without an executor refuses any other)."""
        if execution is None:
            return self.factory(params)
        if not self.execution:
            raise ValueError(
                f"algorithm {self.name!r} runs its jobs in this process: it takes no execution "
                "settings"
            )
        return self.factory(params, execution=execution)

    def build(self, execution: Any = None, **values: Any) -> Algorithm[Any]:
        """Build the algorithm from keyword values of its params (unknown keys are an error)
        and ``execution`` (see ``create``)."""
        known = {f.name for f in dataclasses.fields(self.params)}  # type: ignore[arg-type]
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(
                f"algorithm {self.name!r}: unknown parameter(s) {', '.join(unknown)}; "
                f"allowed: {', '.join(sorted(known))}"
            )
        return self.create(self.params(**values), execution)


class Registry:
    """Name -> ``Entry``. Refuses duplicate names; lookups of unknown names list what exists."""

    def __init__(self) -> None:
        self._entries: dict[str, Entry[Any]] = {}

    def register(
        self,
        name: str,
        params: type[P],
        state_classes: Sequence[type] = (),
        *,
        execution: bool = False,
    ) -> Callable[[Callable[..., Algorithm[Any]]], Callable[..., Algorithm[Any]]]:
        """Decorator: ``@ALGORITHMS.register("eant2", EANT2Params, (EANT2State, ...))`` on a
        class or factory. ``state_classes``: see ``Entry`` (a state of builtins and numpy
        values alone, e.g. ``(int, Generator)``, needs none); ``execution``: see ``Entry``."""
        if not dataclasses.is_dataclass(params):
            raise TypeError(f"params of {name!r} must be a dataclass, got {params!r}")
        classes = tuple(state_classes)
        if not all(isinstance(c, type) for c in classes):
            raise TypeError(f"state_classes of {name!r} must be classes, got {classes!r}")

        def decorate(factory: Callable[..., Algorithm[Any]]) -> Callable[..., Algorithm[Any]]:
            if name in self._entries:
                raise ValueError(f"algorithm {name!r} is already registered")
            self._entries[name] = Entry(name, params, factory, classes, execution)
            return factory

        return decorate

    def __getitem__(self, name: str) -> Entry[Any]:
        try:
            return self._entries[name]
        except KeyError:
            raise KeyError(
                f"unknown algorithm {name!r}; registered: {', '.join(sorted(self._entries))}"
            ) from None

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._entries))

    def __len__(self) -> int:
        return len(self._entries)

    def items(self) -> Mapping[str, Entry[Any]]:
        return dict(sorted(self._entries.items()))


#: The project's registry: a method registers itself here when its module is imported;
#: ``pipelines.methods`` imports every method the project ships.
ALGORITHMS = Registry()
