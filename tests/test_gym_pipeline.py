"""A Gymnasium environment through the command line, as a user types it: EANT2 balances
CartPole-v1 for its 500 steps (best_fitness = the mean return), the run's best network exports
to ONNX and runs in onnxruntime as in our evaluator; a bad environment is one line, status 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime
import pytest
from mlflow.tracking import MlflowClient
from pipeline_toy import run_module
from stores import empty_store

from eant2.genome import Genome
from eant2.network import compile

pytestmark = pytest.mark.timeout(600)


@pytest.mark.slow
def test_eant2_balances_cartpole_and_its_network_exports_to_onnx(tmp_path: Path) -> None:
    empty_store(tmp_path / "mlflow.db")  # the run finds a migrated store (not what is tested here)
    args = ("task=gym", "task.env_id=CartPole-v1", "algorithm=eant2", "seed=1")
    result = run_module(tmp_path, "pipelines.run", *args)
    assert result.returncode == 0, result.stderr[-3000:]
    client = MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    (run,) = client.search_runs([client.get_experiment_by_name("quick").experiment_id])
    metrics = run.data.metrics
    assert metrics["best_fitness"] == 500.0 and metrics["solved"] == 1.0
    assert metrics["test_return"] > 400  # 100 episodes it was not evolved on
    assert run.data.tags["dataset"] == "CartPole-v1"
    genome_file = client.download_artifacts(run.info.run_id, "best/genome.json", str(tmp_path))
    exported = run_module(tmp_path, "eant2.export", genome_file, "net.onnx")
    assert exported.returncode == 0, exported.stderr
    genome = Genome.load(genome_file)
    X = np.random.default_rng(0).normal(size=(64, 4))
    (y,) = onnxruntime.InferenceSession(str(tmp_path / "net.onnx")).run(None, {"inputs": X})
    np.testing.assert_allclose(y, compile(genome).forward(genome.weights, X), atol=1e-6)


def test_a_bad_environment_ends_with_one_line_and_status_2(tmp_path: Path) -> None:
    result = run_module(tmp_path, "pipelines.run", "task=gym", "task.env_id=CartPol-v1")
    assert result.returncode == 2, result.stderr[-2000:]
    lines = result.stderr.strip().splitlines()
    assert lines[-1].startswith("error: ") and "CartPol-v1" in lines[-1], lines[-3:]
    assert "Did you mean: `CartPole`" in lines[-1]
