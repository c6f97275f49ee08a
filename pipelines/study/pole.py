"""The pole study's page: our methods beside every published pole-balancing number.

``python -m pipelines.study pole page`` writes ``pole.md`` (per variant a table: our methods,
then the published rows of ``pipelines.study.pole_published``; per row n, successes within the
budget, mean / median / sd of the evaluations to solve, generalisation, and one sentence on
what it shows; then the solutions' robustness, a column per method of ours, and one sentence;
then the adaptive rule's lever table, ``pipelines.study.pole_levers``)
and ``pole.png`` (per variant the ECDF of evaluations to solve: the fraction of a cell's runs
solved within x evaluations, so a curve ends at its success rate).

It is rebuilt from the committed runs file (``pipelines.study.pole_runs``) and the robustness
file beside it (``pipelines.study.pole_robustness``; ``read`` joins the two) alone, on any
machine, from however many seeds have finished; n is stated per row. Mean, median and sd are
over the runs solved within the budget; a run that did not solve is counted in n, in the
success rate and in ``expected``: the expected evaluations to a solution (Auger & Hansen's ERT,
as the COCO platform reports it), every run's evaluations up to its solution or its budget,
summed, over the number of solved runs. With every run solved it is the mean; with some
unsolved it charges them, so cells of different success rates compare
on it. Every ratio on the page uses it. The robustness of a cell is over its solved runs (a
genome each) that the robustness file holds at ``COPIES`` copies.

A method of ours is one entry of ``pole_runs.METHODS`` (its runs file key, the page's name
and its short name); a column of the table is one entry of ``COLUMNS``, a row of the
robustness table one of ``MEASURES``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from eant2.tasks.pole import START_ANGLE
from pipelines.study import Analysis, Study, pole_levers
from pipelines.study.pole_published import PublishedPole, published
from pipelines.study.pole_robustness import COLUMNS as ROBUSTNESS_COLUMNS
from pipelines.study.pole_robustness import COPIES, ROBUSTNESS_FILE, read_robustness
from pipelines.study.pole_runs import (
    BUDGETS,
    METHODS,
    NAMES,
    SHORT,
    VARIANTS,
    read_runs,
    within_budget,
)

TITLES = {
    "single_pole": "Single pole, with velocities",
    "double_pole": "Double pole, with velocities",
    "double_pole_no_velocities": "Double pole, without velocities",
}


def cell_stats(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per (variant, method) of ``VARIANTS`` x ``METHODS``: ``n`` runs, ``successes``
    within the budget, ``budget``, ``mean`` / ``median`` / ``sd`` (ddof 1) / ``min`` / ``max``
    of their evaluations to solve, ``expected`` (``expected_evaluations``), ``generalisation``
    (mean over the solved; NaN with velocities), ``seconds`` (mean run time) and ``seeds``
    (e.g. ``0-49``)."""
    runs = runs.assign(success=within_budget(runs))
    rows = []
    for variant in VARIANTS:
        for method in METHODS:
            cell = runs[(runs["variant"] == variant) & (runs["method"] == method)]
            wins = cell[cell["success"]]
            budget = BUDGETS[variant]
            evals = pd.to_numeric(wins["evaluations_to_solve"]).to_numpy(np.float64)
            general = pd.to_numeric(wins["generalisation"], errors="coerce").dropna()
            rows.append(
                {
                    "variant": variant,
                    "method": method,
                    "n": len(cell),
                    "successes": len(wins),
                    "budget": budget,
                    "mean": float(evals.mean()) if len(evals) else math.nan,
                    "median": float(np.median(evals)) if len(evals) else math.nan,
                    "sd": float(evals.std(ddof=1)) if len(evals) > 1 else math.nan,
                    "min": float(evals.min()) if len(evals) else math.nan,
                    "max": float(evals.max()) if len(evals) else math.nan,
                    "expected": expected_evaluations(evals, len(cell) - len(wins), budget),
                    "generalisation": float(general.mean()) if len(general) else math.nan,
                    "seconds": float(cell["wall_time_s"].mean()) if len(cell) else math.nan,
                    "seeds": _ranges(sorted(int(s) for s in cell["seed"])),
                }
            )
    return pd.DataFrame(rows)


#: The robustness file's figures (its columns after the run's key) joined onto a solved run's
#: row by ``read``.
ROBUST = ROBUSTNESS_COLUMNS[3:]
#: A solution that balances at least this share of its moved starts counts as robust.
ROBUST_SHARE = 0.9


