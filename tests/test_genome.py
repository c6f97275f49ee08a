"""The linear genome: minimal networks, immutability, JSON form, structure key, validation."""

from __future__ import annotations

import copy
import dataclasses
import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from genomes import JUMPER_FIRST, genome_from

from eant2.genome import Genome, minimal


def test_minimal_connects_every_output_to_every_input_and_computes_zero() -> None:
    g = minimal(10, 3)
    assert len(g) == 3 * 11 == g.weights.shape[0]
    assert g.layout.roots == (0, 11, 22)
    assert [int(g.id[r]) for r in g.layout.roots] == [0, 1, 2]
    for r in g.layout.roots:
        assert g.arity[r] == 10
        assert g.id[r + 1 : r + 11].tolist() == list(range(10))
        assert g.weight[r] == 1.0
        assert not g.weight[r + 1 : r + 11].any()
    assert g.hidden_neurons() == frozenset()
    assert (g.hidden_activation, g.output_activation) == ("tanh", "identity")


def test_minimal_rejects_bad_sizes_and_activations() -> None:
    with pytest.raises(ValueError, match="n_inputs must be an integer >= 1, got 0"):
        minimal(0, 3)
    with pytest.raises(ValueError, match="unknown output_activation 'relu'"):
        minimal(2, 1, output="relu")


def test_genome_is_immutable_and_with_weights_returns_a_new_one() -> None:
    g = minimal(3, 2)
    with pytest.raises(ValueError, match="read-only"):
        g.weight[0] = 5.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.n_inputs = 4  # type: ignore[misc]
    w = np.arange(len(g), dtype=float)
    h = g.with_weights(w)
    w[0] = 99.0  # the caller's array is copied, not aliased
    assert h.weights.tolist() == list(range(len(g)))
    assert not g.weights[1:4].any()  # the parent is unchanged
    assert h.structure_key() == g.structure_key() and h != g
    with pytest.raises(ValueError, match="expected 8 weights, got shape"):
        g.with_weights(np.zeros(7))
    with pytest.raises(ValueError, match="non-finite weight: gene 2 has weight inf"):
        g.with_weights(np.array([1, 0, np.inf, 0, 1, 0, 0, 0.0]))


