"""The command-line check that runs before Hydra: every job composes and validates, or one line.

docs/design.md, "Configuration and the command line": a bad override exits with status 2 and one
line on stderr naming the key and what is allowed. Hydra itself prints a traceback wall and exits 1,
and in a sweep it would fail only after the sweep callback has opened the store and the parent run.
So ``check`` composes the config of every job the command line describes (a multirun's sweep of the
command line and of ``hydra.sweeper.params``, expanded like Hydra's basic sweeper) with Hydra's
compose API and validates it before anything is created: one path for every entry point (``check``
for ``pipelines.run``, ``check_command`` with ``pipelines.report.app.settings`` for the report).

Hydra has no public API for two things this needs: parsing its own command line, and expanding a
sweep as its basic sweeper does. Both come from ``hydra._internal`` in ``hydra_internals`` only;
``tests/test_cli.py`` fails with a message naming that function when a Hydra upgrade changes them.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import typing
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override
from hydra.errors import HydraException, MissingConfigException
from omegaconf import DictConfig
from omegaconf.errors import (
    ConfigAttributeError,
    ConfigKeyError,
    OmegaConfBaseException,
    ValidationError,
)

from eant2.executors import ExecutionParams
from eant2.protocol import Registry
from pipelines.config import CONF_DIR, ConfigError, available_algorithms, validate

#: Checks a composed config beyond its schema; raises ``ValueError`` (or ``ConfigError``) naming
#: the bad value. Its return value is not used.
Validator = Callable[[DictConfig], object]
#: Hydra's flags that run no job: the check leaves these command lines to Hydra.
NO_JOB_FLAGS = (
    "help",
    "hydra_help",
    "cfg",
    "info",
    "shell_completion",
    "config_path",
    "config_name",
    "config_dir",
    "experimental_rerun",
)


@dataclasses.dataclass(frozen=True)
class HydraInternals:
    """What the check takes from Hydra's private API (see ``hydra_internals``).

    ``parse_args(argv)``: Hydra's own command-line parser (``overrides``, ``multirun`` and the
    ``NO_JOB_FLAGS``); ``split_sweep(overrides)``: the basic sweeper's expansion of parsed
    overrides into batches of jobs (lists of ``key=value``); ``basic_sweeper``: the
    ``hydra.sweeper._target_`` of that sweeper.
    """

    parse_args: Callable[[Sequence[str]], argparse.Namespace]
    split_sweep: Callable[[list[Override]], list[list[list[str]]]]
    basic_sweeper: str


def hydra_internals() -> HydraInternals:
    """The one place that touches ``hydra._internal`` (tested by ``tests/test_cli.py``)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra._internal.utils import get_args_parser

    return HydraInternals(
        parse_args=lambda argv: get_args_parser().parse_args(list(argv)),
        split_sweep=lambda overrides: BasicSweeper.split_arguments(overrides, None),
        basic_sweeper=f"{BasicSweeper.__module__}.{BasicSweeper.__qualname__}",
    )


def fail(message: str) -> NoReturn:
    """Print ``error: <message>`` (one line) on stderr and exit with status 2."""
    line = " ".join(message.split())
    print(f"error: {line}", file=sys.stderr)
    sys.exit(2)


def _allowed_keys(object_type: Any) -> str:
    if dataclasses.is_dataclass(object_type):
        return ", ".join(f.name for f in dataclasses.fields(object_type))
    return "print the composed config with --cfg job"


def _expected_type(object_type: Any, key: str) -> str | None:
    if not dataclasses.is_dataclass(object_type):
        return None
    hint = typing.get_type_hints(object_type).get(key.rsplit(".", 1)[-1])
    return getattr(hint, "__name__", None) if hint is not None else None


