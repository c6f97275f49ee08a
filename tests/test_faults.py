"""Corrupt input: each gives one clear error line, exit status 2, and changes nothing.

docs/design.md, "Checkpoints, interruption and corrupt input". Genome files go through
``python -m eant2.evaluate`` (in-process); data files, missing files and foreign checkpoints
through ``python -m pipelines.run`` (subprocesses, real algorithms).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from eant2 import evaluate
from eant2.genome import minimal
from eant2.tasks.visual_servoing import default_path


def _genome_json() -> dict[str, Any]:
    return minimal(10, 3).to_dict()


def _arity(d: dict[str, Any]) -> None:
    d["genes"][0]["arity"] = 99


def _kind(d: dict[str, Any]) -> None:
    d["genes"][1]["kind"] = "synapse"


def _dangling(d: dict[str, Any]) -> None:
    d["genes"].insert(1, {"kind": "forward", "id": 777, "weight": 0.0})
    d["genes"][0]["arity"] += 1


def _cycle(d: dict[str, Any]) -> None:
    # output neuron 1 reads neuron 2 and neuron 2 reads neuron 1: a cycle of forward jumpers
    ids = [g["id"] for g in d["genes"] if g["kind"] == "neuron"]
    positions = [i for i, g in enumerate(d["genes"]) if g["kind"] == "neuron"]
    d["genes"].insert(positions[2] + 1, {"kind": "forward", "id": ids[1], "weight": 0.0})
    d["genes"][positions[2]]["arity"] += 1
    d["genes"].insert(positions[1] + 1, {"kind": "forward", "id": ids[2], "weight": 0.0})
    d["genes"][positions[1]]["arity"] += 1


@pytest.mark.parametrize(
    ("corrupt", "message"),
    [
        (_arity, "arity mismatch: neuron 0 (gene 0) has arity 99"),
        (_kind, "gene 1: unknown kind 'synapse'; allowed: neuron, input, bias, forward"),
        (_dangling, "dangling jumper: forward jumper at gene 1 reads neuron 777"),
        (_cycle, "cycle"),
    ],
)
def test_malformed_genome_json_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], corrupt: Any, message: str
) -> None:
    data = _genome_json()
    corrupt(data)
    path = tmp_path / "genome.json"
    path.write_text(json.dumps(data))
    before = path.read_bytes()
    assert evaluate.main([str(path)]) == 2
    captured = capsys.readouterr()
    (line,) = captured.err.strip().splitlines()
    assert line.startswith(f"error: genome file {str(path)!r}: invalid genome"), line
    assert message in line
    assert captured.out == ""
    assert path.read_bytes() == before


def test_truncated_genome_json_and_missing_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "genome.json"
    path.write_text(json.dumps(_genome_json())[:40])
    assert evaluate.main([str(path)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"error: genome file {str(path)!r} is not valid JSON:")
    assert evaluate.main([str(tmp_path / "absent.json")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line == f"error: cannot read genome file {str(tmp_path / 'absent.json')!r}: " + (
        "No such file or directory"
    )


def test_a_valid_genome_is_scored_like_no_movement(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "genome.json"
    minimal(10, 3).save(path)  # the zero function: no movement
    assert evaluate.main([str(path), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures["train_fitness"] == pytest.approx(-0.85, abs=0.01)
    assert figures["size"] == 33 and figures["hidden"] == 0


def _run(cwd: Path, *overrides: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    return subprocess.run(
        [sys.executable, "-m", "pipelines.run", *overrides],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def _last_line(result: subprocess.CompletedProcess[str]) -> str:
    lines = result.stderr.strip().splitlines()
    assert lines, result.stdout
    return lines[-1]


@pytest.mark.slow
def test_data_file_missing_tampered_or_foreign_is_refused_before_any_run(tmp_path: Path) -> None:
    missing = tmp_path / "missing.npz"
    result = _run(tmp_path, "algorithm=no_move", f"task.path={missing}")
    assert result.returncode == 2
    assert _last_line(result) == f"error: task.path='{missing}': no such file"

    arrays = dict(np.load(default_path()))
    arrays["focal_length"] = arrays["focal_length"] * 1.001  # one value off: checksum fails
    tampered = tmp_path / "tampered.npz"
    np.savez(tampered, **arrays)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not an npz archive")
    for path, words in ((tampered, "has checksum"), (garbage, "is not a readable npz")):
        before = path.read_bytes()
        result = _run(tmp_path, "algorithm=no_move", f"task.path={path}")
        assert result.returncode == 2
        line = _last_line(result)
        assert line.startswith(f"error: task: visual-servoing data file {path} {words}"), line
        assert path.read_bytes() == before
    assert not (tmp_path / "mlflow.db").exists()  # refused before any store or run


@pytest.mark.slow
@pytest.mark.usefixtures("migrated_store")
def test_foreign_checkpoint_is_refused_and_left_unchanged(tmp_path: Path) -> None:
    for algorithm in ("no_move", "jacobian"):
        done = _run(tmp_path, f"algorithm={algorithm}", f"hydra.run.dir={tmp_path / algorithm}")
        assert done.returncode == 0, done.stderr
    checkpoint = tmp_path / "no_move" / "checkpoint.ckpt"
    checkpoint.write_bytes((tmp_path / "jacobian" / "checkpoint.ckpt").read_bytes())
    before = checkpoint.read_bytes()
    result = _run(
        tmp_path, "algorithm=no_move", f"hydra.run.dir={tmp_path / 'no_move'}", "resume=true"
    )
    assert result.returncode == 2
    assert _last_line(result) == (
        f"error: checkpoint {checkpoint}: written by algorithm 'jacobian', expected 'no_move'"
    )
    assert checkpoint.read_bytes() == before
