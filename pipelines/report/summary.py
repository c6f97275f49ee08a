"""What the report states in numbers: per-run final values, per-algorithm statistics, the paper's.

Paper: Siebel, Krause & Sommer (DAGM 2007), section 4.3 and Fig. 3. The paper's numbers are
facts of the paper, so they live here as constants, each with the sentence it comes from.

Choices (a reader of the report needs them to be fixed and stated):

- A run's *final* value of a metric is its last logged value (a failed run: where it stopped).
- Statistics per algorithm (mean, sample sd, n) are over its runs with status FINISHED; runs that
  did not finish are flagged and listed, not averaged in (their histories end early, which would
  bias a mean at the final generation). An algorithm with no finished run falls back to all runs
  and says so.
- A *level* is an algorithm all of whose runs have exactly one generation (the Image Jacobian,
  no movement): drawn as a horizontal line or a point, never as a one-point curve.
- A generation is counted as the paper counts (``pipelines.report.history``); how, per method,
  is ``GENERATION_COUNTING``, stated on the Fig. 3 page and the title page.
- Runs are grouped by their ``algorithm`` tag and, where a run has one, its ``variant`` tag
  (``group_key``: ``eant2:paper-rule`` beside ``eant2:sd1-deviation``): each group is one
  "algorithm" of the report, labelled ``EANT2 (paper-rule)``; the paper's numbers, order and
  generation counting are those of its method.
- The reference lines of Fig. 3 (no movement, Image Jacobian) take the mean final best fitness of
  those baselines' runs when the selection has them, else the paper's value; the label says which.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import Any

import numpy as np
import pandas as pd

from pipelines.records import VARIANT_SEPARATOR
from pipelines.records import group_key as group_key  # the report's groups are the records'
from pipelines.report.history import HISTORY_METRICS

ALGORITHM_ORDER: tuple[str, ...] = (
    "eant2",
    "eant2_adaptive",
    "fixed_cmaes",
    "neat",
    "jacobian",
    "jacobian_fixed_depth",
    "jacobian_teach_depth",
    "no_move",
)
LABELS: dict[str, str] = {
    "eant2": "EANT2",
    "eant2_adaptive": "EANT2, adaptive rule",
    "fixed_cmaes": "fixed topology + CMA-ES",
    "neat": "NEAT",
    "jacobian": "Image Jacobian",
    "jacobian_fixed_depth": "Image Jacobian, fixed depth",
    "jacobian_teach_depth": "Image Jacobian, teach depth",
    "no_move": "no movement",
}
#: What generation k of a method is (methods count differently), as the report states it.
GENERATION_COUNTING: dict[str, str] = {
    "eant2": "EANT2: generation 0 = the minimal network (3 outputs on all inputs) after CMA-ES, "
    "generation k = the k-th exploration generation",
    "neat": "NEAT: generation k = k neat-python generations (evaluate, then breed); "
    "generation 1 = the best of the random first population",
    "fixed_cmaes": "fixed topology: generation k = k IPOP-CMA-ES restarts (population doubled "
    "each restart) on the one-hidden-layer network",
}
#: The reference lines of Fig. 3, bottom to top.
REFERENCE_ALGORITHMS: tuple[str, ...] = ("no_move", "jacobian")
FINAL = [f"final_{m}" for m in HISTORY_METRICS]


@dataclasses.dataclass(frozen=True)
class PaperValue:
    """One number the paper reports; ``generation`` None when it names none."""

    algorithm: str
    metric: str
    generation: int | None
    value: float
    text: str


PAPER_VALUES: tuple[PaperValue, ...] = (
    # "After 5 generations the average best individual has a fitness of -0.27, which increases
    # to -0.23 at generation 15." / "The mean size at generation 5 is 55 ... 83 at generation 15"
    PaperValue("eant2", "best_fitness", 5, -0.27, "mean best fitness, generation 5"),
    PaperValue("eant2", "best_fitness", 15, -0.23, "mean best fitness, generation 15"),
    PaperValue("eant2", "best_size", 5, 55.0, "mean size, generation 5"),
    PaperValue("eant2", "best_size", 15, 83.0, "mean size, generation 15"),
    # "after around 25,000 generations the fitness values in NEAT reach -0.33 (better runs) and
    # -0.38 (worse runs)" / "The best performing network has 17 genes" (runs stopped at 100,000)
    PaperValue("neat", "best_fitness", 25_000, -0.33, "better runs, ~25,000 generations"),
    PaperValue("neat", "best_fitness", 25_000, -0.38, "worse runs, ~25,000 generations"),
    PaperValue("neat", "best_size", 100_000, 17.0, "best network, 2 hidden; at 100,000"),
    # "a standard method [15] yields a fitness of -0.61" / "the initial -0.85"
    PaperValue("jacobian", "best_fitness", None, -0.61, "undamped Image-Jacobian step"),
    PaperValue("no_move", "best_fitness", None, -0.85, "no movement"),
)


@dataclasses.dataclass(frozen=True)
class Reference:
    """A horizontal reference level: ``source`` is ``"paper"`` or ``"runs (n=k)"``."""

    algorithm: str
    value: float
    source: str

    @property
    def label(self) -> str:
        return f"{label(self.algorithm)} {self.value:.3f} ({self.source})"


def method_of(key: str) -> str:
    """The method (``algorithm`` tag) of a group key."""
    return key.split(VARIANT_SEPARATOR, 1)[0]


def label(algorithm: str) -> str:
    method, _, variant = algorithm.partition(VARIANT_SEPARATOR)
    name = LABELS.get(method, method)
    return f"{name} ({variant})" if variant else name


def order(algorithms: Iterable[str]) -> list[str]:
    """EANT2 and its ablation, NEAT, Image Jacobian, no movement, then the rest by name;
    the variants of a method together, by name."""
    rank = {name: i for i, name in enumerate(ALGORITHM_ORDER)}
    return sorted(
        set(algorithms), key=lambda key: (rank.get(method_of(key), len(rank)), method_of(key), key)
    )


def generation_counting(algorithms: Iterable[str]) -> list[str]:
    """How the generations of ``algorithms`` are counted, for those with a statement."""
    methods = dict.fromkeys(method_of(a) for a in order(algorithms))
    return [GENERATION_COUNTING[m] for m in methods if m in GENERATION_COUNTING]


def paper_values(algorithm: str, metric: str | None = None) -> list[PaperValue]:
    """The paper's numbers for ``algorithm`` (a group key: those of its method)."""
    method = method_of(algorithm)
    return [p for p in PAPER_VALUES if p.algorithm == method and metric in (None, p.metric)]


