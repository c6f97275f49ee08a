"""The two CMA-ES engines in distribution: evaluations to a fixed target, pycma against Cholesky.

EANT2 may run its CMA-ES with pycma (``eant2.cmaes``) or with the Cholesky CMA-ES
(``eant2.cholesky_cmaes``, Krause, Arbones & Igel, NeurIPS 2016). They are different
implementations of the same strategy (Hansen's tutorial, arXiv:1604.00772), so their results
differ run by run and should agree in distribution. This compares the number of evaluations
each needs to reach ``f <= TARGET`` on three functions (minimised; both engines maximise
``-f``), each from the same start, with the same settings as EANT2's (population
``4 + int(3 ln n)``, ``SIGMA0``), over independent seeds:

- ``sphere``: ``sum x_i^2`` from ``x = 1``;
- ``ellipsoid``: ``sum 10^(6 (i - 1) / (n - 1)) (R x)_i^2`` with a fixed random rotation ``R``
  (condition 1e6), from ``x = 1``;
- ``rosenbrock``: ``sum 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2`` from ``x = 0``.

A run that stops before the target (a local optimum, pycma's own termination criteria or the
budget) counts as infinitely many evaluations. Per function and ``n``: both engines' medians,
their ratio, and the two-sided Mann-Whitney U test's p-value (scipy).

``python -m pipelines.bench.cma_engines --out reports/reference/cma-engines.json`` writes the
full comparison (n = 10 and 83, 20 seeds each) and a page of it beside (``.md``);
``tests/test_cholesky_cmaes.py`` runs a smaller one and checks the committed one.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import importlib.metadata
import json
import math
import platform
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.stats
from threadpoolctl import threadpool_limits

from eant2 import cholesky_cmaes, cmaes
from eant2.cmaes import CMAESSettings, default_popsize
from pipelines.versions import blas

TARGET = 1e-8
SIGMA0 = 0.5
CONDITION = 1e6
#: evaluations a run may spend, times n^2 (at least ``MIN_BUDGET``)
BUDGET_PER_N2 = 1000
MIN_BUDGET = 200_000
ENGINES: dict[str, Callable[..., cmaes.CMAESResult]] = {
    "pycma": cmaes.maximise,
    "cholesky": cholesky_cmaes.maximise,
}
FUNCTIONS = ("sphere", "ellipsoid", "rosenbrock")


def objective(name: str, n: int) -> tuple[Callable[[np.ndarray], np.ndarray], np.ndarray]:
    """The batch objective ``(lam, n) -> (lam,)`` called ``name`` at ``n`` and its start."""
    if name == "sphere":
        return (lambda X: np.sum(X**2, axis=1)), np.ones(n)
    if name == "ellipsoid":
        R, _ = np.linalg.qr(np.random.default_rng(1000 + n).standard_normal((n, n)))
        scale = CONDITION ** (np.arange(n) / (n - 1))
        return (lambda X: ((X @ R.T) ** 2) @ scale), np.ones(n)
    if name == "rosenbrock":

        def rosenbrock(X: np.ndarray) -> np.ndarray:
            a, b = X[:, :-1], X[:, 1:]
            return np.sum(100.0 * (b - a**2) ** 2 + (1.0 - a) ** 2, axis=1)

        return rosenbrock, np.zeros(n)
    raise ValueError(f"unknown function {name!r}; expected one of {', '.join(FUNCTIONS)}")


def _json(evaluations: float) -> float | None:
    """A run's evaluations for JSON: ``None`` for a run that did not reach the target."""
    return evaluations if math.isfinite(evaluations) else None


class _Reached(Exception):
    """Raised by the objective once a candidate reaches the target (ends the run there)."""


def evaluations_to_target(engine: str, function: str, n: int, seed: int) -> float:
    """Evaluations ``engine`` spends on ``function`` at ``n`` until ``f <= TARGET`` (the start
    vector included; ``inf`` if the run stops first)."""
    f, x0 = objective(function, n)
    spent = [0]

    def fitness(W: np.ndarray) -> np.ndarray:
        values = f(W)
        hits = np.flatnonzero(values <= TARGET)
        if hits.size:
            spent[0] += int(hits[0]) + 1
            raise _Reached
        spent[0] += len(W)
        return -values

    budget = max(MIN_BUDGET, BUDGET_PER_N2 * n * n)
    settings = CMAESSettings(
        sigma0=SIGMA0, std_tol=0.0, max_iterations=budget // default_popsize(n)
    )
    try:
        ENGINES[engine](fitness, x0, np.random.default_rng(seed), settings)
    except _Reached:
        return float(spent[0])
    return math.inf


def _timed_run(task: tuple[str, str, int, int]) -> tuple[float, float]:
    """``evaluations_to_target(*task)`` and the CPU seconds it took (one BLAS thread)."""
    with threadpool_limits(limits=1):
        start = time.process_time()
        evaluations = evaluations_to_target(*task)
        return evaluations, time.process_time() - start


