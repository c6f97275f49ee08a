"""The documentation site builds in strict mode, and every Python example in it runs.

``python -m mkdocs build --strict`` (what ``make docs`` runs) must succeed: any warning, a broken
link, a docstring mkdocstrings cannot render, a page missing from the navigation, fails it.
Every fenced ``python`` block of every page under ``docs/`` is executed, each page's blocks in
order in one namespace (one module per page, so a page reads as one script), in a temporary
working directory. A block that must not run is marked by the line ``<!-- docs: no-run -->``
directly before its fence (it renders as nothing); keep that rare. Blocks in other languages
(``sh``, ``json``, ``text``) are not run.

Needs nothing beyond the venv: mkdocs, mkdocs-material and mkdocstrings are in the lock (the
``docs`` extra); no network, no services. Not marked slow: ``make test-fast`` runs it too.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest

import eant2

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.rglob("*.md"))
NO_RUN = "<!-- docs: no-run -->"
FENCE = re.compile(r"^```python[ \t]*$")

pytestmark = pytest.mark.timeout(600)


def python_blocks(path: Path) -> list[tuple[int, str]]:
    """The page's ``python`` blocks to run: (line number of the fence, source), in order."""
    lines = path.read_text().splitlines()
    blocks: list[tuple[int, str]] = []
    i = 0
    while i < len(lines):
        if FENCE.match(lines[i]):
            start = i
            i += 1
            body: list[str] = []
            while i < len(lines) and lines[i].rstrip() != "```":
                body.append(lines[i])
                i += 1
            assert i < len(lines), f"{path.name}:{start + 1}: unclosed ```python block"
            previous = next((s.strip() for s in reversed(lines[:start]) if s.strip()), "")
            if previous != NO_RUN:
                blocks.append((start + 1, "\n".join(body) + "\n"))
        i += 1
    return blocks


def _require_mkdocs() -> None:
    if importlib.util.find_spec("mkdocs") is None:
        pytest.fail(
            "mkdocs is missing: it is in requirements/lock.txt (make .venv/.installed-stamp)"
        )


def test_the_site_builds_in_strict_mode(tmp_path: Path) -> None:
    _require_mkdocs()
    site = tmp_path / "site"
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},  # Material's banner about its future
        capture_output=True,
        text=True,
        timeout=540,
    )
    assert done.returncode == 0, done.stderr[-4000:]
    api = (site / "api" / "index.html").read_text()
    for name in eant2.__all__:  # every exported name has its entry in the reference
        assert f'id="eant2.{name}"' in api, f"API reference lacks eant2.{name}"


def test_every_page_is_in_the_navigation() -> None:
    config = (ROOT / "mkdocs.yml").read_text()
    missing = [p.name for p in PAGES if f": {p.relative_to(DOCS).as_posix()}" not in config]
    assert missing == [], f"docs pages missing from mkdocs.yml's nav: {missing}"


def test_the_pages_have_examples() -> None:
    counts = {p.name: len(python_blocks(p)) for p in PAGES}
    assert counts["index.md"] >= 1 and counts["own-task.md"] >= 5, counts


@pytest.mark.parametrize("page", [p for p in PAGES if python_blocks(p)], ids=lambda p: p.name)
@pytest.mark.slow
def test_the_examples_of_a_page_run(
    page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    # One module per page, registered while it runs: dataclasses (and pickle) look classes'
    # modules up in sys.modules, as for any script.
    page_module = types.ModuleType(f"docs_example_{page.stem.replace('-', '_')}")
    monkeypatch.setitem(sys.modules, page_module.__name__, page_module)
    for line, source in python_blocks(page):
        code = compile(source, f"{page.relative_to(ROOT)}:{line}", "exec")
        try:
            exec(code, page_module.__dict__)
        except Exception as error:  # name the block, keep the traceback
            raise AssertionError(
                f"{page.name}, the block at line {line} raised {error!r}"
            ) from error


def test_a_block_marked_no_run_is_not_run(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text(
        "Text.\n\n```python\nx = 1\n```\n\n"
        f"{NO_RUN}\n```python\nraise SystemExit\n```\n\n```sh\nmake docs\n```\n"
    )
    assert python_blocks(page) == [(3, "x = 1\n")]
