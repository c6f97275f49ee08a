"""``make ui``: the MLflow UI on the local store, and the address of an experiment's runs table.

MLflow 3's UI opens an experiment in its GenAI view (traces), where none of our runs shows;
the runs table with its data-set column is the view of ``workflowType=machine_learning``.
``python -m pipelines.ui [--experiment NAME] [--store URI] [--port N]`` prints that address for
the experiment (its id read from the store), then becomes ``mlflow ui`` on the store. A store
that does not exist, or holds no such experiment, is one line on stderr and status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from pipelines.store_uri import sqlite_path

HOST = "127.0.0.1"


def runs_address(experiment_id: str, port: int, host: str = HOST) -> str:
    """The address of an experiment's runs table (the machine-learning view)."""
    return f"http://{host}:{port}/#/experiments/{experiment_id}/runs?workflowType=machine_learning"


def experiment_id(store: str, name: str) -> str:
    """The id of experiment ``name`` in ``store``; ValueError (one line) when there is none."""
    path = sqlite_path(store)
    if path is not None and not path.is_file():
        raise ValueError(f"no MLflow store at {path} (run make reproduce first)")
    from mlflow import MlflowClient

    found = MlflowClient(tracking_uri=store).get_experiment_by_name(name)
    if found is None:
        raise ValueError(f"the store {store} holds no experiment {name!r}")
    return str(found.experiment_id)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipelines.ui", description=__doc__)
    parser.add_argument("--experiment", default="quick", help="MLflow experiment (default quick)")
    parser.add_argument("--store", default="sqlite:///mlflow.db", help="tracking store URI")
    parser.add_argument("--port", type=int, default=5000)
    parser.add_argument("--print-only", action="store_true", help="print the address, no UI")
    args = parser.parse_args(argv)
    try:
        found = experiment_id(args.store, args.experiment)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"runs of experiment {args.experiment}: {runs_address(found, args.port)}", flush=True)
    if args.print_only:
        return 0
    argv_ui = [sys.executable, "-m", "mlflow", "ui", "--backend-store-uri", args.store]
    os.execv(sys.executable, [*argv_ui, "--host", HOST, "--port", str(args.port)])
    return 0  # pragma: no cover - execv does not return


if __name__ == "__main__":
    raise SystemExit(main())
