"""EANT2 speed: one generation at the paper's settings, and where a CMA-ES iteration's time goes.

Figures (``python -m pipelines.bench --only eant2``; BLAS limited to one thread by the runner):

- ``iteration``: per CMA-ES iteration at ``n`` weights (83, the paper's mean size at
  generation 15) with pycma's population ``4 + int(3 ln n)``: network evaluation
  (``net.forward`` on the 1023 training inputs, plus ``task.fitness``) against pycma's
  bookkeeping (ask/tell through ``eant2.cmaes.maximise`` on a fitness costing microseconds).
  Measured side by side in one process; ``evaluation_over_pycma`` < 1 means evaluation is the
  smaller part.
- ``maximise``: per iteration of ``eant2.cmaes.maximise`` at n = 40, 60, 83 (``maximise_split``):
  the real fitness against a cheap one (pycma alone, the floor), interleaved, CPU time, and the
  evaluation timed inside the run against the same call in a tight loop. What it showed (2026-12,
  this 2-core VM): pycma behaves the same on both (an eigendecomposition every iteration either
  way); what the real run adds is the evaluation, about 1.4x slower in situ than alone (pycma
  evicts its caches between calls; reusing buffers does not help), pycma's ``tell`` ~5% slower
  after a real evaluation, and ~1% our loop. A numba forward was tried and not kept: ``np.tanh``
  (SIMD) is about half the forward; numba's ``math.tanh`` costs 20 ns an element against
  numpy's 1.5-2 (no SVML in this llvmlite), and a prototype with a vectorised tanh of its own
  (agreeing with the numpy path to 2e-16 of scale) was 10-20% slower alone, 5-9% in situ.
- ``generation``: wall time of one exploration generation (``EANT2.step``) at the paper's
  settings (population 30, 2 children, 2 CMA-ES runs each = 120 runs of up to 500 iterations)
  on the processes executor with 2 workers, from a synthetic population of 30 distinct
  structures of 40..83 genes grown by the mutation operators (weights those of the zero
  function). The time includes starting the worker pool (about a second).

``quick`` shrinks both (fewer repetitions; population 3, 10 iterations) for tests.

``python -m pipelines.bench.eant2 --reference`` makes the committed reference run instead: the
paper's settings for ``--generations`` (15) exploration generations with ``--seed`` (0; the
same Generator as ``pipelines.run``'s ``seed=0``), writing one CSV row per generation
(generation 0 = after ``init``) and the best genome as JSON after each one
(``reports/reference/eant2_paper_seed0.csv`` / ``.json``).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from eant2.algorithm import EANT2, EANT2Params, EANT2State, population_metrics
from eant2.cmaes import CMAESSettings, default_popsize, maximise
from eant2.executors import EXECUTORS, ExecutionParams
from eant2.genome import Genome, minimal
from eant2.inputs import input_basis
from eant2.mutation import MutationParams, mutate
from eant2.network import compile
from eant2.protocol import METRIC_NAMES
from eant2.selection import Individual
from eant2.tasks.visual_servoing import load_task

#: grow structures only (no connection removal) so a target size is reached quickly; the last
#: genes one at a time (a connection or a bias), so the size is exact
_GROW = MutationParams(remove_connection=0.0)
_GROW_ONE = MutationParams(add_subnetwork=0.0, remove_connection=0.0)


def grown(size: int, rng: np.random.Generator) -> Genome:
    """A genome of ``size`` genes (usually exactly; at least), mutated from the minimal one."""
    genome = minimal(10, 3)
    while len(genome) < size:
        near = size - len(genome) <= 12 and bool(genome.hidden_neurons())
        try:
            genome = mutate(genome, rng, _GROW_ONE if near else _GROW)
        except ValueError:  # every connection and bias is there already: add a neuron
            genome = mutate(genome, rng, _GROW)
    return genome


def _seconds_per_call(fn: Any, repeats: int) -> float:
    """Median wall time of ``fn()`` over ``repeats`` rounds of 10 calls."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(10):
            fn()
        times.append((time.perf_counter() - start) / 10)
    return float(np.median(times))


