"""The registry refuses duplicates, names what exists, and rejects unknown parameters."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from eant2.protocol import Registry


@dataclasses.dataclass(frozen=True)
class _Params:
    scale: float = 1.0


class _Constant:
    def __init__(self, params: _Params) -> None:
        self.params = params

    def init(self, task: Any, rng: np.random.Generator) -> int:
        return 0

    def step(self, state: int) -> tuple[int, dict[str, float]]:
        return state + 1, {"best_fitness": -self.params.scale}

    def best(self, state: int) -> Any:
        return lambda x: np.zeros((len(x), 3))


def test_registry_builds_with_params_and_refuses_duplicates() -> None:
    registry = Registry()
    registry.register("constant", _Params)(_Constant)
    algo = registry["constant"].build(scale=2.0)
    state, metrics = algo.step(algo.init(None, np.random.default_rng(0)))
    assert state == 1 and metrics == {"best_fitness": -2.0}
    with pytest.raises(ValueError, match="already registered"):
        registry.register("constant", _Params)(_Constant)


def test_registry_errors_name_the_problem() -> None:
    registry = Registry()
    registry.register("constant", _Params)(_Constant)
    with pytest.raises(KeyError, match="unknown algorithm 'nope'; registered: constant"):
        registry["nope"]
    with pytest.raises(ValueError, match=r"unknown parameter.*bogus.*allowed: scale"):
        registry["constant"].build(bogus=1)
    with pytest.raises(TypeError, match="must be a dataclass"):
        registry.register("other", int)


def test_registry_keeps_the_classes_a_state_holds() -> None:
    registry = Registry()
    registry.register("constant", _Params, [_Params])(_Constant)
    assert registry["constant"].state_classes == (_Params,)
    with pytest.raises(TypeError, match="state_classes of 'other' must be classes"):
        registry.register("other", _Params, (_Params, len))  # type: ignore[arg-type]
    assert "other" not in registry


class _Pooled(_Constant):
    """An algorithm whose jobs run somewhere: it takes ``execution`` beside its params."""

    def __init__(self, params: _Params, execution: Any = "serial") -> None:
        super().__init__(params)
        self.execution = execution


def test_execution_settings_go_only_to_an_algorithm_that_takes_them() -> None:
    registry = Registry()
    registry.register("constant", _Params)(_Constant)
    registry.register("pooled", _Params, execution=True)(_Pooled)
    assert (registry["constant"].execution, registry["pooled"].execution) == (False, True)
    pooled = registry["pooled"].build("processes", scale=3.0)
    assert isinstance(pooled, _Pooled) and pooled.execution == "processes"
    assert pooled.params == _Params(3.0)
    assert registry["pooled"].create(_Params()).execution == "serial"  # None: its default
    assert registry["constant"].create(_Params(2.0)).params == _Params(2.0)
    with pytest.raises(ValueError, match="'constant' runs its jobs in this process"):
        registry["constant"].build("processes")
