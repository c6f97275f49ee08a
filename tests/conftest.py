"""Shared fixtures: an empty MLflow SQLite store migrated once per test process.

A fresh SQLite store runs all of MLflow's alembic migrations (seconds each). A test that is not
about creating a store copies ``store_template`` instead; tests that are (the sweep into a fresh
store, ``prepare_store``, a refused config that must create nothing) keep making their own.
"""

from __future__ import annotations

import contextlib
import shutil
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def store_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An empty, fully migrated ``mlflow.db`` (no experiment but MLflow's Default)."""
    from mlflow import MlflowClient

    folder = tmp_path_factory.mktemp("store_template")
    with contextlib.chdir(folder):  # MLflow's Default experiment points here, not at the repo
        MlflowClient(f"sqlite:///{folder / 'mlflow.db'}").search_experiments()
    return folder / "mlflow.db"


@pytest.fixture
def migrated_store(store_template: Path, tmp_path: Path) -> Path:
    """``tmp_path / "mlflow.db"``: a copy of the template, where the CLI's default store is."""
    return Path(shutil.copyfile(store_template, tmp_path / "mlflow.db"))
