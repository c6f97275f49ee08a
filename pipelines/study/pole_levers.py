"""The adaptive rule's lever table: the rule with one lever taken out or changed, on the pole.

Each lever run (``pole_runs.LEVERS``) is ``algorithm=eant2_adaptive`` with one change, run on the
double pole without velocities on seeds the rule's setting was not chosen on (10 and above).
``lever_table`` sets each beside the full rule and the paper's rule on the same seeds: n, solved
within the budget, expected evaluations per solution (every run up to its solution or the
budget, over the solved runs; the pole page's measure), median, and against the full rule the
difference of means of the evaluations charged (a run unsolved within the budget at the budget),
its percentile bootstrap interval and a two-sided Mann-Whitney U (``compare.compare_samples``, as
the generation-15 ablation's page). A positive difference: the row costs more than the full
rule (for a lever taken out: what the lever saves). ``CHANGED``: page methods that are the full
rule with one lever changed, read on the lever runs' seeds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from pipelines.report import compare
from pipelines.study.pole_runs import BUDGETS, LEVERS, within_budget

VARIANT = "double_pole_no_velocities"
FULL, PAPER = "eant2_adaptive", "eant2"
#: Methods of the pole page that are the full rule with one lever changed, set in the table on
#: the lever runs' seeds (their own cells run every seed): runs-file key -> what it changes.
CHANGED = {"eant2_adaptive_fresh": "a child with new memory searched from scratch (fresh_memory)"}
#: The goals on this variant: the fixed network's mean on seeds 0-49 (the pole page's row) and
#: CoSyNE's published mean (Gomez, Schmidhuber & Miikkulainen 2008).
GOALS = {"fixed network (ours)": 3935, "CoSyNE (published)": 3416}
COLUMNS = (
    "change",
    "method",
    "seeds",
    "n",
    "solved",
    "expected",
    "median",
    "difference",
    "difference_low",
    "difference_high",
    "u",
    "p",
)


def charged(cell: pd.DataFrame) -> np.ndarray:
    """Evaluations to solve per run of ``cell``, a run unsolved within the budget charged it."""
    budget = BUDGETS[VARIANT]
    ok = within_budget(cell).to_numpy(bool)
    solved = pd.to_numeric(cell["evaluations_to_solve"], errors="coerce").to_numpy(np.float64)
    return np.where(ok, solved, float(budget))


def _seeds(seeds: list[int]) -> str:
    return (
        f"{seeds[0]}-{seeds[-1]}"
        if seeds == list(range(seeds[0], seeds[-1] + 1))
        else (",".join(map(str, seeds)))
    )


def lever_table(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per lever run cell with runs, after the full rule and before ``CHANGED`` and the
    paper rule, each on the seeds that cell holds (the full rule's, ``CHANGED``'s and the paper
    rule's rows: on every seed some lever cell holds); empty (``COLUMNS``) when no lever run is
    recorded."""
    runs = runs[runs["variant"] == VARIANT]
    levers = runs[runs["method"].isin(list(LEVERS))]
    if levers.empty:
        return pd.DataFrame({c: pd.Series(dtype=object) for c in COLUMNS})
    every = sorted(int(s) for s in levers["seed"].unique())
    rows: list[dict[str, Any]] = []
    names = {FULL: "none: the full rule", PAPER: "all: the paper's rule"}
    names.update({k: change for k, (change, _) in LEVERS.items()})
    names.update(CHANGED)
    for method in (FULL, *LEVERS, *CHANGED, PAPER):
        own = levers[levers["method"] == method]
        seeds = sorted(int(s) for s in own["seed"]) if method in LEVERS else every
        if not seeds:
            continue
        cell = runs[(runs["method"] == method) & runs["seed"].isin(seeds)].sort_values("seed")
        if cell.empty:
            continue
        full = runs[(runs["method"] == FULL) & runs["seed"].isin(seeds)]
        values, base = charged(cell), charged(full)
        test = compare.compare_samples(values, base) if method != FULL else None
        solved = int(within_budget(cell).sum())
        rows.append(
            {
                "change": names[method],
                "method": method,
                "seeds": _seeds(seeds) if len(cell) == len(seeds) else _seeds(seeds) + " (some)",
                "n": len(cell),
                "solved": solved,
                "expected": float(values.sum() / solved) if solved else math.nan,
                "median": float(np.median(values)) if len(values) else math.nan,
                "difference": math.nan if test is None else test.difference,
                "difference_low": math.nan if test is None else test.ci_low,
                "difference_high": math.nan if test is None else test.ci_high,
                "u": math.nan if test is None else test.u,
                "p": math.nan if test is None else test.p,
            }
        )
    return pd.DataFrame(rows, columns=list(COLUMNS))


