"""The pole campaign's cells, budgets and its committed runs file (``runs.csv``).

The campaign (``python -m pipelines.study pole run``, ``make pole``) runs seeds ``SEEDS`` of
every method on every variant (a *cell*), each run ending at its first solution or when its
evaluations reach the variant's ``BUDGETS`` entry. A budget differs per variant, never per
method; success within it is ``solved`` with ``evaluations_to_solve <= budget``
(``within_budget``); a cell of ``CELL_SEEDS`` runs fewer seeds. Each finished run becomes one
row of ``RUNS_FILE`` (``COLUMNS``), which is committed: the page (``pipelines.study.pole``) is
rebuilt from it alone, and the campaign skips every (method, variant, seed) it already holds at
the variant's current budget.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from pipelines.study import StudyError

RUNS_FILE = Path("reports/reference/pole/runs.csv")
#: Where the solutions' genomes are kept, beside the runs file.
GENOMES = "genomes"
#: Our methods on the page, in its order: the runs file's key -> (the page's name, its short
#: name in a sentence). A method of ours is added here, with its cells below. ``neat`` is
#: neat-python's NEAT at Stanley & Miikkulainen's Table 1 setting, ``neat_target`` the same NEAT
#: holding a target number of species (``experiment=pole``'s NEAT setting), ``cosyne`` CoSyNE on
#: the fixed networks; ``eant2_adaptive_memory`` the adaptive rule started from one recurrent
#: hidden neuron (``algorithm.initial_structure=memory``), a user's option, never the
#: from-minimal result; ``eant2_adaptive_fresh`` the rule from the minimal start with
#: ``algorithm.fresh_memory=true`` (a child with new memory searched from scratch, not raced);
#: ``eant2_adaptive_memory_restarts`` the same with one restart a
#: generation (``algorithm.restarts=1``; docs/design.md, "The adaptive rule").
OURS: dict[str, tuple[str, str]] = {
    "eant2": ("EANT2 (ours)", "EANT2"),
    "eant2_adaptive": ("EANT2, adaptive rule (ours)", "EANT2's adaptive rule"),
    "eant2_adaptive_fresh": (
        "EANT2, adaptive rule with fresh memory (ours)",
        "the adaptive rule with fresh memory",
    ),
    "eant2_adaptive_memory": (
        "EANT2, adaptive rule from a memory start (ours)",
        "the adaptive rule from a memory start",
    ),
    "eant2_adaptive_memory_restarts": (
        "EANT2, adaptive rule from a memory start, with restarts (ours)",
        "the adaptive rule from a memory start with restarts",
    ),
    "fixed_cmaes": ("CMA-ES, fixed network (ours)", "our fixed-network CMA-ES"),
    "neat": ("NEAT, neat-python at Table 1's setting (ours)", "our Table-1 NEAT"),
    "neat_target": ("NEAT, target number of species (ours)", "our target-species NEAT"),
    "cosyne": ("CoSyNE, fixed network (ours)", "our CoSyNE"),
}
METHODS = tuple(OURS)
#: The adaptive rule with one lever taken out or changed, for the page's lever table (without
#: velocities only, against the full rule and the paper rule): runs-file key -> (what it
#: changes, the overrides that make it from ``algorithm=eant2_adaptive``).
LEVERS: dict[str, tuple[str, tuple[str, ...]]] = {
    "lever_no_racing": ("no racing", ("algorithm.race_iterations=null",)),
    "lever_no_continue": (
        "no running on of a parent still improving",
        ("algorithm.continue_improving=false",),
    ),
    "lever_no_inherit": ("no inheritance (sigma0 on every weight)", ("algorithm.inherit=false",)),
    "lever_scaled": (
        "step sizes scaled to each weight instead of inherited",
        ("algorithm.inherit=false", "algorithm.step_sizes=scaled"),
    ),
    "lever_no_memory": ("no memory operator", ("algorithm.mutation_add_memory=0",)),
    "lever_saddle": (
        "a new neuron's input weights 0 (the paper's saddle)",
        ("algorithm.mutation_subnetwork_input_sd=0",),
    ),
    "lever_restarts": (
        "one restart a generation added (restarts=1)",
        ("algorithm.restarts=1",),
    ),
    "lever_two_runs": (
        "two CMA-ES runs per child (the paper's)",
        ("algorithm.cma_runs_per_child=2",),
    ),
}
#: Every method the runs file may hold: ours on the page's tables, then the lever runs.
RUN_METHODS = (*METHODS, *LEVERS)
NAMES = {key: name for key, (name, _) in OURS.items()}
SHORT = {key: short for key, (_, short) in OURS.items()}
VARIANTS = ("single_pole", "double_pole", "double_pole_no_velocities")
SEEDS = range(50)
#: Fitness evaluations a run may spend, per variant: 100,000 with velocities (the threshold
#: EANT2's double-pole check uses); 1,000,000 without, above every published mean there
#: (cellular encoding's 840,000 the largest).
BUDGETS: dict[str, int] = {
    "single_pole": 100_000,
    "double_pole": 100_000,
    "double_pole_no_velocities": 1_000_000,
}
#: The order the campaign runs its cells in, cheapest first (time per run measured on a few
#: seeds: EANT2 and fixed-network CMA-ES with velocities and fixed-network CMA-ES without take
#: seconds; NEAT, whose networks run in Python, about a minute with velocities; EANT2 without
#: velocities minutes; NEAT without velocities the most).
CELLS: tuple[tuple[str, str], ...] = (
    ("eant2", "single_pole"),
    ("fixed_cmaes", "single_pole"),
    ("eant2", "double_pole"),
    ("fixed_cmaes", "double_pole"),
    ("fixed_cmaes", "double_pole_no_velocities"),
    ("neat", "single_pole"),
    ("neat", "double_pole"),
    ("eant2", "double_pole_no_velocities"),
    ("neat", "double_pole_no_velocities"),
    ("cosyne", "single_pole"),
    ("cosyne", "double_pole"),
    ("cosyne", "double_pole_no_velocities"),
    ("neat_target", "double_pole"),
    ("neat_target", "double_pole_no_velocities"),
    ("eant2_adaptive", "single_pole"),
    ("eant2_adaptive", "double_pole"),
    ("eant2_adaptive", "double_pole_no_velocities"),
    ("eant2_adaptive_fresh", "single_pole"),
    ("eant2_adaptive_fresh", "double_pole"),
    ("eant2_adaptive_fresh", "double_pole_no_velocities"),
    ("eant2_adaptive_memory", "single_pole"),
    ("eant2_adaptive_memory", "double_pole"),
    ("eant2_adaptive_memory", "double_pole_no_velocities"),
    ("eant2_adaptive_memory_restarts", "single_pole"),
    ("eant2_adaptive_memory_restarts", "double_pole"),
    ("eant2_adaptive_memory_restarts", "double_pole_no_velocities"),
    *((lever, "double_pole_no_velocities") for lever in LEVERS),
)
#: Cells that run other seeds than ``SEEDS``: NEAT without velocities 20, as Stanley &
#: Miikkulainen's Table 2; EANT2's adaptive rule (from either start) 10-59, since its setting
#: was chosen on seeds 0-9 (docs/design.md, "The adaptive rule"), and so do its lever runs.
CELL_SEEDS: dict[tuple[str, str], range] = {
    ("neat_target", "double_pole_no_velocities"): range(20),
    **{
        (method, variant): range(10, 60)
        for method in (
            "eant2_adaptive",
            "eant2_adaptive_fresh",
            "eant2_adaptive_memory",
            "eant2_adaptive_memory_restarts",
        )
        for variant in VARIANTS
    },
    **{(lever, "double_pole_no_velocities"): range(10, 60) for lever in LEVERS},
}
#: Every seed a cell may run.
ALL_SEEDS = range(
    min(r.start for r in (SEEDS, *CELL_SEEDS.values())),
    max(r.stop for r in (SEEDS, *CELL_SEEDS.values())),
)
#: One row per finished run. ``solved``: found a solution (0/1; it may lie beyond the budget
#: when the generation that crossed it found one); ``evaluations_to_solve``: empty if not
#: solved; ``evaluations``: spent in all; ``generalisation``: starts of 625 the solution balanced
#: (empty with velocities, or unsolved); ``wall_time_s``: the run's loop time (start-up not
#: included); ``git_commit``: the code the run came from.
COLUMNS = (
    "method",
    "variant",
    "seed",
    "solved",
    "evaluations_to_solve",
    "evaluations",
    "generalisation",
    "budget",
    "wall_time_s",
    "git_commit",
)
#: the integer columns (``generalisation`` too: a count of starts)
COUNTS = ("seed", "solved", "evaluations_to_solve", "evaluations", "generalisation", "budget")


class RunsFileError(StudyError):
    """The runs file cannot be read as one (a one-line message naming it)."""


def read_runs(path: Path) -> pd.DataFrame:
    """The runs file as a frame with ``COLUMNS`` (empty if ``path`` does not exist)."""
    if not path.exists():
        return pd.DataFrame({c: pd.Series(dtype=object) for c in COLUMNS})
    try:
        frame = pd.read_csv(path)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise RunsFileError(f"{path}: not a runs file ({' '.join(str(exc).split())})") from None
    missing = [c for c in COLUMNS if c not in frame.columns]
    if missing:
        raise RunsFileError(f"{path}: not a runs file (missing columns: {', '.join(missing)})")
    unknown = sorted(set(frame["method"]) - set(RUN_METHODS)) + sorted(
        set(frame["variant"]) - set(VARIANTS)
    )
    if unknown:
        raise RunsFileError(f"{path}: unknown method or variant {unknown[0]!r}")
    # an export beside a running campaign may append a run twice: the first row counts
    return frame[list(COLUMNS)].drop_duplicates(["method", "variant", "seed", "budget"])


def append_rows(path: Path, rows: Iterable[Mapping[str, Any]]) -> int:
    """Append ``rows`` (dicts of ``COLUMNS``) to the runs file, creating it with its header;
    returns how many were written."""
    frame = pd.DataFrame(list(rows), columns=list(COLUMNS))
    if frame.empty:
        return 0
    # counts stay integers in the file when a round holds an unsolved run (an empty cell)
    for column in COUNTS:
        frame[column] = pd.to_numeric(frame[column]).round().astype("Int64")
    path.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(path, mode="a", header=not path.exists(), index=False)
    return len(frame)


def keep(path: Path, runs: pd.DataFrame, fresh: pd.DataFrame) -> pd.DataFrame:
    """``Study.keep`` of the pole: the fresh runs appended to the runs file."""
    append_rows(path, fresh.to_dict(orient="records"))
    return read_runs(path)


def recorded(runs: pd.DataFrame, budgets: Mapping[str, int] = BUDGETS) -> set[tuple[str, str, int]]:
    """The (method, variant, seed) the campaign skips: rows at their variant's current budget
    (a row of another budget is a run of another campaign)."""
    current = runs["budget"].astype("int64") == runs["variant"].map(budgets)
    chosen = runs[current]
    return {
        (str(m), str(v), int(s))
        for m, v, s in zip(chosen["method"], chosen["variant"], chosen["seed"], strict=True)
    }


def within_budget(runs: pd.DataFrame) -> pd.Series:
    """Per row: solved at or before its budget (the success the report counts)."""
    to_solve = pd.to_numeric(runs["evaluations_to_solve"], errors="coerce")
    solved = runs["solved"].astype(float) == 1.0
    return solved & (to_solve <= runs["budget"].astype(float))
