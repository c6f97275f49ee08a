"""The fixed-topology ablation: one hidden layer of k tanh neurons, weights by IPOP-CMA-ES.

Does growing the structure (EANT2) beat optimising a fixed one of the same size with the same
number of fitness evaluations? The fixed network is written as a CGE genome
(``fully_connected``), so ``eant2.network.compile`` evaluates it exactly as EANT2's genomes.
pycma's ``fmin2`` runs every restart in one call, which could be neither checkpointed nor
logged between, so each ``step`` here is one CMA-ES run (one IPOP restart). The gene count, the
restarts, the budget, the structures and the metrics: docs/design.md, "The fixed network".
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from eant2.algorithm import GenomeController
from eant2.cmaes import CMAESSettings, default_popsize, maximise
from eant2.episodic import SOLVED, EpisodicTask, maximise_until_solved
from eant2.genes import ACTIVATIONS, FORWARD, INPUT, NEURON, RECURRENT
from eant2.genome import Genome, minimal
from eant2.inputs import input_basis
from eant2.network import compile
from eant2.protocol import ALGORITHMS, FloatArray, Metrics, Task

__all__ = ["FixedCMAES", "FixedCMAESParams", "FixedCMAESState", "fully_connected", "n_genes"]

#: ``FixedCMAESParams.structure`` values (docs/design.md, "The fixed network")
STRUCTURES = ("layer", "recurrent", "igel")
#: Candidates evaluated per ``Network.forward`` call: late IPOP populations have 10^4..10^6
#: members, and ``forward`` holds ``(lam, n_neurons, n_tasks)`` values at once.
CHUNK = 256


@dataclasses.dataclass(frozen=True)
class FixedCMAESParams:
    """The ablation's parameters (docs/design.md, "The fixed network").

    ``max_evaluations``: the budget, EANT2's cumulative evaluations at generation 15; default
    9,314,210, the v1 reference run (``reports/reference/v1/paper_seed0_history.csv``, seed 0,
    generation 15): a paper sweep sets it from its own EANT2 runs. ``hidden``: k. ``sigma0``,
    ``std_tol``: as EANT2's CMA-ES (``cma_sigma0``, ``cma_std_tol``). ``popsize``: of the first
    run (None: pycma's default); ``incpopsize``: pycma's IPOP factor; ``max_iterations``: a
    run's cap (None: pycma's default ``maxiter``; the smoke and quick presets set a small one
    so that their few steps make several restarts).
    """

    hidden: int = 6
    max_evaluations: int = 9_314_210
    sigma0: float = 0.5
    std_tol: float = 5e-5
    popsize: int | None = None
    incpopsize: float = 2.0
    max_iterations: int | None = None
    hidden_activation: str = "tanh"
    output_activation: str = "identity"
    structure: str = "layer"

    def __post_init__(self) -> None:
        if self.structure not in STRUCTURES:
            raise ValueError(
                f"FixedCMAESParams.structure must be one of {', '.join(STRUCTURES)}; "
                f"got {self.structure!r}"
            )
        _check_int("hidden", self.hidden, 1)
        _check_int("max_evaluations", self.max_evaluations, 2)
        if self.popsize is not None:
            _check_int("popsize", self.popsize, 2, "None or ")
        if self.max_iterations is not None:
            _check_int("max_iterations", self.max_iterations, 1, "None or ")
        _check_number("sigma0", self.sigma0, low=0.0, strict=True)
        _check_number("std_tol", self.std_tol, low=0.0, strict=False)
        _check_number("incpopsize", self.incpopsize, low=1.0, strict=False)
        for name in ("hidden_activation", "output_activation"):
            value = getattr(self, name)
            if value not in ACTIVATIONS:
                raise ValueError(
                    f"FixedCMAESParams.{name} must be one of {', '.join(ACTIVATIONS)}; "
                    f"got {value!r}"
                )


@dataclasses.dataclass(frozen=True, eq=False)
class FixedCMAESState:
    """A run's state (picklable: the checkpoint). ``runs``: CMA-ES runs made (the next run's
    index); ``weights (n_genes,)``: the best so far (None before the first run); ``run_fitness``:
    each run's best; ``metrics``: of the last step (repeated once the budget is spent)."""

    task: Task | EpisodicTask
    entropy: tuple[int, ...]
    runs: int = 0
    weights: FloatArray | None = None
    fitness: float = -math.inf
    evaluations: int = 0
    run_fitness: tuple[float, ...] = ()
    metrics: Metrics | None = None
    solved: bool = False  # episodic tasks: a run passed the success test (then step repeats)


def n_genes(n_inputs: int, n_outputs: int, hidden: int) -> int:
    """Genes (= weights) of ``fully_connected``: ``n_outputs + hidden * (n_inputs + n_outputs)``."""
    return n_outputs + hidden * (n_inputs + n_outputs)


