"""Logging overhead per generation: batched (``MetricLogger``) vs one MLflow call per generation.

One ``log_metrics`` call costs milliseconds, so logging 100,000 NEAT generations one call
at a time would cost longer than the run. The stream is NEAT-like: the six protocol metrics plus
``wall_time_s`` per generation, 10,000 generations (400 in quick mode), into a fresh SQLite store
in a temporary directory. ``batched`` flushes every ``flush_every`` generations, as the pipeline
does every ``save_seconds`` (5 s of ~25 ms NEAT generations = 200); ``per_call`` writes each
generation with its own ``log_batch`` call, timed on a sample (the cost per call is flat).
Batched is measured twice: ``inline`` (the job's process writes) and ``process`` (a writer
process writes; ``tracking.writer=auto`` for runs of >= 1000 generations): ``loop_ms`` is what
the generation loop waits, ``total_ms`` includes waiting for the last write at the end. The
target: what the loop waits < 1% of a NEAT generation (~25 ms, ``pipelines.bench.neat``).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from mlflow.entities import Metric

from eant2.protocol import METRIC_NAMES
from pipelines.tracking import MetricLogger, Retry, prepare_store

NEAT_GENERATION_MS = 25.0
NAMES = (*METRIC_NAMES, "wall_time_s")


def _metrics(generation: int) -> dict[str, float]:
    """Plausible NEAT values: fitness creeping up, size growing slowly."""
    return {
        "best_fitness": -0.85 + 0.3 * generation / (generation + 1000),
        "mean_fitness": -0.9 + 0.3 * generation / (generation + 1200),
        "best_size": 13.0 + generation // 500,
        "best_hidden": float(generation // 2000),
        "test_fitness": -0.86 + 0.3 * generation / (generation + 1000),
        "evaluations": 150.0 * (generation + 1),
        "wall_time_s": 0.025 * (generation + 1),
    }


def run(quick: bool) -> dict[str, Any]:
    generations = 400 if quick else 10_000
    sample = 20 if quick else 500
    flush_every = 200
    with tempfile.TemporaryDirectory() as tmp:
        uri = f"sqlite:///{Path(tmp) / 'bench.db'}"
        client, experiment_id = prepare_store(uri, "bench", None, Retry())
        batched = {}
        for mode, background in (("inline", False), ("process", True)):
            run_id = client.create_run(experiment_id).info.run_id
            logger = MetricLogger(client, run_id, background=background)
            if background:  # start the writer process before timing (a job does it at start)
                logger.log(-1, {"warm_up": 0.0})
                logger.flush(wait=True)
            start = time.perf_counter()
            for generation in range(generations):
                logger.log(generation, _metrics(generation))
                if (generation + 1) % flush_every == 0:
                    logger.flush(wait=False)
            loop_ms = (time.perf_counter() - start) * 1e3 / generations
            logger.close()
            total_ms = (time.perf_counter() - start) * 1e3 / generations
            stored = len(client.get_metric_history(run_id, "best_fitness"))
            batched[mode] = {"loop_ms": loop_ms, "total_ms": total_ms, "stored": stored}

        per_call_run = client.create_run(experiment_id).info.run_id
        start = time.perf_counter()
        for generation in range(sample):
            stamp = int(time.time() * 1000)
            points = [Metric(k, v, stamp, generation) for k, v in _metrics(generation).items()]
            client.log_batch(per_call_run, metrics=points)
        per_call_ms = (time.perf_counter() - start) * 1e3 / sample
    figures: dict[str, Any] = {
        "generations": generations,
        "metrics_per_generation": len(NAMES),
        "flush_every_generations": flush_every,
        "per_call_ms_per_generation": round(per_call_ms, 3),
        "per_call_sampled_generations": sample,
        "per_call_percent_of_neat_generation": round(100 * per_call_ms / NEAT_GENERATION_MS, 1),
        "per_call_seconds_for_100k_generations": round(per_call_ms * 100, 0),
    }
    for mode, b in batched.items():
        figures[f"batched_{mode}_loop_ms_per_generation"] = round(b["loop_ms"], 4)
        figures[f"batched_{mode}_loop_percent_of_neat_generation"] = round(
            100 * b["loop_ms"] / NEAT_GENERATION_MS, 2
        )
        figures[f"batched_{mode}_total_ms_per_generation"] = round(b["total_ms"], 4)
        figures[f"batched_{mode}_history_points"] = b["stored"]
        figures[f"speedup_batched_{mode}_vs_per_call"] = round(per_call_ms / b["loop_ms"], 1)
    return figures
