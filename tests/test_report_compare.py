"""The report's comparison pages against a synthetic experiment whose logged
values are known (``tests/synthetic_runs.py``): EANT2 by the paper's rule (seeds 0-4) and with
the sd1 deviation (seeds 5-9), NEAT at population 150 (seeds 0-4), the two baselines. Every
expected number is computed here from what was logged, not from the report's own output."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mlflow import MlflowClient
from stores import empty_store
from synthetic_runs import SyntheticExperiment, SyntheticRun, log_synthetic_experiment

from pipelines.report import build as report
from pipelines.report import compare, comparepage
from pipelines.report import published as pub
from pipelines.report.curves import PlotSettings
from pipelines.report.data import Selection, load_experiment, open_client
from pipelines.report.summary import run_summary

pytestmark = [
    pytest.mark.timeout(600),
    pytest.mark.filterwarnings("ignore:The ``noload`` loader strategy:DeprecationWarning"),
]
NEAT_GENERATIONS = 2000


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, SyntheticExperiment]:
    uri = empty_store(tmp_path_factory.mktemp("store") / "mlflow.db")
    logged = log_synthetic_experiment(
        uri,
        "paper",
        eant2_seeds=tuple(range(10)),
        neat_seeds=tuple(range(5)),
        neat_generations=NEAT_GENERATIONS,
        failed=None,
    )
    client = MlflowClient(uri)
    for run in logged.runs:
        if run.algorithm == "eant2":
            variant = "paper-rule" if run.seed < 5 else "sd1-deviation"
            client.set_tag(run.run_id, "variant", variant)
        elif run.algorithm == "neat":
            client.set_tag(run.run_id, "variant", "pop150")
    return uri, logged


@pytest.fixture(scope="module")
def tables(store: tuple[str, SyntheticExperiment]) -> compare.Tables:
    uri, _ = store
    data = load_experiment(open_client(uri), Selection("paper"))
    return compare.tables(run_summary(data.runs, data.history), data.history)


def _runs(logged: SyntheticExperiment, algorithm: str, seeds: range) -> list[SyntheticRun]:
    return [r for r in logged.runs if r.algorithm == algorithm and r.seed in seeds]


def _at(run: SyntheticRun, metric: str, generation: int) -> float:
    return float(run.history[metric][run.generations.index(generation)])


def _row(table: pd.DataFrame, **where: object) -> dict:
    mask = np.ones(len(table), dtype=bool)
    for column, value in where.items():
        mask &= (table[column] == value).fillna(False).to_numpy(dtype=bool)
    (row,) = table[mask].to_dict(orient="records")
    return row


def _check_stats(row: dict, values: list[float]) -> None:
    assert row["n"] == len(values)
    assert row["mean"] == pytest.approx(np.mean(values), abs=1e-12)
    assert row["sd"] == pytest.approx(np.std(values, ddof=1), abs=1e-12)
    assert (row["min"], row["max"]) == (min(values), max(values))


@pytest.mark.slow
def test_published_rows_have_our_spread_at_the_published_generation(
    store: tuple[str, SyntheticExperiment], tables: compare.Tables
) -> None:
    _, logged = store
    table = tables.published
    rule, deviation = _runs(logged, "eant2", range(5)), _runs(logged, "eant2", range(5, 10))
    for group, runs in (("eant2:paper-rule", rule), ("eant2:sd1-deviation", deviation)):
        for metric, generation, paper in (("best_fitness", 5, -0.27), ("best_size", 15, 83.0)):
            row = _row(table, source="DAGM07", group=group, metric=metric, generation=generation)
            values = [_at(r, metric, generation) for r in runs]
            _check_stats(row, values)
            assert row["published"] == paper
            assert row["ours"] == pytest.approx(np.mean(values), abs=1e-12)
            assert row["difference"] == pytest.approx(np.mean(values) - paper, abs=1e-12)
            assert row["ours_generation"] == generation
        assert _row(table, source="DAGM07", group=group, metric="best_fitness", generation=5)[
            "primary"
        ] == (group == "eant2:paper-rule")
    # CIMI08 Fig. 9 has both rows at generation 0 (the optimised minimal network) and 10
    for text in ('Fig. 9 "many fevals"', 'Fig. 9 "few fevals"'):
        for generation in (0, 10):
            row = _row(table, group="eant2:paper-rule", text=text, generation=generation)
            _check_stats(row, [_at(r, "best_fitness", generation) for r in rule])
    # PRUNE09's five sizes at generation 5 (36-50) are read against our spread
    sizes = _row(
        table, group="eant2:paper-rule", source="PRUNE09", metric="best_size", generation=5
    )
    assert sizes["published"] == pytest.approx(43.4)
    assert sizes["published_runs"] == "36 46 50 43 42"
    _check_stats(sizes, [_at(r, "best_size", 5) for r in rule])


def test_neat_better_worse_and_best_network_rows(
    store: tuple[str, SyntheticExperiment], tables: compare.Tables
) -> None:
    """NEAT's "better runs" is our best seed, "worse runs" our worst, the 17-gene network the
    size of our best seed's network; the runs stopped before 25,000, so at their last one."""
    _, logged = store
    neat = _runs(logged, "neat", range(5))
    final = [float(r.history["best_fitness"][-1]) for r in neat]
    table = tables.published
    for statistic, paper, expected in (("max", -0.33, max(final)), ("min", -0.38, min(final))):
        row = _row(table, group="neat:pop150", generation=25_000, statistic=statistic)
        assert (row["ours"], row["published"], row["ours_generation"]) == (
            expected,
            paper,
            NEAT_GENERATIONS,
        )
        _check_stats(row, final)
    best = neat[int(np.argmax(final))]
    for metric, paper in (("best_size", 17.0), ("best_hidden", 2.0)):
        row = _row(table, group="neat:pop150", metric=metric, statistic="best run")
        assert (row["ours"], row["published"]) == (float(best.history[metric][-1]), paper)


