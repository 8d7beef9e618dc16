"""Sign mutants of the component models: does a component test catch every flipped term?

Not a test module (pytest does not collect it): a tool for the component tests' authors. For each
``+``/``-`` between two terms and each unary minus inside a function of a model in
``components/``, it writes the model with that one sign flipped (or the minus dropped), runs the
model's component tests with ``-x`` and reports the mutants no test killed. Index arithmetic and
the joining of message text are no terms and are left alone. The file is restored
after every mutant, also when interrupted.

    python tests/mutants.py controller plant        # the models to mutate (default: all)
    python tests/mutants.py controller --lines 380-400

A surviving mutant is either a gap in the tests (add a test that asserts the term's effect) or a
sign that cannot matter (e.g. in an error message's arithmetic): the report says where it is.
"""

from __future__ import annotations

import argparse
import ast
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the component tests that cover each model
TESTS = {
    "battery": ["test_battery.py", "test_battery_faults.py"],
    "controller": ["test_controller.py", "test_controller_terms.py"],
    "frames": ["test_frames.py"],
    "mixer": ["test_mixer.py"],
    "motor": ["test_motor.py", "test_motor_exact.py", "test_motor_terms.py"],
    "noise": ["test_noise.py", "test_noise_terms.py"],
    "pilot": ["test_pilot.py"],
    "plant": ["test_plant.py", "test_plant_terms.py"],
    "sensor": ["test_sensor.py", "test_sensor_faults.py", "test_sensor_terms.py"],
    "wind": ["test_wind.py"],
}

#: lines (or a line and the column of one sign) whose sign mutants cannot change what the
#: model computes, and why
EQUIVALENT = {
    "r = (a + math.pi) % TWO_PI - math.pi":
        "wrap: a - pi and a + pi differ by one turn, which the modulo removes; and a result "
        "shifted by 2 pi is brought back by the r >= pi branch",
    "d[D_K] = -1.0":
        "controller.initial_discrete: reset() overwrites the sample count before any use",
    # motor._Linear.whole: in each regime one of the two products is 0 (interior: the held
    # voltage vf is 0; fixed voltage: the command's coefficients s00, s10, s20 are 0)
    "iss = s00 * wc + s01 * vf": "motor: one of the two terms is 0 in either regime",
    "wss = s10 * wc + s11 * vf": "motor: one of the two terms is 0 in either regime",
    "ess = s20 * wc + s21 * vf": "motor: one of the two terms is 0 in either regime",
    # noise.qs_log's series: the last two signs move log(m) by at most 0.3 ulp (|z| < 0.172):
    # below the 2 ulp the function states, not a term a test can tell
    ("_C15 + w * (_C17 + w * (_C19 + w * (_C21 + w * _C23))))))))))", 37):
        "noise: the z^21 term, below the stated accuracy",
    ("_C15 + w * (_C17 + w * (_C19 + w * (_C21 + w * _C23))))))))))", 49):
        "noise: the z^23 term, below the stated accuracy",
    ("x = xn if xn is not None else self.rk4_substeps(t + j * hs, x, d, u, 1, hs)", 62):
        "motor: the sub-step's start time, which the motor's equations (autonomous) never read",
}


def mutants(source: str) -> list[tuple[int, int, str, str]]:
    """(line, column, old, new) of every sign mutant inside a function body: the operator of a
    binary ``+``/``-`` swapped, a unary minus dropped."""
    out = []
    lines = source.splitlines()
    tree = ast.parse(source)
    skip = _not_terms(tree)
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if id(node) in skip:
                continue
            if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub)):
                op = "+" if isinstance(node.op, ast.Add) else "-"
                where = _operator_position(lines, node, op)
                if where:
                    out.append((*where, op, "-" if op == "+" else "+"))
            elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
                out.append((node.lineno, node.col_offset, "-", ""))
    return sorted(set(out))


def _not_terms(tree: ast.AST) -> set[int]:
    """Nodes that are no term of an equation: index arithmetic (``u[IWX + 1]``, slices) and
    the joining of message text (``f"{name}: " + text``)."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Subscript):
            skip.update(id(n) for n in ast.walk(node.slice))
        elif isinstance(node, ast.BinOp) and any(
                isinstance(o, ast.JoinedStr) or (isinstance(o, ast.Constant)
                                                 and isinstance(o.value, str))
                for o in (node.left, node.right)):
            skip.add(id(node))
    return skip


def _operator_position(lines, node, op):
    """Line and column of ``node``'s operator: the first ``op`` after its left operand."""
    line, col = node.left.end_lineno, node.left.end_col_offset
    while line <= node.right.lineno:
        text = lines[line - 1]
        stop = node.right.col_offset if line == node.right.lineno else len(text)
        i = text.find(op, col, stop)
        if i >= 0:
            return line, i
        line, col = line + 1, 0
    return None


def apply(source: str, mutant: tuple[int, int, str, str]) -> str:
    line, col, old, new = mutant
    lines = source.splitlines(keepends=True)
    text = lines[line - 1]
    assert text[col] == old, (line, col, text)
    lines[line - 1] = text[:col] + new + text[col + 1:]
    return "".join(lines)


def killed(model: str) -> bool:
    tests = [str(ROOT / "tests" / "components" / t) for t in TESTS[model]]
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
    try:
        run = subprocess.run(cmd, cwd=ROOT, capture_output=True, timeout=600)
    except subprocess.TimeoutExpired:
        return True  # a mutant that makes the tests hang is found
    return run.returncode != 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="*", default=sorted(TESTS))
    ap.add_argument("--lines", help="only mutants on these lines, e.g. 380-400")
    args = ap.parse_args(argv)
    # SIGTERM unwinds like Ctrl-C, so the finally below puts the model back
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    lo, hi = map(int, args.lines.split("-")) if args.lines else (0, 10**9)
    survivors = 0
    for model in args.models:
        path = ROOT / "components" / f"{model}.py"
        source = path.read_text()
        lines = source.splitlines()
        todo = [m for m in mutants(source) if lo <= m[0] <= hi
                and lines[m[0] - 1].strip() not in EQUIVALENT
                and (lines[m[0] - 1].strip(), m[1]) not in EQUIVALENT]
        print(f"{model}: {len(todo)} mutants", flush=True)
        try:
            for m in todo:
                path.write_text(apply(source, m))
                if not killed(model):
                    survivors += 1
                    code = source.splitlines()[m[0] - 1].strip()
                    print(f"  SURVIVED {path.name}:{m[0]}:{m[1]} '{m[2]}'->'{m[3]}': {code}",
                          flush=True)
        finally:
            path.write_text(source)
    print(f"{survivors} mutants survived")
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
