"""The speed floor of a sweep as it ran, against its measured wall time (issue 13, item 1).

``pipelines.bench.floor`` predicts the floor before a sweep, at assumed sizes (every CMA-ES
iteration at 83 weights, NEAT's populations after 50 generations). After the sweep the sizes are
known, so this costs the libraries' work at the sizes the sweep really had:

- pycma: for every EANT2 run and generation, ``cma_iterations`` (the metric) x the CPU time of
  one pycma ask/tell iteration at ``cma_mean_weights`` weights (the runs' dimension weighted by
  iterations; pycma's default population for that size), interpolated linearly between
  ``pycma_ms`` measured here at ``POINTS``;
- neat-python: for every NEAT run, its ``generations`` x the CPU time of one generation of
  neat-python *as shipped* (``DefaultGenome``, ``DefaultSpeciesSet``; zero-cost fitness) on that
  run's final population, loaded from its checkpoint in the sweep folder. The populations only
  grow (no deletions in the paper's NEAT settings), so this overstates the floor where they
  grew during the run: population 30 from 13 to ~19 genes; population 150 mostly to 15-18 genes
  within 20,000 generations, but one seed of the paper sweep (seed 0) kept growing to ~27
  (``mean_size``; 55 connections a genome at the end, neat-python 42.7 ms a generation there
  against 12.3 ms on seed 1's final population).

The floor is that CPU time over the machine's 2 cores; the wall time is the sweep's own
(``pipelines.sweeptime``: every stretch, end to end). The ratio is wall over floor (goal 1.25).
The fixed-topology ablation is not part of the issue's sweep and is costed separately when
``--ablation-time`` is given (its pycma work is not: IPOP's populations differ per restart).

``python -m pipelines.bench.sweepfloor --experiment paper --sweep-dir multirun/paper
--time reports/paper-sweep-time.json --out floor.json``
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from eant2.checkpoint import load_checkpoint
from eant2.tasks.visual_servoing import load_task
from pipelines import sweeptime
from pipelines.bench.floor import neat_library_ms, pycma_ms
from pipelines.loop import CHECKPOINT, read_run_id
from pipelines.methods import checkpoint_classes, load_methods
from pipelines.report.data import Selection, load_experiment, open_client
from pipelines.report.history import load_history

POINTS: tuple[int, ...] = (10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 120)
CORES = 2


def pycma_curve(points: Sequence[int], iterations: int) -> dict[int, float]:
    """CPU ms of one pycma iteration at each ``n`` of ``points`` (``floor.pycma_ms``)."""
    return {n: pycma_ms(n, iterations) for n in points}


def pycma_seconds(iterations: np.ndarray, weights: np.ndarray, curve: Mapping[int, float]) -> float:
    """Seconds of ``iterations[i]`` pycma iterations at ``weights[i]`` each (NaN rows: none)."""
    ns = np.array(sorted(curve), dtype=float)
    ms = np.array([curve[int(n)] for n in ns])
    ok = np.isfinite(iterations) & np.isfinite(weights) & (iterations > 0)
    if np.any(weights[ok] > ns[-1]) or np.any(weights[ok] < ns[0]):
        raise ValueError(f"weights outside the measured range {ns[0]:.0f}..{ns[-1]:.0f}")
    return float(np.sum(iterations[ok] * np.interp(weights[ok], ns, ms)) / 1e3)


def _checkpoints(sweep_dir: Path) -> dict[str, Path]:
    """MLflow run id -> checkpoint file, for every job folder of the sweep that has both."""
    found = {}
    for folder in sorted(p for p in sweep_dir.iterdir() if p.is_dir()):
        run_id = read_run_id(folder)
        if run_id is not None and (folder / CHECKPOINT).is_file():
            found[run_id] = folder / CHECKPOINT
    return found


def measure(
    uri: str, experiment: str, sweep_dir: Path, time_log: Path, iterations: int
) -> dict[str, Any]:
    """Floor, measured wall time and ratio of the sweep (module docstring)."""
    load_before = os.getloadavg()[0]
    client = open_client(uri)
    data = load_experiment(client, Selection(experiment, statuses=("FINISHED",), dataset="v2"))
    runs = data.runs
    curve = pycma_curve(POINTS, iterations)
    per_run: list[dict[str, Any]] = []
    eant2 = runs[runs["method"] == "eant2"]
    cma = load_history(client, list(eant2["run_id"]), keys=("cma_iterations", "cma_mean_weights"))
    for run in eant2.to_dict(orient="records"):
        rows = cma[cma["run_id"] == run["run_id"]]
        seconds = pycma_seconds(
            rows["cma_iterations"].to_numpy(), rows["cma_mean_weights"].to_numpy(), curve
        )
        per_run.append({"run_id": run["run_id"], "group": run["algorithm"], "floor_s": seconds})
    checkpoints = _checkpoints(sweep_dir)
    task = load_task()
    classes = checkpoint_classes(load_methods(), "neat", task)
    neat_runs = runs[runs["method"] == "neat"]
    stock_ms: dict[str, float] = {}
    for run in neat_runs.to_dict(orient="records"):
        path = checkpoints.get(run["run_id"])
        if path is None:
            raise SystemExit(
                f"sweepfloor: no checkpoint of NEAT run {run['run_id']} in {sweep_dir}"
            )
        state, _ = load_checkpoint(path, "neat", classes=classes)
        ms = neat_library_ms(state.population, state.params, state.innovations)
        stock_ms[run["run_id"]] = ms
        seconds = state.generation * ms / 1e3
        per_run.append({"run_id": run["run_id"], "group": run["algorithm"], "floor_s": seconds})
    library_s = sum(r["floor_s"] for r in per_run)
    floor_s = library_s / CORES
    wall = sweeptime.summary(sweeptime.read_segments(time_log))
    wall_s = float(wall["total_wall_s"])
    groups: dict[str, float] = {}
    for row in per_run:
        groups[row["group"]] = groups.get(row["group"], 0.0) + row["floor_s"] / 3600
    return {
        "library_cpu_h": library_s / 3600,
        "floor_h": floor_s / 3600,
        "wall_h": wall_s / 3600,
        "ratio": wall_s / floor_s if floor_s else float("nan"),
        "goal_ratio": 1.25,
        "library_cpu_h_by_group": groups,
        "pycma_ms_by_weights": curve,
        "neat_stock_ms_by_run": stock_ms,
        "runs_costed": len(per_run),
        "sweep_time": wall,
        "load_average_while_measuring": [load_before, os.getloadavg()[0]],
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pipelines.bench.sweepfloor", description=__doc__
    )
    parser.add_argument("--uri", default="sqlite:///mlflow.db")
    parser.add_argument("--experiment", default="paper")
    parser.add_argument("--sweep-dir", type=Path, default=Path("multirun/paper"))
    parser.add_argument("--time", type=Path, default=Path("reports/paper-sweep-time.json"))
    parser.add_argument("--iterations", type=int, default=200, help="pycma iterations per block")
    parser.add_argument("--out", type=Path, default=None, help="write the figures as JSON here")
    options = parser.parse_args(argv)
    if not options.time.is_file():
        raise SystemExit(f"sweepfloor: no sweep time log at {options.time}")
    if not options.sweep_dir.is_dir():
        raise SystemExit(f"sweepfloor: no sweep folder at {options.sweep_dir}")
    with threadpool_limits(1):
        figures = measure(
            options.uri, options.experiment, options.sweep_dir, options.time, options.iterations
        )
    print(
        "sweepfloor: libraries alone {floor_h:.2f} h on 2 cores | the sweep {wall_h:.2f} h wall"
        " | ratio {ratio:.2f} (goal <= 1.25)".format(**figures),
        file=sys.stderr,
    )
    text = json.dumps(figures, indent=1) + "\n"
    if options.out is not None:
        options.out.write_text(text)
    else:
        print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
