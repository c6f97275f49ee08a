"""The pole experiment through the command line, as a user types it: EANT2 solves, the run logs
``solved`` and ``evaluations_to_solve`` and its best network, which ``eant2.evaluate --task``
replays; bad values end with one line and status 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient
from pipeline_toy import run_module
from stores import empty_store

pytestmark = pytest.mark.timeout(600)


@pytest.mark.slow
def test_eant2_solves_the_double_pole_and_its_network_replays(tmp_path: Path) -> None:
    empty_store(tmp_path / "mlflow.db")  # the run finds a migrated store (not what is tested here)
    result = run_module(
        tmp_path,
        "pipelines.run",
        *("experiment=pole", "task=double_pole", "algorithm=eant2", "seed=3"),
        "algorithm.generations=3",
    )
    assert result.returncode == 0, result.stderr[-3000:]
    client = MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    (run,) = client.search_runs([client.get_experiment_by_name("pole").experiment_id])
    metrics = run.data.metrics
    assert metrics["solved"] == 1.0
    assert 1 <= metrics["evaluations_to_solve"] <= metrics["evaluations"]
    assert metrics["steps_balanced"] == 100_000
    assert run.data.tags["dataset"] == "double_pole"
    genome = Path(
        client.download_artifacts(run.info.run_id, "best/genome.json", str(tmp_path))
    ).resolve()
    replay = run_module(tmp_path, "eant2.evaluate", str(genome), "--task", "double_pole", "--json")
    assert replay.returncode == 0, replay.stderr
    figures = json.loads(replay.stdout)
    assert figures["steps_balanced"] == 100_000 and figures["solved"] == 1.0


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (("task=double_pole", "task.dataset=triple_pole"), "unknown pole variant 'triple_pole'"),
        (("experiment=quick", "algorithm.mutation_add_recurrent=0.2"), "needs an episodic task"),
    ],
)
def test_bad_values_end_with_one_line_and_status_2(
    tmp_path: Path, overrides: tuple[str, ...], message: str
) -> None:
    result = run_module(tmp_path, "pipelines.run", *overrides, "algorithm.generations=1")
    assert result.returncode == 2, result.stderr[-2000:]
    lines = result.stderr.strip().splitlines()
    assert message in lines[-1] and lines[-1].startswith("error:"), lines[-3:]


def test_evaluate_replays_a_genome_without_velocities(tmp_path: Path) -> None:
    from eant2.genome import minimal

    path = tmp_path / "genome.json"
    path.write_text(json.dumps(minimal(3, 1).to_dict()))
    result = run_module(
        tmp_path, "eant2.evaluate", str(path), "--task", "double_pole_no_velocities", "--json"
    )
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    assert 0 < figures["steps_balanced"] < 1_000  # the zero force lets the poles fall
    # only the 5 starts at rest upright (x' = th_1 = th_1' = 0, five cart positions) stay up
    assert figures["generalisation"] == 5.0 and figures["solved"] == 0.0
    wrong = run_module(tmp_path, "eant2.evaluate", str(path), "--task", "double_pole", "--json")
    assert wrong.returncode == 2
    assert wrong.stderr.strip() == (
        "error: the genome has 3 inputs and 1 outputs; double_pole needs 6 and 1"
    )
