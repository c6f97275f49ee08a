"""Checkpoints: an algorithm's state saved atomically and loaded only after it is verified.

Used by the pipeline for every method: the state returned by ``init``/``step`` is the
checkpoint. ``save_checkpoint`` replaces the file atomically; ``load_checkpoint`` verifies the
header and checksum before unpickling, and unpickles with a restricted ``Unpickler`` that
admits only the classes the method declared, so a crafted file can run no function of its
choosing. Every problem is a one-line ``CheckpointError`` (a ``ValueError``). The file format
and what the unpickler admits: docs/design.md, "Checkpoints, interruption and corrupt input".
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import pickle
import tempfile
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

MAGIC = b"EANT2-CHECKPOINT\n"
FORMAT_VERSION = 1
_MAX_HEADER_BYTES = 1 << 20

#: numpy's reconstruction helpers: what the arrays, scalars, dtypes and Generators of any state
#: need (``numpy.core`` is numpy 1's name for ``numpy._core``).
_NUMPY_GLOBALS = frozenset(
    {
        ("numpy", "dtype"),
        ("numpy", "ndarray"),
        *(
            (m, n)
            for m in ("numpy._core.multiarray", "numpy.core.multiarray")
            for n in ("_reconstruct", "scalar")
        ),
        ("numpy._core.numeric", "_frombuffer"),
        ("numpy.core.numeric", "_frombuffer"),
        ("numpy.random._pickle", "__bit_generator_ctor"),
        ("numpy.random._pickle", "__generator_ctor"),
        ("numpy.random._pickle", "__randomstate_ctor"),
        ("numpy.random.bit_generator", "SeedSequence"),
        ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
        ("numpy.random._pcg64", "PCG64"),
        ("numpy.random._pcg64", "PCG64DXSM"),
        ("numpy.random._mt19937", "MT19937"),
        ("numpy.random._philox", "Philox"),
        ("numpy.random._sfc64", "SFC64"),
    }
)
#: Builtin types whose constructors only build a value from values (e.g. neat-python's config
#: parameters hold ``float``; ``complex`` is pickled through its constructor).
_BUILTIN_GLOBALS = frozenset(
    ("builtins", n)
    for n in (
        *("bool", "int", "float", "complex", "str", "bytes", "bytearray"),
        *("tuple", "list", "dict", "set", "frozenset"),
    )
)


class CheckpointError(ValueError):
    """A checkpoint that cannot be trusted or used; the message is one line naming the file."""


@dataclasses.dataclass(frozen=True)
class CheckpointHeader:
    """What a checkpoint says about itself (readable without unpickling anything)."""

    format: int
    algorithm: str
    fingerprint: str
    payload_bytes: int
    payload_sha256: str
    meta: dict[str, Any]


def fingerprint(config: Mapping[str, Any]) -> str:
    """A short stable hash of a JSON-able configuration (key order does not matter).

    Callers decide what identifies a run: e.g. the resolved algorithm parameters, the task and
    the seed, but not the number of generations (so a finished run can be extended).
    """
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def save_checkpoint(path: str | os.PathLike[str], state: Any, meta: Mapping[str, Any]) -> None:
    """Write ``state`` to ``path`` atomically. ``meta`` needs str ``algorithm`` and
    ``fingerprint`` keys; everything in it must be JSON-serialisable (e.g. generation, run id).
    """
    target = Path(path)
    algorithm, fp = meta.get("algorithm"), meta.get("fingerprint")
    if not isinstance(algorithm, str) or not isinstance(fp, str):
        raise ValueError(
            f"checkpoint {target}: meta needs str 'algorithm' and 'fingerprint', got "
            f"algorithm={algorithm!r}, fingerprint={fp!r}"
        )
    payload = pickle.dumps(state, protocol=5)
    header = {
        "format": FORMAT_VERSION,
        "algorithm": algorithm,
        "fingerprint": fp,
        "payload_bytes": len(payload),
        "payload_sha256": hashlib.sha256(payload).hexdigest(),
        "meta": dict(meta),
    }
    try:
        header_line = json.dumps(header, sort_keys=True, allow_nan=False).encode() + b"\n"
    except (TypeError, ValueError) as exc:
        raise ValueError(f"checkpoint {target}: meta is not JSON-serialisable ({exc})") from None
    directory = target.parent if str(target.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as tmp:
            tmp.write(MAGIC + header_line + payload)
            tmp.flush()
            os.fsync(tmp.fileno())
        os.replace(tmp_name, target)
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise
    dir_fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(dir_fd)  # make the rename itself durable
    finally:
        os.close(dir_fd)


def _split(path: Path) -> tuple[CheckpointHeader, bytes]:
    """Read and parse the file into header and payload; verify format, length and checksum."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise CheckpointError(f"checkpoint {path}: no such file") from None
    except OSError as exc:
        raise CheckpointError(f"checkpoint {path}: cannot be read ({exc.strerror})") from None
    if not data.startswith(MAGIC):
        raise CheckpointError(f"checkpoint {path}: not a checkpoint file (bad magic)")
    end = data.find(b"\n", len(MAGIC), len(MAGIC) + _MAX_HEADER_BYTES)
    if end < 0:
        raise CheckpointError(f"checkpoint {path}: truncated or corrupt header")
    try:
        raw = json.loads(data[len(MAGIC) : end])
        header = CheckpointHeader(**raw)
    except (ValueError, TypeError, UnicodeDecodeError):
        raise CheckpointError(f"checkpoint {path}: corrupt header") from None
    if header.format != FORMAT_VERSION:
        raise CheckpointError(
            f"checkpoint {path}: format version {header.format!r}, this code reads "
            f"version {FORMAT_VERSION}"
        )
    payload = data[end + 1 :]
    if len(payload) != header.payload_bytes:
        raise CheckpointError(
            f"checkpoint {path}: truncated or padded payload ({len(payload)} bytes, header "
            f"says {header.payload_bytes})"
        )
    if hashlib.sha256(payload).hexdigest() != header.payload_sha256:
        raise CheckpointError(f"checkpoint {path}: payload checksum mismatch (corrupt file)")
    return header, payload


