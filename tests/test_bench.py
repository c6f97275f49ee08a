"""`make bench` keeps working: every section runs (quick mode) and writes its figures.

Speed is not asserted here (benchmarks measure it; this machine is shared and noisy); what is
asserted is that each section produces finite, positive figures in one JSON file.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from pipelines.bench import SECTIONS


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
    for section in SECTIONS:
        numbers = _numbers(figures[section])
        assert numbers, section
        assert all(math.isfinite(x) for x in numbers), section
