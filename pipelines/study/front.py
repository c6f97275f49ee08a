"""What the project found, in one short table for the README, from the studies' committed pages.

``python -m pipelines.study index`` writes it between two marker lines of ``README.md``
(``BEGIN``, ``END``), so no number on the front page is typed by hand: each row is read from
the files a study's page is made of (``paper.json``, the ablation's and the levers' runs
files, the pole's runs file, the servo loop's ``closed_loop.csv``), and a test holds the README
to what this module writes now.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from pipelines.study.catalog import REFERENCE, study

BEGIN = "<!-- findings:begin (written by python -m pipelines.study index) -->"
END = "<!-- findings:end -->"
README = Path("README.md")


def _paper() -> list[list[str]]:
    summary = study("paper").rows().attrs["summary"]
    paper = pd.DataFrame(summary["paper"])

    def ours(group: str, metric: str, generation: int | None) -> pd.Series:
        at = paper[(paper["algorithm"] == group) & (paper["metric"] == metric)]
        if generation is not None:
            at = at[at["generation"] == generation]
        return at.iloc[0]

    rule = [ours("eant2:paper-rule", "best_fitness", g) for g in (5, 15)]
    neat = ours("neat:pop150", "best_fitness", 25_000)
    jacobian = ours("jacobian", "best_fitness", None)
    link = "[paper](reports/reference/paper-reference.md)"
    return [
        [
            "EANT2 by the paper's rule, best fitness F at generations 5 and 15 (5 seeds)",
            f"{rule[0]['ours']:.3f}, {rule[1]['ours']:.3f}",
            f"{rule[0]['paper']:.2f}, {rule[1]['paper']:.2f} (DAGM07)",
            link,
        ],
        [
            "NEAT, population 150, F after 25,000 generations",
            f"{neat['ours']:.3f}",
            "-0.33 to -0.38 (DAGM07)",
            link,
        ],
        [
            "Image Jacobian, one undamped step (the benchmark's anchor)",
            f"{jacobian['ours']:.3f}",
            f"{jacobian['paper']:.2f} (DAGM07)",
            link,
        ],
    ]


def _ablation() -> list[list[str]]:
    found = study("ablation15").analysis().findings
    settled = ", ".join(found["settled"]) or "none"
    return [
        [
            "What moves generation 15 toward the published -0.2267 (5 seeds, p < 0.05)",
            settled,
            "-",
            "[ablation15](reports/reference/ablation15.md)",
        ]
    ]


def _levers() -> list[list[str]]:
    found = study("cma_levers").analysis().findings
    return [
        [
            "CMA-ES speed levers that leave EANT2's numbers where they were",
            ", ".join(found["leave"]) or "none",
            "-",
            "[cma-levers](reports/reference/cma-levers.md)",
        ]
    ]


#: The pole page's methods on the front page: (runs-file key, name).
POLE_ROWS = (
    ("eant2", "EANT2"),
    ("eant2_adaptive", "EANT2's adaptive rule"),
    ("eant2_adaptive_fresh", "Adaptive rule, fresh memory"),
    ("eant2_adaptive_memory_restarts", "Adaptive rule, memory start + restarts"),
)


def _pole() -> list[list[str]]:
    from pipelines.study import pole
    from pipelines.study.pole_published import published

    cells = pole.cell_stats(study("pole").rows())
    rows = []
    for variant in ("double_pole", "double_pole_no_velocities"):
        best = min(published(variant), key=lambda p: p.evaluations)
        for method, name in POLE_ROWS:
            chosen = cells[(cells["variant"] == variant) & (cells["method"] == method)]
            if chosen.empty or not chosen.iloc[0]["n"]:
                continue
            if method != "eant2" and variant == "double_pole":
                continue  # the adaptive rule is shown where it was made to help: no velocities
            mine = chosen.iloc[0]
            rows.append(
                [
                    f"{name} on {pole.TITLES[variant].lower()}: evaluations to solve "
                    f"({int(mine['successes'])} of {int(mine['n'])} solved)",
                    f"{mine['expected']:,.0f}",
                    f"{best.evaluations:,.0f} ({best.method}, the best published)",
                    "[pole](reports/reference/pole/pole.md)",
                ]
            )
    return rows


#: The servo loop's group of EANT2's adaptive rule (``conf/run/servo_eant2_adaptive.yaml``).
ADAPTIVE_SERVO = "eant2_adaptive:loop-adaptive"


def _servo() -> list[list[str]]:
    closed = pd.read_csv(REFERENCE / "servo_loop" / "closed_loop.csv")
    last = closed[(closed["step"] == closed["step"].max()) & (closed["damping"] == 1.0)]
    share = last.groupby("algorithm")["train_converged"].mean()
    goal = closed[
        (closed["algorithm"] == "jacobian_fixed_depth")
        & (closed["damping"] == 0.5)
        & (closed["step"] == closed["step"].max())
    ]["train_converged"].iloc[0]
    methods = [("EANT2", "eant2:loop-ff"), ("adaptive rule", ADAPTIVE_SERVO)]
    shown = [(name, group) for name, group in methods if group in share.index]
    shown.append(("fixed network", "fixed_cmaes:loop"))
    return [
        [
            "Trained in the closed loop: tasks converged after 10 steps "
            f"({'; '.join(name for name, _ in shown)})",
            "; ".join(f"{share[group]:.0%}" for _, group in shown),
            f"{goal:.0%} (damped Image Jacobian, the goal)",
            "[servo loop](reports/reference/servo_loop/servo_loop.md)",
        ]
    ]


def table() -> str:
    """The findings as a Markdown table (``DataFrame.to_markdown``)."""
    rows = [*_paper(), *_ablation(), *_levers(), *_pole(), *_servo()]
    frame = pd.DataFrame(rows, columns=["finding", "ours", "published", "page"])
    return str(frame.to_markdown(index=False, tablefmt="github"))


def write(path: Path = README) -> Path:
    """Replace the block between the markers of ``path`` (which must hold both)."""
    text = path.read_text()
    begin, end = text.find(BEGIN), text.find(END)
    if begin == -1 or end < begin:
        raise ValueError(f"{path}: no {BEGIN!r} ... {END!r} block to write the findings into")
    path.write_text(text[:begin] + f"{BEGIN}\n\n{table()}\n\n{END}" + text[end + len(END) :])
    return path
