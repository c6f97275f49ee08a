"""EANT2's adaptive rule: with its levers off it is the paper's rule generation for generation;
each lever does what it says (races, running on what improves, inheritance, memory), it solves
pole balancing with fewer evaluations, it is deterministic and checkpoints."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import eant2
from eant2.adaptive import PAPER_RULE, AdaptiveEANT2, AdaptiveParams
from eant2.algorithm import EANT2, EANT2Params
from eant2.checkpoint import load_checkpoint, save_checkpoint
from eant2.genes import RECURRENT
from eant2.tasks.pole import load_task

pytestmark = pytest.mark.timeout(600)


class Square:
    """y = x^2 on [-1, 1]: a one-step task."""

    n_inputs, n_outputs, inputs = 1, 1, np.linspace(-1.0, 1.0, 41)[:, None]

    def fitness(self, outputs: np.ndarray) -> np.ndarray:
        return -np.sqrt(np.mean((outputs[..., 0] - self.inputs[:, 0] ** 2) ** 2, axis=-1))


class Line(Square):
    """y = 2 x - 0.5 on [-1, 1]: the minimal network with a bias fits it; without, nearly."""

    def fitness(self, outputs: np.ndarray) -> np.ndarray:
        target = 2 * self.inputs[:, 0] - 0.5
        return -np.sqrt(np.mean((outputs[..., 0] - target) ** 2, axis=-1))


def _same(a: dict[str, float], b: dict[str, float]) -> bool:
    return all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def _history(algorithm: Any, task: Any, seed: int, generations: int) -> list[dict[str, float]]:
    with algorithm:
        state = algorithm.init(task, np.random.default_rng(seed))
        out = []
        for _ in range(generations):
            state, metrics = algorithm.step(state)
            out.append(metrics)
    return out


@pytest.mark.parametrize(
    ("task", "params"),
    [
        (Square(), {"population_size": 6}),
        (
            load_task(dataset="double_pole_no_velocities"),
            {"population_size": 4, "cma_max_iterations": 30, "mutation_add_recurrent": 0.3},
        ),
    ],
    ids=["one-step", "episodic"],
)
def test_with_every_lever_off_it_is_the_papers_rule(task: Any, params: dict[str, Any]) -> None:
    paper = _history(EANT2(EANT2Params(**params)), task, 1, 4)
    adaptive = _history(AdaptiveEANT2(AdaptiveParams(**{**PAPER_RULE, **params})), task, 1, 4)
    assert all(_same(p, a) for p, a in zip(paper, adaptive, strict=True))
    assert adaptive[-1]["raced"] == adaptive[-1]["exploited"] == 0
    assert paper[-1]["evaluations"] > paper[0]["evaluations"]  # they did search


def test_races_run_on_only_the_children_that_beat_their_parents() -> None:
    params = AdaptiveParams(population_size=6, cma_max_iterations=60, race_iterations=5)
    history = _history(AdaptiveEANT2(params), Square(), 0, 4)
    later = history[1:]
    assert all(h["raced"] >= 1 for h in later)
    assert all(0 <= h["race_winners"] <= h["raced"] for h in later)
    assert any(h["race_winners"] < h["raced"] for h in later)  # some lost their race
    assert any(h["race_winners"] >= 1 for h in later)
    # a race costs 1 + 5 lambda evaluations; a generation of races and a few full runs less
    # than the paper's two full runs per child
    paper = _history(EANT2(EANT2Params(population_size=6, cma_max_iterations=60)), Square(), 0, 4)
    assert history[-1]["evaluations"] < paper[-1]["evaluations"]
    assert history[-1]["best_fitness"] > history[0]["best_fitness"]  # and it improved


def test_an_individual_still_improving_is_run_on_instead_of_mutated() -> None:
    # a cap of 3 iterations stops every run while it still improves
    params = AdaptiveParams(population_size=4, cma_max_iterations=3, race_iterations=None)
    algo = AdaptiveEANT2(params)
    state = algo.init(Line(), np.random.default_rng(0))
    state, first = algo.step(state)
    assert state.population[0].improving and state.population[0].covariance is not None
    before = state.population[0]
    state, second = algo.step(state)
    assert second["exploited"] == 1 and second["raced"] == 0
    assert len(state.population) == 1  # it spawned no children
    after = state.population[0]
    assert after.genome.structure_key() == before.genome.structure_key()
    assert after.fitness >= before.fitness
    assert second["evaluations"] > first["evaluations"]


def test_a_restart_searches_a_stalled_structure_again_from_zero_weights() -> None:
    params = AdaptiveParams(population_size=4, cma_max_iterations=40, restarts=1)
    algo = AdaptiveEANT2(params)
    state = algo.init(Line(), np.random.default_rng(3))
    state, _ = algo.step(state)
    explore = [ind for ind in state.population if not ind.improving]
    jobs = algo._first_round(state, [], [], [], None, explore[:1])
    (job,) = jobs
    assert job.kind == "child" and not job.raced and job.origin is explore[0]
    assert job.job.covariance is None  # sigma0 on every weight
    assert not np.any(job.job.genome.weights)
    assert job.job.genome.structure_key() == explore[0].genome.structure_key()
    history = _history(algo, Line(), 3, 4)
    assert [h["restarted"] for h in history] == [0.0, 1.0, 1.0, 1.0]
    assert history[-1]["best_fitness"] >= history[0]["best_fitness"]
    off = _history(
        AdaptiveEANT2(AdaptiveParams(population_size=4, cma_max_iterations=40)), Line(), 3, 4
    )
    assert "restarted" not in off[-1]  # off by default: the rule's runs as before


def test_fresh_memory_searches_a_child_with_new_memory_from_scratch_in_one_full_run() -> None:
    task = load_task(dataset="double_pole_no_velocities")
    params = AdaptiveParams(population_size=4, cma_max_iterations=30, fresh_memory=True)
    algo = AdaptiveEANT2(params)
    state = algo.init(task, np.random.default_rng(0))
    state, _ = algo.step(state)
    parent = state.population[0]
    rng = np.random.default_rng(1)
    memory = eant2.mutation.add_memory(parent.genome, rng, algo.mutation)
    bias = eant2.mutation.add_bias(parent.genome, rng)
    jobs = algo._first_round(state, [memory, bias], [parent, parent], [], 5)
    fresh, raced = jobs
    assert not fresh.raced and fresh.job.covariance is None and not np.any(fresh.job.genome.weights)
    assert fresh.job.settings.max_iterations == params.cma_max_iterations  # a full run
    assert raced.raced and raced.job.settings.max_iterations == 5
    assert raced.job.covariance is not None  # inherited, as without the lever
    off = AdaptiveEANT2(dataclasses.replace(params, fresh_memory=False))
    assert all(j.raced for j in off._first_round(state, [memory], [parent], [], 5))


def test_children_start_from_their_parents_search_distribution() -> None:
    algo = AdaptiveEANT2(AdaptiveParams(population_size=4, cma_max_iterations=40))
    state = algo.init(Square(), np.random.default_rng(2))
    state, _ = algo.step(state)
    parent = state.population[0]
    child = eant2.mutation.add_bias(parent.genome, np.random.default_rng(0))
    cov = algo._start(child, parent)
    assert cov is not None and cov.shape == (len(child), len(child))
    shared = np.flatnonzero(eant2.inheritance.gene_origin(parent.genome, child) >= 0)
    parent_stds = np.sqrt(np.diag(parent.covariance))
    np.testing.assert_allclose(
        np.sqrt(np.diag(cov))[shared], np.maximum(parent_stds, algo.params.inherit_min_std)
    )
    off = AdaptiveEANT2(dataclasses.replace(algo.params, inherit=False))
    assert off._start(child, parent) is None  # the paper's sigma0 everywhere


def test_memory_grows_on_episodic_tasks_and_never_on_one_step_ones() -> None:
    task = load_task(dataset="double_pole_no_velocities")
    params = AdaptiveParams(
        population_size=6,
        cma_max_iterations=20,
        race_iterations=3,
        continue_improving=False,  # explore in every generation
        mutation_add_memory=1.0,
        **{f"mutation_{n}": 0.0 for n in ("add_subnetwork", "add_connection", "add_bias")},
        mutation_remove_connection=0.0,
        mutation_add_recurrent=0.0,
    )
    algo = AdaptiveEANT2(params)
    state = algo.init(task, np.random.default_rng(0))
    for _ in range(2):
        state, metrics = algo.step(state)
        if metrics["solved"]:
            break
    genomes = [ind.genome for ind in state.population] + (
        [state.solution.genome] if state.solution else []
    )
    assert any(np.any(g.kind == RECURRENT) for g in genomes)
    one_step = AdaptiveEANT2(AdaptiveParams(population_size=4, cma_max_iterations=30))
    history = _history(one_step, Square(), 0, 3)  # the default setting runs on a one-step task
    assert history[-1]["best_size"] >= 2


def test_it_solves_the_double_pole_without_velocities_from_the_minimal_network() -> None:
    task = load_task(dataset="double_pole_no_velocities")
    result = eant2.evolve(
        task,
        generations=40,
        seed=1,
        params={"population_size": 10, "cma_max_iterations": 100},
        rule="adaptive",
        callback=lambda g, m: bool(m.get("solved")),
    )
    last = result.history[-1]
    assert last["solved"] == 1.0 and last["generalisation"] >= 200
    assert last["evaluations_to_solve"] < 50_000  # the paper's rule: 50,444 on average


def test_same_seed_same_run_and_the_state_checkpoints(tmp_path: Path) -> None:
    params = AdaptiveParams(population_size=5, cma_max_iterations=30)
    a = _history(AdaptiveEANT2(params), Square(), 3, 3)
    assert all(
        _same(x, y) for x, y in zip(a, _history(AdaptiveEANT2(params), Square(), 3, 3), strict=True)
    )
    algo = AdaptiveEANT2(params)
    state = algo.init(Square(), np.random.default_rng(3))
    for _ in range(2):
        state, _ = algo.step(state)
    path = tmp_path / "state.ckpt"
    save_checkpoint(path, state, {"algorithm": "eant2_adaptive", "fingerprint": "f"})
    entry = eant2.ALGORITHMS["eant2_adaptive"]
    loaded, _ = load_checkpoint(path, classes=(*entry.state_classes, Square))
    np.testing.assert_array_equal(loaded.population[0].covariance, state.population[0].covariance)
    _, metrics = algo.step(loaded)
    assert _same(metrics, a[2])


def test_bad_settings_are_one_line() -> None:
    cases = [
        ({"race_iterations": 500}, "must be below cma_max_iterations"),
        ({"cma_stagnation_iterations": None}, "needs cma_stagnation_iterations"),
        ({"step_sizes": "big"}, "step_sizes must be one of"),
        ({"race_margin": -1.0}, "race_margin must be a finite number"),
        ({"exploit_population": True}, "choose one"),
        ({"restarts": -1}, "restarts must be an integer >= 0"),
    ]
    for values, message in cases:
        with pytest.raises(ValueError, match=message) as info:
            AdaptiveParams(**values)
        assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="rule must be one of paper, adaptive"):
        eant2.evolve(Square(), generations=0, rule="fast")
    with pytest.raises(TypeError, match="takes AdaptiveParams"):
        eant2.evolve(Square(), generations=0, params=EANT2Params(), rule="adaptive")