def lever_findings(table: pd.DataFrame) -> dict[str, Any]:
    """The lever whose removal costs the most (``most``), any whose removal saves evaluations
    with p < 0.05 (``harmful``), the lowest expected of any row (``closest``) and its ratio to
    each goal (``GOALS``); empty without lever runs."""
    levers = table[table["method"].isin([*LEVERS, *CHANGED])]
    if levers.empty:
        return {}
    out = levers[levers["method"].isin(list(LEVERS))]  # taken out, not ``CHANGED``
    out = out if not out.empty else levers
    most = out.loc[out["difference"].idxmax()]
    harmful = levers[(levers["difference"] < 0) & (levers["p"] < 0.05)]
    rules = table[table["method"] != PAPER]
    closest = rules.loc[rules["expected"].idxmin()]
    return {
        "most": str(most["method"]),
        "harmful": [str(m) for m in harmful["method"]],
        "closest": str(closest["method"]),
        "closest_expected": float(closest["expected"]),
        "goal_ratios": {goal: float(closest["expected"]) / v for goal, v in GOALS.items()},
    }


def _number(value: float, spec: str = ",.0f") -> str:
    return (
        "-"
        if value is None or (isinstance(value, float) and math.isnan(value))
        else (format(value, spec))
    )


def markdown(table: pd.DataFrame) -> list[str]:
    """The page's section of the lever table (none without lever runs)."""
    found = lever_findings(table)
    if not found:
        return []
    shown = pd.DataFrame(
        {
            "taken out or changed": table["change"],
            "seeds": table["seeds"],
            "solved": [f"{s}/{n}" for s, n in zip(table["solved"], table["n"], strict=True)],
            "expected": [_number(v) for v in table["expected"]],
            "median": [_number(v) for v in table["median"]],
            "row less the full rule [bootstrap 95 %]": [
                "-" if math.isnan(d) else f"{d:,.0f} [{_number(lo)}, {_number(hi)}]"
                for d, lo, hi in zip(
                    table["difference"],
                    table["difference_low"],
                    table["difference_high"],
                    strict=True,
                )
            ],
            "U": [_number(v, ".0f") for v in table["u"]],
            "p": [_number(v, ".3g") for v in table["p"]],
        }
    )
    names = dict(zip(table["method"], table["change"], strict=True))
    harmful = found["harmful"]
    ratios = found["goal_ratios"]
    closest = names[found["closest"]]
    most = table.set_index("method").loc[found["most"]]
    sentence = (
        f"The costliest change is {names[found['most']]}: "
        f"{most['difference']:,.0f} more evaluations per run on average (p = {most['p']:.3g}). "
        + (
            "Fewer evaluations at p < 0.05: " + "; ".join(names[m] for m in harmful) + ". "
            if harmful
            else "No change saves evaluations at p < 0.05. "
        )
        + f"The lowest expected count of any row but the paper's rule ({closest}, "
        f"{found['closest_expected']:,.0f}) misses the goals by "
        + " and ".join(f"{r:.1f}x ({g})" for g, r in ratios.items())
        + "."
    )
    return [
        "## The adaptive rule's levers, double pole without velocities",
        "",
        "The adaptive rule (`algorithm=eant2_adaptive`) with one lever taken out or changed "
        "(`pipelines/study/pole_runs.py`, `LEVERS`: the overrides), on seeds its setting was "
        "not chosen on, beside the full rule and the paper's rule on the same seeds. *row less "
        "the full rule*: the mean evaluations to solve (a run unsolved within the budget counted "
        "at the budget) of the row, less the full rule's: positive where the row costs more, so "
        "for a lever taken out, what the lever saves; U and p: two-sided Mann-Whitney against "
        "the full rule. Run: `python -m pipelines.study pole run --only "
        "lever_no_racing:double_pole_no_velocities,...` (`make pole` runs every cell).",
        "",
        str(shown.to_markdown(index=False, tablefmt="github")),
        "",
        sentence,
        "",
    ]
