"""The versions that can move a number, and the lock that installed them.

A result is a function of the code, the seed, the data and the numeric stack under them:
Python, numpy (with the tier of its own SIMD loops, the BLAS it calls and the kernel that BLAS
picked for this processor), scipy, numba and llvmlite (the compiled kernels), pycma and
neat-python. Every run records them as MLflow tags (``version.<package>``,
``version.numpy_simd``, ``blas``, ``lock_sha256``), the golden file records them,
and a golden mismatch names those that differ, so a changed last digit can be told from a
changed algorithm. Versions are read from the installed distributions' metadata; the BLAS from
threadpoolctl, which inspects the library numpy actually loaded.
"""

from __future__ import annotations

import collections
import hashlib
import platform
from collections.abc import Iterable, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

#: Distributions whose version can change a result, in the order reports print them.
PACKAGES: tuple[str, ...] = ("numpy", "scipy", "numba", "llvmlite", "cma", "neat-python")

#: The hashed lock the Makefile installs from (relative to the checkout).
LOCK = Path(__file__).resolve().parent.parent / "requirements" / "lock.txt"


def _numpy_blas() -> tuple[dict[str, Any] | None, str]:
    """threadpoolctl's entry of numpy's BLAS (None if not found) and the name to report then."""
    import numpy  # threadpoolctl sees only libraries already loaded
    from threadpoolctl import threadpool_info

    # scipy loads a BLAS of its own; numpy's lies in numpy/ or numpy.libs/ (a common prefix)
    home = str(Path(numpy.__file__).resolve().parent)
    blas_libs = [info for info in threadpool_info() if info.get("user_api") == "blas"]
    found = [info for info in blas_libs if str(info.get("filepath", "")).startswith(home)]
    if not found:
        return None, str(blas_libs[0]["internal_api"]) if blas_libs else "unknown"
    return found[0], ""


def blas() -> str:
    """numpy's BLAS as ``<library> <version> <kernel architecture>``, e.g. ``openblas 0.3.31
    SkylakeX``; the architecture is the kernel the library chose for this processor, which can
    change the last bits of a matrix product on the same versions."""
    info, fallback = _numpy_blas()
    if info is None:
        return fallback
    parts = (info.get("internal_api"), info.get("version"), info.get("architecture"))
    return " ".join(str(p) for p in parts if p) or "unknown"


def blas_architecture() -> str:
    """The kernel architecture numpy's BLAS chose for this processor (``SkylakeX``,
    ``Haswell``, ...; ``unknown`` where the library reports none)."""
    info, _ = _numpy_blas()
    return str(info.get("architecture") or "unknown") if info is not None else "unknown"


def numpy_simd() -> str:
    """The tier of SIMD loops numpy dispatches to here: ``avx512`` (its AVX512_SKX loops, whose
    ``exp`` and ``log`` round otherwise than the AVX2 ones), ``avx2``, or ``baseline``.
    It moves last digits independently of the BLAS kernel: OpenBLAS picks ``Haswell`` on
    processors with AVX-512 too (some AMD EPYC), where numpy still runs its AVX-512 loops."""
    features = _cpu_features()
    if features.get("AVX512_SKX"):
        return "avx512"
    return "avx2" if features.get("AVX2") else "baseline"


def _cpu_features() -> dict[str, bool]:
    """numpy's CPU feature table (as ``NPY_DISABLE_CPU_FEATURES`` leaves it); empty where this
    numpy has none."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__
    except ImportError:
        return {}
    return dict(__cpu_features__)


def simd_extensions() -> list[str]:
    """The SIMD extensions numpy's own loops dispatch to on this processor (``AVX2``,
    ``AVX512_SKX``, ...), from the CPU feature table ``numpy.show_runtime`` reads; empty
    where this numpy has none."""
    features = _cpu_features()
    wanted = ("SSE42", "AVX", "AVX2", "FMA3", "AVX512F", "AVX512_SKX")
    return [name for name in wanted if features.get(name)]


def lock_sha256(path: Path = LOCK) -> str:
    """sha256 of the lock file, or ``none`` when there is none (an install from pyproject)."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return "none"


def versions() -> dict[str, str]:
    """``{"python": ..., "numpy": ..., ..., "blas": ...}``: what can move a number here."""
    found = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "not installed"
    found["numpy_simd"] = numpy_simd()
    found["blas"] = blas()
    return found


def tags() -> dict[str, str]:
    """The MLflow tags of a run: ``version.<name>`` per entry of ``versions()``, ``blas`` and
    ``lock_sha256``."""
    found = versions()
    blas_name = found.pop("blas")
    return {f"version.{k}": v for k, v in found.items()} | {
        "blas": blas_name,
        "lock_sha256": lock_sha256(),
    }


#: The tags ``tags()`` sets on a run, in the order reports print them.
TAG_NAMES: tuple[str, ...] = (
    "version.python",
    *(f"version.{name}" for name in PACKAGES),
    "version.numpy_simd",
    "blas",
    "lock_sha256",
)


def stack_summary(runs: Iterable[Mapping[str, Any]]) -> str:
    """The numeric stacks of ``runs`` (rows holding ``TAG_NAMES``), each with its number of
    runs: ``"python 3.11.7, numpy 2.4.6, ..., openblas 0.3.31 SkylakeX, lock 1a2b3c4d5e6f (5
    runs)"``; runs made before these tags existed count as "not recorded"."""
    counts: collections.Counter[str] = collections.Counter()
    for run in runs:
        values = {name: str(run.get(name) or "") for name in TAG_NAMES}
        if not any(values.values()):
            counts["not recorded"] += 1
            continue
        parts = [
            f"{name.removeprefix('version.')} {values[name] or '?'}" for name in TAG_NAMES[:-2]
        ]
        parts += [values["blas"] or "BLAS ?", f"lock {values['lock_sha256'][:12] or '?'}"]
        counts[", ".join(parts)] += 1
    return "; ".join(f"{text} ({n} run{'s' * (n != 1)})" for text, n in counts.most_common())


def differences(recorded: Mapping[str, str], current: Mapping[str, str]) -> list[str]:
    """``["numpy 2.4.6 -> 2.5.0", ...]``: the entries where ``current`` differs from
    ``recorded`` (an entry missing on one side counts as a difference)."""
    return [
        f"{key} {recorded.get(key, '?')} -> {current.get(key, '?')}"
        for key in sorted(set(recorded) | set(current))
        if recorded.get(key) != current.get(key)
    ]
