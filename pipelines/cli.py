"""The command-line check that runs before Hydra: every job composes and validates, or one line.

DESIGN.md, "Command-line contract": a bad override exits with status 2 and one line on stderr
naming the key and what is allowed. Hydra itself prints a traceback wall and exits 1, and in a
sweep it would fail only after the sweep callback has opened the store and the parent run. So
``check`` composes the config of every job the command line describes (a multirun's sweep of the
command line and of ``hydra.sweeper.params``, expanded like Hydra's basic sweeper) with Hydra's
compose API and validates it (``pipelines.config.validate``) before anything is created.
"""

from __future__ import annotations

import dataclasses
import sys
import typing
from typing import Any, NoReturn

from hydra import compose, initialize_config_dir
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra._internal.utils import get_args_parser
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException, MissingConfigException
from omegaconf import DictConfig
from omegaconf.errors import (
    ConfigAttributeError,
    ConfigKeyError,
    OmegaConfBaseException,
    ValidationError,
)

from eant2.protocol import Registry
from pipelines.config import CONF_DIR, ConfigError, available_algorithms, validate


def fail(message: str) -> NoReturn:
    """Print ``error: <message>`` (one line) on stderr and exit with status 2."""
    line = " ".join(message.split())
    print(f"error: {line}", file=sys.stderr)
    sys.exit(2)


def _allowed_keys(object_type: Any) -> str:
    if dataclasses.is_dataclass(object_type):
        return ", ".join(f.name for f in dataclasses.fields(object_type))
    return "see `python -m pipelines.run --cfg job`"


def _expected_type(object_type: Any, key: str) -> str | None:
    if not dataclasses.is_dataclass(object_type):
        return None
    hint = typing.get_type_hints(object_type).get(key.rsplit(".", 1)[-1])
    return getattr(hint, "__name__", None) if hint is not None else None


def describe(exc: BaseException, overrides: list[str], registry: Registry) -> str:
    """One line for a composition error: the key, the bad value, what is allowed."""
    if isinstance(exc, MissingConfigException) and exc.missing_cfg_file:
        group, _, choice = exc.missing_cfg_file.rpartition("/")
        group = group.removeprefix("schema/")
        options = list(exc.options or [])
        if group == "algorithm":  # a yaml without a registered algorithm cannot run
            options = [o for o in options if o in registry] or available_algorithms(registry)
        return f"{group}={choice}: no such {group}; allowed: {', '.join(options)}"
    cause = exc.__cause__
    if isinstance(cause, ConfigKeyError | ConfigAttributeError) and cause.full_key:
        return f"{cause.full_key}: unknown key; allowed: {_allowed_keys(cause.object_type)}"
    if isinstance(cause, ValidationError) and cause.full_key:
        given = next((o for o in overrides if o.lstrip("+~").startswith(f"{cause.full_key}=")), "")
        value = given.split("=", 1)[1] if given else "?"
        expected = _expected_type(cause.object_type, cause.full_key)
        hint = f"; expected {expected}" if expected else ""
        first = str(cause.msg).strip().splitlines()[0]
        return f"{cause.full_key}={value}: {first}{hint}"
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _compose(overrides: list[str], registry: Registry) -> DictConfig:
    try:
        return compose("config", overrides=overrides, return_hydra_config=True)
    except (HydraException, OmegaConfBaseException) as exc:
        raise ConfigError(describe(exc, overrides, registry)) from None


def _jobs(overrides: list[str], multirun: bool, registry: Registry) -> list[list[str]]:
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
    base = _compose(fixed, registry)
    if base.hydra.sweeper._target_ != "hydra._internal.core_plugins.basic_sweeper.BasicSweeper":
        return [fixed]  # another sweeper chooses its own jobs: check the fixed part only
    params = base.hydra.sweeper.get("params") or {}
    lines = [f"{k}={v}" for k, v in params.items()] + list(overrides)
    try:
        (batch,) = BasicSweeper.split_arguments(parser.parse_overrides(lines), None)
    except HydraException as exc:
        raise ConfigError(describe(exc, lines, registry)) from None
    return [list(job) for job in batch]


def check(argv: list[str], registry: Registry) -> int:
    """Compose and validate every job of ``argv``; returns how many. ``ConfigError`` if bad.

    Flags that do not run jobs (``--help``, ``--cfg``, ``--info``, ...) and other config
    directories or names are left to Hydra.
    """
    args = get_args_parser().parse_args(argv)
    if (
        args.help
        or args.hydra_help
        or args.cfg
        or args.info
        or args.shell_completion
        or args.config_path
        or args.config_name
        or args.config_dir
        or args.experimental_rerun
    ):
        return 0
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(str(CONF_DIR), version_base="1.3", job_name="check"):
            jobs = _jobs(list(args.overrides), bool(args.multirun), registry)
            for overrides in jobs:
                cfg = _compose(overrides, registry)
                try:
                    validate(cfg, registry)
                except OmegaConfBaseException as exc:  # e.g. an interpolation that fails
                    raise ConfigError(describe(exc, overrides, registry)) from None
    finally:
        GlobalHydra.instance().clear()
    return len(jobs)