def run_summary(runs: pd.DataFrame, history: pd.DataFrame) -> pd.DataFrame:
    """One row per run: ids, tags, ``generations`` logged, ``final_<metric>``, ``flag``."""
    grouped = history.groupby("run_id", sort=False)
    finals = grouped[list(HISTORY_METRICS)].last()  # last non-NaN value of each metric
    finals.columns = FINAL
    counts = grouped["generation"].agg(generations="count", last_generation="max")
    per_run = runs.join(counts, on="run_id").join(finals, on="run_id")
    per_run["generations"] = per_run["generations"].fillna(0).astype("int64")
    per_run["last_generation"] = per_run["last_generation"].fillna(0).astype("int64")
    planned = pd.to_numeric(
        per_run.get("params.algorithm.generations", pd.Series(np.nan, per_run.index)),
        errors="coerce",
    )
    per_run["planned_generations"] = planned.astype("Float64")
    per_run["flag"] = [
        _flag(status, last, plan)
        for status, last, plan in zip(
            per_run["status"], per_run["last_generation"], planned, strict=True
        )
    ]
    return per_run


def _flag(status: str, last: int, planned: float) -> str:
    of = f" of {int(planned):,}" if np.isfinite(planned) else ""
    if status != "FINISHED":
        return f"{status} after {last:,}{of} generations"
    if np.isfinite(planned) and last < planned:
        return f"stopped after {last:,}{of} generations"
    return ""


def basis(per_run: pd.DataFrame) -> pd.DataFrame:
    """The runs statistics are taken over: per algorithm its FINISHED runs, else all of them."""
    finished = per_run.groupby("algorithm")["finished"].transform("any")
    return per_run[per_run["finished"] | ~finished]


def level_algorithms(per_run: pd.DataFrame) -> list[str]:
    """Algorithms every run of which has exactly one generation (drawn as levels)."""
    single = per_run.groupby("algorithm")["generations"].max() == 1
    return order(single.index[single])