def read(path: Path) -> pd.DataFrame:
    """The runs file with each solution's robustness (``pipelines.study.pole_robustness``, the
    file ``robustness.csv`` beside it, at ``COPIES`` copies) joined on as ``robustness_*``
    columns: empty for an unsolved run or one not replayed yet."""
    runs = read_runs(path)
    robust = read_robustness(path.parent / ROBUSTNESS_FILE.name)
    robust = robust[robust["copies"] == COPIES]
    robust = robust.rename(columns={c: f"robustness_{c}" for c in ROBUST})
    key = ["method", "variant", "seed"]
    robust = robust.astype({"method": str, "variant": str, "seed": "int64"})
    joined = runs.astype({"seed": "int64"}).merge(robust, on=key, how="left", validate="m:1")
    return joined.reset_index(drop=True)


def robustness_stats(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per (variant, method) of ``VARIANTS`` x ``METHODS``: ``solutions`` (the solved
    runs), ``replayed`` (those with robustness figures), ``median_share`` of their copies
    balancing 100,000 steps, ``robust`` (solutions whose share is at least ``ROBUST_SHARE``)
    and, without velocities, the generalisation count's spread over a solution's copies (its
    largest minus its least): ``spread_median`` and ``spread_max``, with ``general_min`` and
    ``general_max`` the least and largest count of any copy (NaN where there is none)."""
    if "robustness_share" not in runs:
        runs = runs.assign(**{f"robustness_{c}": math.nan for c in ROBUST})
    solved = runs[runs["solved"].astype(float) == 1.0]
    rows = []
    for variant in VARIANTS:
        for method in METHODS:
            cell = solved[(solved["variant"] == variant) & (solved["method"] == method)]
            share = pd.to_numeric(cell["robustness_share"], errors="coerce").dropna()
            low = pd.to_numeric(cell["robustness_generalisation_min"], errors="coerce")
            high = pd.to_numeric(cell["robustness_generalisation_max"], errors="coerce")
            spread = (high - low).dropna()
            rows.append(
                {
                    "variant": variant,
                    "method": method,
                    "solutions": len(cell),
                    "replayed": len(share),
                    "median_share": float(share.median()) if len(share) else math.nan,
                    "robust": int((share >= ROBUST_SHARE).sum()),
                    "spread_median": float(spread.median()) if len(spread) else math.nan,
                    "spread_max": float(spread.max()) if len(spread) else math.nan,
                    "general_min": float(low.min()) if low.notna().any() else math.nan,
                    "general_max": float(high.max()) if high.notna().any() else math.nan,
                }
            )
    return pd.DataFrame(rows)


#: The robustness table's rows: a measure's name and its cell of ``robustness_stats``; the last
#: only without velocities.
MEASURES: tuple[tuple[str, Callable[[pd.Series], str]], ...] = (
    (
        "solutions replayed",
        lambda r: f"{int(r['replayed'])} of {int(r['solutions'])}" if r["solutions"] else "-",
    ),
    ("median share balancing 100,000 steps", lambda r: _n(r["median_share"], 2)),
    (
        f"solutions with a share of at least {ROBUST_SHARE:g}",
        lambda r: f"{int(r['robust'])} of {int(r['replayed'])}" if r["replayed"] else "-",
    ),
    (
        "generalisation spread over the copies (median; largest)",
        lambda r: (
            "-"
            if math.isnan(r["spread_max"])
            else f"{r['spread_median']:.0f}; {r['spread_max']:.0f}"
        ),
    ),
)


def robustness_table(robust: pd.DataFrame) -> str:
    """The robustness table (``DataFrame.to_markdown``): a row per variant and measure, a
    column per method of ours."""
    rows = []
    for variant in VARIANTS:
        own = robust[robust["variant"] == variant]
        cells = {m: own[own["method"] == m].iloc[0] for m in METHODS}
        measures = MEASURES if variant == "double_pole_no_velocities" else MEASURES[:-1]
        for name, cell in measures:
            row = {"variant": TITLES[variant].lower(), "measure": name}
            row.update({NAMES[m].removesuffix(" (ours)"): cell(cells[m]) for m in METHODS})
            rows.append(row)
    return str(pd.DataFrame(rows).to_markdown(index=False, tablefmt="github"))


def robustness_findings(robust: pd.DataFrame) -> dict[str, dict[str, Any]]:
    """Per ``method:variant`` with a solution: its ``robustness_stats`` figures."""
    return {
        f"{r['method']}:{r['variant']}": {
            k: r[k]
            for k in (
                "solutions",
                "replayed",
                "median_share",
                "robust",
                "spread_median",
                "spread_max",
                "general_min",
                "general_max",
            )
        }
        for r in robust.to_dict(orient="records")
        if r["solutions"]
    }


def robustness_summary(found: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Over the cells of ``robustness_findings``: the solutions ``replayed`` and how many are
    ``robust``; ``fragile``, the cell with the lowest median share when it is below
    ``ROBUST_SHARE`` (None: none is); ``spread_max``, the largest generalisation spread of a
    solution without velocities, and its cell ``spread_cell`` (NaN and None: none replayed)."""
    replayed = {k: f for k, f in found.items() if f["replayed"]}
    worst = min(replayed, key=lambda k: (replayed[k]["median_share"], k), default=None)
    if worst is not None and replayed[worst]["median_share"] >= ROBUST_SHARE:
        worst = None
    spreads = {k: f["spread_max"] for k, f in replayed.items() if not math.isnan(f["spread_max"])}
    widest = max(spreads, key=lambda k: (spreads[k], k), default=None)
    return {
        "replayed": sum(int(f["replayed"]) for f in replayed.values()),
        "robust": sum(int(f["robust"]) for f in replayed.values()),
        "fragile": worst,
        "spread_max": spreads[widest] if widest is not None else math.nan,
        "spread_cell": widest,
    }


def _cell_name(key: str) -> str:
    """``eant2:double_pole`` -> ``EANT2 on the double pole, with velocities``."""
    method, variant = key.split(":")
    return f"{NAMES[method].removesuffix(' (ours)')} on the {TITLES[variant].lower()}"


def robustness_sentence(found: dict[str, dict[str, Any]]) -> str:
    """What the robustness table shows, from its findings (``robustness_summary``): how many
    replayed solutions are robust, the most fragile cell, how far a generalisation count moves."""
    summary = robustness_summary(found)
    if not summary["replayed"]:
        return "No solution has been replayed from moved starts yet."
    text = (
        f"{summary['robust']} of the {summary['replayed']} solutions replayed so far still "
        f"balance at least {ROBUST_SHARE:.0%} of their {COPIES} moved starts"
    )
    if summary["fragile"] is None:
        text += f", and every cell's median share is at least {ROBUST_SHARE:g}"
    else:
        worst = found[summary["fragile"]]
        text += (
            f"; the most fragile are the solutions of {_cell_name(summary['fragile'])} "
            "(median share "
            f"{worst['median_share']:.2f}, {int(worst['robust'])} of {int(worst['replayed'])} "
            "robust)"
        )
    if summary["spread_cell"] is not None and summary["spread_max"] == 0:
        text += "; without velocities no generalisation count moves between copies"
    elif summary["spread_cell"] is not None:
        text += (
            f"; without velocities a solution's generalisation count moves by up to "
            f"{summary['spread_max']:.0f} of the 625 starts between copies (one of "
            f"{_cell_name(summary['spread_cell'])})"
        )
    return text + "."


def expected_evaluations(solved: np.ndarray, failures: int, budget: int) -> float:
    """Evaluations spent per solution: the solved runs' evaluations to solve plus ``budget``
    for each of ``failures`` unsolved runs, over the number solved (NaN: none solved). The
    expected cost of a solution when a method is restarted until it solves (ERT)."""
    if not len(solved):
        return math.nan
    return float((solved.sum() + failures * budget) / len(solved))


def _ranges(seeds: Sequence[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``0-2, 5``."""
    parts: list[str] = []
    for s in seeds:
        if parts and s == int(parts[-1].split("-")[-1]) + 1:
            parts[-1] = f"{parts[-1].split('-')[0]}-{s}"
        else:
            parts.append(str(s))
    return ", ".join(parts)


def _n(value: float, digits: int = 0) -> str:
    return "-" if math.isnan(value) else f"{value:,.{digits}f}"


def _ratio(ours: float, theirs: float) -> str:
    ratio = ours / theirs
    return f"{ratio:.2g}x" if ratio < 10 else f"{ratio:,.0f}x"


def our_sentence(cell: pd.Series, rows: Sequence[PublishedPole]) -> str:
    """What one of our rows shows: success within the budget, and its expected evaluations (the
    mean when every run solved) against the same method's published mean (if any) and the best
    published mean of the variant."""
    n, wins, budget = int(cell["n"]), int(cell["successes"]), int(cell["budget"])
    if n == 0:
        return "No finished run yet."
    if wins == 0:
        return f"None of {n} runs solved within {budget:,} evaluations."
    text = f"Solved {wins} of {n} runs within {budget:,} evaluations"
    measure = "its mean"
    if wins < n:
        text += (
            f" (mean {cell['mean']:,.0f} over the {wins} solved; {cell['expected']:,.0f} "
            f"expected per solution, charging each of the {n - wins} unsolved its budget)"
        )
        measure = "its expected evaluations are"
    ours = float(cell["expected"])
    best = min(rows, key=lambda p: p.evaluations, default=None)
    same = [p for p in rows if cell["method"] in p.ours][:1]
    against = [
        f"{_ratio(ours, p.evaluations)} {p.method}'s {p.evaluations:,.0f} ({p.source})"
        for p in same
    ]
    if best is not None and best not in same:
        against.append(
            f"{_ratio(ours, best.evaluations)} the best published mean "
            f"({best.method}, {best.evaluations:,.0f})"
        )
    if not against:
        return text + "."
    verb = " is " if measure == "its mean" else " "
    return text + f": {measure}{verb}" + " and ".join(against) + "."


def published_sentence(row: PublishedPole, stats: pd.DataFrame) -> str:
    """What a published row shows against ours: each method of ours of the same kind (the
    first always, another once it has runs on the variant), or (for one we did not run) our
    best; ours by expected evaluations (the mean when every run
    solved); and the source's start angle where it differs from ours."""
    ours = stats[(stats["variant"] == row.variant) & (stats["successes"] > 0)]
    runs = f" over {row.runs} runs" if row.runs else ""
    start = ""
    if row.start_deg is not None:
        mine_deg = math.degrees(START_ANGLE[row.variant != "double_pole_no_velocities"])
        start = f" (its long pole starts at {row.start_deg:g} deg, ours at {mine_deg:g} deg)"
    if row.ours:
        ran = set(stats[(stats["variant"] == row.variant) & (stats["n"] > 0)]["method"])
        against = []
        for i, method in enumerate(row.ours):
            mine = ours[ours["method"] == method]
            if mine.empty:
                if i == 0 or method in ran:  # a later one without runs is left out
                    against.append(f"{SHORT[method]} has no solved run yet")
                continue
            cell = mine.iloc[0]
            needs = _ratio(float(cell["expected"]), row.evaluations)
            against.append(f"{SHORT[method]} needs {needs} as many ({_ours(cell)})")
        return f"Published mean{runs}{start}; " + "; ".join(against) + "."
    if ours.empty:
        return f"Published mean{runs}{start}; a method we did not run."
    best = ours.loc[ours["expected"].idxmin()]
    return (
        f"Published mean{runs}{start}, a method we did not run; our best "
        f"({SHORT[best['method']]}, {_ours(best)}) is "
        f"{_ratio(float(best['expected']), row.evaluations)} of it."
    )


def _ours(cell: pd.Series) -> str:
    """``6,719`` (every run solved: the mean) or ``4,000,796 expected, 2 of 10 solved``."""
    if int(cell["successes"]) == int(cell["n"]):
        return f"{cell['mean']:,.0f}"
    return f"{cell['expected']:,.0f} expected, {int(cell['successes'])} of {int(cell['n'])} solved"


def _seeds(c: pd.Series) -> str:
    return f"seeds {c['seeds']}" if c["n"] else "-"


def _solved(c: pd.Series) -> str:
    return f"{int(c['successes'])}/{int(c['n'])}" if c["n"] else "-"


def _general(p: PublishedPole) -> str:
    return "-" if p.generalisation is None else f"{p.generalisation:g}"


Ours = Callable[[pd.Series, Sequence[PublishedPole]], str]
Theirs = Callable[[PublishedPole, pd.DataFrame], str]
#: The table's columns: header, our row's cell (from ``cell_stats``), a published row's cell.
COLUMNS: tuple[tuple[str, Ours, Theirs], ...] = (
    ("method", lambda c, _: NAMES[c["method"]], lambda p, _: p.method),
    ("source", lambda c, _: _seeds(c), lambda p, _: f"{p.source}, {p.where}"),
    ("n", lambda c, _: str(int(c["n"])), lambda p, _: str(p.runs or "-")),
    ("solved", lambda c, _: _solved(c), lambda p, _: "-"),
    ("mean", lambda c, _: _n(c["mean"]), lambda p, _: f"{p.evaluations:,.0f}"),
    ("median", lambda c, _: _n(c["median"]), lambda p, _: "-"),
    ("sd", lambda c, _: _n(c["sd"]), lambda p, _: "-"),
    ("expected", lambda c, _: _n(c["expected"]), lambda p, _: "-"),
    ("generalisation", lambda c, _: _n(c["generalisation"]), lambda p, _: _general(p)),
    ("what it shows", our_sentence, published_sentence),
)


def robustness_section(robust: pd.DataFrame) -> list[str]:
    """The page's robustness section: what was replayed, the table, one sentence."""
    return [
        "## Robustness of the solutions",
        "",
        "Every committed solution replayed from the standard start with the long pole's angle "
        f"moved by k x 1e-12 rad (k = +-1 .. +-{COPIES // 2}, {COPIES} copies; "
        "`eant2/tasks/pole/robustness.py`): the share of copies that still balance 100,000 "
        "steps and, without velocities, how far the generalisation count (of the 625 starts, "
        "each with the same angle moved) spreads over the copies. A row per solution in "
        "`reports/reference/pole/robustness.csv`, made and, after the campaign adds "
        "solutions, extended by `python -m pipelines.study.pole_robustness`; one genome: "
        "`python -m eant2.evaluate GENOME --task VARIANT --robustness 32`.",
        "",
        robustness_table(robust),
        "",
        robustness_sentence(robustness_findings(robust)),
        "",
    ]


def markdown(
    stats: pd.DataFrame,
    figure: str | None = "pole.png",
    robust: pd.DataFrame | None = None,
    levers: pd.DataFrame | None = None,
) -> str:
    """The page: per variant its table of our rows and the published ones, then the solutions'
    robustness (``robustness_stats``; none: the section is left out) and the adaptive rule's
    lever table (``pole_levers``; left out without lever runs) (module docstring)."""
    lines = [
        "# Pole balancing: our methods beside the published numbers",
        "",
        "Evaluations to the first solution (a solution of the variant's success test; without "
        "velocities it includes 100,000 steps from the standard start and at least 200 of the "
        "625 generalisation starts). Our rows: seeds of the committed runs file "
        "(`reports/reference/pole/runs.csv`); mean, median and sd over the runs solved within "
        "the budget, which is the same for every method of a variant; *expected*: evaluations "
        "per solution counting every run, each unsolved one at the budget (the ERT of Auger & "
        "Hansen, as the COCO platform reports it; the mean when every run solved), which the "
        "ratios use, so that cells of different success rates compare. Published rows: means as "
        "their sources print them (`pipelines/study/pole_published.py`: sources, and where "
        "their task differs from ours). Rebuild: `python -m pipelines.study pole page`; "
        "continue the campaign: `make pole`.",
        "",
        "Where the tasks differ: our long pole starts at 1 deg with velocities and at 4.5 deg "
        "without (Stanley & Miikkulainen 2002; Igel 2003); Gomez et al. 2008, whose CoSyNE "
        "rows stand beside ours, start it at 4 deg on the double pole (every row they quote "
        "but CMA-ES without velocities, Igel 2003's run from our start): 3 deg further from "
        "upright than ours with velocities, 0.5 deg nearer without. With "
        "velocities EANT2 starts from a linear network (each output on every input) and our "
        "fixed-network CMA-ES and CoSyNE evolve one (Igel 2003's setting); without velocities "
        "the fixed network is small and fully recurrent. The adaptive rule's memory-start row "
        "starts from that network plus one hidden neuron reading every input and its own last "
        "output (`algorithm.initial_structure=memory`, a user's option), not from EANT2's "
        "start, so it is never the from-minimal result. Our NEAT is neat-python's in two "
        "settings: Stanley & Miikkulainen's Table 1 (population 150, a fixed compatibility "
        "threshold) on every variant, and the same with the threshold moved each generation "
        "toward a target number of species (10, rtNEAT's rule); the original NEAT's parameter "
        "file for the variant without velocities has population 1,000 and other speciation "
        "coefficients, which neat-python's genome distance does not reproduce "
        '(docs/design.md, "NEAT on the pole tasks"). An evaluation is one candidate scored by '
        "the task (its episode and, for one that balances it, the success test), counted the "
        "same way for every method.",
        "",
    ]
    header = "| " + " | ".join(name for name, _, _ in COLUMNS) + " |"
    header += "\n|" + " --- |" * len(COLUMNS)
    for variant in VARIANTS:
        rows = published(variant)
        own = stats[stats["variant"] == variant]
        budget = int(own["budget"].iloc[0])
        lines += [f"## {TITLES[variant]} (budget {budget:,} evaluations)", "", header]
        for _, c in own.iterrows():
            lines.append("| " + " | ".join(ours(c, rows) for _, ours, _ in COLUMNS) + " |")
        for p in rows:
            lines.append("| " + " | ".join(theirs(p, stats) for _, _, theirs in COLUMNS) + " |")
        lines.append("")
    if robust is not None:
        lines += robustness_section(robust)
    if levers is not None:
        lines += pole_levers.markdown(levers)
    times = stats[stats["n"] > 0]
    if not times.empty:
        lines += [
            "Mean time per run (the run's loop, seconds, on the machine and load it ran "
            "under): "
            + "; ".join(
                f"{r['method']} {r['variant']} {r['seconds']:.0f}" for _, r in times.iterrows()
            )
            + ".",
            "",
        ]
    if figure:
        lines += [f"![ECDF of evaluations to solve]({figure})", ""]
    return "\n".join(lines)


def ecdf_figure(runs: pd.DataFrame) -> Figure:
    """Per variant the ECDF of evaluations to solve of each method with runs (the fraction of
    its n runs solved within x), the published means as dotted lines."""
    runs = runs.assign(success=within_budget(runs))
    figure = Figure(figsize=(13, 4.2), layout="constrained")
    axes = figure.subplots(1, len(VARIANTS))
    for ax, variant in zip(axes, VARIANTS, strict=True):
        for method in METHODS:
            cell = runs[(runs["variant"] == variant) & (runs["method"] == method)]
            if cell.empty:
                continue
            x = np.sort(pd.to_numeric(cell[cell["success"]]["evaluations_to_solve"]).to_numpy())
            y = np.arange(1, len(x) + 1) / len(cell)
            x = np.concatenate([[1.0], x, [BUDGETS[variant]]])
            y = np.concatenate([[0.0], y, [y[-1] if len(y) else 0.0]])
            ax.step(x, y, where="post", label=f"{NAMES[method]}, n={len(cell)}")
        for i, p in enumerate(published(variant)):  # labels staggered so that they do not overlap
            ax.axvline(p.evaluations, color="0.6", linestyle=":", linewidth=1)
            ax.text(p.evaluations, 0.97 - 0.07 * i, f" {p.method}", fontsize=6, color="0.35")
        ax.set(xscale="log", ylim=(0, 1.02), xlabel="evaluations to solve")
        ax.set_xlim(left=1)
        ax.set_title(TITLES[variant], fontsize=10)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="lower right")
    axes[0].set_ylabel("fraction of runs solved")
    figure.suptitle("Fraction of runs solved within x evaluations; dotted: published means")
    return figure


def analyse(runs: pd.DataFrame) -> Analysis:
    """The cells' statistics (``cells``), the solutions' robustness (``robustness``) and the
    runs; findings per variant: the method of ours with the fewest expected evaluations
    (``best``), each cell's success rate and, per cell with a solution, its robustness
    figures (``robustness``, ``robustness_findings``) and their summary
    (``robustness_summary``)."""
    stats = cell_stats(runs)
    levers = pole_levers.lever_table(runs)
    robust = robustness_stats(runs)
    found = robustness_findings(robust)
    ran = stats[stats["successes"] > 0]
    best = {
        str(v): str(cells.loc[cells["expected"].idxmin(), "method"])
        for v, cells in ran.groupby("variant")
    }
    success = {
        f"{r['method']}:{r['variant']}": (int(r["successes"]), int(r["n"]))
        for r in stats.to_dict(orient="records")
    }
    return Analysis(
        {"cells": stats, "robustness": robust, "runs": runs, "levers": levers},
        {
            "best": best,
            "success": success,
            "robustness": found,
            "robustness_summary": robustness_summary(found),
            "levers": pole_levers.lever_findings(levers),
        },
    )


def render(study: Study, analysis: Analysis) -> list[Path]:
    """``pole.md`` and ``pole.png`` in ``study.out``."""
    study.out.mkdir(parents=True, exist_ok=True)
    page, png = study.out / "pole.md", study.out / "pole.png"
    ecdf_figure(analysis.tables["runs"]).savefig(png, dpi=120)
    tables = analysis.tables
    page.write_text(markdown(tables["cells"], png.name, tables["robustness"], tables["levers"]))
    return [page, png]
