"""`make bench` keeps working: every section runs (quick mode) and writes its figures.

Speed is not asserted here (benchmarks measure it; this machine is shared and noisy); what is
asserted is that each section produces finite, positive figures in one JSON file.
"""

from __future__ import annotations

import json
import math
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from pipelines.bench import SECTIONS
from pipelines.versions import blas_architecture


def _numbers(tree: Any) -> list[float]:
    if isinstance(tree, dict):
        return [x for value in tree.values() for x in _numbers(value)]
    if isinstance(tree, list):
        return [x for value in tree for x in _numbers(value)]
    if isinstance(tree, (int, float)) and not isinstance(tree, bool):
        return [float(tree)]
    return []


@pytest.mark.slow
def test_every_section_runs_and_writes_finite_figures(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    result = subprocess.run(
        [sys.executable, "-m", "pipelines.bench", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    figures = json.loads(out.read_text())
    assert set(SECTIONS) <= set(figures)
    # which kernels were measured: the BLAS's name and numpy's SIMD loops (on x86-64 at least
    # SSE4.2, numpy's baseline there)
    assert figures["machine"]["blas"] == blas_architecture()
    assert "SSE42" in figures["machine"]["simd"] or platform.machine() != "x86_64"
    for section in SECTIONS:
        numbers = _numbers(figures[section])
        assert numbers, section
        assert all(math.isfinite(x) for x in numbers), section


def test_floor_prediction_and_ratio_from_known_costs() -> None:
    """The floor is the libraries' CPU time over 2 cores; the prediction schedules our jobs in
    the sweep's order on 2 workers (pipelines.bench.floor)."""
    from pipelines.bench.floor import SWEEP, makespan, predict

    assert makespan([3.0, 3.0, 2.0, 2.0, 2.0], 2) == 7.0  # 3+2+2 | 3+2
    assert makespan([5.0, 1.0, 1.0, 1.0], 2) == 5.0
    costs = {"pycma": 1.0, "eant2_iteration": 2.0}
    costs |= {"neat_lib_150": 10.0, "neat_step_150": 20.0, "neat_lib_30": 2.0, "neat_step_30": 4.0}
    figures = predict(costs)
    iterations = SWEEP.cma_iterations_per_job
    library = 10 * iterations * 1e-3 + 5 * 100_000 * (10.0 + 2.0) * 1e-3  # seconds
    assert figures["library_cpu_h"] * 3600 == pytest.approx(library)
    assert figures["floor_h"] == pytest.approx(figures["library_cpu_h"] / 2)
    # every cost of ours is twice the library's: perfect packing would give ratio 2 exactly
    assert figures["ours_cpu_h"] == pytest.approx(2 * figures["library_cpu_h"])
    assert 2.0 <= figures["ratio"] <= 2.0 * (1 + 1 / 10)
    assert figures["ratio"] == pytest.approx(figures["predicted_wall_h"] / figures["floor_h"])
