"""Shared fixtures: the empty migrated MLflow store of ``tests/stores.py``, as fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest
from stores import empty_store, template


@pytest.fixture(scope="session")
def store_template() -> Path:
    """An empty, fully migrated ``mlflow.db`` (no experiment but MLflow's Default)."""
    return template()


@pytest.fixture
def migrated_store(tmp_path: Path) -> Path:
    """``tmp_path / "mlflow.db"``: a copy of the template, where the CLI's default store is."""
    path = tmp_path / "mlflow.db"
    empty_store(path)
    return path
