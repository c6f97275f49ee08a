"""The report's CMA-ES page: stop reasons summed per EANT2 variant and generation, the worst
conditioning, from the metrics a run logs (a real SQLite store)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from mlflow import MlflowClient
from stores import empty_store

from pipelines.report import cmapage

LOGGED = {  # run -> per step: std, cap, other, condition
    "a": [(0, 2, 0, 10.0), (1, 3, 0, 500.0)],
    "b": [(1, 1, 0, 20.0), (0, 4, 1, 90.0)],
}


def _store(tmp_path: Path) -> tuple[MlflowClient, pd.DataFrame]:
    client = MlflowClient(empty_store(tmp_path / "mlflow.db"))
    experiment = client.create_experiment("cma")
    rows = []
    for name, steps in LOGGED.items():
        run_id = client.create_run(experiment).info.run_id
        for step, (std, cap, other, condition) in enumerate(steps):
            values = dict(zip(cmapage.KEYS, (std, cap, other, condition), strict=True))
            for key, value in values.items():
                client.log_metric(run_id, key, float(value), step=step)
        client.set_terminated(run_id, "FINISHED")
        rows.append((run_id, "eant2:paper-rule", "eant2", "FINISHED", 0, name))
    neat = client.create_run(experiment).info.run_id
    rows.append((neat, "neat:pop150", "neat", "FINISHED", 1, "neat"))
    columns = ["run_id", "algorithm", "method", "status", "generation_offset", "run_name"]
    return client, pd.DataFrame(rows, columns=columns)


def test_stop_reasons_are_summed_and_the_worst_condition_kept(tmp_path: Path) -> None:
    client, per_run = _store(tmp_path)
    frame = cmapage.table(client, per_run)
    assert frame["algorithm"].tolist() == ["eant2:paper-rule"] * 2
    assert frame["generation"].tolist() == [0, 1]  # EANT2's offset 0: step k is generation k
    assert frame["runs"].tolist() == [2, 2]
    assert frame["std"].tolist() == [1, 1] and frame["cap"].tolist() == [3, 7]
    assert frame["other"].tolist() == [0, 1]
    assert frame["condition"].tolist() == [20.0, 500.0]
    title, figure = cmapage.page(client, per_run) or ("", None)
    assert title == cmapage.TITLE and figure is not None


def test_no_finished_eant2_run_means_no_page(tmp_path: Path) -> None:
    client, per_run = _store(tmp_path)
    assert cmapage.page(client, per_run[per_run["method"] == "neat"]) is None
    unfinished = per_run.assign(status="RUNNING")
    assert cmapage.page(client, unfinished) is None
