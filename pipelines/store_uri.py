"""The database file of a tracking URI, without importing MLflow.

``python -m pipelines.ui`` checks that its store exists before it loads MLflow (seconds), so a
missing store is one line at once; ``pipelines.tracking`` uses the same function.
"""

from __future__ import annotations

from pathlib import Path


def sqlite_path(uri: str) -> Path | None:
    """The database file of a ``sqlite:///`` URI (relative to the working directory), else None."""
    if not uri.startswith("sqlite:///"):
        return None
    return Path(uri.removeprefix("sqlite:///")).resolve()