def curve_algorithms(per_run: pd.DataFrame) -> list[str]:
    """Algorithms drawn as curves over generations: some run has at least two."""
    many = per_run.groupby("algorithm")["generations"].max() >= 2
    return order(many.index[many])


def silent_algorithms(per_run: pd.DataFrame) -> list[str]:
    """Algorithms none of whose runs logged a metric yet (neither curve nor level)."""
    none = per_run.groupby("algorithm")["generations"].max() == 0
    return order(none.index[none])


def algorithm_summary(per_run: pd.DataFrame, history: pd.DataFrame) -> pd.DataFrame:
    """One row per algorithm: counts and the mean and sd of each final metric (basis runs)."""
    base = basis(per_run)
    rows = []
    for algorithm in order(per_run["algorithm"]):
        mine = per_run[per_run["algorithm"] == algorithm]
        used = base[base["algorithm"] == algorithm]
        row: dict[str, Any] = {
            "algorithm": algorithm,
            "label": label(algorithm),
            "runs": len(mine),
            "finished": int(mine["finished"].sum()),
            "n": len(used),
            "seeds": sorted(int(s) for s in mine["seed"].dropna()),
            "generations": int(mine["last_generation"].max()),
            "basis": "finished runs" if mine["finished"].any() else "unfinished runs only",
        }
        for column in FINAL:
            values = used[column].dropna().to_numpy(dtype=np.float64)
            row[f"{column}_mean"] = float(np.mean(values)) if values.size else np.nan
            row[f"{column}_sd"] = float(np.std(values, ddof=1)) if values.size > 1 else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


def paper_comparison(per_run: pd.DataFrame, history: pd.DataFrame) -> pd.DataFrame:
    """One row per paper value of a selected algorithm, next to ours: the basis runs' mean at
    the paper's generation (``n`` = runs that reached it); if no run reached it, at the last
    generation all of them reached (``ours_generation`` says which); the final mean if the
    paper names no generation."""
    base = basis(per_run)
    rows = []
    for algorithm in order(per_run["algorithm"]):
        used = base[base["algorithm"] == algorithm]
        for paper in paper_values(algorithm):
            generation = paper.generation
            if generation is None:
                ours = used[f"final_{paper.metric}"].dropna()
            else:
                if len(used) and not (used["last_generation"] >= generation).any():
                    generation = int(used["last_generation"].min())
                at = history[history["generation"] == generation].set_index("run_id")
                # in the runs' order (algorithm, seed), as every other mean: sums are exact
                ours = at[paper.metric].reindex(used["run_id"]).dropna()
            rows.append(
                {
                    "algorithm": algorithm,
                    "metric": paper.metric,
                    "generation": paper.generation,
                    "paper": paper.value,
                    "text": paper.text,
                    "ours": float(np.mean(ours.to_numpy())) if len(ours) else np.nan,
                    "ours_generation": generation,
                    "n": len(ours),
                }
            )
    columns = ["algorithm", "metric", "generation", "paper", "text", "ours", "ours_generation"]
    frame = pd.DataFrame(rows, columns=[*columns, "n"])
    return frame.astype({"generation": "Int64", "ours_generation": "Int64"})


def reference_levels(per_algorithm: pd.DataFrame, per_run: pd.DataFrame) -> list[Reference]:
    """Fig. 3's reference lines, plus any other level algorithm of the selection."""
    levels = set(level_algorithms(per_run))
    found = {row["algorithm"]: row for row in per_algorithm.to_dict(orient="records")}
    references = []
    for algorithm in [*REFERENCE_ALGORITHMS, *sorted(levels - set(REFERENCE_ALGORITHMS))]:
        if algorithm in levels:
            value = float(found[algorithm]["final_best_fitness_mean"])
            n = int(found[algorithm]["n"])
            references.append(Reference(algorithm, value, f"runs, n={n}"))
        else:
            (paper,) = paper_values(algorithm, "best_fitness")
            references.append(Reference(algorithm, paper.value, "paper"))
    return references


def to_jsonable(value: Any) -> Any:
    """NaN/NA -> None, numpy/pandas scalars -> Python, timestamps -> ISO 8601 (for json.dumps)."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, pd.Timestamp):
        return value.isoformat()
    if value is None or value is pd.NA or value is pd.NaT:
        return None
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def records(frame: pd.DataFrame) -> list[dict[str, Any]]:
    return [to_jsonable(dict(row)) for row in frame.to_dict(orient="records")]
