"""Checkpoints round-trip, are written atomically, and every untrustworthy file is refused
with one line naming it - before anything from the file is unpickled. A file may name only the
classes its caller allows (exactly those its state holds), numpy's helpers and builtin values:
any other class or function is refused before it is resolved, so nothing is constructed."""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from eant2.checkpoint import (
    MAGIC,
    CheckpointError,
    fingerprint,
    load_checkpoint,
    read_header,
    save_checkpoint,
)
from eant2.cmaes import CMAESResult, CMAESSettings

META = {"algorithm": "eant2", "fingerprint": "abc123", "generation": 2}


def sample_state() -> dict[str, Any]:
    rng = np.random.default_rng(42)
    rng.standard_normal(3)
    return {
        "result": CMAESResult(np.arange(4.0), -0.5, 10, 171, "std_tol"),
        "settings": CMAESSettings(popsize=7),
        "rng": rng,
        "seed": np.random.SeedSequence(7, spawn_key=(1, 2)),
        "arrays": (np.eye(3, dtype=np.float32), np.array([1, 2], dtype=np.int8), np.float64(2.5)),
        "misc": [frozenset({1, 2}), {3}, complex(1, 2), b"x", None, True],
    }


def write_raw(path: Path, payload: bytes, **header: Any) -> None:
    """A checkpoint with a valid header around an arbitrary payload (as an attacker could)."""
    fields = {
        "format": 1,
        "algorithm": "eant2",
        "fingerprint": "abc123",
        "payload_bytes": len(payload),
        "payload_sha256": hashlib.sha256(payload).hexdigest(),
        "meta": META,
    }
    fields.update(header)
    path.write_bytes(MAGIC + json.dumps(fields).encode() + b"\n" + payload)


def refused(path: Path, match: str, **expect: Any) -> str:
    with pytest.raises(CheckpointError, match=match) as info:
        load_checkpoint(path, **expect)
    message = str(info.value)
    assert str(path) in message and "\n" not in message
    return message


def test_round_trip_restores_state_and_meta(tmp_path: Path) -> None:
    path = tmp_path / "state.ckpt"
    state = sample_state()
    save_checkpoint(path, state, META)
    classes = (CMAESResult, CMAESSettings)
    loaded, meta = load_checkpoint(path, "eant2", "abc123", classes=classes)
    assert meta == META
    assert read_header(path).algorithm == "eant2" and read_header(path).meta == META
    assert loaded["result"].fitness == -0.5 and loaded["settings"] == state["settings"]
    np.testing.assert_array_equal(loaded["result"].weights, np.arange(4.0))
    # the generator continues exactly where the saved one stood
    np.testing.assert_array_equal(loaded["rng"].random(5), state["rng"].random(5))
    assert loaded["seed"].spawn_key == (1, 2) and loaded["seed"].entropy == 7
    for a, b in zip(loaded["arrays"], state["arrays"], strict=True):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    assert loaded["misc"] == state["misc"]


def test_save_is_atomic_and_leaves_no_temporary_files(tmp_path: Path) -> None:
    path = tmp_path / "state.ckpt"
    save_checkpoint(path, {"generation": 1}, META)
    save_checkpoint(path, {"generation": 2}, META)
    assert [p.name for p in tmp_path.iterdir()] == ["state.ckpt"]
    assert load_checkpoint(path)[0] == {"generation": 2}
    before = path.read_bytes()
    with pytest.raises((pickle.PicklingError, AttributeError, TypeError)):
        save_checkpoint(path, {"unpicklable": lambda: 0}, META)
    with pytest.raises(ValueError, match="not JSON-serialisable"):
        save_checkpoint(path, {"generation": 3}, {**META, "bad": object()})
    with pytest.raises(ValueError, match="meta needs str 'algorithm' and 'fingerprint'"):
        save_checkpoint(path, {"generation": 3}, {"algorithm": "eant2"})
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["state.ckpt"]


