"""components/native/qs_base.h against the Python it mirrors, value by value: Python's float
``%``, ``frames.wrap``, ``min``/``max`` (signed zeros included) and ``repr(float)`` (the
messages), on seeded random and edge-case doubles. Equality is exact (``float.hex``)."""

from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pytest

from quadsim.components.frames import wrap
from quadsim.fmus.native import NATIVE_SRC

pytestmark = pytest.mark.native

PROGRAM = r"""
#include <stdio.h>
#include <stdlib.h>
#include "qs_base.h"

int main(void)
{
    char a_text[64], b_text[64], buf[64];
    while (scanf("%63s %63s", a_text, b_text) == 2) {
        double a = strtod(a_text, NULL), b = strtod(b_text, NULL);
        qs_format_double(buf, sizeof buf, a);
        printf("%a %a %a %a %s\n", qs_pymod(a, b), qs_wrap(a), qs_pymin(a, b), qs_pymax(a, b),
               buf);
    }
    return 0;
}
"""


@pytest.fixture(scope="module")
def base_program(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("qs_base")
    (tmp / "main.c").write_text(PROGRAM)
    cc = shutil.which("cc") or shutil.which("gcc")
    exe = tmp / "main"
    proc = subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I",
                           str(NATIVE_SRC), str(tmp / "main.c"), "-o", str(exe), "-lm"],
                          check=False, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def _values():
    rng = np.random.default_rng(5)
    pi = math.pi
    edge = [0.0, -0.0, pi, -pi, 2 * pi, -2 * pi, 3 * pi, -3 * pi, pi * (1 + 2**-52),
            math.nextafter(pi, 0.0), math.nextafter(-pi, 0.0), 1e-300, -1e-300, 1e300, 1.5,
            100.0, 1e16, 1e15, 123456789.0, 0.0001, 1e-05, 0.1, 1 / 3, 2.5e-7, -7.25]
    a = edge + list(rng.uniform(-20.0, 20.0, 1500)) + list(rng.normal(0.0, 1e6, 300)) + \
        list(np.exp(rng.uniform(-700, 700, 300)) * rng.choice([-1, 1], 300))
    b = list(rng.choice([2 * pi, -2 * pi, 0.5, 3.0, -7.0, 1e-3], len(a)))
    b[:4] = [0.0, 0.0, 2 * pi, 2 * pi]  # min/max with the signed zeros
    return [float(x) for x in a], [float(x) for x in b]


def test_qs_base_matches_python(base_program):
    a, b = _values()
    text = "\n".join(f"{x!r} {y!r}" for x, y in zip(a, b)) + "\n"
    proc = subprocess.run([str(base_program)], input=text, check=True, capture_output=True,
                          text=True)
    lines = proc.stdout.splitlines()
    assert len(lines) == len(a)
    for x, y, line in zip(a, b, lines):
        mod, wrapped, lo, hi, formatted = line.split(" ")
        expected_mod = x % y if y != 0.0 else None
        if expected_mod is not None:
            assert float.fromhex(mod).hex() == expected_mod.hex(), (x, y)
        assert float.fromhex(wrapped).hex() == wrap(x).hex(), x
        assert float.fromhex(lo).hex() == min(x, y).hex(), (x, y)
        assert float.fromhex(hi).hex() == max(x, y).hex(), (x, y)
        assert formatted == repr(x)
