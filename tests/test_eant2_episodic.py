"""EANT2 on episodic tasks: it solves pole balancing, stops at the first success with the
evaluation count, explores recurrent structure, and refuses recurrence on a one-step task."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from eant2.algorithm import EANT2, EANT2Params
from eant2.cmaes import CMAESResult, CMAESSettings
from eant2.episodic import SOLVED, Rollout, maximise_until_solved
from eant2.executors import ExecutionParams
from eant2.genes import RECURRENT
from eant2.tasks.pole import load_task
from eant2.tasks.visual_servoing import load_task as load_servoing

pytestmark = pytest.mark.timeout(600)

SMALL: dict[str, Any] = {
    "population_size": 4,
    "children_per_individual": 1,
    "cma_runs_per_child": 2,
    "cma_max_iterations": 40,
}


def _run(
    variant: str,
    seed: int,
    generations: int,
    execution: ExecutionParams | None = None,
    **params: Any,
) -> list[dict[str, float]]:
    task = load_task(dataset=variant)
    history = []
    with EANT2(EANT2Params(**{**SMALL, **params}), execution) as algo:
        state = algo.init(task, np.random.default_rng(seed))
        for _ in range(generations):
            state, metrics = algo.step(state)
            history.append(metrics)
    return history


def test_eant2_solves_single_pole_and_then_stops() -> None:
    history = _run("single_pole", 0, 3)
    assert history[0]["solved"] == 1.0  # a linear controller balances one pole
    solved_at = history[0]["evaluations_to_solve"]
    assert 1 <= solved_at <= history[0]["evaluations"]
    assert history[-1] == history[0]  # after the success nothing changes
    assert _run("single_pole", 0, 1)[0]["evaluations_to_solve"] == solved_at  # determinism


@pytest.mark.slow
def test_the_processes_executor_finds_the_same_solution() -> None:
    serial = _run("double_pole", 1, 1)[0]
    pooled = _run("double_pole", 1, 1, ExecutionParams("processes", n_workers=2))[0]
    assert serial["solved"] == pooled["solved"] == 1.0
    assert serial.keys() == pooled.keys()
    np.testing.assert_array_equal(list(serial.values()), list(pooled.values()))  # NaN == NaN


def test_success_ends_a_cmaes_run_with_the_evaluation_count() -> None:
    def rollout(W: np.ndarray) -> Rollout:  # solved once some weight exceeds 1
        return Rollout(-np.abs(W - 2).sum(axis=1), (W > 1).any(axis=1))

    result = maximise_until_solved(
        rollout, np.zeros(3), np.random.default_rng(0), CMAESSettings(sigma0=0.3)
    )
    assert isinstance(result, CMAESResult) and result.stop_reason == SOLVED
    assert (result.weights > 1).any()
    assert result.evaluations > 1 and result.iterations >= 1


def test_recurrent_structure_is_explored_and_optimised_without_velocities() -> None:
    task = load_task(dataset="double_pole_no_velocities")
    params = {**SMALL, "cma_max_iterations": 5, "mutation_add_recurrent": 1.0}
    for name in ("add_subnetwork", "add_connection", "remove_connection", "add_bias"):
        params[f"mutation_{name}"] = 0.0
    with EANT2(EANT2Params(**params)) as algo:
        state = algo.init(task, np.random.default_rng(1))
        state, _ = algo.step(state)
        state, metrics = algo.step(state)
    assert metrics["solved"] == 0.0
    recurrent = [
        ind.genome.weight[ind.genome.kind == RECURRENT]
        for ind in state.population
        if np.any(ind.genome.kind == RECURRENT)
    ]
    assert recurrent  # children with recurrent jumpers survived selection
    assert any(np.any(w != 0) for w in recurrent)  # CMA-ES moved their weights off 0


def test_a_one_step_task_refuses_recurrence_with_one_line() -> None:
    algo = EANT2(EANT2Params(mutation_add_recurrent=0.1))
    with pytest.raises(ValueError, match="needs an episodic task") as info:
        algo.init(load_servoing(), np.random.default_rng(0))
    assert "\n" not in str(info.value)
    EANT2(EANT2Params(mutation_add_recurrent=0.1)).check_task(load_task(dataset="double_pole"))