def test_train_test_deviation_per_run_then_over_seeds(
    store: tuple[str, SyntheticExperiment], tables: compare.Tables
) -> None:
    _, logged = store
    per_run = []
    for run in _runs(logged, "eant2", range(5)):
        train, test = run.history["best_fitness"], run.history["test_fitness"]
        pct = 100 * np.abs(test - train) / np.abs(train)
        per_run.append((float(pct.max()), float(pct.mean())))
    for metric, k, paper in ((pub.DEVIATION_MAX, 0, 2.738), (pub.DEVIATION_MEAN, 1, 0.5527)):
        row = _row(tables.published, group="eant2:paper-rule", metric=metric)
        assert row["published"] == paper
        values = [v[k] for v in per_run]
        assert row["mean"] == pytest.approx(np.mean(values), rel=1e-12)
        assert row["sd"] == pytest.approx(np.std(values, ddof=1), rel=1e-12)
        assert (row["min"], row["max"]) == pytest.approx((min(values), max(values)), rel=1e-12)


def test_train_test_deviation_by_hand() -> None:
    """|test - train| / |train| in per cent; non-finite values and train == 0 are skipped."""
    history = pd.DataFrame(
        {
            "run_id": ["a", "a", "a", "a", "b"],
            "best_fitness": [-0.5, -0.25, 0.0, -0.4, -0.2],
            "test_fitness": [-0.51, -0.24, -0.1, np.nan, -0.2],
        }
    )
    deviation = compare.train_test_deviation(history)
    assert deviation.loc["a", "max_pct"] == pytest.approx(4.0)
    assert deviation.loc["a", "mean_pct"] == pytest.approx(3.0)
    assert deviation.loc["a", "networks"] == 2
    assert deviation.loc["b", "max_pct"] == 0.0


def test_mann_whitney_exact_for_two_separated_groups_of_five() -> None:
    """Complete separation of 5 against 5: U = 0 and the exact two-sided p = 2 / C(10, 5)."""
    a = np.array([-0.30, -0.29, -0.31, -0.28, -0.305])
    b = a - 0.1
    test = compare.compare_samples(b, a)
    assert test.p_method == "exact"
    assert test.u == 0.0
    assert test.p == pytest.approx(2 / math.comb(10, 5), rel=1e-12)
    assert test.p == pytest.approx(2 / 252, rel=1e-12)
    assert compare.compare_samples(a, b).p == pytest.approx(2 / 252, rel=1e-12)
    mixed = compare.compare_samples(a, np.array([-0.295, -0.285, -0.30001, -0.2, -0.4]))
    assert mixed.p > 0.2  # interleaved groups are nowhere near significant
    assert test.difference == pytest.approx(-0.1)
    assert test.ci_low <= -0.1 <= test.ci_high


def test_bootstrap_is_deterministic_for_a_seed() -> None:
    rng = np.random.default_rng(7)
    a, b = rng.normal(0, 1, 5), rng.normal(1, 1, 5)
    first, again = compare.compare_samples(a, b, seed=3), compare.compare_samples(a, b, seed=3)
    assert (first.ci_low, first.ci_high) == (again.ci_low, again.ci_high)
    other = compare.compare_samples(a, b, seed=4)
    assert (other.ci_low, other.ci_high) != (first.ci_low, first.ci_high)
    assert first.ci_low < a.mean() - b.mean() < first.ci_high


def test_best_fitness_at_a_budget_is_a_step_function() -> None:
    curve = pd.DataFrame(
        {"generation": [0, 1, 2], "evaluations": [10.0, 20.0, 40.0], "best_fitness": [-3, -2, -1]}
    )
    at = compare.best_at_budgets(curve, "evaluations", np.array([5.0, 10.0, 39.0, 40.0, 99.0]))
    np.testing.assert_array_equal(at, [np.nan, -3, -2, -1, -1])
    other = curve.assign(evaluations=[5.0, 30.0, 80.0])
    budgets = compare.common_budgets([curve, other], "evaluations", points=3)
    assert budgets == pytest.approx([10.0, 20.0, 40.0])


