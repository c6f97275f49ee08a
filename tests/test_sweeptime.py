"""The sweep time log: segments add up across runs, a killed segment stays on file."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipelines import sweeptime

PY = sys.executable


def test_segments_accumulate_with_exit_codes_and_load(tmp_path: Path) -> None:
    log = tmp_path / "time.json"
    assert sweeptime.run(log, [PY, "-c", "import time; time.sleep(0.3)"], every=0.1) == 0
    assert sweeptime.run(log, [PY, "-c", "raise SystemExit(3)"], every=0.1) == 3
    first, second = sweeptime.read_segments(log)
    assert (first.status, first.exit_code) == (sweeptime.DONE, 0)
    assert (second.status, second.exit_code) == (sweeptime.DONE, 3)
    assert 0.3 <= first.wall_s < 5 and len(first.load_1min) >= 3
    body = json.loads(log.read_text())
    assert body["total_wall_s"] == pytest.approx(first.wall_s + second.wall_s)
    total = sweeptime.summary([first, second])
    assert total["segments"] == 2 and total["per_segment"][1]["exit_code"] == 3
    assert total["load_1min"]["min"] <= total["load_1min"]["mean"] <= total["load_1min"]["max"]


def _wait_for(predicate: object, seconds: float = 20.0) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if predicate():  # type: ignore[operator]
            return
        time.sleep(0.05)
    raise AssertionError("timed out")


def _wrapper(log: Path, code: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [PY, "-m", "pipelines.sweeptime", "--log", str(log), "--every", "0.1", "--", PY, "-c", code]
    )


def test_a_killed_segment_stays_on_file_as_running(tmp_path: Path) -> None:
    log, marker = tmp_path / "time.json", tmp_path / "started"
    wrapper = _wrapper(
        log, f"import pathlib, time; pathlib.Path({str(marker)!r}).touch(); time.sleep(60)"
    )
    try:
        _wait_for(marker.exists)
        _wait_for(lambda: sweeptime.read_segments(log)[-1].wall_s > 0.3)
        wrapper.send_signal(signal.SIGKILL)  # the session ends: this process dies too
        wrapper.wait()
    finally:
        subprocess.run(["pkill", "-f", str(marker)], check=False)  # the orphaned child
    (segment,) = sweeptime.read_segments(log)
    assert segment.status == sweeptime.RUNNING and segment.exit_code is None
    assert segment.wall_s > 0.3


def test_a_signal_reaches_the_commands_workers_too(tmp_path: Path) -> None:
    """Like Ctrl-C in a terminal: a launcher's worker processes get SIGINT as well."""
    log, ready, got = tmp_path / "time.json", tmp_path / "ready", tmp_path / "got"
    worker = (
        "import pathlib, signal, sys, time\n"
        f"got = pathlib.Path({str(got)!r})\n"
        "signal.signal(signal.SIGINT, lambda *a: (got.touch(), sys.exit(0)))\n"
        f"pathlib.Path({str(ready)!r}).touch()\n"
        "time.sleep(60)\n"
    )
    launcher = (
        "import signal, subprocess, sys\n"
        "signal.signal(signal.SIGINT, signal.SIG_IGN)  # a launcher that waits for its workers\n"
        f"sys.exit(subprocess.call([sys.executable, '-c', {worker!r}]))\n"
    )
    wrapper = _wrapper(log, launcher)
    _wait_for(ready.exists)
    os.kill(wrapper.pid, signal.SIGINT)
    assert wrapper.wait(timeout=20) == 0
    assert got.exists()
    (segment,) = sweeptime.read_segments(log)
    assert (segment.status, segment.exit_code) == (sweeptime.DONE, 0)


def test_sigterm_reaches_the_command_and_its_exit_code_is_recorded(tmp_path: Path) -> None:
    log, marker = tmp_path / "time.json", tmp_path / "started"
    code = (
        "import pathlib, signal, sys, time\n"
        "signal.signal(signal.SIGTERM, lambda *a: sys.exit(7))\n"
        f"pathlib.Path({str(marker)!r}).touch()\n"
        "time.sleep(60)\n"
    )
    wrapper = _wrapper(log, code)
    _wait_for(marker.exists)
    os.kill(wrapper.pid, signal.SIGTERM)
    assert wrapper.wait(timeout=20) == 7
    (segment,) = sweeptime.read_segments(log)
    assert (segment.status, segment.exit_code) == (sweeptime.DONE, 7)


def test_bad_input_ends_in_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SystemExit, match="is not a sweep time log"):
        sweeptime.read_segments(bad)
    with pytest.raises(SystemExit, match="no command given"):
        sweeptime.run(tmp_path / "t.json", [], every=1.0)
    with pytest.raises(SystemExit, match="cannot run"):
        sweeptime.run(tmp_path / "t.json", [str(tmp_path / "missing")], every=1.0)
    assert not (tmp_path / "t.json").exists()  # a command that never started leaves no segment
    with pytest.raises(SystemExit, match="no such log"):
        sweeptime.main(["--summary", str(tmp_path / "none.json")])
