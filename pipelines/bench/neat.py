"""NEAT baseline speed: milliseconds per generation, split into neat-python's own work and ours.

One run, side by side, one BLAS thread (``python -m pipelines.bench`` sets it): for population
150 and 30 (paper section 4.1) a seeded run is warmed up, then each measured generation is timed
as a whole (``NEAT.step``) and its population's evaluation is timed again on its own:

- ``evaluate_ms``: our part, the vectorised networks on all 1023 tasks (``network_ms``) plus the
  task's batched fitness (``task_fitness_ms``);
- ``neat_ms``: the rest of the step, i.e. neat-python's reproduction (crossover, mutation),
  stagnation and speciation plus the adapter's bookkeeping (``step_ms - evaluate_ms``; the
  re-timed evaluation finds its structures compiled, so compiling new ones counts here).

Each figure comes as wall time (``*_ms``) and as this process's CPU time (``*_cpu_ms``): on a
shared machine wall time also counts waiting for a core, CPU time is what one core spends.
For comparison, ``activate``: neat-python's per-sample ``FeedForwardNetwork.create`` +
``activate`` on the 1023 tasks plus the fitness, per genome and scaled to a generation, against
our ``evaluate_cpu_ms``. Target (issue 5): ``step_cpu_ms`` <= 25 at population 150 on one core.
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable
from functools import partial
from typing import Any, TypeVar

import neat
import numpy as np

from baselines.neat import NEAT, NEATParams
from baselines.neat.config import neat_config
from baselines.neat.evaluate import evaluate_genomes
from eant2.tasks.visual_servoing import load_task

TARGET_MS = 25.0
T = TypeVar("T")


def _ms(run: Callable[[], T]) -> tuple[tuple[float, float], T]:
    """(wall, CPU) milliseconds of one call, and its result."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = run()
    return ((time.perf_counter() - wall) * 1e3, (time.process_time() - cpu) * 1e3), result


def _generations(task: Any, pop_size: int, warmup: int, measured: int) -> dict[str, float]:
    params = NEATParams(pop_size=pop_size)
    algorithm = NEAT(params)
    genome_config = neat_config(params).genome_config
    state = algorithm.init(task, np.random.default_rng(0))
    for _ in range(warmup):
        state, _ = algorithm.step(state)
    rows: dict[str, list[tuple[float, float]]] = {"step": [], "network": [], "task_fitness": []}
    for _ in range(measured):
        genomes = list(state.population.values())
        times, (state, _) = _ms(partial(algorithm.step, state))
        rows["step"].append(times)
        times, moves = _ms(partial(evaluate_genomes, genomes, genome_config, task.inputs))
        rows["network"].append(times)
        rows["task_fitness"].append(_ms(partial(task.fitness, moves))[0])
    figures: dict[str, float] = {}
    for suffix, column in (("ms", 0), ("cpu_ms", 1)):
        step, network, fitness = (statistics.median(r[column] for r in rows[k]) for k in rows)
        figures.update(
            {
                f"step_{suffix}": step,
                f"evaluate_{suffix}": network + fitness,
                f"network_{suffix}": network,
                f"task_fitness_{suffix}": fitness,
                f"neat_{suffix}": step - network - fitness,
            }
        )
    figures["generations_measured"] = float(measured)
    figures["hours_per_100k_generations"] = figures["step_ms"] * 100_000 / 3.6e6
    return figures


def _activate(task: Any, genomes: list[Any], config: neat.Config) -> float:
    """CPU milliseconds per genome: neat-python's create + activate row by row, and fitness."""

    def one(genome: Any) -> None:
        network = neat.nn.FeedForwardNetwork.create(genome, config)
        moves = np.array([network.activate(row) for row in task.inputs.tolist()])
        task.fitness(moves)

    return statistics.median(_ms(partial(one, g))[0][1] for g in genomes)


def run(quick: bool) -> dict[str, Any]:
    """Figures for population 150 and 30 (see the module docstring)."""
    load_before = os.getloadavg()[0]
    task = load_task()
    warmup, measured = (3, 5) if quick else (50, 200)
    figures: dict[str, Any] = {
        f"pop_{pop}": _generations(task, pop, warmup, measured) for pop in (150, 30)
    }
    params = NEATParams()
    config = neat_config(params)
    state = NEAT(params).init(task, np.random.default_rng(1))
    genomes = list(state.population.values())[: 3 if quick else 20]
    per_genome = _activate(task, genomes, config)
    ours = figures["pop_150"]["evaluate_cpu_ms"]
    figures["activate"] = {
        "per_genome_cpu_ms": per_genome,
        "pop_150_generation_cpu_ms": per_genome * 150,
        "vectorised_pop_150_generation_cpu_ms": ours,
        "speedup": per_genome * 150 / ours,
    }
    # a shared machine: the 1-minute load average around the measurement, for reading the figures
    figures["load_average"] = [load_before, os.getloadavg()[0]]
    figures["cpu_count"] = os.cpu_count()
    figures["target_ms_pop_150"] = TARGET_MS
    figures["meets_target"] = figures["pop_150"]["step_cpu_ms"] <= TARGET_MS
    return figures