def test_budget_table_compares_the_paper_rule_with_neat_on_both_axes(
    store: tuple[str, SyntheticExperiment], tables: compare.Tables
) -> None:
    _, logged = store
    budgets = tables.budgets
    pairs = set(zip(budgets["a"], budgets["b"], strict=True))
    assert pairs == {
        ("eant2:paper-rule", "neat:pop150"),
        ("eant2:paper-rule", "eant2:sd1-deviation"),
    }
    for axis in compare.BUDGET_AXES:
        mine = budgets[(budgets["b"] == "neat:pop150") & (budgets["axis"] == axis)]
        final = mine[mine["budget_kind"] == "final"].to_dict(orient="records")[0]
        neat = _runs(logged, "neat", range(5))
        rule = _runs(logged, "eant2", range(5))
        assert final["budget"] == min(r.history[axis][-1] for r in [*neat, *rule])
        expected = []
        for runs in (rule, neat):
            values = [_step(r, axis, final["budget"]) for r in runs]
            expected.append([v for v in values if np.isfinite(v)])
        assert (final["n_a"], final["n_b"]) == tuple(len(v) for v in expected)
        assert final["mean_b"] == pytest.approx(np.mean(expected[1]), abs=1e-12)
        if expected[0]:
            assert final["mean_a"] == pytest.approx(np.mean(expected[0]), abs=1e-12)
            assert final["difference"] == pytest.approx(
                np.mean(expected[0]) - np.mean(expected[1]), abs=1e-12
            )


def _step(run: SyntheticRun, axis: str, budget: float) -> float:
    within = run.history[axis] <= budget
    return float(np.max(run.history["best_fitness"][within])) if within.any() else math.nan


def test_deviations_name_the_required_departures(tables: compare.Tables) -> None:
    text = " ".join(" ".join(map(str, row)) for row in tables.deviations.to_numpy())
    for needle in ("sd1-deviation", "sigma0 = 0.5", "neat-python", "NEAT4J", "threshold"):
        assert needle in text
    assert "re-optimised" in text and "0.2125" in text
    # pycma's extra stop criteria and the bias rule, each with the switch back to the paper
    switches = dict(zip(tables.deviations["component"], tables.deviations["switch"], strict=True))
    assert "tolflatfitness" in text and "bias" in switches["EANT2 remove connection"]
    assert switches["EANT2 CMA-ES stop rules"] == "cma_pycma_stops=false"
    assert switches["EANT2 remove connection"] == "mutation_remove_keeps_bias=true"
    assert switches["EANT2 exploitation"] == "exploit_population=true"
    assert switches["PRUNE09 starts"].startswith("initial_inputs=5")
    assert switches["EANT2 similarity"].startswith("similarity=ancestry")
    from eant2.algorithm import EANT2Params

    fields = {f"{name}=" for name in EANT2Params.__dataclass_fields__}
    for component, switch in switches.items():  # every EANT2 switch names a real setting
        if component.startswith("EANT2") and "=" in switch:
            assert any(switch.startswith(f) for f in fields), switch


@pytest.mark.slow
def test_the_pdf_json_and_csv_gain_the_comparison(
    store: tuple[str, SyntheticExperiment], tmp_path: Path
) -> None:
    uri, _ = store
    settings = report.Settings(uri, Selection("paper"), tmp_path, False, PlotSettings())
    contents, outputs = report.build_report(settings)
    titles = [p.title for p in contents.pages]
    assert set(comparepage.TITLES) <= set(titles)
    pdf_pages = len(re.findall(rb"/Type\s*/Page\b", outputs.pdf.read_bytes()))
    assert pdf_pages == len(titles)
    document = json.loads(outputs.json.read_text())
    assert document["pages"] == titles
    published = document["compare"]["published"]
    assert len(published) == len(contents.compare.published)
    row = next(r for r in published if r["source"] == "PRUNE09" and r["generation"] == 15)
    assert row["published"] == -0.226681
    csv = pd.read_csv(outputs.compare)
    assert len(csv) == len(contents.compare.published)
    assert set(csv["source"]) == {"DAGM07", "CIMI08", "PRUNE09"}


def test_a_selection_without_the_papers_methods_draws_empty_tables(
    store: tuple[str, SyntheticExperiment],
) -> None:
    """A method the papers do not report on (here: relabelled runs) gives no row and no test,
    and the pages still draw."""
    uri, _ = store
    data = load_experiment(open_client(uri), Selection("paper", algorithms=("jacobian",)))
    per_run = run_summary(data.runs, data.history).assign(algorithm="fixed_cmaes")
    empty = compare.tables(per_run, data.history)
    assert empty.published.empty and empty.budgets.empty
    assert list(empty.published.columns) == list(compare.PUBLISHED_COLUMNS)
    assert [title for title, _ in comparepage.figures(empty)] == list(comparepage.TITLES)
