"""The pole study's sweeps and its runs from the store: seeds 0-49 of each method on each
pole variant, resumable, into ``runs.csv``.

``python -m pipelines.study pole run [--only eant2:single_pole,...] [--seeds 0-49]
[--dry-run]`` runs the seeds in rounds of ``ROUND`` (seeds 0-9 of every cell, then 10-19,
...), each round through the cells of ``pipelines.study.pole_runs.CELLS`` in order (cheapest
first), so that every cell has seeds early, however long the expensive ones take. Per cell and
round it runs the seeds the runs file does not yet hold as one sweep of ``experiment=pole``
with the variant's evaluation budget (``budget=``, the same for every method),
``tracking.experiment_name=pole_campaign``, ``resume=true`` and a fixed sweep directory per
cell (``SWEEP_ROOT/<method>/<variant>``); after each sweep ``collect`` appends every finished
run to the runs file (``from_store``) and keeps each solved run's network in ``genomes/``. So an
interruption costs at most the unfinished runs' progress since their last checkpoint.

What a method needs for the budget to bind: EANT2, NEAT and CoSyNE get
``algorithm.generations`` far above what the budget allows (the run ends at the budget or its
first solution); fixed_cmaes keeps its 20 IPOP restarts and gets the budget as its own
``max_evaluations``; NEAT's input count follows the variant. A method of the runs file that is
a setting of an algorithm (``LABELS``: NEAT at Table 1's setting, ``neat``, and with a target
number of species, ``neat_target``) adds the overrides that select it, and its runs are told
apart by their ``variant`` tag. Everything else is ``experiment=pole``'s setting per method.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from pipelines.study import Study, StudyError
from pipelines.study.pole_runs import (
    ALL_SEEDS,
    BUDGETS,
    CELL_SEEDS,
    CELLS,
    GENOMES,
    LEVERS,
    METHODS,
    SEEDS,
    read_runs,
    recorded,
)
from pipelines.study.store import Store, export_genomes

EXPERIMENT = "pole_campaign"
#: The fixed sweep directories of the cells (``multirun/pole_campaign/<method>/<variant>``).
SWEEP_ROOT = Path("multirun") / EXPERIMENT
#: Seeds per cell and round.
ROUND = 10
#: Generations that never bind before the budget (EANT2 and NEAT).
UNBOUNDED_GENERATIONS = 1_000_000
NEAT_INPUTS = {"single_pole": 4, "double_pole": 6, "double_pole_no_velocities": 3}
#: A runs-file method that is not an algorithm's name: (algorithm, its run's ``variant`` tag,
#: the overrides that select it). ``neat`` is the Table-1 setting (``run=pole_neat_table1``),
#: ``neat_target`` experiment=pole's own NEAT setting, tagged so that its rows stay apart;
#: ``eant2_adaptive_memory`` the adaptive rule from one recurrent hidden neuron (and with one
#: restart a generation, ``eant2_adaptive_memory_restarts``).
LABELS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "neat": ("neat", "table1", ("run=pole_neat_table1",)),
    "neat_target": ("neat", "target_species", ("variant=target_species",)),
    "eant2_adaptive_fresh": (
        "eant2_adaptive",
        "fresh_memory",
        ("variant=fresh_memory", "algorithm.fresh_memory=true"),
    ),
    "eant2_adaptive_memory": (
        "eant2_adaptive",
        "memory_start",
        ("variant=memory_start", "algorithm.initial_structure=memory"),
    ),
    "eant2_adaptive_memory_restarts": (
        "eant2_adaptive",
        "memory_start_restarts",
        (
            "variant=memory_start_restarts",
            "algorithm.initial_structure=memory",
            "algorithm.restarts=1",
        ),
    ),
    **{
        lever: ("eant2_adaptive", lever, (f"variant={lever}", *changes))
        for lever, (_, changes) in LEVERS.items()
    },
}


def method_of(tags: dict[str, str]) -> str:
    """The runs-file method of a run from its tags: its algorithm, or the ``LABELS`` entry of its
    algorithm and variant (a run without a variant tag, as the first campaign's NEAT runs of
    the Table-1 setting, is its algorithm)."""
    pair = (tags["algorithm"], tags.get("variant"))
    return next((m for m, (a, v, _) in LABELS.items() if (a, v) == pair), tags["algorithm"])


def overrides(
    method: str, variant: str, seeds: Sequence[int], root: Path = SWEEP_ROOT
) -> list[str]:
    """The ``pipelines.run -m`` overrides of one sweep of a cell (module docstring)."""
    budget = BUDGETS[variant]
    algorithm, _, selected = LABELS.get(method, (method, "", ()))
    per_algorithm = {
        "eant2": [f"algorithm.generations={UNBOUNDED_GENERATIONS}"],
        "eant2_adaptive": [f"algorithm.generations={UNBOUNDED_GENERATIONS}"],
        "neat": [
            f"algorithm.generations={UNBOUNDED_GENERATIONS}",
            f"algorithm.num_inputs={NEAT_INPUTS[variant]}",
        ],
        "fixed_cmaes": [f"algorithm.max_evaluations={budget}"],
        "cosyne": [f"algorithm.generations={UNBOUNDED_GENERATIONS}"],
    }[algorithm]
    return [
        "experiment=pole",
        f"task={variant}",
        f"algorithm={algorithm}",
        *selected,
        f"seed={','.join(str(s) for s in seeds)}",
        f"budget={budget}",
        *per_algorithm,
        f"tracking.experiment_name={EXPERIMENT}",
        "tracking.writer=inline",  # no writer process per job: a run's steps are few
        "resume=true",
        f"hydra.sweep.dir={root / method / variant}",
        # in a cell's directory only the seed varies: a job's directory (its checkpoint) is named
        # for it, not for every override, whose names outgrow a file name's 255 bytes
        "hydra.sweep.subdir=seed${seed}",
    ]


def rounds(
    seeds: Sequence[int],
    size: int,
    cells: Sequence[tuple[str, str]],
    done: set[tuple[str, str, int]],
) -> Iterator[tuple[list[int], tuple[str, str]]]:
    """``(seeds to run, cell)`` per round and cell with seeds left (module docstring)."""
    for i in range(0, len(seeds), size):
        for method, variant in cells:
            allowed = CELL_SEEDS.get((method, variant), SEEDS)
            chunk = seeds[i : i + size]
            todo = [s for s in chunk if s in allowed and (method, variant, s) not in done]
            if todo:
                yield todo, (method, variant)


def parse_seeds(text: str | None) -> list[int]:
    """``A-B`` (or ``A``) within ``ALL_SEEDS``; all of them when None (each cell runs those of
    its own, ``CELL_SEEDS`` or ``SEEDS``)."""
    if text is None:
        return list(ALL_SEEDS)
    try:
        low, _, high = text.partition("-")
        seeds = list(range(int(low), int(high or low) + 1))
    except ValueError:
        seeds = []
    if not seeds or not set(seeds) <= set(ALL_SEEDS):
        raise StudyError(
            f"--seeds {text!r}: give A-B within {ALL_SEEDS.start}-{ALL_SEEDS.stop - 1}"
        )
    return seeds


def parse_cells(text: str | None) -> list[tuple[str, str]]:
    """``method:variant,...`` of ``CELLS``; all of them, cheapest first, when None."""
    if text is None:
        return list(CELLS)
    cells = [tuple(c.split(":", 1)) for c in text.split(",")]
    bad = [":".join(c) for c in cells if c not in CELLS]
    if bad:
        allowed = ", ".join(f"{m}:{v}" for m, v in CELLS)
        raise StudyError(f"--only {bad[0]!r}: not a cell; allowed: {allowed}")
    return [(c[0], c[1]) for c in cells]


def sweeps(study: Study, only: str | None = None, seeds: str | None = None) -> Iterator[list[str]]:
    """The campaign's sweeps that the runs file still needs, round by round."""
    chosen, cells = parse_seeds(seeds), parse_cells(only)
    done = recorded(read_runs(study.runs))
    for chunk, (method, variant) in rounds(chosen, ROUND, cells, done):
        yield overrides(method, variant, chunk, SWEEP_ROOT)


