"""tests/mutants.py, the sign-mutation tool of the component tests: which signs it flips."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mutants  # noqa: E402  (tests/mutants.py, a tool beside the tests)

SOURCE = '''
LIMIT = 1.0 - 0.5
def f(x, u):
    y = x[0] - 2.0 * u[IDX + 1]
    msg = "bad: " + str(y)
    return -y + x[1:N + 1][0]
'''


def test_it_flips_the_terms_and_leaves_indices_and_text_alone() -> None:
    found = mutants.mutants(SOURCE)
    # the '-' between the terms of y, the unary minus and the '+' of the return: nothing in the
    # module-level constant, the indices, the slice or the message
    assert [(line, old, new) for line, _, old, new in found] == [
        (4, "-", "+"), (6, "-", ""), (6, "+", "-")]
    line, col, _, _ = found[0]
    assert mutants.apply(SOURCE, found[0]).splitlines()[line - 1] == (
        "    y = x[0] + 2.0 * u[IDX + 1]")
    assert mutants.apply(SOURCE, found[1]).splitlines()[5] == "    return y + x[1:N + 1][0]"


def test_every_model_has_its_component_tests() -> None:
    root = Path(mutants.ROOT)
    for model, tests in mutants.TESTS.items():
        assert (root / "components" / f"{model}.py").exists(), model
        for t in tests:
            assert (root / "tests" / "components" / t).exists(), t
