"""The fixed-topology ablation (``baselines.fixed_cmaes``): structure, budget, determinism, CLI.

The genome is checked against the network it claims to be (a hand-written one-hidden-layer
forward pass), the budget against a task that counts every training evaluation, and the smoke
preset through ``python -m pipelines.run`` against no movement and its own first step.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mlflow import MlflowClient
from threadpoolctl import threadpool_limits

from baselines.fixed_cmaes import (
    FixedCMAES,
    FixedCMAESParams,
    fully_connected,
    n_genes,
    pycma_maxiter,
)
from eant2.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from eant2.genes import FORWARD, INPUT, NEURON
from eant2.genome import Genome
from eant2.network import compile, reference_forward
from eant2.protocol import METRIC_NAMES
from eant2.tasks.visual_servoing import VisualServoing, load_task
from pipelines.methods import checkpoint_classes, load_methods

ROOT = Path(__file__).resolve().parents[1]
#: Small enough for a second: runs of 40 iterations, the third cut short by the budget.
SMALL = {"max_evaluations": 3000, "max_iterations": 40}


@pytest.fixture(autouse=True)
def one_blas_thread() -> Any:
    """As the pipeline runs it: pycma's small matrix operations slow down on many threads."""
    with threadpool_limits(limits=1):
        yield


@pytest.fixture(scope="module")
def task() -> VisualServoing:
    return load_task()


class CountingTask:
    """``task`` with a count of the training evaluations its ``fitness`` makes."""

    def __init__(self, task: VisualServoing) -> None:
        self.task, self.evaluations = task, 0
        self.n_inputs, self.n_outputs = task.n_inputs, task.n_outputs
        self.inputs, self.test_inputs = task.inputs, task.test_inputs

    def fitness(self, moves: np.ndarray) -> np.ndarray:
        self.evaluations += int(np.prod(np.shape(moves)[:-2]))
        return self.task.fitness(moves)

    def test_fitness(self, moves: np.ndarray) -> np.ndarray:
        return self.task.test_fitness(moves)


def _history(task: Any, seed: int, steps: int, **params: Any) -> list[dict[str, float]]:
    algorithm = FixedCMAES(FixedCMAESParams(**params))
    state = algorithm.init(task, np.random.default_rng(seed))
    rows = []
    for _ in range(steps):
        state, metrics = algorithm.step(state)
        rows.append(metrics)
    return rows


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("hidden", 0),
        ("hidden", 2.5),
        ("hidden", True),
        ("max_evaluations", 1),
        ("popsize", 1),
        ("sigma0", 0.0),
        ("sigma0", float("nan")),
        ("std_tol", -1e-3),
        ("incpopsize", 0.5),
        ("max_iterations", 0),
        ("hidden_activation", "relu"),
    ],
)
def test_bad_params_fail_with_one_line_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError) as caught:
        FixedCMAESParams(**{field: value})
    message = str(caught.value)
    assert message.startswith(f"FixedCMAESParams.{field} must be ") and "\n" not in message
    assert repr(value) in message


def test_the_registry_builds_it_from_its_params_and_refuses_unknown_keys() -> None:
    entry = load_methods()["fixed_cmaes"]
    assert entry.params is FixedCMAESParams
    assert entry.build(hidden=3).params == FixedCMAESParams(hidden=3)  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) layers"):
        entry.build(layers=2)


@pytest.mark.parametrize("hidden", [1, 6, 7])
def test_genome_is_the_fully_connected_one_hidden_layer_network(hidden: int) -> None:
    genome = fully_connected(10, 3, hidden)
    assert len(genome) == n_genes(10, 3, hidden) == 3 + 13 * hidden
    counts = {k: int(np.sum(genome.kind == k)) for k in (NEURON, INPUT, FORWARD)}
    assert counts == {NEURON: 3 + hidden, INPUT: 10 * hidden, FORWARD: 2 * hidden}
    assert len(genome) == sum(counts.values())  # no bias, no recurrent jumper
    assert len(genome.hidden_neurons()) == hidden
    assert (genome.hidden_activation, genome.output_activation) == ("tanh", "identity")
    # by hand: out_j = a_j * sum_h V[j, h] tanh(U[h] . x), every input to every hidden neuron
    rng = np.random.default_rng(hidden)
    w = rng.normal(size=len(genome))
    X = rng.normal(size=(7, 10))
    block = w[1 : 1 + 11 * hidden].reshape(hidden, 11)  # per hidden neuron: its gene, inputs
    U, V = block[:, 1:], np.empty((3, hidden))
    V[0] = block[:, 0]
    a = np.empty(3)
    a[0] = w[0]
    for j in (1, 2):
        start = 1 + 11 * hidden + (j - 1) * (1 + hidden)
        a[j], V[j] = w[start], w[start + 1 : start + 1 + hidden]
    expected = (np.tanh(X @ U.T) @ V.T) * a
    net = compile(genome)
    assert np.allclose(net.forward(w, X), expected, rtol=0, atol=1e-12)
    assert np.allclose(reference_forward(genome.with_weights(w), X), expected, rtol=0, atol=1e-12)


def test_default_k_matches_eant2s_size_at_generation_15(task: VisualServoing) -> None:
    """The paper's EANT2 has 83 genes at generation 15; k = 6 gives the closest count, 81."""
    algorithm = FixedCMAES(FixedCMAESParams())
    assert algorithm.params.hidden == 6 and len(algorithm.genome(task)) == 81
    assert min(range(1, 20), key=lambda k: abs(n_genes(10, 3, k) - 83)) == 6


