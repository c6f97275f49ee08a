"""Tracking: retries, batched metrics with explicit steps, the store made once, a real server.

Stores live in temporary directories; the server test starts ``mlflow server`` on 127.0.0.1 on a
free port itself, waits a bounded time for it and kills it at the end.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import requests
import sqlalchemy.exc
from mlflow import MlflowClient
from mlflow.entities import Dataset, DatasetInput
from mlflow.exceptions import MlflowException, RestException
from mlflow.protos.databricks_pb2 import (
    BAD_REQUEST,
    REQUEST_LIMIT_EXCEEDED,
    RESOURCE_DOES_NOT_EXIST,
    TEMPORARILY_UNAVAILABLE,
)
from pipeline_toy import run_cli

from pipelines.tracking import (
    MAX_BATCH,
    MetricLogger,
    Retry,
    StoreError,
    create_run,
    default_artifact_location,
    flatten,
    is_duplicate_key,
    is_transient,
    log_dataset,
    logged_steps,
    prepare_store,
)


class _Flaky:
    """Fails with ``error`` ``failures`` times, then returns ``"ok"``."""

    def __init__(self, error: Exception, failures: int) -> None:
        self.error, self.failures, self.calls = error, failures, 0

    def __call__(self) -> str:
        self.calls += 1
        if self.calls <= self.failures:
            raise self.error
        return "ok"


def _raised_from(error: Exception, cause: BaseException) -> Exception:
    """``error`` as if raised ``from cause`` (the chain MLflow builds)."""
    error.__cause__ = cause
    return error


def _locked_sqlite(tmp_path: Path) -> sqlite3.OperationalError:
    """A real "database is locked" (SQLITE_BUSY): another connection holds a write lock."""
    holder = sqlite3.connect(tmp_path / "locked.db", isolation_level=None)
    holder.execute("CREATE TABLE t (x)")
    holder.execute("BEGIN EXCLUSIVE")
    try:
        sqlite3.connect(tmp_path / "locked.db", timeout=0).execute("SELECT * FROM t")
    except sqlite3.OperationalError as error:
        return error
    finally:
        holder.close()
    raise AssertionError("the database was not locked")


def _http_error(status: int) -> requests.exceptions.HTTPError:
    response = requests.Response()
    response.status_code = status
    return requests.exceptions.HTTPError(f"{status} from the server", response=response)


def _mlflow_locked(locked: sqlite3.OperationalError) -> MlflowException:
    """What MLflow's SQLAlchemy store raises on a locked SQLite database."""
    wrapped = sqlalchemy.exc.OperationalError("INSERT INTO metrics ...", {}, locked)
    message = f"(sqlite3.OperationalError) {locked}"
    return _raised_from(MlflowException(message, error_code=TEMPORARILY_UNAVAILABLE), wrapped)


TRANSIENT: dict[str, Callable[[Path], BaseException]] = {
    "TEMPORARILY_UNAVAILABLE": lambda _: MlflowException("busy", TEMPORARILY_UNAVAILABLE),
    "REQUEST_LIMIT_EXCEEDED": lambda _: MlflowException("slow down", REQUEST_LIMIT_EXCEEDED),
    "RestException 503": lambda _: RestException({"error_code": "503", "message": "restarting"}),
    "HTTP 503": lambda _: _http_error(503),
    "HTTP 429": lambda _: _http_error(429),
    "sqlite3 database is locked": _locked_sqlite,
    "MLflow store, database is locked": lambda tmp: _mlflow_locked(_locked_sqlite(tmp)),
    "connection refused": lambda _: _raised_from(
        MlflowException("API request to http://mlflow:5000 failed with exception ..."),
        requests.exceptions.ConnectionError("Connection refused"),
    ),
    "a response cut off by a server that died": lambda _: _raised_from(
        MlflowException("API request to http://mlflow:5000 failed with exception ..."),
        requests.exceptions.ChunkedEncodingError("Connection broken: IncompleteRead(0 bytes read)"),
    ),
}

NOT_TRANSIENT: dict[str, BaseException] = {
    "a message mentioning 503": MlflowException("Invalid metric name 'loss_503': error 503"),
    "a plain 503 text": RuntimeError("HTTP 503 Service Unavailable"),
    "INTERNAL_ERROR": MlflowException("something broke"),
    "RESOURCE_DOES_NOT_EXIST": MlflowException("no run", RESOURCE_DOES_NOT_EXIST),
    "HTTP 400": _http_error(400),
    "HTTP 500": _http_error(500),
    "another SQLite error": _mlflow_locked(sqlite3.OperationalError("no such table: metrics")),
    "text only": MlflowException("(sqlite3.OperationalError) database is locked"),
}