def describe(exc: BaseException, overrides: list[str], registry: Registry | None = None) -> str:
    """One line for a composition error: the key, the bad value, what is allowed (``registry``:
    the algorithms a run may choose, if the config has an ``algorithm`` group)."""
    if isinstance(exc, MissingConfigException) and exc.missing_cfg_file:
        group, _, choice = exc.missing_cfg_file.rpartition("/")
        group = group.removeprefix("schema/")
        options = list(exc.options or [])
        if group == "algorithm" and registry is not None:  # a yaml without a registered one
            options = [o for o in options if o in registry] or available_algorithms(registry)
        return f"{group}={choice}: no such {group}; allowed: {', '.join(options)}"
    cause = exc.__cause__
    if isinstance(cause, ConfigKeyError | ConfigAttributeError) and cause.full_key:
        allowed = _allowed_keys(cause.object_type)
        return f"{cause.full_key}: unknown key; allowed: {allowed}{_moved(cause.full_key)}"
    if isinstance(cause, ValidationError) and cause.full_key:
        given = next((o for o in overrides if o.lstrip("+~").startswith(f"{cause.full_key}=")), "")
        value = given.split("=", 1)[1] if given else "?"
        expected = _expected_type(cause.object_type, cause.full_key)
        hint = f"; expected {expected}" if expected else ""
        first = str(cause.msg).strip().splitlines()[0]
        return f"{cause.full_key}={value}: {first}{hint}"
    return _first_line(exc)


def _moved(key: str) -> str:
    """Where an execution setting given as the algorithm's (as it once was) belongs now."""
    group, _, name = key.partition(".")
    if group == "algorithm" and name in {f.name for f in dataclasses.fields(ExecutionParams)}:
        return f"; where the jobs run is not the algorithm's: execution.{name}"
    return ""


def _compose(config_name: str, overrides: list[str], registry: Registry | None) -> DictConfig:
    try:
        return compose(config_name, overrides=overrides, return_hydra_config=True)
    except (HydraException, OmegaConfBaseException) as exc:
        raise ConfigError(describe(exc, overrides, registry)) from None


def _jobs(
    config_name: str,
    overrides: list[str],
    multirun: bool,
    registry: Registry | None,
    hydra: HydraInternals,
) -> list[list[str]]:
    """The override lists of every job (one job without ``-m``)."""
    parser = OverridesParser.create()
    for line in overrides:
        try:
            parser.parse_override(line)
        except HydraException as exc:
            raise ConfigError(f"{line}: {describe(exc, overrides, registry)}") from None
    parsed = parser.parse_overrides(overrides)
    sweeps = [str(o.input_line) for o in parsed if o.is_sweep_override()]
    if not multirun:
        if sweeps:
            raise ConfigError(f"{sweeps[0]} is a sweep: add -m (--multirun) to run every value")
        return [overrides]
    fixed = [str(o.input_line) for o in parsed if not o.is_sweep_override()]
    base = _compose(config_name, fixed, registry)
    if base.hydra.sweeper._target_ != hydra.basic_sweeper:
        return [fixed]  # another sweeper chooses its own jobs: check the fixed part only
    params = base.hydra.sweeper.get("params") or {}
    lines = [f"{k}={v}" for k, v in params.items()] + list(overrides)
    try:
        (batch,) = hydra.split_sweep(parser.parse_overrides(lines))
    except HydraException as exc:
        raise ConfigError(describe(exc, lines, registry)) from None
    return [list(job) for job in batch]


def check(argv: list[str], registry: Registry) -> int:
    """``check_command`` for ``pipelines.run``: ``conf/config.yaml``, ``config.validate``."""
    return check_command(argv, "config", lambda cfg: validate(cfg, registry), registry)


def check_command(
    argv: list[str],
    config_name: str,
    validator: Validator,
    registry: Registry | None = None,
) -> int:
    """Compose every job of ``argv`` from ``conf/<config_name>.yaml`` and check it with
    ``validator``;
    returns how many jobs; ``ConfigError`` (one line) if one is bad.

    ``registry``: the algorithms ``algorithm=`` may name (for the error message). Flags that run
    no job (``NO_JOB_FLAGS``: ``--help``, ``--cfg``, ``--info``, other config directories or
    names, ...) are left to Hydra.
    """
    hydra = hydra_internals()
    args = hydra.parse_args(argv)
    if any(getattr(args, flag) for flag in NO_JOB_FLAGS):
        return 0
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(str(CONF_DIR), version_base="1.3", job_name="check"):
            jobs = _jobs(config_name, list(args.overrides), bool(args.multirun), registry, hydra)
            for overrides in jobs:
                cfg = _compose(config_name, overrides, registry)
                try:
                    validator(cfg)
                except OmegaConfBaseException as exc:  # e.g. an interpolation that fails
                    raise ConfigError(describe(exc, overrides, registry)) from None
                except ValueError as exc:  # ConfigError, or a settings class's own check
                    raise ConfigError(_first_line(exc)) from None
    finally:
        GlobalHydra.instance().clear()
    return len(jobs)


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__
