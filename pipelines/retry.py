"""Retrying tracking-store calls that fail for a passing reason (tenacity).

docs/design.md, "Tracking": many jobs of a sweep share one store. A SQLite store answers a writer
that waits too long with "database is locked"; a server that restarts or is overloaded answers 503
or 429, or refuses the connection. Such a call is worth repeating; every other error (a bad value, a
missing run, a bug) propagates at once, unchanged.

What counts as transient is read from the error's *type*, never from its text alone (a message
that merely mentions "503", e.g. a metric named ``p503``, is not a busy server). The exception
and the errors it was raised from (``__cause__``, ``__context__``) are examined:

- a database error decides when there is one: SQLite's ``SQLITE_BUSY`` / ``SQLITE_LOCKED``
  ("database is locked", "database table is locked") as ``sqlite3.OperationalError`` or wrapped
  in ``sqlalchemy.exc.OperationalError``; any other SQLite error is not transient (MLflow reports
  every ``OperationalError``, "no such table" included, as ``TEMPORARILY_UNAVAILABLE``). For a
  server database (PostgreSQL, MySQL), SQLAlchemy's ``OperationalError`` (a dropped or refused
  connection) and an invalidated connection are transient;
- otherwise a connection error or timeout (Python's, or ``requests``'), ``requests``' exhausted
  retries (``RetryError``; MLflow's HTTP client already retried 429/5xx and gave up), an
  ``HTTPError`` with status 408, 429, 502, 503 or 504, or an ``MlflowException`` whose error code
  MLflow maps to 429, 503 or 504 (``TEMPORARILY_UNAVAILABLE``, ``REQUEST_LIMIT_EXCEEDED``,
  ``RESOURCE_EXHAUSTED``, ``DEADLINE_EXCEEDED``; also a ``RestException`` from a server).
  ``INTERNAL_ERROR`` (500) is not: it is MLflow's default code for any error, bugs included.

A duplicate key is a different matter (``is_duplicate_key``): MLflow creates a data set's row by
"look it up, insert it if missing", so two jobs logging the same new data set at one moment collide
on the row's unique key (SQLite "UNIQUE constraint failed", PostgreSQL ``UniqueViolation``). The
loser's transaction is rolled back whole; once more finds the row. ``tracking.log_dataset`` does
that; no other call treats it as anything but an error.

After the last attempt a ``StoreError`` names what failed, how often, and the last error, in one
line.
"""

from __future__ import annotations

import logging
import sqlite3
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TypeVar

import requests.exceptions
import sqlalchemy.exc
import tenacity
from mlflow.exceptions import MlflowException

__all__ = ["TRANSIENT_HTTP_STATUS", "Retry", "StoreError", "is_duplicate_key", "is_transient"]

log = logging.getLogger(__name__)

T = TypeVar("T")

#: HTTP statuses of a busy, rate-limiting or restarting server (or of a gateway before it).
TRANSIENT_HTTP_STATUS = frozenset({408, 429, 502, 503, 504})
_SQLITE_BUSY = frozenset({"SQLITE_BUSY", "SQLITE_LOCKED"})
_SQLITE_BUSY_TEXT = ("database is locked", "database table is locked")
_CONNECTION = (
    ConnectionError,
    TimeoutError,
    requests.exceptions.ConnectionError,
    requests.exceptions.ChunkedEncodingError,  # the server died mid-answer (IncompleteRead)
    requests.exceptions.Timeout,
    requests.exceptions.RetryError,
)


class StoreError(RuntimeError):
    """A store call still failed transiently after its last attempt (one-line message)."""


def _chain(exc: BaseException) -> Iterator[BaseException]:
    """``exc`` and the errors it was raised from or while handling, nearest first."""
    seen: set[int] = set()
    todo: list[BaseException | None] = [exc]
    while todo and len(seen) < 16:
        current = todo.pop(0)
        if current is None or id(current) in seen:
            continue
        seen.add(id(current))
        yield current
        todo += [current.__cause__, current.__context__]


def _sqlite_busy(error: sqlite3.OperationalError) -> bool:
    name = getattr(error, "sqlite_errorname", None)
    if name is not None:
        return name in _SQLITE_BUSY
    return str(error).strip().lower().startswith(_SQLITE_BUSY_TEXT)