@pytest.mark.parametrize("case", sorted(TRANSIENT))
def test_typed_transient_errors_are_retried_then_succeed(case: str, tmp_path: Path) -> None:
    error = TRANSIENT[case](tmp_path)
    assert is_transient(error)
    call = _Flaky(error, failures=2)
    assert Retry(attempts=3, base_seconds=0.0)(call, "logging") == "ok"
    assert call.calls == 3


@pytest.mark.parametrize("case", sorted(NOT_TRANSIENT))
def test_other_errors_propagate_at_once_unchanged(case: str) -> None:
    error = NOT_TRANSIENT[case]
    assert not is_transient(error)
    call = _Flaky(error, failures=10)
    with pytest.raises(type(error)) as raised:
        Retry(attempts=5, base_seconds=0.0)(call, "logging")
    assert raised.value is error and call.calls == 1


def test_retries_back_off_exponentially() -> None:
    call = _Flaky(MlflowException("busy", TEMPORARILY_UNAVAILABLE), failures=3)
    start = time.perf_counter()
    assert Retry(attempts=5, base_seconds=0.01)(call, "logging") == "ok"
    assert call.calls == 4
    assert time.perf_counter() - start >= 0.01 + 0.02 + 0.04


def test_the_attempt_limit_holds_and_the_last_error_is_one_line(tmp_path: Path) -> None:
    locked = _Flaky(_mlflow_locked(_locked_sqlite(tmp_path)), failures=100)
    with pytest.raises(StoreError) as raised:
        Retry(attempts=3, base_seconds=0.0)(locked, "logging 5 metrics to run abc")
    assert locked.calls == 3
    message = str(raised.value)
    assert "\n" not in message
    assert message.startswith("logging 5 metrics to run abc failed 3 times")
    assert "database is locked" in message
    assert isinstance(raised.value.__cause__, MlflowException)


def test_a_refused_connection_of_a_real_client_is_transient(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "0")  # MLflow's own retries off
    with pytest.raises(MlflowException) as raised:  # a port nobody listens on
        MlflowClient(tracking_uri=f"http://127.0.0.1:{_free_port()}").search_experiments()
    assert is_transient(raised.value)


def _sqlite_duplicate() -> MlflowException:
    """What MLflow's SQLAlchemy store raises when an insert hits a taken unique key (real)."""
    db = sqlite3.connect(":memory:")
    db.execute("CREATE TABLE datasets (name TEXT UNIQUE)")
    db.execute("INSERT INTO datasets VALUES ('v2')")
    try:
        db.execute("INSERT INTO datasets VALUES ('v2')")
    except sqlite3.IntegrityError as error:
        wrapped = sqlalchemy.exc.IntegrityError("INSERT INTO datasets ...", {}, error)
        return _raised_from(MlflowException(str(wrapped), error_code=BAD_REQUEST), wrapped)
    finally:
        db.close()
    raise AssertionError("the insert did not collide")


#: A PostgreSQL-backed ``mlflow server``'s answer to the same collision (as CI saw it).
_POSTGRES_DUPLICATE = RestException(
    {
        "error_code": "BAD_REQUEST",
        "message": "(psycopg2.errors.UniqueViolation) duplicate key value violates unique "
        'constraint "dataset_pk" DETAIL: Key (experiment_id, name, digest)=(1, v2, 8d1c) exists.',
    }
)


def test_a_taken_unique_key_is_a_duplicate_and_nothing_else_is(tmp_path: Path) -> None:
    assert is_duplicate_key(_sqlite_duplicate())
    assert is_duplicate_key(_POSTGRES_DUPLICATE)
    assert not is_transient(_sqlite_duplicate()) and not is_transient(_POSTGRES_DUPLICATE)
    others = [
        RestException({"error_code": "BAD_REQUEST", "message": "Invalid metric name 'unique'"}),
        RestException({"error_code": "INTERNAL_ERROR", "message": "duplicate key value ..."}),
        MlflowException("Run 'abc' not found", RESOURCE_DOES_NOT_EXIST),
        _mlflow_locked(_locked_sqlite(tmp_path)),
    ]
    assert not any(is_duplicate_key(error) for error in others)


class _DatasetClient:
    """``log_inputs`` fails with ``errors`` in turn, then records the call."""

    def __init__(self, *errors: BaseException) -> None:
        self.errors, self.calls, self.logged = list(errors), 0, []

    def log_inputs(self, run_id: str, datasets: list[DatasetInput]) -> None:
        self.calls += 1
        if self.errors:
            raise self.errors.pop(0)
        self.logged.append((run_id, datasets))


