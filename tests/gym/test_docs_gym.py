"""docs/gym.md: each executed Python block prints what the ```text block after it says."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "gym.md"
PAIRS = re.findall(r"```python\n(.*?)```\n\n(?:prints[^\n]*\n(?:[^\n]+\n)*\n)?```text\n(.*?)```",
                   DOC.read_text(encoding="utf-8"), flags=re.S)
pytestmark = pytest.mark.native


def test_the_page_has_its_examples() -> None:
    assert len(PAIRS) == 2


@pytest.mark.parametrize("code,expected", PAIRS, ids=["single", "vector"])
def test_example_prints_what_the_page_says(code: str, expected: str) -> None:
    """Exact text: the examples are seeded and the flights are bit-for-bit repeatable."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(DOC), "exec"), {"__name__": "__docs__"})
    assert out.getvalue() == expected
