"""Every study's committed page is what its committed runs file gives: ``python -m
pipelines.study NAME page``, as a user types it in a copy of the checkout, rewrites the study's
files with no difference; ``python -m pipelines.study index`` leaves the reference index and the
README's table of findings as committed, so no number on the front page drifts from its page.
The catalog's studies, their command and the sweeps of ``run`` are checked here too."""

from __future__ import annotations

import filecmp
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pipelines.study import catalog
from pipelines.study.cli import main as study

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "reports" / "reference"
#: The studies whose page is quick to remake; the servo loop scores 30 controllers (minutes).
QUICK = ("pole", "ablation15", "cma_levers", "paper")


def _copy(tmp_path: Path) -> Path:
    """The checkout's README and reference folder in ``tmp_path``, where the commands run."""
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    shutil.copytree(REFERENCE, tmp_path / "reports" / "reference")
    return tmp_path


def _run(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "pipelines.study", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=900,
        env={**os.environ, "MPLBACKEND": "Agg", "EANT2_REPORT_CACHE": str(cwd / "cache")},
    )


def _unchanged(copy: Path, files: list[str]) -> list[str]:
    """The ``files`` (relative to the checkout) that differ between ``copy`` and the checkout."""
    return [f for f in files if not filecmp.cmp(copy / f, ROOT / f, shallow=False)]


def _pages(name: str) -> list[str]:
    found = catalog.study(name)
    return [str(found.out / page) for page in found.pages]


@pytest.mark.slow
@pytest.mark.parametrize("name", QUICK)
def test_a_study_page_is_rebuilt_from_its_runs_file_with_no_difference(
    tmp_path: Path, name: str
) -> None:
    copy = _copy(tmp_path)
    done = _run(copy, name, "page")
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.startswith(f"{name}: wrote ")
    assert _unchanged(copy, _pages(name)) == []


@pytest.mark.slow
def test_the_servo_loop_page_is_rendered_from_its_scores_with_no_difference(
    tmp_path: Path,
) -> None:
    """The servo loop's page from its committed scores (``closed_loop.csv``, ``one_step.csv``:
    scoring its 30 controllers again takes minutes; ``tests/test_servo_loop_reference.py``
    replays a genome against them) and runs: the same page and figure."""
    import dataclasses

    import pandas as pd

    from pipelines.report.beyond_data import Beyond
    from pipelines.study import Analysis, servo_loop

    copy = _copy(tmp_path)
    found = dataclasses.replace(
        catalog.study("servo_loop"), out=copy / "reports/reference/servo_loop"
    )
    controllers, notes = servo_loop.read_controllers(found.out)
    scores = {n: pd.read_csv(found.out / f"{n}.csv") for n in ("closed_loop", "one_step")}
    scores = {n: f.astype({"seed": "Int64"}) for n, f in scores.items()}
    beyond = Beyond(scores["closed_loop"], scores["one_step"], tuple(controllers), tuple(notes))
    tables = {"runs": found.rows(), "index": servo_loop._read_index(found.out)}
    servo_loop.render(found, Analysis(tables, {"beyond": beyond}))
    assert _unchanged(copy, _pages("servo_loop")) == []


@pytest.mark.slow
def test_the_index_and_the_readmes_findings_are_the_pages(tmp_path: Path) -> None:
    copy = _copy(tmp_path)
    done = _run(copy, "index")
    assert done.returncode == 0, done.stderr[-3000:]
    assert _unchanged(copy, ["README.md", "reports/reference/README.md"]) == []


def test_every_study_is_in_the_catalog_with_its_runs_file_and_pages() -> None:
    assert set(catalog.STUDIES) == {"paper", "ablation15", "cma_levers", "servo_loop", "pole"}
    for found in catalog.STUDIES.values():
        assert (ROOT / found.runs).is_file(), found.runs
        assert all((ROOT / found.out / page).is_file() for page in found.pages), found.name


