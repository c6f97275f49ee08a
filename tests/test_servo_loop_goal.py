"""The servo-loop page's goal table: every loop-trained genome, whatever learned it, is set
against the damped Image Jacobian with a fixed depth guess, EANT2's first."""

from __future__ import annotations

import pandas as pd

from pipelines.report.beyond_data import STEPS, Beyond, Controller
from pipelines.report.servo_loop import GOAL, goal_rows


def _row(algorithm: str, run_id: str, damping: float, converged: float) -> dict[str, object]:
    return {
        "algorithm": algorithm,
        "run_id": run_id,
        "damping": damping,
        "step": STEPS,
        f"{GOAL[2]}_converged": converged,
    }


def test_every_learner_is_set_against_the_goal_eant2_first() -> None:
    shares = {  # group, run: converged at A = 1 and A = 0.5
        ("neat:loop", "n0"): (0.10, 0.05),
        ("fixed_cmaes:loop", "f1"): (0.30, 0.80),
        ("eant2:loop-ff", "e0"): (0.50, 0.20),
    }
    rows = [_row(GOAL[0], "", GOAL[1], 0.76), _row(GOAL[0], "", 1.0, 0.74)]
    for (group, run), (a1, a05) in shares.items():
        rows += [_row(group, run, 1.0, a1), _row(group, run, 0.5, a05)]
    rows.append({**_row("eant2:loop-ff", "e0", 1.0, 0.99), "step": STEPS - 1})  # not the last step
    controllers = tuple(Controller(g, 0, r, "best/genome.json", {}) for g, r in shares)
    beyond = Beyond(pd.DataFrame(rows), pd.DataFrame(), controllers, ())

    goals = goal_rows(beyond)

    assert [g["group"] for g in goals] == ["eant2:loop-ff", "fixed_cmaes:loop", "neat:loop"]
    assert [g["goal"] for g in goals] == [0.76] * 3
    assert [(g["converged_A1"], g["converged_A0.5"]) for g in goals] == [
        (0.50, 0.20),
        (0.30, 0.80),
        (0.10, 0.05),
    ]
    assert [g["reached"] for g in goals] == [False, True, False]
