"""Report loading: full metric histories from a SQLite store, SQL fast path vs public API.

NEAT runs log up to 100,000 steps per metric, so the report reads histories with one
plain-column query per run (``pipelines.report.history._long_sql``) instead of
``MlflowClient.get_metric_history`` (one ``Metric`` object per value). Both are timed here side by
side (CPU seconds, one process) on one synthetic NEAT-like run of 7 metrics, tidy frame included,
and checked to give the same frame.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from mlflow import MlflowClient
from mlflow.entities import Metric

from pipelines.report.data import open_client
from pipelines.report.history import HISTORY_METRICS, _long_client, _long_sql, tidy_history


def _store(folder: Path, steps: int) -> tuple[str, str]:
    uri = f"sqlite:///{folder / 'mlflow.db'}"
    client = MlflowClient(uri)
    experiment = client.create_experiment("bench", (folder / "artifacts").as_uri())
    run_id = client.create_run(experiment, tags={"algorithm": "neat", "seed": "0"}).info.run_id
    values = np.random.default_rng(0).random((steps, len(HISTORY_METRICS)))
    metrics = [
        Metric(key, float(values[step, k]), 1_000 + step, step)
        for step in range(steps)
        for k, key in enumerate(HISTORY_METRICS)
    ]
    for first in range(0, len(metrics), 1000):
        client.log_batch(run_id, metrics=metrics[first : first + 1000])
    return uri, run_id


def run(quick: bool) -> dict[str, Any]:
    steps = 500 if quick else 30_000
    with tempfile.TemporaryDirectory() as folder:
        uri, run_id = _store(Path(folder), steps)
        client = open_client(uri)
        seconds = {}
        frames = {}
        for name, load in (
            ("sql_s", lambda: _long_sql(uri, [run_id], HISTORY_METRICS)),
            ("api_s", lambda: _long_client(client, [run_id], HISTORY_METRICS)),
        ):
            start = time.process_time()
            frames[name] = tidy_history(load())
            seconds[name] = time.process_time() - start
    if not frames["sql_s"].equals(frames["api_s"]):
        raise AssertionError("the two loaders disagree")
    return {
        "steps": steps,
        "values": steps * len(HISTORY_METRICS),
        **{k: round(v, 3) for k, v in seconds.items()},
        "api_over_sql": round(seconds["api_s"] / seconds["sql_s"], 1),
    }
