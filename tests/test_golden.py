"""Golden values: every method's short seeded history equals
``tests/golden/histories-py3XX-<kernel>-<simd>.json`` (this Python's minor version, BLAS kernel
and numpy SIMD tier) to the last digit (nevergrad's habit).

A change of any number fails here, naming the first differing step and metric. If the change is
intended, regenerate the file and commit it with the change that explains it:

    python -m tests.golden --write        # or: make golden

The settings, the data set and the comparison live in ``tests/golden/__init__.py``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import golden
import pytest


@pytest.fixture(scope="module")
def document() -> dict[str, Any]:
    absent = golden.missing()
    if absent is not None:
        pytest.skip(absent)
    stored = golden.load()
    problem = golden.stale(stored)
    if problem is not None:
        pytest.fail(problem, pytrace=False)
    return stored


@pytest.mark.parametrize("name", sorted(golden.SETTINGS))
def test_history_equals_the_golden_values(document: dict[str, Any], name: str) -> None:
    stored = document["methods"][name]["history"]
    problem = golden.first_difference(name, stored, golden.history(name))
    if problem is not None:
        pytest.fail(f"{problem} ({golden.version_note(document)})", pytrace=False)


def test_a_changed_number_is_named_with_its_step_and_metric() -> None:
    rows = [
        {"best_fitness": -0.5, "evaluations": 10.0},
        {"best_fitness": -0.4, "evaluations": 20.0},
    ]
    changed = [rows[0], {**rows[1], "best_fitness": -0.4 + 2**-54}]
    message = golden.first_difference("m", rows, changed)
    assert message is not None and message.startswith("m step 2 best_fitness: golden -0.4 (")
    assert message.endswith(f"regenerate with {golden.COMMAND}")
    assert golden.first_difference("m", rows, [dict(r) for r in rows]) is None
    assert "1 steps, golden 2" in str(golden.first_difference("m", rows, rows[:1]))


def test_a_mismatch_names_the_versions_that_differ_from_the_golden_files() -> None:
    now = golden.versions()
    assert {"python", "numpy", "scipy", "numba", "llvmlite", "cma", "neat-python"} <= set(now)
    assert now["blas"] != "unknown"
    older = {**now, "numpy": "1.0.0", "blas": "openblas 0.0 Haswell"}
    note = golden.version_note({"versions": older})
    assert note.startswith("versions differ from the golden file's: ")
    assert f"numpy 1.0.0 -> {now['numpy']}" in note
    assert f"blas openblas 0.0 Haswell -> {now['blas']}" in note
    assert "scipy" not in note
    assert golden.version_note({"versions": now}).startswith("same versions")


def test_the_golden_file_records_the_versions_that_made_it(document: dict[str, Any]) -> None:
    recorded = document["versions"]
    assert set(recorded) == set(golden.versions())
    assert all(isinstance(v, str) and v for v in recorded.values())


@pytest.mark.slow
def test_the_command_compares_and_names_the_file() -> None:
    """``python -m tests.golden`` as typed, from the checkout: status 0 and its one line."""
    absent = golden.missing()
    if absent is not None:
        pytest.skip(absent)
    done = subprocess.run(
        [sys.executable, "-m", "tests.golden"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=Path(golden.__file__).resolve().parents[2],
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip() == f"{golden.NAME}: every history equals the golden values"


def test_each_python_minor_version_blas_kernel_and_simd_tier_has_its_own_file() -> None:
    assert golden.file_name((3, 11), "SkylakeX-avx512") == "histories-py311-skylakex-avx512.json"
    assert golden.file_name((3, 12), "haswell-avx2") != golden.file_name((3, 11), "haswell-avx2")
    assert golden.file_name((3, 11), "haswell-avx2") != golden.file_name((3, 11), "skylakex-avx512")
    # OpenBLAS's Haswell kernel under numpy's AVX-512 loops (AMD EPYC) is a platform of its own
    assert golden.file_name((3, 11), "haswell-avx512") != golden.file_name((3, 11), "haswell-avx2")
    assert golden.PATH.name == golden.file_name((sys.version_info[0], sys.version_info[1]))
    committed = sorted(p.name for p in golden.PATH.parent.glob("histories-py3*.json"))
    # the version the lock and CI are made on, on the kinds of x86-64 processor seen
    expected = {f"histories-py311-{p}.json" for p in ("skylakex-avx512", "haswell-avx2")}
    assert expected | {"histories-py311-haswell-avx512.json"} <= set(committed)
    for name in committed:
        recorded = golden.load(golden.PATH.parent / name)["versions"]
        python = tuple(int(v) for v in recorded["python"].split(".")[:2])
        platform = f"{recorded['blas'].split()[-1]}-{recorded['numpy_simd']}"
        assert name == golden.file_name(python, platform), name


def test_reports_name_each_numeric_stack_with_its_runs() -> None:
    from pipelines.versions import TAG_NAMES, stack_summary, tags

    now = tags()
    assert set(now) == set(TAG_NAMES)
    older = {**now, "version.numpy": "2.0.0"}
    text = stack_summary([now, now, older, {}])
    first, second, third = text.split("; ")
    assert first.startswith(f"python {now['version.python']}, numpy {now['version.numpy']}")
    assert first.endswith(f"lock {now['lock_sha256'][:12]} (2 runs)")
    assert "numpy 2.0.0" in second and second.endswith("(1 run)")
    assert third == "not recorded (1 run)"


def test_the_file_is_named_by_the_kernel_the_blas_reports_and_numpys_simd_tier() -> None:
    from pipelines.versions import blas, blas_architecture, numpy_simd

    architecture = blas_architecture()
    assert architecture == "unknown" or blas().split()[-1] == architecture
    assert numpy_simd() in ("avx512", "avx2", "baseline")
    assert golden.PATH.name.endswith(f"-{architecture.lower()}-{numpy_simd()}.json")


@pytest.mark.slow
def test_numpys_simd_tier_follows_what_numpy_dispatches_to() -> None:
    """numpy with its AVX-512 loops switched off (``NPY_DISABLE_CPU_FEATURES``) is another
    platform: the tier is read from what numpy dispatches, not from the processor's flags."""
    from pipelines.versions import numpy_simd

    if numpy_simd() != "avx512":
        pytest.skip("numpy runs no AVX-512 loops on this processor")
    code = "from pipelines.versions import numpy_simd; print(numpy_simd())"
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "avx2"
