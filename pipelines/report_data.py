"""MLflow -> tidy pandas: the runs of an experiment and their full metric histories.

DESIGN.md, "Tracking" and "Report"; issue 7. The pipeline logs one MLflow run per job (tags
``algorithm``, ``seed``, ``experiment``, ``git_commit``, ``hydra_job``; children of a multirun
carry ``mlflow.parentRunId``) with one metric value per generation (``step`` = generation,
0-based). This module selects those runs and returns

- ``runs``: one row per run (ids, tags, status, times, and every param as ``params.<key>``);
- ``history``: one row per run x generation, one float column per metric, ``step`` (MLflow's,
  0-based) and ``generation`` = ``step + 1`` (generations completed, the paper's counting:
  "after 5 generations" is ``generation == 5``).

Loading is the slow part: a NEAT run logs up to 100,000 steps per metric. The public
``MlflowClient.get_metric_history`` builds one Python ``Metric`` object per value; for a SQL
store (sqlite, postgresql, mysql, mssql) we read the same rows with one plain-column query per
run on the table of MLflow's own model ``SqlMetric``. ``python -m pipelines.bench --only report``
(one run of 7 x 30,000 values, tidy frame included, CPU side by side): 7.2 s through the API,
1.1 s this way (6.5x; at 7 x 100,000 values 21.7 s vs 3.7 s). Other stores (an ``mlflow server``
over http, a file store) go through the public API. Both paths give identical frames (tested).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pandas as pd
import requests
import sqlalchemy as sa
from mlflow import MlflowClient
from mlflow.entities import Run, ViewType
from mlflow.exceptions import MlflowException
from mlflow.store.db.db_types import DATABASE_ENGINES
from mlflow.store.tracking.dbmodels.models import SqlMetric

from eant2.protocol import METRIC_NAMES

#: Every per-generation metric the report reads (the algorithms' plus the pipeline's wall time).
HISTORY_METRICS: tuple[str, ...] = (*METRIC_NAMES, "wall_time_s")
#: MLflow run statuses a selection may name.
RUN_STATUSES: tuple[str, ...] = ("RUNNING", "SCHEDULED", "FINISHED", "FAILED", "KILLED")
PARENT_TAG = "mlflow.parentRunId"
LATEST = "latest"  # select.parent_run_id=latest: the most recent sweep of the experiment
_RUN_TAGS: tuple[str, ...] = ("algorithm", "seed", "experiment", "git_commit", "hydra_job")


class ReportError(Exception):
    """A problem the user can fix (a name, a path, a filter); the app prints it as one line."""


@dataclasses.dataclass(frozen=True)
class Selection:
    """Which runs the report covers: an MLflow experiment, optionally narrowed down.

    ``parent_run_id``: only the children of that multirun parent (``"latest"``: of the
    experiment's most recent sweep); ``algorithms``/``statuses``:
    only runs with these ``algorithm`` tags / MLflow statuses (empty: all).
    """

    experiment_name: str
    parent_run_id: str | None = None
    algorithms: tuple[str, ...] = ()
    statuses: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.experiment_name:
            raise ValueError("tracking.experiment_name is empty: name an MLflow experiment")
        bad = sorted(set(self.statuses) - set(RUN_STATUSES))
        if bad:
            raise ValueError(f"select.statuses has {bad}: allowed are {list(RUN_STATUSES)}")


@dataclasses.dataclass(frozen=True)
class ExperimentData:
    """What the report is built from (frames described in the module docstring)."""

    tracking_uri: str
    experiment_id: str
    selection: Selection
    runs: pd.DataFrame
    history: pd.DataFrame
    parent_run_ids: tuple[str, ...]


def is_sql_uri(uri: str) -> bool:
    """True for the database URIs MLflow's SQLAlchemy store accepts (``sqlite:///x.db``, ...)."""
    return urlparse(uri).scheme.split("+")[0] in DATABASE_ENGINES


def open_client(uri: str) -> MlflowClient:
    """A client on ``uri``; refuses a sqlite file that does not exist (MLflow would create it)."""
    if urlparse(uri).scheme.split("+")[0] == "sqlite":
        database = sa.engine.make_url(uri).database
        if database and not Path(database).is_file():
            raise ReportError(
                f"tracking.uri={uri!r}: no MLflow store at {database!r} (file not found); "
                "run the pipeline first or point tracking.uri at an existing store"
            )
    if urlparse(uri).scheme in ("http", "https"):
        _check_server(uri)
    # MLflow's SQL store checks its schema through alembic, which logs INFO lines to stderr.
    logging.getLogger("alembic").setLevel(logging.WARNING)
    return MlflowClient(tracking_uri=uri)


def _check_server(uri: str) -> None:
    """One quick request, so an absent server is one line now, not MLflow's minutes of retries.

    Any HTTP answer (even 401 from an authenticating proxy) counts as reachable."""
    try:
        requests.get(f"{uri.rstrip('/')}/health", timeout=10)
    except requests.RequestException as error:
        raise ReportError(
            f"tracking.uri={uri!r}: no MLflow server answers ({type(error).__name__})"
        ) from None


def load_experiment(client: MlflowClient, selection: Selection) -> ExperimentData:
    """Select the runs of ``selection`` and load their params and full metric histories."""
    uri = client.tracking_uri
    try:
        experiment = client.get_experiment_by_name(selection.experiment_name)
    except MlflowException as error:
        first = (str(error).strip().splitlines() or ["MlflowException"])[0]
        raise ReportError(f"tracking.uri={uri!r}: {first}") from None
    if experiment is None:
        names = sorted(e.name for e in client.search_experiments())
        raise ReportError(
            f"tracking.experiment_name={selection.experiment_name!r}: no such MLflow experiment "
            f"in {uri} (experiments there: {', '.join(names) or 'none'})"
        )
    filter_string = ""
    if selection.parent_run_id == LATEST:
        selection = dataclasses.replace(
            selection, parent_run_id=_latest_sweep(client, experiment.experiment_id, uri)
        )
    if selection.parent_run_id is not None:
        try:
            client.get_run(selection.parent_run_id)
        except MlflowException as error:
            raise ReportError(
                f"select.parent_run_id={selection.parent_run_id!r}: no such run in {uri}"
            ) from error
        filter_string = f"tags.`{PARENT_TAG}` = '{selection.parent_run_id}'"
    found = _search_all(client, experiment.experiment_id, filter_string)
    runs = _runs_frame([r for r in found if "algorithm" in r.data.tags])
    described = _describe(selection)
    if runs.empty:
        raise ReportError(f"{described}: no runs with an 'algorithm' tag in {uri}")
    present = sorted(set(runs["algorithm"]))
    if selection.algorithms:
        runs = runs[runs["algorithm"].isin(selection.algorithms)]
    if selection.statuses:
        runs = runs[runs["status"].isin(selection.statuses)]
    if runs.empty:
        raise ReportError(f"{described}: no runs match (algorithms present: {', '.join(present)})")
    runs = runs.sort_values(["algorithm", "seed", "start_time"], ignore_index=True)
    history = load_history(client, list(runs["run_id"]))
    if history.empty:
        raise ReportError(f"{described}: {len(runs)} runs, but none has logged a metric yet")
    parents = sorted({p for p in runs["parent_run_id"] if isinstance(p, str) and p})
    if selection.parent_run_id is not None:
        parents = [selection.parent_run_id]
    return ExperimentData(uri, experiment.experiment_id, selection, runs, history, tuple(parents))


def _latest_sweep(client: MlflowClient, experiment_id: str, uri: str) -> str:
    """The run id of the experiment's most recently started sweep parent (tag ``sweep``)."""
    newest = client.search_runs(
        [experiment_id],
        filter_string="tags.sweep = 'true'",
        run_view_type=ViewType.ACTIVE_ONLY,
        max_results=1,
        order_by=["attributes.start_time DESC"],
    )
    if not newest:
        raise ReportError(f"select.parent_run_id=latest: the experiment has no sweep in {uri}")
    return str(newest[0].info.run_id)


def _describe(selection: Selection) -> str:
    parts = [f"tracking.experiment_name={selection.experiment_name!r}"]
    if selection.parent_run_id:
        parts.append(f"select.parent_run_id={selection.parent_run_id!r}")
    if selection.algorithms:
        parts.append(f"select.algorithms={list(selection.algorithms)}")
    if selection.statuses:
        parts.append(f"select.statuses={list(selection.statuses)}")
    return ", ".join(parts)


def _search_all(client: MlflowClient, experiment_id: str, filter_string: str) -> list[Run]:
    found: list[Run] = []
    token: str | None = None
    while True:
        page = client.search_runs(
            [experiment_id],
            filter_string=filter_string,
            run_view_type=ViewType.ACTIVE_ONLY,
            max_results=1000,
            page_token=token,
        )
        found.extend(page)
        token = page.token
        if not token:
            return found


def _runs_frame(found: Sequence[Run]) -> pd.DataFrame:
    """One row per run: ids, tags, status, UTC times, params as ``params.<key>`` (strings)."""
    rows = []
    for run in found:
        tags = run.data.tags
        row: dict[str, object] = {
            "run_id": run.info.run_id,
            "run_name": run.info.run_name,
            "status": run.info.status,
            "start_time": run.info.start_time,
            "end_time": run.info.end_time,
            "parent_run_id": tags.get(PARENT_TAG, ""),
        }
        row |= {name: tags.get(name, "") for name in _RUN_TAGS}
        row |= {f"params.{key}": value for key, value in sorted(run.data.params.items())}
        rows.append(row)
    columns = ["run_id", "run_name", "status", "start_time", "end_time", "parent_run_id"]
    frame = pd.DataFrame(rows, columns=None if rows else [*columns, *_RUN_TAGS])
    frame["seed"] = pd.to_numeric(frame["seed"], errors="coerce").astype("Int64")
    for column in ("start_time", "end_time"):
        frame[column] = pd.to_datetime(frame[column], unit="ms", utc=True)
    frame["finished"] = frame["status"] == "FINISHED"
    return frame


def load_history(
    client: MlflowClient, run_ids: Sequence[str], keys: Sequence[str] = HISTORY_METRICS
) -> pd.DataFrame:
    """Full histories of ``keys`` for ``run_ids`` as one row per run x step (see module doc)."""
    uri = client.tracking_uri
    long = _long_sql(uri, run_ids, keys) if is_sql_uri(uri) else _long_client(client, run_ids, keys)
    return tidy_history(long, keys)


def _long_sql(uri: str, run_ids: Sequence[str], keys: Sequence[str]) -> pd.DataFrame:
    """All (run_id, key, step, value, timestamp) rows, read from the SQL store's metrics table.

    One query per run (the index ``(run_uuid, key, step)`` serves it), selecting plain columns
    of the table rather than ORM entities: no per-value Python object, no repeated run id."""
    table = SqlMetric.__table__
    query = sa.select(
        table.c.key, table.c.step, table.c.value, table.c.timestamp, table.c.is_nan
    ).where(table.c.run_uuid == sa.bindparam("run"), table.c.key.in_(list(keys)))
    engine = sa.create_engine(uri)
    parts: list[pd.DataFrame] = []
    try:
        with engine.connect() as connection:
            for run_id in run_ids:
                part = pd.read_sql(query, connection, params={"run": run_id})
                parts.append(part.assign(run_id=run_id))
    finally:
        engine.dispose()
    long = pd.concat(parts, ignore_index=True) if parts else _empty_long()
    # MLflow stores NaN as value 0 with is_nan set (SqlMetric.to_mlflow_entity undoes it).
    long["value"] = long["value"].astype("float64").where(~long["is_nan"].astype(bool), np.nan)
    return long.drop(columns="is_nan")


def _long_client(client: MlflowClient, run_ids: Sequence[str], keys: Sequence[str]) -> pd.DataFrame:
    """The same rows through the public API (any store: http server, file store)."""
    parts = []
    for run_id in run_ids:
        for key in keys:
            metrics = client.get_metric_history(run_id, key)
            if not metrics:
                continue
            parts.append(
                pd.DataFrame(
                    {
                        "run_id": run_id,
                        "key": key,
                        "step": np.fromiter((m.step for m in metrics), np.int64, len(metrics)),
                        "value": np.fromiter((m.value for m in metrics), np.float64, len(metrics)),
                        "timestamp": np.fromiter(
                            (m.timestamp for m in metrics), np.int64, len(metrics)
                        ),
                    }
                )
            )
    return pd.concat(parts, ignore_index=True) if parts else _empty_long()


def _empty_long() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "run_id": pd.Series([], dtype="str"),
            "key": pd.Series([], dtype="str"),
            "step": pd.Series([], dtype="int64"),
            "value": pd.Series([], dtype="float64"),
            "timestamp": pd.Series([], dtype="int64"),
            "is_nan": pd.Series([], dtype="bool"),
        }
    )


def tidy_history(long: pd.DataFrame, keys: Sequence[str] = HISTORY_METRICS) -> pd.DataFrame:
    """Long (run_id, key, step, value, timestamp) rows -> one row per run x step.

    A step logged twice (a resumed run repeating a generation) keeps its latest value.
    Columns: ``run_id``, ``step`` (int64), ``generation`` (= step + 1), one float64 per key
    (NaN where a metric was not logged at that step). Sorted by run, then step.
    """
    latest = long.sort_values(["run_id", "key", "step", "timestamp"], kind="stable")
    latest = latest.drop_duplicates(["run_id", "key", "step"], keep="last")
    wide = latest.pivot(index=["run_id", "step"], columns="key", values="value")
    wide = wide.reindex(columns=list(keys)).astype("float64")
    wide.columns.name = None
    wide = wide.reset_index()
    wide["run_id"] = wide["run_id"].astype("str")
    wide["step"] = wide["step"].astype("int64")
    wide.insert(2, "generation", wide["step"] + 1)
    return wide.sort_values(["run_id", "step"], ignore_index=True)
