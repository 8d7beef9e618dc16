"""No long functions in the shipped code: a body (its docstring aside) of at most 100 lines,
and at most 80 in ``orchestrator/cosim/`` (the master's loop and algorithms, read most often).

A function that grows past these is two functions; the limits are counted on the source
lines from the first statement after the docstring to the last line of the body, comments
and blank lines included, so they are what a reader scrolls through.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ("components", "fmus", "orchestrator", "analysis", "quadsim")
LIMIT = 100
#: folder -> its tighter limit
LIMITS = {"orchestrator/cosim": 80}


def _body_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    body = node.body
    first = body[0]
    if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
            and isinstance(first.value.value, str)):
        body = body[1:]
    if not body:
        return 0
    return body[-1].end_lineno - body[0].lineno + 1  # type: ignore[operator]


def _limit(path: Path) -> int:
    rel = path.relative_to(ROOT).as_posix()
    return min([LIMIT, *(n for folder, n in LIMITS.items() if rel.startswith(folder + "/"))])


def long_functions() -> list[str]:
    found = []
    for folder in SHIPPED:
        for path in sorted((ROOT / folder).rglob("*.py")):
            limit = _limit(path)
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    n = _body_lines(node)
                    if n > limit:
                        found.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}: "
                                     f"{n} lines (limit {limit})")
    return found


def test_no_function_body_over_the_limit() -> None:
    assert long_functions() == []


def test_the_count_sees_a_long_function(tmp_path) -> None:
    # the counter itself: a 101-line body is found, a 100-line one and its docstring are not
    src = "def f():\n    '''doc\n    more'''\n" + "    x = 1\n" * 101
    node = ast.parse(src).body[0]
    assert _body_lines(node) == 101  # type: ignore[arg-type]
    node = ast.parse(src.replace("    x = 1\n", "", 1)).body[0]
    assert _body_lines(node) == 100  # type: ignore[arg-type]