def _dataset() -> DatasetInput:
    return DatasetInput(Dataset(name="v2", digest="8d1c", source_type="code", source="{}"))


def test_log_dataset_tries_again_after_losing_the_race_for_the_row() -> None:
    retry = Retry(attempts=3, base_seconds=0.0)
    lost_once = _DatasetClient(_sqlite_duplicate(), _POSTGRES_DUPLICATE)
    log_dataset(lost_once, "run", _dataset(), retry)  # type: ignore[arg-type]
    assert lost_once.calls == 3 and len(lost_once.logged) == 1
    # a transient error inside is retried by ``retry`` as everywhere else
    busy = _DatasetClient(MlflowException("busy", TEMPORARILY_UNAVAILABLE), _POSTGRES_DUPLICATE)
    log_dataset(busy, "run", _dataset(), retry)  # type: ignore[arg-type]
    assert busy.calls == 3 and len(busy.logged) == 1


def test_log_dataset_raises_other_errors_at_once_and_a_lasting_duplicate() -> None:
    retry = Retry(attempts=3, base_seconds=0.0)
    missing = MlflowException("Run 'run' not found", RESOURCE_DOES_NOT_EXIST)
    client = _DatasetClient(missing)
    with pytest.raises(MlflowException) as raised:
        log_dataset(client, "run", _dataset(), retry)  # type: ignore[arg-type]
    assert raised.value is missing and client.calls == 1
    client = _DatasetClient(*[_POSTGRES_DUPLICATE] * 10)
    with pytest.raises(RestException):
        log_dataset(client, "run", _dataset(), retry)  # type: ignore[arg-type]
    assert client.calls == 3 and not client.logged


def _log_dataset_at_once(uri: str, run_id: str, barrier: Any, answers: Any) -> None:
    """One job's first step: log the data set as soon as every job is ready."""
    client = MlflowClient(uri)
    barrier.wait()
    try:
        log_dataset(client, run_id, _dataset(), Retry(attempts=8, base_seconds=0.05))
        answers.put("ok")
    except Exception as error:  # reported to the test, which shows it
        answers.put(f"{type(error).__name__}: {error}")


@pytest.mark.slow
def test_jobs_logging_one_new_data_set_at_once_all_succeed(
    tmp_path: Path, store_template: Path
) -> None:
    """8 processes released by one barrier log the same new data set into one SQLite store.

    Without ``log_dataset``'s second try, ``log_inputs`` here fails in most rounds (measured:
    3 of 5 rounds, 2-5 of the 8 jobs) with UNIQUE constraint failed: datasets..."""
    jobs, rounds = 8, 3
    # fresh processes, as the sweep's workers are, forked from a server that imported MLflow
    # once: a spawned worker spends seconds importing it, and the race needs only the barrier
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["mlflow", __name__])
    for round_ in range(rounds):
        db = Path(shutil.copyfile(store_template, tmp_path / f"race{round_}.db"))
        uri = f"sqlite:///{db}"
        client = MlflowClient(uri)
        experiment_id = client.create_experiment("race")
        run_ids = [client.create_run(experiment_id).info.run_id for _ in range(jobs)]
        barrier, answers = context.Barrier(jobs), context.Queue()
        workers = [
            context.Process(target=_log_dataset_at_once, args=(uri, run_id, barrier, answers))
            for run_id in run_ids
        ]
        for worker in workers:
            worker.start()
        results = [answers.get(timeout=300) for _ in workers]
        for worker in workers:
            worker.join(timeout=60)
        assert results == ["ok"] * jobs, results
        for run_id in run_ids:
            (used,) = client.get_run(run_id).inputs.dataset_inputs
            assert (used.dataset.name, used.dataset.digest) == ("v2", "8d1c")


def test_flatten_gives_dotted_params() -> None:
    tree = {"seed": 0, "algorithm": {"name": "neat", "pop_size": 30}, "task": {"path": None}}
    assert flatten(tree) == {
        "seed": "0",
        "algorithm.name": "neat",
        "algorithm.pop_size": "30",
        "task.path": "None",
    }


@pytest.fixture
def store(tmp_path: Path, store_template: Path) -> tuple[MlflowClient, str, str]:
    """Experiment ``test`` in a copy of the migrated template store."""
    (tmp_path / "sub").mkdir()
    db = shutil.copyfile(store_template, tmp_path / "sub" / "mlflow.db")
    uri = f"sqlite:///{db}"
    client, experiment_id = prepare_store(uri, "test", None, Retry())
    return client, experiment_id, uri


