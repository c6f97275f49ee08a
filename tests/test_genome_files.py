"""Bad genome files, made from valid ones, given to ``python -m eant2.evaluate`` as a user would.

Every fault a saved or hand-edited file can carry (truncated JSON, a neuron whose arity does
not match its children, an unknown gene kind, a non-finite weight, an input index out of range,
a forward jumper to a missing neuron, and any JSON value put where a field was) ends with exactly
one line on stderr naming the file and the fault, status 2, never a traceback. Hypothesis makes
the files from genomes grown by the mutation operators; the command runs in-process for the
many examples and as a subprocess, exactly as typed, once per fault.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, find, given, settings
from hypothesis import strategies as st

from eant2 import evaluate
from eant2.genome import Genome, minimal
from eant2.mutation import mutate

Corruption = Callable[[dict[str, Any], Any], str]


def _grown(seed: int, mutations: int) -> Genome:
    """A valid genome of the benchmark's shape, grown by ``mutations`` structural mutations."""
    rng = np.random.default_rng(seed)
    genome = minimal(10, 3)
    for _ in range(mutations):
        genome = mutate(genome, rng)
    return genome.with_weights(rng.normal(size=len(genome)))


def _gene(data: dict[str, Any], draw: Any, kind: str | None = None) -> dict[str, Any]:
    genes = [g for g in data["genes"] if kind is None or g["kind"] == kind]
    gene: dict[str, Any] = draw(st.sampled_from(genes))
    return gene


def _arity(data: dict[str, Any], draw: Any) -> str:
    gene = _gene(data, draw, "neuron")
    gene["arity"] += draw(st.sampled_from([1, -gene["arity"], 7, 10**6]))
    return "arity"


def _kind(data: dict[str, Any], draw: Any) -> str:
    _gene(data, draw)["kind"] = draw(st.sampled_from(["synapse", "Neuron", "", "recurrent "]))
    return "unknown kind"


def _weight(data: dict[str, Any], draw: Any) -> str:
    _gene(data, draw)["weight"] = draw(st.sampled_from([float("nan"), float("inf"), -float("inf")]))
    return "non-finite weight"


def _input(data: dict[str, Any], draw: Any) -> str:
    _gene(data, draw, "input")["id"] = draw(
        st.one_of(st.integers(10, 10**30), st.integers(-(10**30), -1))
    )
    return "out of"  # the index range, or int64's for a huge one


def _forward(data: dict[str, Any], draw: Any) -> str:
    used = {g["id"] for g in data["genes"] if g["kind"] == "neuron"}
    missing = draw(st.integers(0, 10**6).filter(lambda i: i not in used))
    position = draw(
        st.sampled_from([i for i, g in enumerate(data["genes"]) if g["kind"] == "neuron"])
    )
    data["genes"][position]["arity"] += 1
    data["genes"].insert(position + 1, {"kind": "forward", "id": missing, "weight": 0.0})
    return "dangling jumper"


FAULTS: dict[str, Corruption] = {
    "arity": _arity,
    "kind": _kind,
    "weight": _weight,
    "input": _input,
    "forward": _forward,
}

JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=3), inner, max_size=3)
    ),
    max_leaves=5,
)


def _score(path: Path) -> tuple[int, str, str]:
    """``python -m eant2.evaluate PATH --json``, in-process: (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = evaluate.main([str(path), "--json"])
    return status, out.getvalue(), err.getvalue()


def _assert_one_line(path: Path, status: int, out: str, err: str) -> str:
    assert status == 2 and out == "", (status, out, err)
    (line,) = err.strip().splitlines()
    assert line.startswith("error: ") and str(path) in line, line
    assert "Traceback" not in err
    return line


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    seed=st.integers(0, 2**32 - 1),
    mutations=st.integers(0, 12),
    fault=st.sampled_from(sorted(FAULTS)),
    data=st.data(),
)
def test_every_fault_is_one_line_and_status_2(
    tmp_path: Path, seed: int, mutations: int, fault: str, data: st.DataObject
) -> None:
    document = _grown(seed, mutations).to_dict()
    if fault == "input" and not any(g["kind"] == "input" for g in document["genes"]):
        return
    expected = FAULTS[fault](document, data.draw)
    path = tmp_path / "genome.json"
    path.write_text(json.dumps(document))
    line = _assert_one_line(path, *_score(path))
    assert expected in line, line


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(seed=st.integers(0, 2**32 - 1), cut=st.floats(0, 1, exclude_max=True), data=st.data())
@pytest.mark.slow
def test_truncated_or_rewritten_files_never_raise(
    tmp_path: Path, seed: int, cut: float, data: st.DataObject
) -> None:
    """A file cut anywhere, or with any field replaced by any JSON value: either a valid
    controller (status 0, JSON out) or one line and status 2."""
    document = _grown(seed, 4).to_dict()
    text = json.dumps(document)
    path = tmp_path / "genome.json"
    path.write_text(text[: int(cut * len(text))])
    _assert_one_line(path, *_score(path))
    changed = copy.deepcopy(document)
    target = data.draw(st.sampled_from([changed, *changed["genes"]]))
    target[data.draw(st.sampled_from(sorted(target)))] = data.draw(JSON_VALUES)
    path.write_text(json.dumps(changed))
    status, out, err = _score(path)
    if status == 0:
        assert np.isfinite(json.loads(out)["train_fitness"])
    else:
        _assert_one_line(path, status, out, err)


@pytest.mark.parametrize("fault", sorted(FAULTS))
@pytest.mark.slow
def test_the_command_as_typed_names_the_file_and_the_fault(tmp_path: Path, fault: str) -> None:
    document = _grown(3, 8).to_dict()

    def simplest(strategy: Any) -> Any:  # each choice's simplest value: the same every run
        return find(strategy, lambda _: True)

    expected = FAULTS[fault](document, simplest)
    path = tmp_path / f"{fault}.json"
    path.write_text(json.dumps(document))
    done = subprocess.run(
        [sys.executable, "-m", "eant2.evaluate", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    line = _assert_one_line(path, done.returncode, done.stdout, done.stderr)
    assert expected in line, line
