"""The report groups runs by algorithm and variant: EANT2 by the paper's rule beside
EANT2 with the sd1 deviation, from a synthetic experiment (``tests/synthetic_runs.py``)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from mlflow import MlflowClient
from stores import empty_store
from synthetic_runs import log_synthetic_experiment

from pipelines.report import build as report
from pipelines.report.curves import PlotSettings
from pipelines.report.data import Selection, load_experiment, open_client
from pipelines.report.summary import algorithm_summary, order, paper_comparison, run_summary

pytestmark = [
    pytest.mark.timeout(300),
    pytest.mark.filterwarnings("ignore:The ``noload`` loader strategy:DeprecationWarning"),
]


def test_variants_of_one_method_are_grouped_apart(tmp_path: Path) -> None:
    """EANT2 by the paper's rule and with the sd1 deviation are two groups of the
    report (tag ``variant``), each compared with the paper's EANT2 numbers; runs without a
    variant stay grouped by algorithm alone."""
    uri = empty_store(tmp_path / "mlflow.db")
    logged = log_synthetic_experiment(
        uri, "paper", eant2_seeds=(0, 1, 2, 3), eant2_generations=5, neat_seeds=(), failed=None
    )
    client = MlflowClient(uri)
    variants = {0: "paper-rule", 1: "paper-rule", 2: "sd1-deviation", 3: "sd1-deviation"}
    eant2 = [r for r in logged.runs if r.algorithm == "eant2"]
    for run in eant2:
        client.set_tag(run.run_id, "variant", variants[run.seed])
    data = load_experiment(open_client(uri), Selection("paper", algorithms=("eant2",)))
    assert sorted(set(data.runs["algorithm"])) == ["eant2:paper-rule", "eant2:sd1-deviation"]
    assert set(data.runs["method"]) == {"eant2"}
    per_run = run_summary(data.runs, data.history)
    table = algorithm_summary(per_run, data.history).set_index("algorithm")
    assert table.loc["eant2:paper-rule", "label"] == "EANT2 (paper-rule)"
    for variant in ("paper-rule", "sd1-deviation"):
        mine = [r.history["best_fitness"][-1] for r in eant2 if variants[r.seed] == variant]
        row = table.loc[f"eant2:{variant}"]
        assert (row["runs"], row["final_best_fitness_mean"]) == (2, np.mean(mine))
    comparison = paper_comparison(per_run, data.history)
    at5 = comparison[(comparison["metric"] == "best_fitness") & (comparison["generation"] == 5)]
    assert sorted(at5["algorithm"]) == ["eant2:paper-rule", "eant2:sd1-deviation"]
    everything = load_experiment(open_client(uri), Selection("paper"))
    assert order(everything.runs["algorithm"]) == [
        "eant2:paper-rule",
        "eant2:sd1-deviation",
        "jacobian",
        "no_move",
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        contents = report.assemble(open_client(uri), everything, PlotSettings())
    assert {"eant2:paper-rule", "eant2:sd1-deviation"} <= set(contents.per_algorithm["algorithm"])
