"""The adaptive rule's lever table (``pipelines.study.pole_levers``) and the campaign's cells
that make it and the memory-start rows (``pipelines.study.pole_campaign``)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from pipelines.study import pole, pole_levers
from pipelines.study.pole_campaign import overrides
from pipelines.study.pole_runs import BUDGETS, COLUMNS, LEVERS

VARIANT = "double_pole_no_velocities"
BUDGET = BUDGETS[VARIANT]


def _runs(cells: dict[str, list[int | None]]) -> pd.DataFrame:
    rows = []
    for method, evaluations in cells.items():
        for seed, e in enumerate(evaluations, start=10):
            rows.append(
                {
                    "method": method,
                    "variant": VARIANT,
                    "seed": seed,
                    "solved": int(e is not None),
                    "evaluations_to_solve": e,
                    "evaluations": BUDGET if e is None else e,
                    "generalisation": None if e is None else 250,
                    "budget": BUDGET,
                    "wall_time_s": 1.0,
                    "git_commit": "c0ffee",
                }
            )
    return pd.DataFrame(rows, columns=list(COLUMNS))


def test_each_lever_is_set_beside_the_full_rule_on_the_seeds_it_holds() -> None:
    runs = _runs(
        {
            "eant2_adaptive": [1000, 2000, 3000, 4000],
            "lever_no_racing": [5000, None],  # seeds 10-11 only, one unsolved
            "lever_no_memory": [500, 1000, 1500, 2000],
            "eant2_adaptive_fresh": [900, 900, 900, 900, 100],  # seed 14: no lever ran it
            "eant2": [50_000, 40_000, 30_000, 20_000],
        }
    )
    table = pole_levers.lever_table(runs).set_index("method")
    order = [
        "eant2_adaptive",
        "lever_no_racing",
        "lever_no_memory",
        "eant2_adaptive_fresh",
        "eant2",
    ]
    assert list(table.index) == order
    fresh = table.loc["eant2_adaptive_fresh"]  # a changed rule, on the lever runs' seeds only
    assert (fresh["n"], fresh["expected"], fresh["difference"]) == (4, 900, 900 - 2500)
    racing = table.loc["lever_no_racing"]
    assert (racing["n"], racing["solved"], racing["seeds"]) == (2, 1, "10-11")
    # ERT: 5,000 + the budget over one solution; the difference against the full rule's 1,000
    # and 2,000 on the same seeds: the lever saves (5,000 + budget) / 2 - 1,500
    assert racing["expected"] == pytest.approx(5000 + BUDGET)
    assert racing["difference"] == pytest.approx((5000 + BUDGET) / 2 - 1500)
    memory = table.loc["lever_no_memory"]
    assert memory["difference"] == pytest.approx(-1250)  # taking it out saves evaluations
    assert memory["difference_low"] <= -1250 <= memory["difference_high"]
    assert table.loc["eant2", "expected"] == pytest.approx(35_000)  # all four seeds
    assert math.isnan(table.loc["eant2_adaptive", "difference"])
    found = pole_levers.lever_findings(table.reset_index())
    assert found["most"] == "lever_no_racing"
    assert found["closest"] == "eant2_adaptive_fresh"
    assert found["goal_ratios"]["CoSyNE (published)"] == pytest.approx(900 / 3416)


def test_without_lever_runs_the_page_has_no_lever_section() -> None:
    runs = _runs({"eant2_adaptive": [1000, 2000], "eant2": [9000, 8000]})
    assert pole_levers.lever_table(runs).empty
    assert pole_levers.markdown(pole_levers.lever_table(runs)) == []
    lines = pole_levers.markdown(
        pole_levers.lever_table(_runs({"eant2_adaptive": [1000], "lever_saddle": [3000]}))
    )
    assert any(line.startswith("## The adaptive rule's levers") for line in lines)


def test_the_page_reads_the_lever_rows_from_the_runs_file() -> None:
    runs = _runs({"eant2_adaptive": [1000, 3000], "lever_two_runs": [2000, 6000]})
    analysis = pole.analyse(runs)
    assert analysis.findings["levers"]["most"] == "lever_two_runs"
    text = pole.markdown(
        analysis.tables["cells"], None, analysis.tables["robustness"], analysis.tables["levers"]
    )
    assert "two CMA-ES runs per child" in text
    # the lever runs are not a row of the method tables
    assert "lever_two_runs" not in set(analysis.tables["cells"]["method"])


@pytest.mark.parametrize("lever", sorted(LEVERS))
def test_a_lever_cell_runs_the_adaptive_rule_with_its_change_tagged(lever: str) -> None:
    args = overrides(lever, VARIANT, [10, 11])
    assert "algorithm=eant2_adaptive" in args and f"variant={lever}" in args
    assert set(LEVERS[lever][1]) <= set(args)


def test_the_memory_start_cell_selects_the_memory_start() -> None:
    args = overrides("eant2_adaptive_memory", "double_pole", [10])
    assert {"algorithm=eant2_adaptive", "algorithm.initial_structure=memory"} <= set(args)
    assert "variant=memory_start" in args


def test_charged_counts_a_run_beyond_the_budget_at_the_budget() -> None:
    runs = _runs({"lever_saddle": [100, None, BUDGET + 5]})
    assert list(pole_levers.charged(runs)) == [100.0, BUDGET, BUDGET]
    assert np.isfinite(pole_levers.charged(runs)).all()
