"""Every run's per-generation history as one small, committable table.

A NEAT run logs 100,000 generations per metric; the reference keeps its shape, not every row.
``thin(generations)`` keeps every generation up to ``KEEP_ALL`` (the whole of an EANT2 run),
every multiple of ``EVERY`` above it, and about ``PER_DECADE`` log-spaced generations per decade
(the report's log axis), plus each run's first and last generation: about 800 of a NEAT run's
100,000. ``history_table`` joins the kept rows with each run's group (``algorithm``: the tag
and its variant, as the report groups), seed and run id; the report writes it as
``<experiment>.history.csv.gz`` beside its other files.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from pipelines.report.history import HISTORY_METRICS

KEEP_ALL = 100
EVERY = 1000
PER_DECADE = 200


def thin(generations: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Which of one run's ``generations`` (sorted, unique) to keep (module docstring)."""
    g = np.asarray(generations, dtype=np.int64)
    keep = (g <= KEEP_ALL) | (g % EVERY == 0)
    if g.size:
        keep[[0, -1]] = True
        top = int(g.max())
        if top > KEEP_ALL:
            decades = np.log10(top) - np.log10(KEEP_ALL)
            marks = np.unique(
                np.round(np.logspace(np.log10(KEEP_ALL), np.log10(top), int(PER_DECADE * decades)))
            ).astype(np.int64)
            keep |= np.isin(g, marks)
    return keep


def thinned(history: pd.DataFrame) -> pd.DataFrame:
    """The rows of ``history`` (one per run and generation) that ``thin`` keeps, per run."""
    parts = []
    for _run_id, rows in history.groupby("run_id", sort=False):
        rows = rows.sort_values("generation")
        parts.append(rows[thin(rows["generation"].to_numpy())])
    return pd.concat(parts, ignore_index=True) if parts else history.iloc[:0]


def history_table(runs: pd.DataFrame, history: pd.DataFrame) -> pd.DataFrame:
    """Thinned histories with ``algorithm``, ``seed``, ``run_id`` and ``generation`` first."""
    kept = thinned(history)
    if kept.empty:
        return pd.DataFrame(columns=["algorithm", "seed", "run_id", "generation", *HISTORY_METRICS])
    labels = runs[["run_id", "algorithm", "seed"]]
    table = kept.merge(labels, on="run_id", how="left", validate="many_to_one")
    metrics = [c for c in HISTORY_METRICS if c in table.columns]
    table = table[["algorithm", "seed", "run_id", "generation", *metrics]]
    return table.sort_values(["algorithm", "seed", "run_id", "generation"], ignore_index=True)