def iteration_split(task: Any, n: int, repeats: int, iterations: int) -> dict[str, float]:
    """Per CMA-ES iteration at about ``n`` weights: evaluation vs pycma's ask/tell (ms)."""
    rng = np.random.default_rng(0)
    genome = grown(n, rng)
    net, lam = compile(genome), default_popsize(len(genome))
    W = genome.weights + 0.01 * rng.standard_normal((lam, len(genome)))
    moves = net.forward(W, task.inputs)
    forward = _seconds_per_call(lambda: net.forward(W, task.inputs), repeats)
    fitness = _seconds_per_call(lambda: task.fitness(moves), repeats)

    def cheap(X: np.ndarray) -> np.ndarray:  # microseconds: what remains is pycma
        return -np.sum(X**2, axis=1)

    settings = CMAESSettings(std_tol=0.0, max_iterations=iterations)
    start = time.perf_counter()
    result = maximise(cheap, genome.weights + 1.0, rng, settings)
    pycma = (time.perf_counter() - start) / result.iterations
    evaluation = forward + fitness
    return {
        "n_weights": float(len(genome)),
        "popsize": float(lam),
        "forward_ms": 1e3 * forward,
        "fitness_ms": 1e3 * fitness,
        "evaluation_ms": 1e3 * evaluation,
        "pycma_ask_tell_ms": 1e3 * pycma,
        "evaluation_over_pycma": evaluation / pycma,
    }


def maximise_split(
    task: Any, sizes: tuple[int, ...], repeats: int, iterations: int
) -> dict[str, dict[str, float]]:
    """Per CMA-ES iteration (ms) of ``maximise`` at each size in ``sizes``, side by side.

    At each ``n``, interleaved over ``repeats`` rounds of ``iterations`` iterations (medians of
    process CPU time): ``real_ms``, ``maximise`` on the network's real fitness (numpy forward,
    the active task kernel, inputs prepared once as ``eant2.exploitation`` does); ``pycma_ms``,
    the same on a fitness costing microseconds (pycma alone: the floor); ``ours_ms`` their
    difference. ``evaluation_in_situ_ms`` is the real evaluation timed inside the real run,
    ``evaluation_alone_ms`` the same call repeated in a tight loop: in situ it is slower (pycma
    evicts its data and code between calls), which is most of what ``ours_ms`` adds to the
    evaluation alone; ``rest_ms`` is what remains (our loop around ask/tell, pycma slowed by
    the evaluation's cache traffic; noise makes it negative at times).
    """
    return {str(n): _maximise_at(task, n, repeats, iterations) for n in sizes}


def _maximise_at(task: Any, n: int, repeats: int, iterations: int) -> dict[str, float]:
    """``maximise_split``'s figures at one size."""
    rng = np.random.default_rng(n)
    genome = grown(n, rng)
    net, lam, inputs = compile(genome), default_popsize(len(genome)), input_basis(task.inputs)
    spent = [0.0]

    def real(W: np.ndarray) -> np.ndarray:
        start = time.process_time()
        values = task.fitness(net.forward(W, inputs))
        spent[0] += time.process_time() - start
        return np.asarray(values)

    def cheap(W: np.ndarray) -> np.ndarray:
        return -np.sum(W**2, axis=1)

    settings = CMAESSettings(std_tol=0.0, max_iterations=iterations)
    W = genome.weights + 0.01 * rng.standard_normal((lam, len(genome)))
    real(W)  # a fresh process loads the fused task kernel on its first call
    figures: dict[str, list[float]] = {k: [] for k in ("real", "pycma", "in_situ", "alone")}
    for rep in range(repeats):
        spent[0] = 0.0
        start = time.process_time()
        result = maximise(real, genome.weights, np.random.default_rng(rep), settings)
        figures["real"].append((time.process_time() - start) / result.iterations)
        figures["in_situ"].append(spent[0] / (result.iterations + 1))  # + the start vector
        start = time.process_time()
        result = maximise(cheap, genome.weights + 1.0, np.random.default_rng(rep), settings)
        figures["pycma"].append((time.process_time() - start) / result.iterations)
        spent[0] = 0.0
        for _ in range(iterations):
            real(W)
        figures["alone"].append(spent[0] / iterations)
    ms = {k: 1e3 * float(np.median(v)) for k, v in figures.items()}
    return {
        "n_weights": float(len(genome)),
        "popsize": float(lam),
        "real_ms": ms["real"],
        "pycma_ms": ms["pycma"],
        "ours_ms": ms["real"] - ms["pycma"],
        "evaluation_in_situ_ms": ms["in_situ"],
        "evaluation_alone_ms": ms["alone"],
        "rest_ms": ms["real"] - ms["pycma"] - ms["in_situ"],
    }