def test_json_round_trip_is_exact_through_text_file_and_pickle(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    g = genome_from(2, 2, JUMPER_FIRST)
    g = g.with_weights(rng.normal(size=len(g)) * 10.0 ** rng.integers(-8, 8, size=len(g)))
    assert Genome.from_dict(json.loads(json.dumps(g.to_dict()))) == g
    g.save(tmp_path / "g.json")
    loaded = Genome.load(tmp_path / "g.json")
    assert loaded == g and loaded.weights.tobytes() == g.weights.tobytes()
    assert json.loads((tmp_path / "g.json").read_text()) == g.to_dict()
    unpickled = pickle.loads(pickle.dumps(g))
    assert unpickled == g and hash(unpickled) == hash(g)
    assert not unpickled.weight.flags.writeable


def test_json_form_matches_design() -> None:
    d = genome_from(2, 2, JUMPER_FIRST).to_dict()
    assert d["activation"] == {"hidden": "tanh", "output": "identity"}
    assert d["genes"][0] == {"kind": "neuron", "id": 0, "weight": 1.0, "arity": 2}
    assert d["genes"][1] == {"kind": "forward", "id": 5, "weight": 0.5}
    assert d["genes"][6] == {"kind": "bias", "weight": 0.25}


def test_structure_key_ignores_weights_and_neuron_labels_but_not_structure() -> None:
    g = genome_from(2, 2, JUMPER_FIRST)
    relabelled = genome_from(
        2,
        2,
        [
            (k, 77 if i == 5 else i, *rest) if k != "bias" else (k, i)
            for k, i, *rest in JUMPER_FIRST
        ],
    )
    assert relabelled.hidden_neurons() == {77} and g.hidden_neurons() == {5}
    assert relabelled.structure_key() == g.structure_key()
    assert hash(g.with_weights(np.ones(len(g))).structure_key()) == hash(g.structure_key())
    rewired = list(JUMPER_FIRST)
    rewired[5] = ("input", 0, 1.5, None)
    assert genome_from(2, 2, rewired).structure_key() != g.structure_key()
    assert minimal(2, 2, hidden="sigmoid").structure_key() != minimal(2, 2).structure_key()


def test_layout_parents_extents_and_levels() -> None:
    g = genome_from(2, 2, JUMPER_FIRST)
    assert g.layout.roots == (0, 3)
    assert g.layout.parent.tolist() == [-1, 0, 0, -1, 3, 4, 4]
    assert g.layout.end.tolist() == [3, 2, 3, 7, 7, 6, 7]
    assert dict(g.layout.level) == {5: 0, 1: 1, 0: 1}


def _minimal_dict() -> dict[str, Any]:
    return minimal(2, 1).to_dict()


def _edit(d: dict[str, Any], path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    d = copy.deepcopy(d)
    target = d
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return d


def _append(d: dict[str, Any], gene: dict[str, Any]) -> dict[str, Any]:
    d = copy.deepcopy(d)
    d["genes"].insert(1, gene)
    d["genes"][0]["arity"] += 1
    return d


MALFORMED = {
    "unknown kind": (_edit(_minimal_dict(), ("genes", 1, "kind"), "inptu"), "unknown kind 'inptu'"),
    "arity too large": (
        _edit(_minimal_dict(), ("genes", 0, "arity"), 3),
        "arity mismatch: neuron 0 \\(gene 0\\) has arity 3 but only 2 sub-genomes follow it",
    ),
    "arity too small": (
        _edit(_minimal_dict(), ("genes", 0, "arity"), 1),
        "wrong number of output sub-genomes: the genes form 2 top-level sub-genomes",
    ),
    "zero arity": (_edit(_minimal_dict(), ("genes", 0, "arity"), 0), "arity: gene 0 \\(neuron\\)"),
    "dangling jumper": (
        _append(_minimal_dict(), {"kind": "forward", "id": 7, "weight": 0.0}),
        "dangling jumper: forward jumper at gene 1 reads neuron 7",
    ),
    "self cycle": (
        _append(_minimal_dict(), {"kind": "forward", "id": 0, "weight": 0.0}),
        "cycle through forward jumpers: neurons 0 -> 0",
    ),
    "input out of range": (
        _edit(_minimal_dict(), ("genes", 2, "id"), 2),
        "input index out of range: gene 2 reads input 2; allowed 0..1",
    ),
    "nan weight": (_edit(_minimal_dict(), ("genes", 1, "weight"), float("nan")), "non-finite"),
    "outputs": (_edit(_minimal_dict(), ("n_outputs",), 2), "wrong number of output sub-genomes"),
    "activation": (_edit(_minimal_dict(), ("activation", "hidden"), "relu"), "'relu'"),
    "extra key": (_edit(_minimal_dict(), ("genes", 1, "arity"), 0), "input genes have exactly"),
    "string id": (_edit(_minimal_dict(), ("genes", 1, "id"), "0"), "gene 1 id must be an integer"),
    "no genes": (_edit(_minimal_dict(), ("genes",), {}), '"genes" must be a list'),
    "missing key": ({"n_inputs": 2}, "missing keys \\['activation', 'genes', 'n_outputs'\\]"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_json_fails_with_one_line_naming_the_problem(case: str) -> None:
    data, message = MALFORMED[case]
    with pytest.raises(ValueError, match=message) as error:
        Genome.from_dict(data)
    assert "\n" not in str(error.value)
    assert str(error.value).startswith("invalid genome")


def test_cycle_through_two_neurons_names_both() -> None:
    genes = [
        ("neuron", 0, 1.0, 1),
        ("neuron", 4, 1.0, 1),
        ("forward", 6, 1.0, None),
        ("neuron", 1, 1.0, 1),
        ("neuron", 6, 1.0, 1),
        ("forward", 4, 1.0, None),
    ]
    with pytest.raises(
        ValueError, match=r"cycle through forward jumpers: neurons (4 -> 6 -> 4|6 -> 4 -> 6)"
    ):
        genome_from(1, 2, genes)
    genes[5] = ("recurrent", 4, 1.0, None)  # a recurrent jumper closes no same-step cycle
    assert dict(genome_from(1, 2, genes).layout.level) == {0: 2, 4: 1, 1: 1, 6: 0}


def test_duplicate_neuron_id_is_rejected() -> None:
    d = _minimal_dict()
    d["genes"] = d["genes"] + d["genes"]
    d["n_outputs"] = 2
    with pytest.raises(ValueError, match="duplicate neuron id: id 0 at genes 0 and 3"):
        Genome.from_dict(d)


def test_load_reports_missing_and_corrupt_files_in_one_line(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"cannot read genome file .*nope\.json"):
        Genome.load(tmp_path / "nope.json")
    (tmp_path / "bad.json").write_text('{"n_inputs": 2,')
    with pytest.raises(ValueError, match=r"bad\.json' is not valid JSON"):
        Genome.load(tmp_path / "bad.json")
    (tmp_path / "kind.json").write_text(json.dumps(MALFORMED["unknown kind"][0]))
    with pytest.raises(ValueError, match=r"kind\.json': invalid genome JSON: gene 1: unknown kind"):
        Genome.load(tmp_path / "kind.json")
