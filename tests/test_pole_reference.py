"""The committed pole runs are what they say: every solved run of a method on the page has its
network kept beside it (the lever runs, which only count, keep none), and the networks replay
as solutions (``python -m eant2.evaluate GENOME --task VARIANT``): the first seed of each cell,
generalisation included without velocities, by the same code a user runs (NEAT's as its runs
ran them, by neat-python's ``RecurrentNetwork``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from eant2.evaluate import replay
from pipelines.study.pole_runs import LEVERS, METHODS, RUNS_FILE, read_runs

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / RUNS_FILE
GENOMES = RUNS.parent / "genomes"


def _solved() -> list[tuple[str, str, int, int | None]]:
    runs = read_runs(RUNS)
    solved = runs[runs["solved"] == 1]
    return [
        (
            r.method,
            r.variant,
            int(r.seed),
            None if pd.isna(r.generalisation) else int(r.generalisation),
        )
        for r in solved.itertuples()
    ]


def test_every_solved_run_has_its_network_kept() -> None:
    solved = _solved()
    missing = [
        f"{m}-{v}-seed{s}.json"
        for m, v, s, _ in solved
        if m in METHODS and not (GENOMES / f"{m}-{v}-seed{s}.json").is_file()
    ]
    assert not missing, f"{len(missing)} solved runs without a genome, e.g. {missing[:3]}"
    assert not [p.name for p in GENOMES.glob("lever_*.json")]
    assert {m for m, *_ in solved} <= {*METHODS, *LEVERS}


@pytest.mark.slow
def test_the_first_network_of_each_cell_replays_as_a_solution() -> None:
    firsts: dict[tuple[str, str], tuple[int, int | None]] = {}
    for method, variant, seed, generalisation in _solved():
        # NEAT genomes are neat-python's format (eant2.evaluate --task replays CGE genomes);
        # lever runs keep no genome
        if method != "neat" and method in METHODS:
            firsts.setdefault((method, variant), (seed, generalisation))
    assert len(firsts) >= 5
    for (method, variant), (seed, generalisation) in firsts.items():
        figures = replay(str(GENOMES / f"{method}-{variant}-seed{seed}.json"), variant)
        assert figures["solved"] == 1.0 and figures["steps_balanced"] == 100_000, (method, variant)
        if generalisation is not None:
            assert figures["generalisation"] == generalisation >= 200


@pytest.mark.slow
def test_a_kept_network_replays_as_typed() -> None:
    method, variant, seed, _ = next(
        r for r in _solved() if r[1] == "double_pole_no_velocities" and r[0] == "eant2"
    )
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "eant2.evaluate",
            str(GENOMES / f"{method}-{variant}-seed{seed}.json"),
            "--task",
            variant,
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert json.loads(result.stdout)["solved"] == 1.0