def test_same_seed_identical_other_seed_different_no_global_rng(task: VisualServoing) -> None:
    before = np.random.get_state()  # noqa: NPY002 - read to check it is untouched
    first = _history(task, 0, 3, **SMALL)
    after = np.random.get_state()  # noqa: NPY002
    assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))
    assert _history(task, 0, 3, **SMALL) == first
    other = _history(task, 1, 3, **SMALL)
    assert [r["best_fitness"] for r in other] != [r["best_fitness"] for r in first]


def test_budget_is_respected_and_counted_exactly(task: VisualServoing) -> None:
    counting = CountingTask(task)
    algorithm = FixedCMAES(FixedCMAESParams(**SMALL))
    state = algorithm.init(counting, np.random.default_rng(0))  # type: ignore[arg-type]
    rows = []
    for _ in range(5):
        state, metrics = algorithm.step(state)
        rows.append(metrics)
        assert metrics["evaluations"] == counting.evaluations <= SMALL["max_evaluations"]
    # IPOP populations 17, 34, 68; the third run gets what is left: 1 + 14 * 68 of 1318
    assert [r["popsize"] for r in rows[:3]] == [17, 34, 68]
    assert [r["cma_iterations"] for r in rows] == [40, 40, 14, 0, 0]
    assert [r["evaluations"] for r in rows] == [681, 2042, 2995, 2995, 2995]
    assert rows[4] == rows[3] and rows[3] == {**rows[2], "cma_iterations": 0.0}
    assert state.runs == 3 and len(state.run_fitness) == 3
    assert [r["best_fitness"] for r in rows] == sorted(r["best_fitness"] for r in rows)
    assert rows[2]["best_fitness"] == max(state.run_fitness) == state.fitness
    assert rows[2]["mean_fitness"] == pytest.approx(np.mean(state.run_fitness))
    assert set(METRIC_NAMES) <= set(rows[0])


def test_a_budget_below_one_population_is_one_clear_error(task: VisualServoing) -> None:
    algorithm = FixedCMAES(FixedCMAESParams(max_evaluations=10))
    state = algorithm.init(task, np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"^fixed_cmaes: max_evaluations=10 cannot pay"):
        algorithm.step(state)
    with pytest.raises(ValueError, match="no controller before the first CMA-ES run"):
        algorithm.best(state)


def test_a_run_is_capped_by_pycmas_default_maxiter() -> None:
    assert pycma_maxiter(81, 17) == int(100 + 150 * 84**2 // 17**0.5)
    assert pycma_maxiter(81, 17) > pycma_maxiter(81, 68)


def test_checkpoint_resumes_identically_with_exactly_its_classes(
    task: VisualServoing, tmp_path: Path
) -> None:
    registry = load_methods()
    algorithm = registry["fixed_cmaes"].build(**SMALL)
    state = algorithm.init(task, np.random.default_rng(0))
    state, _ = algorithm.step(state)
    path = tmp_path / "state.ckpt"
    save_checkpoint(path, state, {"algorithm": "fixed_cmaes", "fingerprint": "f"})
    classes = checkpoint_classes(registry, "fixed_cmaes", task)
    loaded, _ = load_checkpoint(path, "fixed_cmaes", "f", classes=classes)
    assert algorithm.step(loaded)[1] == algorithm.step(state)[1]
    fewer = tuple(c for c in classes if c.__name__ != "FixedCMAESState")
    with pytest.raises(CheckpointError, match="FixedCMAESState"):
        load_checkpoint(path, "fixed_cmaes", "f", classes=fewer)


def test_the_artifact_is_a_genome_json_scoring_the_best_fitness(task: VisualServoing) -> None:
    algorithm = FixedCMAES(FixedCMAESParams(**SMALL))
    state, metrics = algorithm.step(algorithm.init(task, np.random.default_rng(0)))
    artifact = algorithm.controller_artifact(state)
    genome = Genome.from_dict(artifact["genome.json"])
    assert genome == algorithm.best(state).genome and len(genome) == 81
    score = float(task.fitness(compile(genome).forward(genome.weights, task.inputs)))
    assert score == pytest.approx(metrics["best_fitness"], abs=1e-12)
    assert artifact["best.json"] == {"fitness": state.fitness, "runs": 1, "evaluations": 681}


@pytest.mark.usefixtures("migrated_store")
@pytest.mark.slow
def test_smoke_run_through_the_cli_improves_on_no_movement_and_its_first_step(
    task: VisualServoing, tmp_path: Path
) -> None:
    env = os.environ | {
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    }
    env.pop("HYDRA_FULL_ERROR", None)
    argv = [sys.executable, "-m", "pipelines.run", "algorithm=fixed_cmaes", "experiment=smoke"]
    result = subprocess.run(
        argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "fixed_cmaes seed 0: gen 3/3" in result.stdout + result.stderr
    client = MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    (run,) = client.search_runs([e.experiment_id for e in client.search_experiments()])
    assert run.info.status == "FINISHED" and run.data.tags["algorithm"] == "fixed_cmaes"

    def history(key: str) -> list[float]:
        points = sorted((m.step, m.value) for m in client.get_metric_history(run.info.run_id, key))
        assert [s for s, _ in points] == [0, 1, 2], key
        return [v for _, v in points]

    for key in METRIC_NAMES:
        history(key)
    best = history("best_fitness")
    no_move = float(task.fitness(np.zeros((len(task.inputs), 3))))
    assert best[-1] > best[0] > no_move + 0.3, best
    assert history("test_fitness")[-1] > no_move + 0.3
    assert history("evaluations")[-1] <= 50_000
    assert {a.path for a in client.list_artifacts(run.info.run_id, "best")} == {
        "best/genome.json",
        "best/best.json",
    }