def test_the_sweeps_of_run_are_the_presets_resumable_and_timed(capsys) -> None:  # type: ignore[no-untyped-def]
    assert study(["ablation15", "run", "--dry-run"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    # the settling seeds first, then the adaptive rule's seeds, then the screening sweep
    assert len(lines) == 3
    assert "run=ablation_adaptive_rule seed=range(10,15)" in lines[1]
    for line in lines:
        assert "pipelines.run -m experiment=ablation15" in line and "resume=true" in line
        assert line.endswith("time_log=reports/reference/ablation15-time.json")
        # every path a job reads or writes is absolute: a launcher's job may run elsewhere
        assert f"hydra.sweep.dir={Path.cwd() / 'multirun' / 'ablation15'}" in line
        assert f"tracking.uri=sqlite:///{Path.cwd() / 'mlflow.db'}" in line
        assert "hydra/launcher=study_joblib" in line and "skip_recorded=/" in line
    assert "seed=8,9" in lines[0] and "seed=" not in lines[2]
    # another launcher, the same jobs; extra overrides after -- go to every sweep
    argv = ["cma_levers", "run", "--dry-run", "--launcher", "study_slurm", "--", "seed=0"]
    assert study(argv) == 0
    (line,) = capsys.readouterr().out.strip().splitlines()
    assert "hydra/launcher=study_slurm" in line and line.endswith("seed=0")


def test_bad_usage_gets_one_line(capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit) as exit_:
        study(["nope", "page"])
    assert exit_.value.code == 2
    assert "invalid choice: 'nope'" in capsys.readouterr().err
    assert study(["ablation15", "run", "--dry-run", "--only", "eant2:single_pole"]) == 1
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line == "ablation15: --only and --seeds narrow the pole's sweeps only"


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_the_paper_pdf_is_rebuilt_from_the_committed_records(
    tmp_path: Path, tmp_path_factory: pytest.TempPathFactory
) -> None:
    """``python -m pipelines.report ... records=reports/reference``: the PDF alone, from the
    committed CSV, history and summary (no store), its cover's text above the runs table."""
    done = subprocess.run(
        [
            *(sys.executable, "-m", "pipelines.report", "tracking.experiment_name=paper"),
            *(f"records={REFERENCE}", f"output_dir={tmp_path}", "log_to_mlflow=false"),
        ],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=tmp_path,
        env={**os.environ, "EANT2_REPORT_CACHE": str(tmp_path_factory.mktemp("cache"))},
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper.pdf"]  # the records untouched
    assert (tmp_path / "paper.pdf").read_bytes()[:5] == b"%PDF-"


def test_the_cover_never_runs_into_the_runs_table() -> None:
    """However many pages the cover lists, its text ends above the runs table's title."""
    import datetime as dt

    from pipelines.report import summary
    from pipelines.report.curves import PlotSettings
    from pipelines.report.data import Selection, from_records
    from pipelines.report.pages import Meta, title_figure

    data = from_records(REFERENCE, Selection("paper"))
    per_run = summary.run_summary(data.runs, data.history)
    levels = summary.reference_levels(summary.algorithm_summary(per_run, data.history), per_run)
    meta = Meta(
        "paper", "1", data.tracking_uri, data.selection, dt.datetime.now(dt.UTC), "c0ffee",
        data.parent_run_ids, data.dataset, data.dataset_sha256,
    )  # fmt: skip
    for pages in (3, 12, 30):
        titles = [f"page {k}: a title of some length, as the report's are" for k in range(pages)]
        fig = title_figure(meta, per_run, levels, titles, ["a note"], PlotSettings(1500, 100))
        fig.draw_without_rendering()
        renderer = fig._get_renderer()  # type: ignore[attr-defined]
        lowest = min(t.get_window_extent(renderer).y0 for t in fig.texts)
        runs = fig.axes[0]._left_title.get_window_extent(renderer)
        assert runs.y1 < lowest, pages
        assert all(ax.get_position().y0 >= 0 for ax in fig.axes)
