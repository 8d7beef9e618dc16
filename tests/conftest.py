"""Fixtures of every test folder."""

from __future__ import annotations

import logging

import pytest


@pytest.fixture(autouse=True)
def _drop_cli_log_handler():
    """``main`` installs a root stderr handler bound to this test's captured stream; remove it
    afterwards so later tests do not write to a closed stream."""
    root = logging.getLogger()
    level = root.level
    yield
    for h in [h for h in root.handlers if getattr(h, "_quadsim", False)]:
        root.removeHandler(h)
    root.setLevel(level)
