"""Fixtures of the orchestrator tests."""

from __future__ import annotations

import logging

import pytest


@pytest.fixture(autouse=True)
def _drop_cli_log_handler():
    """``main`` installs a root stderr handler bound to the stream of the test that first
    calls it (a captured one, closed afterwards); remove it after each test so later tests
    neither write to a closed stream nor see another test's handler."""
    root = logging.getLogger()
    level = root.level
    yield
    for h in [h for h in root.handlers if getattr(h, "_quadsim", False)]:
        root.removeHandler(h)
    root.setLevel(level)