def test_truncated_files_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "state.ckpt"
    save_checkpoint(path, sample_state(), META)
    data = path.read_bytes()
    header_end = data.index(b"\n", len(MAGIC))
    cases = {
        5: "bad magic",
        len(MAGIC) + 10: "truncated or corrupt header",
        header_end + 1: "truncated or padded payload",
        len(data) - 1: "truncated or padded payload",
    }
    for size, match in cases.items():
        path.write_bytes(data[:size])
        refused(path, match)
    path.write_bytes(b"")
    refused(path, "bad magic")


def test_corrupt_files_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "state.ckpt"
    save_checkpoint(path, sample_state(), META)
    data = bytearray(path.read_bytes())
    flipped = bytearray(data)
    flipped[-20] ^= 0xFF
    path.write_bytes(bytes(flipped))
    refused(path, "payload checksum mismatch")
    header = bytearray(data)
    header[len(MAGIC) + 1] = ord("#")
    path.write_bytes(bytes(header))
    refused(path, "corrupt header")
    write_raw(path, b"payload", format=99)
    refused(path, "format version 99, this code reads version 1")
    path.write_bytes(pickle.dumps({"a": 1}))  # a plain pickle, not our format
    refused(path, "not a checkpoint file")
    refused(tmp_path / "missing.ckpt", "no such file")


def test_foreign_checkpoints_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "state.ckpt"
    save_checkpoint(path, {"g": 1}, {**META, "algorithm": "neat"})
    refused(path, "written by algorithm 'neat', expected 'eant2'", expected_algorithm="eant2")
    save_checkpoint(path, {"g": 1}, META)
    refused(
        path,
        "fingerprint 'abc123' does not match this run's 'zzz'",
        expected_fingerprint="zzz",
    )


class _Evil:
    def __init__(self, target: str) -> None:
        self.target = target

    def __reduce__(self) -> Any:
        return (os.system, (f"touch {self.target}",))


def test_no_code_from_the_file_runs(tmp_path: Path) -> None:
    path = tmp_path / "state.ckpt"
    marker = tmp_path / "pwned"
    write_raw(path, pickle.dumps(_Evil(str(marker))))
    refused(path, r"refused: global '(posix|os)\.system' is not allowed")
    assert not marker.exists()
    # a function of our own package is not a class: refused too (it could write files)
    write_raw(path, pickle.dumps(save_checkpoint))
    refused(path, "global 'eant2.checkpoint.save_checkpoint' is not allowed")
    # a test-module class is outside the allowed packages
    write_raw(path, pickle.dumps(_Evil("x").__class__))
    refused(path, "is not allowed")
    # dotted names could reach a function through a class attribute
    write_raw(path, pickle.dumps(CMAESSettings.__post_init__))
    refused(path, "is not allowed")


def test_several_accepted_fingerprints(tmp_path: Path) -> None:
    path = tmp_path / "state.ckpt"
    save_checkpoint(path, {"x": 1}, META)
    state, _ = load_checkpoint(path, expected_fingerprint=("new", "abc123"))
    assert state == {"x": 1}
    with pytest.raises(CheckpointError, match="does not match this run's 'new'"):
        load_checkpoint(path, expected_fingerprint=("new", "older"))


def test_fingerprint_ignores_key_order_and_sees_values() -> None:
    a = fingerprint({"seed": 0, "algorithm": {"population_size": 30, "sigma0": 0.5}})
    b = fingerprint({"algorithm": {"sigma0": 0.5, "population_size": 30}, "seed": 0})
    c = fingerprint({"algorithm": {"sigma0": 0.5, "population_size": 30}, "seed": 1})
    assert a == b != c and len(a) == 16


def test_only_the_callers_classes_load(tmp_path: Path) -> None:
    path = tmp_path / "state.ckpt"
    save_checkpoint(path, sample_state(), META)
    refused(path, "global 'eant2.cmaes.CMAESResult' is not allowed in this checkpoint")
    with pytest.raises(TypeError, match="classes must be classes"):
        load_checkpoint(path, classes=(CMAESResult, save_checkpoint))  # type: ignore[arg-type]
    # a function neat-python's config holds is no class a state holds
    import neat.activations

    save_checkpoint(path, (neat.activations.sigmoid_activation,), META)
    refused(path, "global 'neat.activations.sigmoid_activation' is not allowed")