def _database_verdict(error: BaseException) -> bool | None:
    """Transient or not, for a database error; None for any other error."""
    if isinstance(error, sqlite3.OperationalError):
        return _sqlite_busy(error)
    if isinstance(error, sqlalchemy.exc.DBAPIError):
        if isinstance(error.orig, sqlite3.OperationalError):
            return _sqlite_busy(error.orig)
        return error.connection_invalidated or isinstance(error, sqlalchemy.exc.OperationalError)
    return None


def _transient_link(error: BaseException) -> bool:
    if isinstance(error, _CONNECTION):
        return True
    if isinstance(error, requests.exceptions.HTTPError):
        return error.response is not None and error.response.status_code in TRANSIENT_HTTP_STATUS
    if isinstance(error, MlflowException):
        return error.get_http_status_code() in TRANSIENT_HTTP_STATUS
    return False


def is_transient(exc: BaseException) -> bool:
    """True for errors worth retrying: a locked SQLite store, a busy or unreachable server."""
    chain = list(_chain(exc))
    for error in chain:  # the database's own error is the most precise evidence
        verdict = _database_verdict(error)
        if verdict is not None:
            return verdict
    return any(_transient_link(error) for error in chain)


#: How a server's database reports a duplicate key in the message a ``RestException`` carries
#: (the error's type stays on the server): SQLite, PostgreSQL (psycopg2's class name and
#: SQLSTATE text), MySQL, SQL Server.
_DUPLICATE_TEXT = (
    "unique constraint failed",
    "uniqueviolation",
    "duplicate key value violates unique constraint",
    "duplicate entry",
    "violation of primary key constraint",
    "violation of unique key constraint",
)


def is_duplicate_key(exc: BaseException) -> bool:
    """True when a store call lost an insert race: a unique or primary key already taken.

    Read from the type where the error comes from a local database (``IntegrityError``
    anywhere in the chain); a tracking server's answer (``RestException``) is a
    ``BAD_REQUEST`` whose message names the database's violation, so its text decides."""
    for error in _chain(exc):
        if isinstance(error, sqlalchemy.exc.IntegrityError | sqlite3.IntegrityError):
            return True
        if isinstance(error, MlflowException) and error.get_http_status_code() == 400:
            text = str(error).lower()
            if any(marker in text for marker in _DUPLICATE_TEXT):
                return True
    return False


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text[:300]}{'...' if len(text) > 300 else ''}"


@dataclass(frozen=True)
class Retry:
    """``attempts`` tries in all, waiting ``base_seconds * 2**k`` (capped at ``max_seconds``)
    plus up to ``base_seconds`` of jitter after the ``k``-th failure (``k = 0, 1, ...``).

    ``retry(call, what)`` returns ``call()``; ``what`` names the call in logs and errors.
    Picklable: it is handed to the metric writer process.
    """

    attempts: int = 8
    base_seconds: float = 0.2
    max_seconds: float = 10.0

    def __post_init__(self) -> None:
        if self.attempts < 1:
            raise ValueError(f"Retry: attempts must be >= 1, got {self.attempts}")
        if not self.base_seconds >= 0:
            raise ValueError(f"Retry: base_seconds must be >= 0, got {self.base_seconds}")

    def __call__(self, call: Callable[[], T], what: str) -> T:
        def warn(state: tenacity.RetryCallState) -> None:
            error = state.outcome.exception() if state.outcome else None
            delay = state.next_action.sleep if state.next_action else 0.0
            log.warning(
                "%s: %s; retry %d/%d in %.1fs",
                what,
                error,
                state.attempt_number,
                self.attempts - 1,
                delay,
            )

        retrying = tenacity.Retrying(
            stop=tenacity.stop_after_attempt(self.attempts),
            wait=tenacity.wait_exponential(multiplier=self.base_seconds, max=self.max_seconds)
            + tenacity.wait_random(0, self.base_seconds),
            retry=tenacity.retry_if_exception(is_transient),
            before_sleep=warn,
        )
        try:
            return retrying(call)
        except tenacity.RetryError as gave_up:
            last = gave_up.last_attempt.exception()
            assert last is not None  # only a failed attempt ends in RetryError
            raise StoreError(
                f"{what} failed {self.attempts} times with a transient store error "
                f"(tracking.retries={self.attempts}); last: {_one_line(last)}"
            ) from last
