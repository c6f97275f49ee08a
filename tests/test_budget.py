"""The ablation's budget comes from the sweep's finished paper-rule EANT2 runs at generation 15."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mlflow import MlflowClient

from baselines.fixed_cmaes import n_genes
from pipelines import budget
from pipelines.report.data import ReportError
from tests.synthetic_runs import log_synthetic_experiment


def test_closest_hidden_matches_the_size_and_prefers_the_smaller_on_a_tie() -> None:
    assert [n_genes(10, 3, k) for k in (5, 6, 7)] == [68, 81, 94]
    assert budget.closest_hidden(81) == 6
    assert budget.closest_hidden(74.5) == 5  # 68 and 81 equally far: the smaller
    assert budget.closest_hidden(74.6) == 6
    assert budget.closest_hidden(3.0) == 1
    with pytest.raises(ValueError, match="finite number > 0"):
        budget.closest_hidden(float("nan"))


@pytest.mark.slow
def test_budget_is_the_mean_over_paper_rule_runs_at_generation_15(migrated_store: Path) -> None:
    uri = f"sqlite:///{migrated_store}"
    logged = log_synthetic_experiment(
        uri, "paper", eant2_seeds=(0, 1, 2), neat_seeds=(0,), baseline_seeds=(0,), failed=None
    )
    client = MlflowClient(tracking_uri=uri)
    eant2 = [r for r in logged.runs if r.algorithm == "eant2"]
    for run in eant2:
        client.set_tag(run.run_id, "variant", "paper-rule" if run.seed < 2 else "sd1-deviation")
    paper = [r for r in eant2 if r.seed < 2]
    # EANT2 logs generation g at step g (offset 0): generation 15 is index 15
    evaluations = np.mean([r.history["evaluations"][15] for r in paper])
    size = np.mean([r.history["best_size"][15] for r in paper])
    found = budget.from_experiment(uri, "paper")
    assert found.eant2_runs == 2
    assert found.eant2_mean_evaluations == pytest.approx(evaluations)
    assert found.max_evaluations == round(evaluations)
    assert found.eant2_mean_size == pytest.approx(size)
    assert found.hidden == budget.closest_hidden(size)
    assert found.overrides() == [
        f"algorithm.max_evaluations={round(evaluations)}",
        f"algorithm.hidden={found.hidden}",
    ]
    with pytest.raises(ReportError, match="never reached generation 16"):
        budget.from_experiment(uri, "paper", generation=16)
    with pytest.raises(ReportError, match="no finished EANT2 run of variant 'other'"):
        budget.from_experiment(uri, "paper", variant="other")
    assert budget.main(["--uri", uri, "--experiment", "nope"]) == 1
    # as make paper types it: the overrides on stdout, read by the shell
    done = subprocess.run(
        [sys.executable, "-m", "pipelines.budget", "--uri", uri, "--experiment", "paper"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == found.overrides()
