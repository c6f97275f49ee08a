"""``python -m pipelines.run [-m] [overrides]``: one run (or a sweep of runs) -> MLflow.

DESIGN.md, "Command-line contract". Before Hydra starts, every job the command line would launch
is composed and validated (``pipelines.cli.check``): a bad override exits with status 2 and one
line on stderr, and no store, run or output directory is created. Each job then: builds the
task and the algorithm from the registry, opens (or, with ``resume=true``, reopens) its MLflow
run, loops ``algorithm.generations`` generations (``pipelines.loop``) with one BLAS thread, and
logs the best controller.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from hydra.utils import get_method
from omegaconf import DictConfig
from threadpoolctl import threadpool_limits

from eant2.checkpoint import CheckpointError, fingerprint
from eant2.protocol import Task
from pipelines import callbacks, cli
from pipelines.config import (
    CONF_DIR,
    ConfigError,
    as_dict,
    background_writer,
    register_schemas,
    run_identities,
    validate,
)
from pipelines.methods import checkpoint_classes, load_methods
from pipelines.signals import Interrupted

log = logging.getLogger("pipelines.run")
REGISTRY = load_methods()
register_schemas(REGISTRY)


def load_task(cfg: DictConfig) -> Task:
    """The benchmark of ``cfg.task``: ``_target_()``, or ``_target_(path)`` with a data file."""
    loader = get_method(cfg.task._target_)
    return loader(cfg.task.path) if cfg.task.path else loader()


def job_tags(cfg: DictConfig, hydra_cfg: Any, run_dir: Path, commit: str) -> dict[str, str]:
    """The tags every run carries (PREAMBLE, "MLflow conventions")."""
    multirun = hydra_cfg.mode == RunMode.MULTIRUN
    return {
        "algorithm": cfg.algorithm.name,
        "seed": str(cfg.seed),
        "experiment": str(hydra_cfg.runtime.choices.get("experiment")),
        "git_commit": commit,
        "hydra_job": str(hydra_cfg.job.num) if multirun else "run",
        "run_dir": str(run_dir),
        "mlflow.runName": f"{cfg.algorithm.name}-seed{cfg.seed}",
    }


def run(cfg: DictConfig) -> str:
    """Run one job of ``cfg`` (composed by Hydra); returns its MLflow run id."""
    from pipelines import loop, tracking  # MLflow loads here: a bad override fails faster

    params = validate(cfg, REGISTRY)
    hydra_cfg = HydraConfig.get()
    run_dir = Path(hydra_cfg.runtime.output_dir)
    retry = tracking.Retry(cfg.tracking.retries, cfg.tracking.retry_seconds)
    algorithm = REGISTRY[cfg.algorithm.name].factory(params)
    try:
        task = load_task(cfg)
    except (OSError, ValueError) as exc:  # a missing data file, a wrong checksum, ...
        raise ConfigError(f"task: {exc}") from None
    client, experiment_id = tracking.prepare_store(
        cfg.tracking.uri, cfg.tracking.experiment_name, cfg.tracking.artifact_location, retry
    )
    multirun = hydra_cfg.mode == RunMode.MULTIRUN
    if cfg.resume:
        run_id, run_dir = loop.find_run(client, run_dir, cfg.run_id, retry)
    else:
        if (existing := loop.read_run_id(run_dir)) is not None:
            raise ConfigError(
                f"{run_dir} already holds MLflow run {existing}: pass resume=true to continue "
                "it, or choose another hydra.run.dir"
            )
        parent = tracking.parent_run_id(Path(hydra_cfg.sweep.dir)) if multirun else None
        tags = job_tags(cfg, hydra_cfg, run_dir, tracking.git_commit(CONF_DIR.parent))
        run_id = tracking.create_run(client, experiment_id, tags, parent, as_dict(cfg), retry)
        loop.write_run_id(run_dir, run_id, cfg.tracking.uri)
    log.info("MLflow run %s (%s) -> %s", run_id, cfg.tracking.uri, run_dir)
    identity, legacy = run_identities(cfg)
    job = loop.Job(
        run_dir=run_dir,
        algorithm_name=cfg.algorithm.name,
        generations=cfg.algorithm.generations,
        fingerprint=fingerprint(identity),
        legacy_fingerprints=(fingerprint(legacy),),
        checkpoint_classes=checkpoint_classes(REGISTRY, cfg.algorithm.name, task),
        save_seconds=cfg.save_seconds,
        progress_seconds=cfg.progress_seconds,
        seed=cfg.seed,
        background_writer=background_writer(cfg),
    )
    with threadpool_limits(limits=1):
        state = loop.loop(job, algorithm, task, client, run_id, retry, resume=cfg.resume)
    hook = getattr(algorithm, "controller_artifact", None)  # optional: {file name: JSON-able}
    loop.finish(client, run_id, hook(state) if hook else {}, retry)
    return run_id


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def _hydra_main(cfg: DictConfig) -> str:
    try:
        return run(cfg)
    except ConfigError as exc:
        cli.fail(str(exc))
    except Interrupted as exc:
        log.warning("interrupted by %s: run saved and marked KILLED", exc)
        sys.exit(128 + exc.signum)
    except CheckpointError as exc:  # a truncated, foreign or corrupt checkpoint
        cli.fail(str(exc))


def main() -> None:
    """Check the command line (one line and status 2 on a bad override), then run Hydra.

    A sweep that stops early (a failed job: Hydra exits 1 after the batch; a job's one-line
    error; a signal: 128 + its number) ends its parent run FAILED or KILLED on the way out.
    """
    try:
        cli.check(sys.argv[1:], REGISTRY)
    except ConfigError as exc:
        cli.fail(str(exc))
    try:
        _hydra_main()
    except KeyboardInterrupt:
        callbacks.end_open_parent("KILLED")
        raise
    except SystemExit as exc:
        if exc.code not in (0, None):
            signalled = isinstance(exc.code, int) and exc.code > 128
            callbacks.end_open_parent("KILLED" if signalled else "FAILED")
        raise


if __name__ == "__main__":
    main()
