"""The one use of Hydra's private API (``pipelines.cli.hydra_internals``) still does its job.

Hydra has no public API for parsing its command line or expanding a sweep as its basic sweeper
does; ``pipelines.cli`` takes both from ``hydra._internal`` in one function. A Hydra upgrade that
moves or changes them must fail here, naming that function, not as a confusing failure of every
command line.
"""

from __future__ import annotations

import hydra
import pytest
from hydra import compose, initialize_config_dir
from hydra.core.override_parser.overrides_parser import OverridesParser

from pipelines.cli import NO_JOB_FLAGS, HydraInternals, hydra_internals
from pipelines.config import CONF_DIR

BROKEN = (
    f"Hydra {hydra.__version__} changed its private API (hydra._internal) that "
    "pipelines.cli.hydra_internals uses; adapt that function"
)


@pytest.fixture(scope="module")
def internals() -> HydraInternals:
    try:
        return hydra_internals()
    except (ImportError, AttributeError) as error:
        pytest.fail(f"{BROKEN}: {type(error).__name__}: {error}")


def test_hydra_parses_its_command_line_as_the_check_expects(internals: HydraInternals) -> None:
    try:
        args = internals.parse_args(["-m", "seed=0,1", "algorithm=neat"])
        plain = internals.parse_args(["seed=3"])
    except (SystemExit, TypeError, AttributeError) as error:
        pytest.fail(f"{BROKEN}: parse_args: {type(error).__name__}: {error}")
    assert args.overrides == ["seed=0,1", "algorithm=neat"], f"{BROKEN}: overrides {args}"
    assert args.multirun is True and not plain.multirun, f"{BROKEN}: multirun {args}"
    missing = [flag for flag in NO_JOB_FLAGS if not hasattr(plain, flag)]
    assert not missing, f"{BROKEN}: the parser has no flags {missing}"
    assert not any(getattr(plain, flag) for flag in NO_JOB_FLAGS), f"{BROKEN}: defaults {plain}"
    assert internals.parse_args(["--cfg", "job"]).cfg == "job", f"{BROKEN}: --cfg"


def test_the_basic_sweeper_expands_a_sweep_as_the_check_expects(
    internals: HydraInternals,
) -> None:
    overrides = OverridesParser.create().parse_overrides(["seed=0,1", "algorithm=neat", "a=x,y"])
    try:
        batches = internals.split_sweep(overrides)
    except (TypeError, AttributeError) as error:
        pytest.fail(f"{BROKEN}: split_sweep: {type(error).__name__}: {error}")
    jobs = sorted(sorted(job) for batch in batches for job in batch)
    expected = sorted(
        sorted([f"seed={s}", "algorithm=neat", f"a={a}"]) for s in (0, 1) for a in ("x", "y")
    )
    assert len(batches) == 1 and jobs == expected, f"{BROKEN}: split_sweep gave {batches}"


def test_the_default_sweeper_is_the_one_the_check_expands(internals: HydraInternals) -> None:
    import pipelines.report.app  # noqa: F401  (stores the report's schema)

    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("report", return_hydra_config=True)
    assert cfg.hydra.sweeper._target_ == internals.basic_sweeper, (
        f"{BROKEN}: the default sweeper is {cfg.hydra.sweeper._target_}, "
        f"not {internals.basic_sweeper}"
    )
