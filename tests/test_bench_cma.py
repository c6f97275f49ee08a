"""The bench section ``cma`` (``python -m pipelines.bench --quick --only cma --out F``) writes,
per size, pycma's, pycma-lazy's and the Cholesky engine's iteration and EANT2's whole iteration
per engine; its timing harness leaves pycma and our wrapper as they were. Speed is not asserted
(the machine is shared); the figures' presence and consistency are."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import cma
import numpy as np
import pytest

import eant2.cmaes
from pipelines.bench.cma import SIZES, VARIANTS, _Clock, instrumented


@pytest.mark.slow
def test_the_section_writes_every_figure_per_size(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    result = subprocess.run(
        [sys.executable, "-m", "pipelines.bench", "--quick", "--only", "cma", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    section = json.loads(out.read_text())["cma"]
    for n in SIZES:
        figures = section[str(n)]
        for key in ("pycma_ms", "pycma_lazy_ms", "cholesky_ms"):
            assert math.isfinite(figures[key]) and figures[key] > 0, (n, key)
        assert set(figures["eant2_iteration_ms"]) == set(VARIANTS)
        for variant, ms in figures["eant2_iteration_ms"].items():
            assert ms > figures["evaluation_ms"][variant] > 0, (n, variant)
        parts = figures["parts_ms"]["pycma"]
        assert parts["pycma_ms"] == figures["pycma_ms"]
        assert math.isclose(
            parts["ask_ms"] + parts["tell_ms"] + parts["stop_ms"], parts["pycma_ms"]
        )
        assert figures["network_weights"] == max(n, 33)


def test_the_harness_times_pycma_and_puts_everything_back() -> None:
    before = (
        cma.CMAEvolutionStrategy,
        eant2.cmaes._ranked_losses,
        eant2.cmaes.covariance_condition,
    )
    clock = _Clock()
    settings = eant2.cmaes.CMAESSettings(max_iterations=5)
    with instrumented(clock):
        timed = eant2.cmaes.maximise(
            lambda W: -np.sum(W**2, axis=1), np.ones(6), np.random.default_rng(0), settings
        )
    plain = eant2.cmaes.maximise(
        lambda W: -np.sum(W**2, axis=1), np.ones(6), np.random.default_rng(0), settings
    )
    after = (cma.CMAEvolutionStrategy, eant2.cmaes._ranked_losses, eant2.cmaes.covariance_condition)
    assert before == after
    np.testing.assert_array_equal(timed.weights, plain.weights)  # timing changes nothing
    assert all(clock.spent[p] > 0 for p in ("ask", "tell", "stop", "stds", "ranking", "init"))
    assert clock.spent["condition"] > 0