def from_store(store: Store, study: Study) -> tuple[pd.DataFrame, list[str]]:
    """A runs-file row for every FINISHED run of the campaign's experiment that the runs file
    does not hold, ordered by method, variant, seed; each solved run's network exported into
    ``genomes/<method>-<variant>-seed<S>.json`` (when missing or just recorded; not for the lever
    runs, ``pole_runs.LEVERS``, which only count). A note counts
    the genomes the robustness file does not yet hold, with the command that adds them
    (``robustness_note``: replaying them takes minutes each without velocities, so collecting
    does not wait for it)."""
    client = store.client
    experiment = client.get_experiment_by_name(study.mlflow_experiment)
    found = client.search_runs([experiment.experiment_id], "attributes.status = 'FINISHED'")
    skip = recorded(read_runs(study.runs))
    rows: dict[tuple[str, str, int], dict[str, Any]] = {}
    solved_runs = []
    for run in found:
        tags, metrics = run.data.tags, run.data.metrics
        if "algorithm" not in tags:
            continue  # a sweep's parent
        key = (method_of(tags), tags["dataset"], int(tags["seed"]))
        solved = metrics.get("solved", 0.0) == 1.0
        target = study.out / GENOMES / f"{key[0]}-{key[1]}-seed{key[2]}.json"
        kept = key[0] in METHODS  # a lever run's network is not kept (nor replayed)
        if kept and solved and (key not in skip or not target.exists()):
            solved_runs.append((run.info.run_id, target.stem))
        if key in skip:
            continue
        rows[key] = {
            "method": key[0],
            "variant": key[1],
            "seed": key[2],
            "solved": int(solved),
            "evaluations_to_solve": int(metrics["evaluations_to_solve"]) if solved else None,
            "evaluations": int(metrics["evaluations"]),
            "generalisation": (
                int(metrics["generalisation"]) if solved and "generalisation" in metrics else None
            ),
            "budget": int(run.data.params["budget"]),
            "wall_time_s": round(float(metrics["wall_time_s"]), 1),
            "git_commit": tags["git_commit"],
        }
    export_genomes(client, solved_runs, study.out / GENOMES)
    return pd.DataFrame([rows[k] for k in sorted(rows)]), robustness_note(study.out)


def robustness_note(folder: Path) -> list[str]:
    """One note when genomes of ``folder`` lack a row of its robustness file: how many, and the
    command that computes them (``pipelines.study.pole_robustness``); none otherwise."""
    from pipelines.study.pole_robustness import ROBUSTNESS_FILE, unscored

    out = folder / ROBUSTNESS_FILE.name
    left = unscored(folder / GENOMES, out)
    if not left:
        return []
    command = "python -m pipelines.study.pole_robustness"
    if folder != ROBUSTNESS_FILE.parent:
        command += f" --genomes {folder / GENOMES} --out {out}"
    return [f"{len(left)} solutions without robustness figures ({command})"]