def read_header(path: str | os.PathLike[str]) -> CheckpointHeader:
    """The verified header of a checkpoint (nothing is unpickled)."""
    return _split(Path(path))[0]


def _key(cls: type) -> tuple[str, str]:
    """The ``(module, name)`` pickle writes for ``cls``."""
    return cls.__module__, cls.__qualname__


class _RestrictedUnpickler(pickle.Unpickler):
    """Resolves only ``classes`` and the numpy and builtin globals (docs/design.md,
    "Checkpoints, interruption and corrupt input")."""

    def __init__(self, file: io.BytesIO, classes: Collection[type]) -> None:
        super().__init__(file)
        odd = [c for c in classes if not isinstance(c, type)]
        if odd:
            raise TypeError(f"load_checkpoint: classes must be classes, got {odd!r}")
        self._classes = {_key(c): c for c in classes}

    def find_class(self, module: str, name: str) -> Any:
        cls = self._classes.get((module, name))
        if cls is not None:
            return cls  # the caller's own class: nothing is imported or looked up
        if (module, name) in _NUMPY_GLOBALS or (module, name) in _BUILTIN_GLOBALS:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(
            f"global '{module}.{name}' is not allowed in this checkpoint (not a class its state "
            "holds: a file of older code, or a crafted one)"
        )


class _Recorder(pickle.Unpickler):
    """An unpickler that notes every global it resolves (of a trusted pickle)."""

    def __init__(self, file: io.BytesIO) -> None:
        super().__init__(file)
        self.found: list[Any] = []

    def find_class(self, module: str, name: str) -> Any:
        obj = super().find_class(module, name)
        self.found.append(obj)
        return obj


def classes_in(obj: object) -> frozenset[type]:
    """The classes pickle names to rebuild ``obj``, an object this process built and trusts
    (e.g. the task a run was built with, which its state holds)."""
    recorder = _Recorder(io.BytesIO(pickle.dumps(obj, protocol=5)))
    recorder.load()
    return frozenset(o for o in recorder.found if isinstance(o, type))


def load_checkpoint(
    path: str | os.PathLike[str],
    expected_algorithm: str | None = None,
    expected_fingerprint: str | Sequence[str] | None = None,
    *,
    classes: Collection[type] = (),
) -> tuple[Any, dict[str, Any]]:
    """Verify and load a checkpoint: ``(state, meta)``.

    ``expected_fingerprint``: the one accepted, or several (the first is this run's own).
    ``classes``: every class the state holds (the allow-list, with numpy's helpers and the
    builtin value types). Raises ``CheckpointError`` when the file is missing, foreign (another
    algorithm or fingerprint than expected), truncated, corrupt, or names any other global.
    """
    target = Path(path)
    header, payload = _split(target)
    if expected_algorithm is not None and header.algorithm != expected_algorithm:
        raise CheckpointError(
            f"checkpoint {target}: written by algorithm {header.algorithm!r}, expected "
            f"{expected_algorithm!r}"
        )
    accepted = (
        (expected_fingerprint,) if isinstance(expected_fingerprint, str) else expected_fingerprint
    )
    if accepted is not None and header.fingerprint not in accepted:
        raise CheckpointError(
            f"checkpoint {target}: configuration fingerprint {header.fingerprint!r} does not "
            f"match this run's {accepted[0]!r} (another configuration or seed)"
        )
    unpickler = _RestrictedUnpickler(io.BytesIO(payload), classes)
    try:
        state = unpickler.load()
    except pickle.UnpicklingError as exc:
        raise CheckpointError(f"checkpoint {target}: refused: {exc}") from None
    except (AttributeError, ImportError, EOFError, TypeError, ValueError) as exc:
        raise CheckpointError(
            f"checkpoint {target}: state cannot be rebuilt by this code "
            f"({type(exc).__name__}: {exc})"
        ) from None
    return state, header.meta
