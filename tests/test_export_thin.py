"""The committed histories keep a long run's shape, not every row: an EANT2 run whole, about 800
of a NEAT run's 100,000 generations, each run's first and last, whatever order they come in."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipelines import records
from pipelines.report.export import KEEP_ALL, thinned

SERVO_RUNS = Path(__file__).resolve().parents[1] / "reports/reference/servo_loop/runs.csv"


def _history(run_id: str, generations: int) -> pd.DataFrame:
    g = np.arange(generations + 1)
    return pd.DataFrame({"run_id": run_id, "generation": g, "best_fitness": -1.0 / (1 + g)})


def test_a_long_run_is_thinned_a_short_one_kept_whole() -> None:
    history = pd.concat([_history("neat", 100_000), _history("eant2", 15)]).sample(
        frac=1.0, random_state=0
    )

    kept = thinned(history)

    neat = kept[kept["run_id"] == "neat"]["generation"].to_numpy()
    eant2 = kept[kept["run_id"] == "eant2"]["generation"].to_numpy()
    assert eant2.tolist() == list(range(16))
    assert 500 < neat.size < 1200
    assert neat[0] == 0 and neat[-1] == 100_000
    assert np.all(np.diff(neat) > 0)
    assert set(range(KEEP_ALL + 1)) <= set(neat.tolist())
    assert thinned(history.iloc[:0]).empty


def test_the_committed_servo_runs_keep_each_runs_last_generation_and_stay_small() -> None:
    runs = records.read(SERVO_RUNS)
    per_run = runs.groupby(records.KEY)["generation"].agg(["count", "max"])
    assert per_run["count"].max() <= 3001  # NEAT trained on the loop: 3,000 generations whole
    neat = per_run.loc["neat:pop30"]
    assert (neat["max"] == 100_000).all() and (neat["count"] < 1200).all()