CONSTRUCTED: list[str] = []


class _Recorder:
    """Records every construction: a refused file must construct nothing."""

    def __init__(self, *args: Any) -> None:
        CONSTRUCTED.append(f"{type(self).__name__}{args!r}")


class _Call:
    """Pickles as ``target(*args)``: how a crafted file names a class or function to run."""

    def __init__(self, target: Any, *args: Any) -> None:
        self.target, self.args = target, args

    def __reduce__(self) -> Any:
        return self.target, self.args


def _all_declared_classes() -> tuple[type, ...]:
    """Every class any shipped method declares its state holds (the widest real allow-list)."""
    from pipelines.methods import load_methods

    return tuple({c for e in load_methods().items().values() for c in e.state_classes})


@pytest.mark.parametrize(
    "target",
    ["eant2.executors.RayExecutor", "neat.config.Config", "_Recorder", "os.system", "eval"],
)
def test_any_other_class_is_refused_and_nothing_is_constructed(
    target: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """RayExecutor(fn, ctx, 1, address) would call ray.init; neat.Config(..., filename) reads a
    file; os.system / eval run anything. Refused with one line, whatever the real methods allow;
    the control load (the class allowed) proves the probe records a construction."""
    import neat

    from eant2.executors import RayExecutor

    marker = tmp_path / "ran"
    CONSTRUCTED.clear()
    classes: dict[str, tuple[type, tuple[Any, ...]]] = {
        "eant2.executors.RayExecutor": (RayExecutor, (None, None, 1, "ray://attacker:10001")),
        "neat.config.Config": (neat.config.Config, (None, None, None, None, "/etc/passwd")),
        "_Recorder": (_Recorder, ("x",)),
    }
    if target in classes:
        cls, args = classes[target]
        if cls is not _Recorder:
            monkeypatch.setattr(cls, "__init__", _Recorder.__init__)  # constructing records
        payload = pickle.dumps(_Call(cls, *args))
        name = f"{cls.__module__}.{cls.__qualname__}"
    elif target == "os.system":
        payload, name = pickle.dumps(_Call(os.system, f"touch {marker}")), "(posix|os).system"
    else:
        payload, name = pickle.dumps(_Call(eval, f"open({str(marker)!r}, 'w')")), "builtins.eval"
    path = tmp_path / "state.ckpt"
    write_raw(path, payload)
    refused(path, rf"refused: global '{name}' is not allowed", classes=_all_declared_classes())
    assert CONSTRUCTED == [] and not marker.exists()
    if target in classes:  # control: the same file, the class allowed, constructs it
        load_checkpoint(path, classes=(classes[target][0],))
        assert len(CONSTRUCTED) == 1


@pytest.mark.parametrize("name", ["no_move", "jacobian", "neat"])
def test_a_methods_checkpoint_needs_exactly_the_classes_it_declares(
    name: str, tmp_path: Path
) -> None:
    """What ``pipelines.methods`` allows suffices, and every declared class is needed (EANT2's
    checkpoint: ``test_eant2``'s resume test)."""
    from eant2.tasks.visual_servoing import load_task
    from pipelines.methods import checkpoint_classes, load_methods

    registry, task = load_methods(), load_task()
    algorithm = registry[name].build(**({"pop_size": 20} if name == "neat" else {}))
    state = algorithm.init(task, np.random.default_rng(0))
    for _ in range(3):
        state, _ = algorithm.step(state)
    path = tmp_path / "state.ckpt"
    save_checkpoint(path, state, {"algorithm": name, "fingerprint": "f"})
    classes = checkpoint_classes(registry, name, task)
    loaded, _ = load_checkpoint(path, name, "f", classes=classes)
    assert algorithm.step(loaded)[1] == algorithm.step(state)[1]
    for needed in registry[name].state_classes:
        fewer = tuple(c for c in classes if c is not needed)
        refused(path, rf"global '{needed.__module__}\.{needed.__qualname__}'", classes=fewer)
