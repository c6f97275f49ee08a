"""Every study of the project, by name: what ``python -m pipelines.study NAME`` knows.

Each entry is a ``pipelines.study.Study``: its preset (``conf/experiment/<preset>.yaml``), its
folder and runs file under ``reports/reference/``, the files its page writes, and the functions
of its own module that read the runs file, analyse it, render the page and turn the store's runs
into rows. The sweeps of ``run`` are the preset's (``preset_sweeps``) unless a study has more.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from pipelines import records
from pipelines.study import Study, ablation, levers, paper, pole, pole_campaign, pole_runs
from pipelines.study import servo_loop as servo
from pipelines.study.store import history_rows, keep_records

REFERENCE = Path("reports/reference")
#: Every sweep is resumable (run again: it continues); the launcher is ``run``'s choice.
JOBS = ("resume=true",)


def preset_sweeps(study: Study, *first: tuple[str, ...]) -> Iterator[list[str]]:
    """``first`` sweeps (each some overrides), then the preset's own, in ``study.sweep_dir``."""
    for overrides in (*first, ()):
        yield [
            f"experiment={study.preset}",
            *overrides,
            *JOBS,
            f"hydra.sweep.dir={study.sweep_dir}",
        ]


def paper_sweeps(study: Study) -> Iterator[list[str]]:
    """The paper sweep, then the fixed-topology ablation with the budget and size read off the
    sweep's finished paper-rule EANT2 runs (``pipelines.budget``, after the first sweep)."""
    from pipelines.budget import from_experiment

    yield ["experiment=paper", *JOBS, "hydra.sweep.dir=multirun/paper"]
    budget = from_experiment("sqlite:///mlflow.db", "paper")
    ablation = ["run=fixed_cmaes", "seed=range(5)", *budget.overrides()]
    timing = f"time_log={study.out / paper.TIME_LOGS['ablation']}"
    yield ["experiment=paper", *ablation, *JOBS, "hydra.sweep.dir=multirun/paper_ablation", timing]


def _store_records(store, study: Study):  # type: ignore[no-untyped-def]
    """The store's finished runs as records rows (``pipelines.study.store.history_rows``)."""
    return history_rows(store.data.runs, store.data.history), []


#: The generation-15 ablation settles first the factors whose screening seeds moved generation
#: 15 by more than 0.02, with the paper rule, at seeds 8 and 9 (5 seeds each).
ABLATION_SETTLE = (
    "run=eant2_paper_rule,ablation_cap50,ablation_sigma0_0p1,ablation_sigma0_2",
    "seed=8,9",
)
#: The adaptive rule at the paper rule's evaluation budget, on seeds 10-14 (its setting was
#: chosen on the pole's seeds 0-9, none of these).
ABLATION_ADAPTIVE = ("run=ablation_adaptive_rule", "seed=range(10,15)")

#: The servo loop's adaptive-rule runs (``conf/run/servo_eant2_adaptive.yaml``, and with
#: ``fresh_memory``: ``servo_eant2_adaptive_fresh.yaml``), on seeds 10-14:
#: the rule's setting was chosen on the pole's seeds 0-9, none of these.
SERVO_ADAPTIVE = ("run=servo_eant2_adaptive,servo_eant2_adaptive_fresh", "seed=range(10,15)")

STUDIES: dict[str, Study] = {
    s.name: s
    for s in (
        Study(
            name="paper",
            title="The paper's experiment on v2 (5 seeds of every method)",
            preset="paper",
            out=REFERENCE,
            runs_file="paper.json",
            pages=("paper.md", paper.PAGE),
            read=paper.read,
            analyse=paper.analyse,
            render=paper.render,
            sweeps=paper_sweeps,
            time_log=paper.TIME_LOGS["paper"],
        ),
        Study(
            name="ablation15",
            title="What explains generation 15: one factor at a time",
            preset="ablation15",
            out=REFERENCE,
            runs_file="ablation15-runs.csv",
            pages=("ablation15.md", "ablation15.csv", "ablation15.json"),
            read=records.read,
            analyse=ablation.analyse,
            render=ablation.render,
            from_store=_store_records,
            keep=keep_records,
            sweeps=lambda study: preset_sweeps(study, ABLATION_SETTLE, ABLATION_ADAPTIVE),
            time_log="ablation15-time.json",
            skips_recorded=True,
        ),
        Study(
            name="cma_levers",
            title="CMA-ES's speed levers on EANT2",
            preset="cma_levers",
            out=REFERENCE,
            runs_file="cma-levers-runs.csv",
            pages=("cma-levers.md", "cma-levers.json"),
            read=levers.read,
            analyse=levers.analyse,
            render=levers.render,
            from_store=_store_records,
            keep=levers.keep,
            sweeps=preset_sweeps,
            time_log="cma-levers-time.json",
            skips_recorded=True,
        ),
        Study(
            name="servo_loop",
            title="Controllers trained in the closed loop",
            preset="servo_loop",
            out=REFERENCE / "servo_loop",
            runs_file="runs.csv",
            pages=("closed_loop.csv", "one_step.csv", "servo_loop.png", "servo_loop.md"),
            read=servo.read,
            analyse=servo.analyse,
            render=servo.render,
            from_store=servo.from_store,
            keep=keep_records,
            sweeps=lambda study: preset_sweeps(study, SERVO_ADAPTIVE),
            time_log="time.json",
            skips_recorded=True,
        ),
        Study(
            name="pole",
            title="Pole balancing beside every published number",
            preset="pole",
            experiment=pole_campaign.EXPERIMENT,
            out=REFERENCE / "pole",
            runs_file="runs.csv",
            pages=("pole.md", "pole.png"),
            read=pole.read,
            analyse=pole.analyse,
            render=pole.render,
            from_store=pole_campaign.from_store,
            keep=pole_runs.keep,
            sweeps=pole_campaign.sweeps,
            dataset=None,
        ),
    )
}


def study(name: str) -> Study:
    """The study ``name``; ``KeyError`` naming the allowed ones."""
    if name not in STUDIES:
        raise KeyError(f"{name!r} is not a study; allowed: {', '.join(STUDIES)}")
    return STUDIES[name]


__all__ = ["STUDIES", "study"]