def fully_connected(
    n_inputs: int,
    n_outputs: int,
    hidden: int,
    hidden_activation: str = "tanh",
    output_activation: str = "identity",
    recurrent: bool = False,
) -> Genome:
    """The CGE genome of ``n_inputs -> hidden -> n_outputs``, fully connected, all weights 0.

    Gene order: output 0 (id 0, arity ``hidden``), then each hidden neuron (ids ``n_outputs``
    ..) followed by its ``n_inputs`` input genes (and, if ``recurrent``, one recurrent jumper
    from every neuron, outputs first); then each other output ``j`` (id ``j``, arity
    ``hidden``) followed by one forward jumper per hidden neuron.
    """
    for name, value, low in (("n_inputs", n_inputs, 1), ("n_outputs", n_outputs, 1)):
        _check_int(name, value, low)
    _check_int("hidden", hidden, 1)
    genes: list[tuple[int, int, int]] = [(NEURON, 0, hidden)]  # (kind, id, arity)
    hidden_ids = range(n_outputs, n_outputs + hidden)
    sources = range(n_outputs + hidden) if recurrent else range(0)
    for h in hidden_ids:
        genes.append((NEURON, h, n_inputs + len(sources)))
        genes.extend((INPUT, i, 0) for i in range(n_inputs))
        genes.extend((RECURRENT, s, 0) for s in sources)
    for j in range(1, n_outputs):
        genes.append((NEURON, j, hidden))
        genes.extend((FORWARD, h, 0) for h in hidden_ids)
    kind, ids, arity = (np.array(column) for column in zip(*genes, strict=True))
    return Genome(
        kind=kind.astype(np.int8),
        id=ids.astype(np.int64),
        weight=np.zeros(len(genes)),
        arity=arity.astype(np.int64),
        n_inputs=n_inputs,
        n_outputs=n_outputs,
        hidden_activation=hidden_activation,
        output_activation=output_activation,
    )


