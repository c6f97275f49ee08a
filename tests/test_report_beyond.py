"""The report's page "Beyond the paper" on a store made by real smoke runs.

The store: ``python -m pipelines.run -m algorithm=eant2,neat,jacobian,no_move experiment=smoke
seed=0,1`` and one tiny ``fixed_cmaes`` run, in a temporary folder. Every check compares the
page's numbers with what something else computed: the runs' logged fitness, the command line
``python -m eant2.evaluate``, the run's NEAT genome file.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mlflow import MlflowClient
from stores import empty_store

from eant2 import evaluate
from pipelines.report import beyond, beyond_data, cmapage, servo_page
from pipelines.report import build as report
from pipelines.report.curves import PlotSettings
from pipelines.report.data import Selection, load_experiment, open_client
from pipelines.report.neat_network import NEAT_GENOME_FILE, from_neat
from pipelines.report.summary import run_summary

pytestmark = [
    pytest.mark.timeout(300),
    pytest.mark.filterwarnings("ignore:The ``noload`` loader strategy:DeprecationWarning"),
]
ROOT = Path(__file__).resolve().parents[1]
LEARNERS = {("eant2", 0), ("eant2", 1), ("neat", 0), ("neat", 1), ("fixed_cmaes", 0)}


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("HYDRA_FULL_ERROR", None)
    result = subprocess.run(
        [sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=240
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return result


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path]:
    folder = tmp_path_factory.mktemp("smoke")
    empty_store(folder / "mlflow.db")  # the runs find a migrated store (not what is tested here)
    sweep = "algorithm=eant2,neat,jacobian,no_move"
    _run(["-m", "pipelines.run", "-m", sweep, "experiment=smoke", "seed=0,1"], folder)
    tiny = ["algorithm.generations=1", "algorithm.max_evaluations=2000"]
    _run(["-m", "pipelines.run", "algorithm=fixed_cmaes", "experiment=smoke", *tiny], folder)
    return f"sqlite:///{folder / 'mlflow.db'}", folder


@pytest.fixture(scope="module")
def page(store: tuple[str, Path]) -> tuple[MlflowClient, pd.DataFrame, beyond_data.Beyond]:
    client = open_client(store[0])
    data = load_experiment(client, Selection("smoke"))
    per_run = run_summary(data.runs, data.history)
    return client, per_run, beyond_data.collect(client, data.dataset, data.dataset_sha256, per_run)


@pytest.mark.slow
def test_the_table_has_a_row_per_method_seed_damping_and_step(
    page: tuple[MlflowClient, pd.DataFrame, beyond_data.Beyond],
) -> None:
    found = page[2]
    closed = found.closed_loop
    steps = range(1, beyond_data.STEPS + 1)
    expected = {(a, s, d, k) for a, s in LEARNERS for d in beyond_data.DAMPINGS for k in steps} | {
        (a, None, d, k) for a in evaluate.NAMED for d in beyond_data.DAMPINGS for k in steps
    }
    got = [
        (a, None if pd.isna(s) else int(s), d, k)
        for a, s, d, k in closed[["algorithm", "seed", "damping", "step"]].itertuples(index=False)
    ]
    assert len(got) == len(set(got)) and set(got) == expected
    assert found.notes == ()  # every learner run logged its controller
    assert {(c.algorithm, c.seed) for c in found.controllers} == LEARNERS
    assert {c.file for c in found.controllers if c.algorithm == "neat"} == {NEAT_GENOME_FILE}
    assert set(found.one_step["algorithm"]) == {a for a, _ in LEARNERS} | set(evaluate.NAMED)
    assert closed[list(beyond_data._STEP_COLUMNS)].notna().all().all()


def test_the_jacobian_rows_are_the_command_lines_figures(
    store: tuple[str, Path], page: tuple[MlflowClient, pd.DataFrame, beyond_data.Beyond]
) -> None:
    closed = page[2].closed_loop
    for damping in beyond_data.DAMPINGS:
        argv = ["-m", "eant2.evaluate", "jacobian", "--steps", "10", "--damping", str(damping)]
        figures = json.loads(_run([*argv, "--json"], store[1]).stdout)
        mine = closed[(closed["algorithm"] == "jacobian") & (closed["damping"] == damping)]
        for s in ("train", "test"):
            for m in ("fitness", "converged", "failed"):
                assert mine[f"{s}_{m}"].tolist() == figures[s][m], (damping, s, m)
    damped = closed[(closed["algorithm"] == "jacobian") & (closed["damping"] == 0.5)]
    assert np.all(np.diff(damped["train_fitness"]) > 0) and damped["train_fitness"].iloc[-1] > -0.01


def test_one_step_undamped_is_each_runs_logged_best_fitness(
    store: tuple[str, Path], page: tuple[MlflowClient, pd.DataFrame, beyond_data.Beyond]
) -> None:
    _, per_run, found = page
    logged = per_run.set_index("run_id")
    first = found.closed_loop[
        (found.closed_loop["damping"] == 1.0) & (found.closed_loop["step"] == 1)
    ]
    for row in found.one_step[found.one_step["run_id"] != ""].to_dict(orient="records"):
        run = logged.loc[row["run_id"]]
        assert abs(row["v2 train"] - run["final_best_fitness"]) <= 1e-12
        assert abs(row["v2 test"] - run["final_test_fitness"]) <= 1e-12
        loop = first[first["run_id"] == row["run_id"]]
        assert abs(loop["train_fitness"].item() - run["final_best_fitness"]) <= 1e-12
    # the test sets are scored as `python -m eant2.evaluate FILE --dataset NAME` scores them
    (neat,) = [c for c in found.controllers if (c.algorithm, c.seed) == ("neat", 1)]
    path = store[1] / "neat.json"
    path.write_text(json.dumps(neat.data))
    scores = found.one_step[found.one_step["run_id"] == neat.run_id].iloc[0]
    for column, (name, which) in beyond_data.ONE_STEP.items():
        assert scores[column] == evaluate.evaluate(str(path), name)[f"{which}_fitness"], column


def test_the_neat_network_is_its_genome(
    page: tuple[MlflowClient, pd.DataFrame, beyond_data.Beyond],
) -> None:
    _, per_run, found = page
    for c in (c for c in found.controllers if c.file == NEAT_GENOME_FILE):
        structure = from_neat(c.data)
        enabled = [link for link in c.data["connections"] if link["enabled"]]
        assert sum(len(links) for links in structure.links.values()) == len(enabled)
        size = per_run.set_index("run_id").loc[c.run_id, "final_best_size"]
        assert structure.genes == size  # node genes + enabled connection genes, as logged
        assert set(structure.outputs) == {0, 1, 2}


def test_runs_without_a_controller_and_other_data_sets_are_notes(
    store: tuple[str, Path], page: tuple[MlflowClient, pd.DataFrame, beyond_data.Beyond]
) -> None:
    client, per_run, _ = page
    elsewhere = client.create_experiment("bare", (store[1] / "bare").as_uri())  # smoke's stays v2
    bare = client.create_run(elsewhere, tags={"algorithm": "eant2", "seed": "7"})
    broken = client.create_run(elsewhere, tags={"algorithm": "eant2", "seed": "8"})
    client.log_dict(broken.info.run_id, {"genes": "none", "n_inputs": 10}, "best/genome.json")
    first = per_run[per_run["algorithm"] == "eant2"].iloc[[0]]
    extra = [first.assign(run_id=r.info.run_id, seed=s) for r, s in ((bare, 7), (broken, 8))]
    found = beyond_data.collect(client, "v2", "", pd.concat([per_run, *extra], ignore_index=True))
    missing, invalid = found.notes
    assert "EANT2 seed 7" in missing and "no best/genome.json" in missing
    assert "EANT2 seed 8" in invalid and "genome" in invalid
    assert {7, 8}.isdisjoint(found.closed_loop["seed"].dropna())
    assert len(found.controllers) == len(LEARNERS)
    other = beyond_data.collect(client, "v1", "", per_run)
    assert other.closed_loop.empty and other.one_step.empty and "data set v1" in other.notes[0]
    drawn = beyond.figure(other)
    assert any("data set v1" in t.get_text() for t in drawn.texts)


def test_scores_are_cached_per_run_and_keyed(
    store: tuple[str, Path], page: tuple[MlflowClient, pd.DataFrame, beyond_data.Beyond]
) -> None:
    client, per_run, found = page
    c = found.controllers[0]
    path = store[1] / ".report-cache" / f"{c.run_id}.json"  # beside the sqlite store
    cached = json.loads(path.read_text())
    cached["figures"]["one_step"]["v2 train"] = 123.0
    path.write_text(json.dumps(cached))
    again = beyond_data.collect(client, "v2", "", per_run)
    assert again.one_step.set_index("run_id").loc[c.run_id, "v2 train"] == 123.0
    cached["key"]["code"] = "another code"
    path.write_text(json.dumps(cached))
    fresh = beyond_data.collect(client, "v2", "", per_run)
    expected = found.one_step.set_index("run_id").loc[c.run_id, "v2 train"]
    assert fresh.one_step.set_index("run_id").loc[c.run_id, "v2 train"] == expected


@pytest.mark.slow
def test_the_pdf_gains_the_pages(store: tuple[str, Path], tmp_path: Path) -> None:
    settings = report.Settings(
        store[0], Selection("smoke"), tmp_path, False, PlotSettings(), figures=True
    )
    _, outputs = report.build_report(settings)
    document = json.loads(outputs.json.read_text())
    titles = document["pages"]
    # the page's findings, in words, reach the summary and its Markdown too
    assert document["findings"] and all(isinstance(f, str) for f in document["findings"])
    assert all(f"- {finding}" in outputs.markdown.read_text() for finding in document["findings"])
    # every page but the title as PNG, numbered as in the PDF
    pngs = sorted((tmp_path / "smoke.figures").iterdir())
    assert [int(p.name[:2]) for p in pngs] == list(range(2, len(titles) + 1))
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    assert titles[-3:] == [beyond.TITLE, servo_page.TITLE, beyond.NEAT_TITLE]
    assert cmapage.TITLE in titles  # the smoke runs include EANT2
    assert beyond.TITLE not in titles[:-3] and len(titles) == 13  # title + 5 + 3 compare + CMA + 3
    pdf = outputs.pdf.read_bytes()
    assert len(re.findall(rb"/Type\s*/Page\b(?!s)", pdf)) == len(titles)
    if shutil.which("pdftotext"):  # poppler: the page's title is text on that page
        at = str(len(titles) - 2)
        text = subprocess.run(
            ["pdftotext", "-f", at, "-l", at, str(outputs.pdf), "-"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        assert "Beyond the paper" in text and "unseen" in text
