"""The documentation site builds with ``mkdocs build --strict`` (no broken link, no missing
picture, every docstring the API pages name is found)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.integration
def test_mkdocs_build_strict(tmp_path: Path) -> None:
    site = tmp_path / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file",
                           str(ROOT / "mkdocs.yml"), "--site-dir", str(site)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    # the pages of each kind are there: a hand-written one, a generated one, an API one
    for page in ("getting-started/index.html", "scenarios/index.html", "cli/index.html",
                 "components/motor/index.html", "api/index.html"):
        assert (site / page).is_file(), page
    api = (site / "api" / "index.html").read_text(encoding="utf-8")
    assert "run_batch" in api and "stop_time" in api  # the docstrings were read
    scenarios = (site / "scenarios" / "index.html").read_text(encoding="utf-8")
    assert "images/scenarios/closed_loop.png" in scenarios
