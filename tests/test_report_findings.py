"""The words on "Beyond the paper" follow the numbers: each verdict can go either way."""

from __future__ import annotations

import pandas as pd

from pipelines.report.beyond_data import DAMPINGS, STEPS, Beyond
from pipelines.report.findings import findings

ONE_STEP_COLUMNS = ("v2 train", "v2 test", "unseen teach poses", "noise sd 0.005", "noise sd 0.02")


def _beyond(
    curves: dict[str, dict[float, list[float]]], one_step: dict[str, list[float]]
) -> Beyond:
    """``curves``: algorithm -> damping -> F at steps 1..STEPS (same for both seeds);
    ``one_step``: algorithm -> the five one-step scores. Baselines have no seed."""
    loop, one = [], []
    for algorithm, by_damping in curves.items():
        seeds = [None] if algorithm == "jacobian" else [0, 1]
        for seed in seeds:
            for damping in DAMPINGS:
                for k, f in enumerate(by_damping[damping], start=1):
                    converged = 1.0 if abs(f) < 0.01 else 0.25
                    loop.append(
                        {
                            "algorithm": algorithm,
                            "seed": seed,
                            "run_id": f"{algorithm}{seed}",
                            "damping": damping,
                            "step": k,
                            "train_fitness": f,
                            "train_converged": converged,
                            "train_failed": 0.0,
                        }
                    )
            one.append(
                {
                    "algorithm": algorithm,
                    "seed": seed,
                    "run_id": f"{algorithm}{seed}",
                    **dict(zip(ONE_STEP_COLUMNS, one_step[algorithm], strict=True)),
                }
            )
    closed = pd.DataFrame(loop).astype({"seed": "Int64"})
    return Beyond(closed, pd.DataFrame(one).astype({"seed": "Int64"}), (), ())


def _falling(first: float, last: float) -> list[float]:
    return [first + (last - first) * k / (STEPS - 1) for k in range(STEPS)]


def test_verdicts_follow_the_numbers() -> None:
    beyond = _beyond(
        {
            "eant2:paper-rule": {1.0: _falling(-0.23, -0.4), 0.5: _falling(-0.3, -0.005)},
            "fixed_cmaes": {1.0: _falling(-0.12, -0.5), 0.5: _falling(-0.2, -0.08)},
            "neat:pop150": {1.0: _falling(-0.35, -0.9), 0.5: _falling(-0.4, -0.6)},
            "jacobian": {1.0: _falling(-0.61, -0.5), 0.5: _falling(-0.39, -0.001)},
        },
        {
            "eant2:paper-rule": [-0.23, -0.24, -0.25, -0.24, -0.26],  # 4 % worse unseen
            "fixed_cmaes": [-0.12, -0.12, -0.30, -0.13, -0.18],  # 150 % worse unseen
            "neat:pop150": [-0.35, -0.36, -0.37, -0.36, -0.40],
            "jacobian": [-0.61, -0.62, -0.62, -0.62, -0.63],
        },
    )
    lines = findings(beyond)
    text = "\n".join(lines)
    assert not any(line.startswith("Image Jacobian") for line in lines)  # a yardstick only
    eant2 = [line for line in lines if line.startswith("EANT2 (paper-rule)")]
    assert "closed loop converges" in eant2[0] and "-0.005 (A = 0.5)" in eant2[0]
    assert "generalises to unseen teach poses" in eant2[1] and "+4% worse" in eant2[1]
    fixed = [line for line in lines if "fixed" in line.lower() and "closed loop" in line]
    assert "improves, does not converge" in fixed[0]
    assert "does not generalise" in text
    neat = [line for line in lines if line.startswith("NEAT") and "closed loop" in line]
    assert "diverges" in neat[0]
    assert (
        lines[-1].startswith("Topology search: a fixed network") and "beats the grown" in lines[-1]
    )


def test_no_topology_sentence_without_both_and_nothing_without_runs() -> None:
    curves = {"eant2:paper-rule": {1.0: _falling(-0.3, -0.2), 0.5: _falling(-0.3, -0.1)}}
    beyond = _beyond(curves, {"eant2:paper-rule": [-0.3, -0.3, -0.3, -0.3, -0.3]})
    assert not any(line.startswith("Topology") for line in findings(beyond))
    empty = Beyond(beyond.closed_loop.iloc[:0], beyond.one_step.iloc[:0], (), ())
    assert findings(empty) == []
