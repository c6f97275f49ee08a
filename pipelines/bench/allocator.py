"""The allocator lever (``pipelines.allocator``): NEAT generations with glibc's default malloc
thresholds and with ``retain_freed_memory``, side by side.

Each measurement is a fresh process (``mallopt`` cannot be undone within one), the two settings
interleaved: a seeded NEAT run (paper settings, the population sizes of the sweep) steps
``warmup`` generations, then ``measured`` more under ``getrusage``: user and kernel CPU ms and
minor page faults per generation. Both settings must log the same metrics (the lever moves
memory, never a value); a difference is an error, not a figure.

``python -m pipelines.bench.allocator --child POP WARMUP MEASURED on|off`` is one measurement.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
from typing import Any

import numpy as np

POPULATIONS = (150, 30)


def child(pop_size: int, warmup: int, measured: int, retain: bool) -> dict[str, Any]:
    """One measurement in this process (module docstring)."""
    from threadpoolctl import threadpool_limits

    from baselines.neat import NEAT, NEATParams
    from eant2.tasks.visual_servoing import load_task
    from pipelines.allocator import retain_freed_memory

    applied = retain_freed_memory() if retain else False
    with threadpool_limits(limits=1):
        algorithm = NEAT(NEATParams(pop_size=pop_size))
        state = algorithm.init(load_task(), np.random.default_rng(0))
        for _ in range(warmup):
            state, _ = algorithm.step(state)
        before = resource.getrusage(resource.RUSAGE_SELF)
        history = []
        for _ in range(measured):
            state, metrics = algorithm.step(state)
            history.append(metrics["best_fitness"])
        after = resource.getrusage(resource.RUSAGE_SELF)
    return {
        "applied": applied,
        "user_ms": 1e3 * (after.ru_utime - before.ru_utime) / measured,
        "sys_ms": 1e3 * (after.ru_stime - before.ru_stime) / measured,
        "minor_faults": (after.ru_minflt - before.ru_minflt) / measured,
        "history": history,
    }


def _measure(pop_size: int, warmup: int, measured: int, retain: bool) -> dict[str, Any]:
    argv = [sys.executable, "-m", "pipelines.bench.allocator", "--child"]
    argv += [str(pop_size), str(warmup), str(measured), "on" if retain else "off"]
    env = os.environ | {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run(argv, capture_output=True, text=True, check=True, env=env)
    return json.loads(done.stdout)


def run(quick: bool) -> dict[str, Any]:
    """Both settings at each population, interleaved; medians over the repeats."""
    warmup, measured, repeats = (2, 5, 1) if quick else (100, 300, 3)
    figures: dict[str, Any] = {"warmup": warmup, "measured": measured, "repeats": repeats}
    for pop in POPULATIONS:
        rows: dict[str, list[dict[str, Any]]] = {"default": [], "retain": []}
        for i in range(repeats):
            for name in ("default", "retain")[:: 1 if i % 2 == 0 else -1]:
                rows[name].append(_measure(pop, warmup, measured, name == "retain"))
        histories = {json.dumps(r["history"]) for group in rows.values() for r in group}
        if len(histories) != 1:
            raise AssertionError(
                f"the allocator setting changed NEAT's results at population {pop}"
            )
        entry: dict[str, Any] = {
            name: {
                key: statistics.median(r[key] for r in group)
                for key in ("user_ms", "sys_ms", "minor_faults")
            }
            for name, group in rows.items()
        }
        entry["applied"] = all(r["applied"] for r in rows["retain"])
        default, retain = entry["default"], entry["retain"]
        total = {name: e["user_ms"] + e["sys_ms"] for name, e in (("d", default), ("r", retain))}
        entry["saved_ms_per_generation"] = total["d"] - total["r"]
        entry["speedup"] = total["d"] / total["r"]
        figures[f"pop_{pop}"] = entry
    print(
        "allocator: NEAT generation at population 150, default malloc {d:.2f} ms"
        " (kernel {k:.2f} ms), retaining freed memory {r:.2f} ms".format(
            d=figures["pop_150"]["default"]["user_ms"] + figures["pop_150"]["default"]["sys_ms"],
            k=figures["pop_150"]["default"]["sys_ms"],
            r=figures["pop_150"]["retain"]["user_ms"] + figures["pop_150"]["retain"]["sys_ms"],
        ),
        file=sys.stderr,
        flush=True,
    )
    return figures


if __name__ == "__main__":
    if sys.argv[1:2] != ["--child"] or len(sys.argv) != 6 or sys.argv[5] not in ("on", "off"):
        raise SystemExit(
            "usage: python -m pipelines.bench.allocator --child POP WARMUP MEASURED on|off"
        )
    pop, warm, measured = (int(x) for x in sys.argv[2:5])
    print(json.dumps(child(pop, warm, measured, sys.argv[5] == "on")))