def compare(
    functions: Sequence[str], sizes: Sequence[int], seeds: Sequence[int], jobs: int = 1
) -> dict[str, Any]:
    """Evaluations to target per function, ``n`` and engine, with medians, their ratio and the
    Mann-Whitney p-value. Every run is independent (its own seed), so ``jobs`` processes may
    share them out; the figures do not depend on ``jobs``."""
    tasks = [
        (engine, function, n, seed)
        for n in sorted(sizes, reverse=True)  # the long runs first
        for function in functions
        for seed in seeds
        for engine in ENGINES
    ]
    if jobs > 1:
        with concurrent.futures.ProcessPoolExecutor(max_workers=jobs) as pool:
            done = dict(zip(tasks, pool.map(_timed_run, tasks), strict=True))
    else:
        done = {task: _timed_run(task) for task in tasks}
    cells: dict[str, Any] = {}
    for function in functions:
        for n in sizes:
            runs = {e: [done[(e, function, n, seed)][0] for seed in seeds] for e in ENGINES}
            seconds = {e: sum(done[(e, function, n, seed)][1] for seed in seeds) for e in ENGINES}
            medians = {e: float(np.median(v)) for e, v in runs.items()}
            p = float(scipy.stats.mannwhitneyu(runs["pycma"], runs["cholesky"]).pvalue)
            cell = {
                "function": function,
                "n": n,
                "popsize": default_popsize(n),
                "evaluations": {e: [_json(x) for x in v] for e, v in runs.items()},
                "failed": {e: int(np.sum(np.isinf(v))) for e, v in runs.items()},
                "median": medians,
                "median_ratio_cholesky_over_pycma": medians["cholesky"] / medians["pycma"],
                "mannwhitney_p": p,
                "cpu_s": seconds,
            }
            cells[f"{function}_{n}"] = cell
            print(
                f"cma_engines: {function} n={n}: median evaluations pycma {medians['pycma']:.0f}"
                f" cholesky {medians['cholesky']:.0f} (ratio"
                f" {cell['median_ratio_cholesky_over_pycma']:.3f}), Mann-Whitney p={p:.3f};"
                f" CPU s pycma {seconds['pycma']:.1f} cholesky {seconds['cholesky']:.1f}",
                file=sys.stderr,
                flush=True,
            )
    return cells


def markdown(summary: dict[str, Any]) -> str:
    """The comparison as a page: what was run, and a row per function and ``n``."""
    lines = [
        "# CMA-ES engines in distribution: pycma and the Cholesky CMA-ES",
        "",
        "Written by `python -m pipelines.bench.cma_engines --out reports/reference/"
        "cma-engines.json` (this page is its `.md`; the runs' evaluations are in the `.json`).",
        "",
        f"Evaluations until `f <= {summary['target']:g}` (the start vector included) from the "
        f"same start with `sigma0 = {summary['sigma0']}` and the population `4 + int(3 ln n)`, "
        f"{summary['seeds']} seeds per engine; sphere and rotated ellipsoid (condition "
        f"{summary['ellipsoid_condition']:.0e}) from `x = 1`, Rosenbrock from `x = 0`. pycma "
        f"{summary['pycma']} through `eant2.cmaes.maximise` (as EANT2 runs it), the Cholesky "
        "CMA-ES (Krause, Arbones & Igel, NeurIPS 2016) through `eant2.cholesky_cmaes.maximise`. "
        "A run that stops before the target counts as infinitely many evaluations. Agreement "
        "means: medians within 25 % and no difference at p < 0.01 (two-sided Mann-Whitney U).",
        "",
        "| function | n | median pycma | median Cholesky | ratio | Mann-Whitney p | failed"
        " (pycma / Cholesky) | CPU s (pycma / Cholesky) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for cell in summary["cells"].values():
        median, failed, cpu = cell["median"], cell["failed"], cell["cpu_s"]
        lines.append(
            f"| {cell['function']} | {cell['n']} | {median['pycma']:.0f} |"
            f" {median['cholesky']:.0f} | {cell['median_ratio_cholesky_over_pycma']:.3f} |"
            f" {cell['mannwhitney_p']:.3f} | {failed['pycma']} / {failed['cholesky']} |"
            f" {cpu['pycma']:.1f} / {cpu['cholesky']:.1f} |"
        )
    agree = all(
        0.75 <= c["median_ratio_cholesky_over_pycma"] <= 1.25 and c["mannwhitney_p"] >= 0.01
        for c in summary["cells"].values()
    )
    lines += [
        "",
        "Every row agrees." if agree else "**Not every row agrees** (see the table).",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pipelines.bench.cma_engines", description=__doc__
    )
    parser.add_argument("--out", type=Path, default=Path("reports/reference/cma-engines.json"))
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 83])
    parser.add_argument("--functions", nargs="+", choices=FUNCTIONS, default=list(FUNCTIONS))
    parser.add_argument("--jobs", type=int, default=1, help="processes sharing out the runs")
    parser.add_argument(
        "--page", action="store_true", help="only rewrite the .md page from the --out JSON"
    )
    args = parser.parse_args(argv)
    if args.page:
        args.out.with_suffix(".md").write_text(markdown(json.loads(args.out.read_text())))
        return 0
    cells = compare(args.functions, args.sizes, range(args.seeds), args.jobs)
    summary = {
        "target": TARGET,
        "sigma0": SIGMA0,
        "ellipsoid_condition": CONDITION,
        "seeds": args.seeds,
        "python": platform.python_version(),
        "blas": blas(),  # the kernel moves the last digits (tests/golden/__init__.py)
        "numpy": np.__version__,
        "pycma": importlib.metadata.version("cma"),
        "cells": cells,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=1) + "\n")
    args.out.with_suffix(".md").write_text(markdown(summary))
    print(f"cma_engines: written to {args.out} and its .md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
