"""The reference NEAT run: 100,000 generations (paper section 4.3), results as small files.

``python -m baselines.neat_reference --seed 0 --pop-size 150 --generations 100000 \\
    --out reports/reference/neat_100k_seed0`` writes, flushing as it goes so that a partial run
survives:

- ``<out>.csv``: the per-generation metrics (``NEAT.step``) at generation 1 and every 100th,
  ``generation`` counting evaluated generations (1-based) plus ``wall_time_s``;
- ``<out>.json``: settings, task checksum, the best fitness at the paper's generations 3,000,
  25,000 and 100,000 next to the paper's values, timing, and the best genome; rewritten every
  5,000 generations (``"status": "running"``) and at the end (``"finished"``);
- ``<out>.ini``: the neat-python configuration of the run.

With ``--checkpoint PATH`` the state is saved there every 5,000 generations and an interrupted
run continues from it (the CSV is cut back to the checkpoint). One BLAS thread (threadpoolctl);
run it under ``nice`` on a shared machine. No tracking: this is the library-only reference.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from baselines.neat import NEAT, NEATParams, NEATState, genome_to_dict
from baselines.neat_config import write_ini
from eant2.checkpoint import load_checkpoint, save_checkpoint
from eant2.protocol import Metrics
from eant2.tasks import visual_servoing

#: Paper section 4.3: NEAT's best fitness "after around 25,000 generations" (better / worse
#: runs), flat until 100,000; the best network has 17 genes (2 hidden), 1 gene added after 3,000.
PAPER = {"fitness_25000_better": -0.33, "fitness_25000_worse": -0.38, "best_size": 17}
MILESTONES = (3_000, 25_000, 100_000)
COLUMNS = ("generation", "best_fitness", "mean_fitness", "best_size", "best_hidden",
           "test_fitness", "evaluations", "mean_size", "species", "wall_time_s")  # fmt: skip
EVERY, SAVE_EVERY = 100, 5_000


def _summary(
    params: NEATParams, seed: int, state: NEATState, milestones: dict[int, Metrics], **extra: Any
) -> dict[str, Any]:
    best = state.best
    return {
        "seed": seed,
        "generations_done": state.generation,
        "params": dataclasses.asdict(params),
        # load_task verified the data file against this checksum when the run started; the
        # file on disk may have changed since.
        "task_sha256": visual_servoing.EXPECTED_SHA256,
        "milestones": {str(g): milestones[g] for g in sorted(milestones)},
        "paper": PAPER,
        "best_genome": None if best is None else genome_to_dict(best, params),
        **extra,
    }


def _write_json(path: Path, summary: dict[str, Any]) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(summary, indent=1) + "\n")
    os.replace(tmp, path)


def _resume(
    checkpoint: Path | None, csv_path: Path
) -> tuple[NEATState | None, float, dict[int, Metrics]]:
    """The checkpointed state (if any), its wall time and milestones; cut the CSV back to it."""
    if checkpoint is None or not checkpoint.exists():
        return None, 0.0, {}
    state, meta = load_checkpoint(checkpoint, expected_algorithm="neat")
    with csv_path.open() as f:
        rows = [r for r in csv.DictReader(f) if int(r["generation"]) <= state.generation]
    with csv_path.open("w", newline="") as f:
        writer = csv.DictWriter(f, COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    milestones = {
        int(r["generation"]): {k: float(v) for k, v in r.items()}
        for r in rows
        if int(r["generation"]) in MILESTONES
    }
    return state, float(meta["wall_time_s"]), milestones


def run_reference(
    out: Path, seed: int, pop_size: int, generations: int, checkpoint: Path | None = None
) -> dict[str, Any]:
    """Run NEAT (paper settings, ``pop_size``) for ``generations``; see the module docstring."""
    params = NEATParams(pop_size=pop_size)
    algorithm, task = NEAT(params), visual_servoing.load_task()
    out.parent.mkdir(parents=True, exist_ok=True)
    csv_path, json_path = out.with_suffix(".csv"), out.with_suffix(".json")
    write_ini(params, out.with_suffix(".ini"))
    state, wall, milestones = _resume(checkpoint, csv_path)
    if state is None:
        state = algorithm.init(task, np.random.default_rng(seed))
        with csv_path.open("w", newline="") as f:
            csv.DictWriter(f, COLUMNS).writeheader()
    start = time.perf_counter() - wall
    with csv_path.open("a", newline="") as f:
        writer = csv.DictWriter(f, COLUMNS)
        while state.generation < generations:
            state, metrics = algorithm.step(state)
            g = state.generation
            row = {"generation": g, **metrics, "wall_time_s": time.perf_counter() - start}
            if g in MILESTONES:
                milestones[g] = row
            if g == 1 or g % EVERY == 0 or g == generations:
                writer.writerow({k: row[k] for k in COLUMNS})
                f.flush()
            if g % SAVE_EVERY == 0 or g == generations:
                elapsed = time.perf_counter() - start
                if checkpoint is not None:
                    meta = {"algorithm": "neat", "fingerprint": f"reference-{seed}-{pop_size}"}
                    save_checkpoint(checkpoint, state, {**meta, "wall_time_s": elapsed})
                status = "finished" if g == generations else "running"
                summary = _summary(
                    params,
                    seed,
                    state,
                    milestones,
                    status=status,
                    wall_time_s=elapsed,
                    ms_per_generation=elapsed / g * 1e3,
                    load_average=os.getloadavg(),
                )
                _write_json(json_path, summary)
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m baselines.neat_reference", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("reports/reference/neat_100k_seed0"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--pop-size", type=int, default=150)
    parser.add_argument("--generations", type=int, default=100_000)
    parser.add_argument("--checkpoint", type=Path, default=None)
    args = parser.parse_args(argv)
    with threadpool_limits(limits=1):
        summary = run_reference(
            args.out, args.seed, args.pop_size, args.generations, args.checkpoint
        )
    print(json.dumps({k: summary[k] for k in ("generations_done", "milestones", "wall_time_s")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
