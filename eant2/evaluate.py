"""Score a saved controller on the visual-servoing benchmark.

``python -m eant2.evaluate GENOME.json [--data FILE.npz] [--json]`` loads a genome in DESIGN.md's
JSON form (what an EANT2 run logs as ``best/genome.json``; download it from MLflow with
``mlflow artifacts download``), validates it, and prints its fitness (Eq. (1)) on the training and
test start poses, its size and its hidden neurons. The file is only read: JSON, no code runs.

A file that is missing, not JSON, or not a valid genome, and a data file that fails its checksum,
end with one line on stderr (``error: ...``) and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from eant2.genome import Genome
from eant2.network import compile
from eant2.tasks.visual_servoing import load_task


def evaluate(genome: Genome, data: Path | None = None) -> dict[str, float]:
    """Training and test fitness, size (genes) and hidden neurons of ``genome``."""
    task = load_task(data)
    if (genome.n_inputs, genome.n_outputs) != (task.n_inputs, task.n_outputs):
        raise ValueError(
            f"genome has {genome.n_inputs} inputs and {genome.n_outputs} outputs; "
            f"the benchmark needs {task.n_inputs} and {task.n_outputs}"
        )
    network = compile(genome)
    return {
        "train_fitness": float(task.fitness(network.forward(genome.weights, task.inputs))),
        "test_fitness": float(task.test_fitness(network.forward(genome.weights, task.test_inputs))),
        "size": float(len(genome)),
        "hidden": float(len(genome.hidden_neurons())),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eant2.evaluate", description=__doc__)
    parser.add_argument("genome", type=Path, help="genome JSON file (e.g. best/genome.json)")
    parser.add_argument("--data", type=Path, default=None, help="npz data (default: frozen)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args(argv)
    try:
        figures = evaluate(Genome.load(args.genome), args.data)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(figures))
    else:
        print(
            f"{args.genome}: train {figures['train_fitness']:.4f}  "
            f"test {figures['test_fitness']:.4f}  size {figures['size']:.0f} genes  "
            f"hidden {figures['hidden']:.0f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