def test_prepare_store_is_idempotent_and_keeps_artifacts_next_to_the_store(
    tmp_path: Path,
) -> None:
    uri = f"sqlite:///{tmp_path / 'sub' / 'mlflow.db'}"  # a fresh store, in a new folder
    client, experiment_id = prepare_store(uri, "test", None, Retry())
    _, same_id = prepare_store(uri, "test", None, Retry())
    assert same_id == experiment_id
    location = client.get_experiment(experiment_id).artifact_location
    assert location == default_artifact_location(uri, "test")
    assert location == (tmp_path / "sub" / "mlartifacts" / "test").as_uri()


class _Counting:
    """Wraps a client and counts ``log_batch`` calls and their sizes."""

    def __init__(self, client: MlflowClient) -> None:
        self.client, self.sizes = client, []  # type: ignore[var-annotated]
        self.tracking_uri = client.tracking_uri

    def log_batch(self, run_id: str, metrics: Any = (), **kwargs: Any) -> None:
        self.sizes.append(len(metrics))
        self.client.log_batch(run_id, metrics=metrics, **kwargs)


def test_metrics_are_written_in_batches_with_explicit_steps(
    store: tuple[MlflowClient, str, str],
) -> None:
    client, experiment_id, _ = store
    run_id = client.create_run(experiment_id).info.run_id
    counting = _Counting(client)
    logger = MetricLogger(counting, run_id)  # type: ignore[arg-type]
    for generation in range(400):
        logger.log(generation, {"best_fitness": -1.0 / (generation + 1), "best_size": 3.0, "x": 1})
    assert counting.sizes == []  # nothing is written before a flush
    logger.flush()
    assert counting.sizes == [MAX_BATCH, 200]  # 1200 points, at most 1000 per request
    history = client.get_metric_history(run_id, "best_fitness")
    assert sorted(m.step for m in history) == list(range(400))
    assert logger.buffer == []


def test_resumed_logger_skips_steps_already_in_the_store(
    store: tuple[MlflowClient, str, str],
) -> None:
    client, experiment_id, _ = store
    run_id = client.create_run(experiment_id).info.run_id
    first = MetricLogger(client, run_id)
    for generation in range(5):
        first.log(generation, {"best_fitness": float(generation)})
    first.flush()
    # a resumed job recomputes generations 3..7 (after a crash past its checkpoint)
    second = MetricLogger(client, run_id, skip=logged_steps(client, run_id, Retry()))
    for generation in range(3, 8):
        second.log(generation, {"best_fitness": 100.0 + generation})
    second.flush()
    history = sorted((m.step, m.value) for m in client.get_metric_history(run_id, "best_fitness"))
    kept = [(s, float(s)) for s in range(5)]
    assert history == [*kept, (5, 105.0), (6, 106.0), (7, 107.0)]


@pytest.mark.slow
def test_background_writer_stores_everything_and_reports_what_is_in_flight(
    store: tuple[MlflowClient, str, str],
) -> None:
    client, experiment_id, _ = store
    run_id = client.create_run(experiment_id).info.run_id
    logger = MetricLogger(client, run_id, background=True)
    for generation in range(2500):
        logger.log(generation, {"best_fitness": float(generation), "best_size": 1.0})
        if generation % 500 == 499:
            logger.flush(wait=False)
            assert len(logger.unwritten()) <= 2 * (generation + 1)
    logger.close()
    assert logger.unwritten() == []
    for key in ("best_fitness", "best_size"):
        steps = sorted(m.step for m in client.get_metric_history(run_id, key))
        assert steps == list(range(2500))


