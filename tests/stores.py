"""An empty MLflow SQLite store for tests: migrated once per test process, then copied.

Creating a SQLite store runs MLflow's alembic migrations (seconds); a test that is not about
store creation starts from a copy of one made earlier in the same process (its schema and
default experiment are what MLflow makes, ``pipelines.tracking`` finds it ready). Tests that are
about creating a store (the sweep into a fresh store, ``prepare_store``, a refused config that
must create nothing) keep making their own. ``tests/conftest.py`` offers the same as fixtures.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import shutil
import tempfile
from pathlib import Path

from mlflow import MlflowClient


@functools.cache
def _template() -> Path:
    folder = Path(tempfile.mkdtemp(prefix="eant2-store-"))
    atexit.register(shutil.rmtree, folder, True)
    path = folder / "mlflow.db"
    with contextlib.chdir(folder):  # MLflow's Default experiment points here, not at the repo
        MlflowClient(f"sqlite:///{path}").search_experiments()  # creates and migrates the schema
    return path


def template() -> Path:
    """The migrated, empty store this process copies (made on first use)."""
    return _template()


def empty_store(path: Path) -> str:
    """A migrated, empty MLflow store at ``path`` (a ``.db`` file); its tracking URI."""
    path.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(_template(), path)
    return f"sqlite:///{path}"