def pycma_maxiter(n: int, popsize: int) -> int:
    """pycma's default ``maxiter``, ``100 + 150 * (N+3)**2 // popsize**0.5`` (a run's cap)."""
    return int(100 + 150 * (n + 3) ** 2 // popsize**0.5)


def run_rng(entropy: tuple[int, ...], run: int) -> np.random.Generator:
    """The Generator of CMA-ES run ``run`` (its start point, then its samples)."""
    return np.random.default_rng(np.random.SeedSequence(list(entropy), spawn_key=(run,)))


@ALGORITHMS.register("fixed_cmaes", FixedCMAESParams, (FixedCMAESState,))
class FixedCMAES:
    """The fixed one-hidden-layer network, one IPOP-CMA-ES run per step (docs/design.md,
    "The fixed network")."""

    def __init__(self, params: FixedCMAESParams) -> None:
        self.params = params

    def genome(self, task: Task | EpisodicTask) -> Genome:
        """The fixed structure for ``task`` (weights 0; docs/design.md, "The fixed network")."""
        p = self.params
        roles = (p.hidden_activation, p.output_activation)
        if p.structure == "igel" and getattr(task, "markovian", True):
            return minimal(task.n_inputs, task.n_outputs, *roles)
        recurrent = p.structure != "layer"
        return fully_connected(task.n_inputs, task.n_outputs, p.hidden, *roles, recurrent)

    def check_task(self, task: Task | EpisodicTask) -> None:
        """Refuse a recurrent structure on a one-step task, with one line naming why."""
        if not isinstance(task, EpisodicTask) and self.params.structure != "layer":
            raise ValueError(
                f"FixedCMAESParams.structure={self.params.structure!r} needs an episodic task: "
                "a one-step task evaluates each network once from the zero state; use layer"
            )

    def popsize(self, run: int, n_weights: int) -> int:
        """Population of run ``run``: pycma's IPOP rule ``popsize0 * incpopsize**run``."""
        first = self.params.popsize or default_popsize(n_weights)
        return int(first * self.params.incpopsize**run)

    # -- the protocol -------------------------------------------------------------------------

    def init(self, task: Task | EpisodicTask, rng: np.random.Generator) -> FixedCMAESState:
        """The state before the first run: the run's entropy, nothing evaluated."""
        self.check_task(task)
        entropy = tuple(int(x) for x in rng.integers(0, 2**32, size=4, dtype=np.uint64))
        return FixedCMAESState(task, entropy)

    def step(self, state: FixedCMAESState) -> tuple[FixedCMAESState, Metrics]:
        """CMA-ES run ``state.runs`` from a fresh random start; a no-op once the budget is
        spent (the next run cannot evaluate its start point and one population)."""
        if state.solved and state.metrics is not None:
            return state, dict(state.metrics)
        genome = self.genome(state.task)
        n = len(genome)
        popsize = self.popsize(state.runs, n)
        remaining = self.params.max_evaluations - state.evaluations
        affordable = (remaining - 1) // popsize  # the start point costs one evaluation
        cap = self.params.max_iterations or pycma_maxiter(n, popsize)
        iterations = min(affordable, cap)
        if affordable < 1:
            if state.metrics is None:
                raise ValueError(
                    f"fixed_cmaes: max_evaluations={self.params.max_evaluations} cannot pay for "
                    f"one population of {popsize} plus the start point"
                )
            return state, {**state.metrics, "cma_iterations": 0.0}
        rng = run_rng(state.entropy, state.runs)
        x0 = rng.normal(0.0, self.params.sigma0, size=n)
        settings = CMAESSettings(
            sigma0=self.params.sigma0,
            std_tol=self.params.std_tol,
            max_iterations=iterations,
            popsize=popsize,
        )
        task = state.task
        if isinstance(task, EpisodicTask):
            net = compile(genome)
            result = maximise_until_solved(lambda W: task.rollout(net, W), x0, rng, settings)
        else:
            result = maximise(_fitness(task, genome), x0, rng, settings)
        solved = result.stop_reason == SOLVED
        better = state.weights is None or result.fitness > state.fitness or solved
        weights = result.weights if better else state.weights
        assert weights is not None
        run_fitness = (*state.run_fitness, float(result.fitness))
        new = dataclasses.replace(
            state,
            runs=state.runs + 1,
            weights=np.array(weights),
            fitness=float(result.fitness) if better else state.fitness,
            evaluations=state.evaluations + result.evaluations,
            run_fitness=run_fitness,
            solved=solved,
        )
        controller = GenomeController(genome.with_weights(weights))
        if isinstance(new.task, EpisodicTask):
            test = new.fitness  # an episodic task has no test set
        else:
            test = float(new.task.test_fitness(controller(new.task.test_inputs)))
        metrics: Metrics = {
            "best_fitness": new.fitness,
            "mean_fitness": float(np.mean(run_fitness)),
            "best_size": float(n),
            "best_hidden": float(self.params.hidden),
            "test_fitness": test,
            "evaluations": float(new.evaluations),
            "restart": float(state.runs),
            "popsize": float(popsize),
            "cma_iterations": float(result.iterations),
            "run_fitness": float(result.fitness),
        }
        if isinstance(new.task, EpisodicTask):
            metrics["solved"] = float(solved)
            if solved:
                replay = new.task.replay(compile(genome), weights)
                metrics.update((k, v) for k, v in replay.items() if k not in ("fitness", "solved"))
                metrics["evaluations_to_solve"] = float(new.evaluations)
        return dataclasses.replace(new, metrics=metrics), dict(metrics)

    def best(self, state: FixedCMAESState) -> GenomeController:
        if state.weights is None:
            raise ValueError("fixed_cmaes: no controller before the first CMA-ES run (step once)")
        return GenomeController(self.genome(state.task).with_weights(state.weights))

    def controller_artifact(self, state: FixedCMAESState) -> dict[str, Any]:
        """``best/genome.json`` (the genome's JSON form, loadable with ``Genome.from_dict``)
        and ``best/best.json`` (its fitness, the runs and evaluations it took)."""
        best = self.best(state)
        return {
            "genome.json": best.genome.to_dict(),
            "best.json": {
                "fitness": state.fitness,
                "runs": state.runs,
                "evaluations": state.evaluations,
            },
        }


def _fitness(task: Task, genome: Genome) -> Any:
    """``W (lam, n_weights) -> (lam,)`` training fitness of ``genome``'s structure, in chunks."""
    net = compile(genome)
    inputs = input_basis(task.inputs)

    def fitness(W: FloatArray) -> FloatArray:
        parts = [
            task.fitness(net.forward(W[i : i + CHUNK], inputs)) for i in range(0, len(W), CHUNK)
        ]
        return np.concatenate(parts)

    return fitness


def _check_int(name: str, value: object, low: int, prefix: str = "") -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(
            f"FixedCMAESParams.{name} must be {prefix}an integer >= {low}, got {value!r}"
        )


def _check_number(name: str, value: object, low: float, strict: bool) -> None:
    number = isinstance(value, int | float) and not isinstance(value, bool)
    ok = number and math.isfinite(value) and (value > low if strict else value >= low)  # type: ignore[arg-type,operator]
    if not ok:
        bound = f"> {low:g}" if strict else f">= {low:g}"
        raise ValueError(f"FixedCMAESParams.{name} must be a finite number {bound}, got {value!r}")
