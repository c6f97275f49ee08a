"""The committable history table: NEAT thinned to its shape, EANT2 whole, values as logged."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from stores import empty_store

from pipelines.report import export
from pipelines.report.data import Selection, load_experiment, open_client
from tests.synthetic_runs import log_synthetic_experiment


def test_thin_keeps_short_runs_whole_and_long_runs_log_spaced() -> None:
    short = np.arange(0, 16)
    assert export.thin(short).all()
    long = np.arange(1, 100_001)
    kept = long[export.thin(long)]
    assert kept[0] == 1 and kept[-1] == 100_000
    assert set(range(1, 101)) <= set(kept) and set(range(1000, 100_001, 1000)) <= set(kept)
    assert 600 < kept.size < 1000  # of 100,000
    decades = [((kept > 10**d) & (kept <= 10 ** (d + 1))).sum() for d in (2, 3, 4)]
    assert min(decades) >= 100  # every decade of the log axis is drawn
    odd = np.array([3, 7, 250_001])
    assert export.thin(odd).all()  # first and last always


@pytest.mark.slow
def test_history_table_has_every_run_and_the_logged_values(tmp_path: Path) -> None:
    uri = empty_store(tmp_path / "mlflow.db")
    logged = log_synthetic_experiment(
        uri, "x", eant2_seeds=(0, 1), neat_seeds=(0,), neat_generations=3000, baseline_seeds=(0,)
    )
    data = load_experiment(open_client(uri), Selection("x"))
    table = export.history_table(data.runs, data.history)
    assert list(table.columns[:4]) == ["algorithm", "seed", "run_id", "generation"]
    assert set(table["run_id"]) == {r.run_id for r in logged.runs}
    for run in logged.runs:
        rows = table[table["run_id"] == run.run_id]
        steps = rows["generation"].to_numpy() - run.offset
        assert np.array_equal(rows["best_fitness"].to_numpy(), run.history["best_fitness"][steps])
        if run.algorithm == "eant2":
            assert len(rows) == len(run.history["best_fitness"])  # whole
        if run.algorithm == "neat":
            assert len(rows) < 3000 and rows["generation"].max() == 3000
    path = tmp_path / "h.csv.gz"
    table.to_csv(path, index=False)
    back = pd.read_csv(path)
    assert np.array_equal(back["best_fitness"].to_numpy(), table["best_fitness"].to_numpy())
