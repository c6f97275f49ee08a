"""``algorithm.cma_engine`` from the command line: EANT2 with the Cholesky CMA-ES runs as a user
types it and ends better than its generation 0; a bad engine name is one line and exit 2."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from mlflow import MlflowClient
from pipeline_toy import ROOT


def _pipelines_run(tmp_path: Path, *overrides: str) -> subprocess.CompletedProcess[str]:
    path = [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
    env = os.environ | {"PYTHONPATH": os.pathsep.join(path)}
    env.pop("HYDRA_FULL_ERROR", None)
    return subprocess.run(
        [sys.executable, "-m", "pipelines.run", *overrides],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.usefixtures("migrated_store")
@pytest.mark.slow
def test_eant2_with_the_cholesky_engine_improves_on_its_generation_0(tmp_path: Path) -> None:
    result = _pipelines_run(
        tmp_path, "algorithm=eant2", "experiment=smoke", "algorithm.cma_engine=cholesky", "seed=0"
    )
    assert result.returncode == 0, result.stderr[-3000:]
    client = MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    ids = [e.experiment_id for e in client.search_experiments()]
    (run,) = client.search_runs(ids)
    assert run.info.status == "FINISHED"
    assert run.data.params["algorithm.cma_engine"] == "cholesky"
    history = sorted(
        (m.step, m.value) for m in client.get_metric_history(run.info.run_id, "best_fitness")
    )
    generations = int(run.data.params["algorithm.generations"])
    assert [s for s, _ in history] == list(range(generations + 1))
    assert history[-1][1] > history[0][1], history


def test_a_bad_engine_name_exits_2_with_one_line(tmp_path: Path) -> None:
    result = _pipelines_run(
        tmp_path, "algorithm=eant2", "experiment=smoke", "algorithm.cma_engine=cmaes"
    )
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "cma_engine must be one of pycma, cholesky" in lines[0], lines
    assert not (tmp_path / "mlflow.db").exists()
