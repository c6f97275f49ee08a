"""Input batches prepared for the compiled evaluator: ``[X, 1]^T``, factored when of low rank.

Every neuron's sum over its input and bias genes is one GEMM ``C_in @ [X, 1]^T`` shared by all
candidates (``eant2.network``). The benchmark's 10 inputs span only 4 dimensions (docs/design.md,
"The visual-servoing benchmark"), so a low-rank ``[X, 1]^T = mix @ factor`` (a truncated SVD,
kept only where exact to rounding) halves the GEMM's multiply-adds. An SVD is costly, so
``input_basis`` caches the last few prepared batches; how it factors and caches: its docstring.
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: singular values below this fraction of the largest one count as zero
RANK_TOLERANCE = 1e-13
CACHE_SIZE = 4

_cache: list[InputBasis] = []
_lock = threading.Lock()


@dataclasses.dataclass(frozen=True, eq=False)
class InputBasis:
    """``[X, 1]^T (n_in + 1, N) == mix @ factor``; ``mix is None`` means ``factor`` is it."""

    x: FloatArray  # (N, n_in), a read-only copy
    factor: FloatArray  # (r, N)
    mix: FloatArray | None  # (n_in + 1, r)
    source: object = None  # the caller's array, when it can not change (identity lookups)


def _augmented(x: FloatArray) -> FloatArray:
    """``[X, 1]^T`` as a C-contiguous ``(n_in + 1, N)`` array."""
    out = np.empty((x.shape[1] + 1, x.shape[0]))
    out[:-1] = x.T
    out[-1] = 1.0
    return out


def plain_basis(x: FloatArray) -> InputBasis:
    """No factorisation, no cache (for sequences, where each step has new inputs)."""
    return InputBasis(x=x, factor=_augmented(x), mix=None)


def factored_basis(x: FloatArray) -> InputBasis:
    """The low-rank form if it saves at least two rows and is exact to ``RANK_TOLERANCE``."""
    full = _augmented(x)
    if not np.all(np.isfinite(full)):
        return InputBasis(x=x, factor=full, mix=None)
    u, s, vt = np.linalg.svd(full, full_matrices=False)  # full = u @ diag(s) @ vt
    rank = int(np.count_nonzero(s > RANK_TOLERANCE * s[0]))
    if rank > full.shape[0] - 2:
        return InputBasis(x=x, factor=full, mix=None)
    mix = u[:, :rank] * s[:rank]
    factor = np.ascontiguousarray(vt[:rank])
    scale = np.abs(full).max()
    if np.abs(mix @ factor - full).max() > RANK_TOLERANCE * 100 * scale:
        return InputBasis(x=x, factor=full, mix=None)
    return InputBasis(x=x, factor=factor, mix=mix)


def _immutable(x: NDArray[np.float64]) -> bool:
    """Can ``x``'s values never change? (read-only itself and every array it views)"""
    array: object = x
    while isinstance(array, np.ndarray):
        if array.flags.writeable:
            return False
        array = array.base
    return array is None or isinstance(array, bytes)


def input_basis(x: FloatArray) -> InputBasis:
    """The prepared form of ``x (N, n_in)``, from the cache when the same values were seen.

    ``[X, 1]`` of the benchmark, shape ``(N, 11)``, has rank 5: writing ``[X, 1]^T = mix @
    factor`` with ``factor (r, N)`` turns the GEMM into ``(C_in @ mix) @ factor``, about half
    the multiply-adds. The factorisation is a truncated SVD kept only if it reproduces
    ``[X, 1]`` to ``RANK_TOLERANCE`` relative, so the results move by rounding only. It costs
    an SVD, so the last few prepared batches are cached: found by identity when the caller's
    array can not change (read-only down to its base), else by comparing its content with a
    private copy, so mutating the caller's array is safe. Callers evaluating many batches on one
    input set may also pass ``input_basis(X)`` itself to ``Network.forward``.
    """
    frozen = _immutable(x)
    with _lock:
        for entry in _cache:
            if frozen and entry.source is x:
                return entry
        for entry in _cache:
            if entry.x.shape == x.shape and np.array_equal(entry.x, x):
                return entry
    copy = np.array(x, dtype=np.float64)
    copy.setflags(write=False)
    basis = dataclasses.replace(factored_basis(copy), source=x if frozen else None)
    with _lock:
        _cache.insert(0, basis)
        del _cache[CACHE_SIZE:]
    return basis