def generation_time(
    task: Any, population_size: int, max_iterations: int, n_workers: int
) -> dict[str, float]:
    """Wall time of one ``EANT2.step`` on a synthetic population (module docstring)."""
    rng = np.random.default_rng(1)
    sizes = np.linspace(40, 83, population_size).astype(int)
    population = []
    seen: set[object] = set()
    for size in sizes:
        genome = grown(int(size), rng)
        while genome.structure_key() in seen:
            genome = mutate(genome, rng, _GROW)
        seen.add(genome.structure_key())
        population.append(Individual(genome, -0.85))
    state = EANT2State(task, (1, 2, 3, 4), 5, tuple(population), 0)
    params = EANT2Params(population_size=population_size, cma_max_iterations=max_iterations)
    with EANT2(params, ExecutionParams("processes", n_workers=n_workers)) as algo:
        start = time.perf_counter()
        _, metrics = algo.step(state)
        wall = time.perf_counter() - start
    runs = population_size * params.children_per_individual * params.cma_runs_per_child
    return {
        "population_size": float(population_size),
        "n_workers": float(n_workers),
        "cma_max_iterations": float(max_iterations),
        "cma_runs": float(runs),
        "cma_iterations": metrics["cma_iterations"],
        "mean_parent_genes": float(np.mean([len(i.genome) for i in population])),
        "wall_s": wall,
        "ms_per_cma_iteration_per_worker": 1e3 * wall * n_workers / metrics["cma_iterations"],
    }


def run(quick: bool) -> dict[str, Any]:
    task = load_task()
    return {
        "iteration": iteration_split(
            task, n=83, repeats=3 if quick else 20, iterations=20 if quick else 300
        ),
        "maximise": maximise_split(
            task,
            sizes=(40,) if quick else (40, 60, 83),
            repeats=2 if quick else 7,
            iterations=10 if quick else 300,
        ),
        "generation": generation_time(
            task,
            population_size=3 if quick else 30,
            max_iterations=10 if quick else 500,
            n_workers=2,
        ),
    }


COLUMNS = (
    "generation",
    *METRIC_NAMES,
    "cma_iterations",
    "population_size",
    "generation_wall_s",
    "wall_time_s",
)


def reference_run(
    stem: Path, seed: int, generations: int, params: EANT2Params, execution: ExecutionParams
) -> None:
    """The paper-setting run (module docstring); files are rewritten as it goes."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    csv_path, json_path = stem.with_suffix(".csv"), stem.with_suffix(".json")
    commit = subprocess.run(
        ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=False
    ).stdout.strip()
    task = load_task()
    started = time.perf_counter()
    with threadpool_limits(limits=1), EANT2(params, execution) as algo, csv_path.open("w") as out:
        writer = csv.DictWriter(out, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        clock = time.perf_counter()
        state = algo.init(task, np.random.default_rng(np.random.SeedSequence(seed)))
        metrics = {**population_metrics(state), "cma_iterations": float("nan")}
        for generation in range(generations + 1):
            if generation > 0:
                clock = time.perf_counter()
                state, metrics = algo.step(state)
            now = time.perf_counter()
            row = {**metrics, "generation_wall_s": now - clock, "wall_time_s": now - started}
            writer.writerow(row)
            out.flush()
            best = state.population[0]
            record = {
                "seed": seed,
                "git_commit": commit,
                "params": dataclasses.asdict(params),
                "execution": dataclasses.asdict(execution),
                "generation": generation,
                "metrics": row,
                "genome": best.genome.to_dict(),
            }
            tmp = json_path.with_suffix(".json.tmp")
            tmp.write_text(json.dumps(record, indent=1) + "\n")
            os.replace(tmp, json_path)
            print(f"generation {generation}: {row}", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipelines.bench.eant2")
    parser.add_argument("--reference", action="store_true", help="make the reference run")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--generations", type=int, default=15)
    parser.add_argument("--executor", default="processes", choices=EXECUTORS)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--population", type=int, default=30, help="(smaller for a smoke test)")
    parser.add_argument("--max-iterations", type=int, default=500, help="(likewise)")
    parser.add_argument("--out", type=Path, default=Path("reports/reference/eant2_paper_seed0"))
    args = parser.parse_args(argv)
    if not args.reference:
        print(json.dumps(run(quick=False), indent=2))
        return 0
    params = EANT2Params(population_size=args.population, cma_max_iterations=args.max_iterations)
    execution = ExecutionParams(args.executor, n_workers=args.workers)
    reference_run(args.out, args.seed, args.generations, params, execution)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