@pytest.mark.slow
def test_the_background_writer_outlives_a_ctrl_c_of_its_process_group(
    store: tuple[MlflowClient, str, str],
) -> None:
    """A signal to the sweep's process group reaches the writer too: it keeps writing, the job
    (which handles the signal) flushes through it, nothing logged is lost."""
    client, experiment_id, _ = store
    run_id = client.create_run(experiment_id).info.run_id
    logger = MetricLogger(client, run_id, background=True)
    logger.log(0, {"best_fitness": 0.0})
    logger.flush(wait=True)
    assert logger._pool is not None
    (writer,) = logger._pool._processes.values()  # the one writer process
    for sig in (signal.SIGINT, signal.SIGTERM):
        os.kill(writer.pid, sig)
    time.sleep(0.5)
    assert writer.is_alive()
    for generation in range(1, 300):
        logger.log(generation, {"best_fitness": float(generation)})
    logger.close()
    steps = sorted(m.step for m in client.get_metric_history(run_id, "best_fitness"))
    assert steps == list(range(300))


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@pytest.fixture
def mlflow_server(tmp_path: Path, store_template: Path) -> Iterator[str]:
    """``mlflow server`` on 127.0.0.1 with a SQLite backend (a copy of the migrated template);
    killed at the end."""
    port = _free_port()
    root = tmp_path / "server"
    root.mkdir()
    shutil.copyfile(store_template, root / "server.db")
    server = subprocess.Popen(
        [
            *(sys.executable, "-m", "mlflow", "server", "--host", "127.0.0.1"),
            *("--port", str(port), "--workers", "1"),
            *("--backend-store-uri", f"sqlite:///{root / 'server.db'}"),
            *("--artifacts-destination", str(root / "artifacts")),
        ],
        cwd=root,
        env=os.environ | {"MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"},  # no GenAI job runner
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                with urllib.request.urlopen(f"{url}/health", timeout=2) as response:
                    if response.status == 200:
                        break
            except OSError:
                pass
            assert server.poll() is None, "mlflow server exited"
            assert time.monotonic() < deadline, "mlflow server did not answer within 120 s"
            time.sleep(0.5)
        yield url
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait()


@pytest.mark.slow
def test_a_sweep_against_a_real_mlflow_server(mlflow_server: str, tmp_path: Path) -> None:
    result = run_cli(
        tmp_path,
        "-m",
        "tracking=server",
        f"tracking.uri={mlflow_server}",
        "seed=0,1",
        "algorithm.generations=4",
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert not (tmp_path / "mlflow.db").exists()  # everything went to the server
    client = MlflowClient(mlflow_server)
    (experiment,) = [e for e in client.search_experiments() if e.name == "smoke"]
    runs = client.search_runs([experiment.experiment_id])
    (parent,) = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    children = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id]
    assert parent.info.status == "FINISHED" and len(children) == 2
    for child in children:
        assert child.info.status == "FINISHED"
        history = client.get_metric_history(child.info.run_id, "best_fitness")
        assert sorted(m.step for m in history) == [0, 1, 2, 3]
        paths = {a.path for a in client.list_artifacts(child.info.run_id, "best")}
        assert paths == {"best/toy.json"}


@pytest.mark.slow
@pytest.mark.usefixtures("migrated_store")
def test_eight_parallel_jobs_on_one_sqlite_store_lose_nothing(tmp_path: Path) -> None:
    """8 workers write every generation (no batching across generations) into one store."""
    generations = 60
    env = os.environ.copy()
    env.pop("HYDRA_FULL_ERROR", None)
    argv = [
        *(sys.executable, "-m", "pipelines.run", "-m", "experiment=smoke", "algorithm=no_move"),
        *("seed=range(8)", f"algorithm.generations={generations}", "tracking.writer=inline"),
        *("save_seconds=0", "progress_seconds=30", "hydra/launcher=joblib"),
        "hydra.launcher.n_jobs=8",
    ]
    result = subprocess.run(
        argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=1200
    )
    assert result.returncode == 0, result.stderr[-3000:]
    client = MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    ids = [e.experiment_id for e in client.search_experiments()]
    children = [r for r in client.search_runs(ids) if "mlflow.parentRunId" in r.data.tags]
    assert len(children) == 8
    for child in children:
        assert child.info.status == "FINISHED"
        for key in ("best_fitness", "evaluations", "wall_time_s"):
            steps = sorted(m.step for m in client.get_metric_history(child.info.run_id, key))
            assert steps == list(range(generations)), (child.data.tags["seed"], key)


class _AnswerLost:
    """A client whose first ``create_run`` creates the run, then loses the answer (the server
    died after committing): a transient connection error."""

    def __init__(self, client: MlflowClient) -> None:
        self.client, self.calls = client, 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.client, name)

    def create_run(self, *args: Any, **kwargs: Any) -> Any:
        self.calls += 1
        run = self.client.create_run(*args, **kwargs)
        if self.calls == 1:
            raise requests.exceptions.ConnectionError("connection reset by peer")
        return run


def test_a_retried_run_creation_never_makes_a_second_run(migrated_store: Path) -> None:
    client = MlflowClient(f"sqlite:///{migrated_store}")
    experiment_id = client.create_experiment("once")
    flaky = _AnswerLost(client)
    run_id = create_run(
        flaky,  # type: ignore[arg-type]
        experiment_id,
        {"algorithm": "toy"},
        None,
        {"seed": 0},
        Retry(attempts=3, base_seconds=0.0),
    )
    runs = client.search_runs([experiment_id])
    assert flaky.calls == 1  # the retry found the run instead of creating another
    assert [r.info.run_id for r in runs] == [run_id]
    assert runs[0].data.params["seed"] == "0" and runs[0].data.tags["algorithm"] == "toy"
