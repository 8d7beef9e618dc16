"""The noise generator's logarithm to its last terms (the project's random generator,
components/noise.py): qs_log within 2 ulp of the true logarithm where the high-order terms of
its series count most, at the ends of the reduced interval [sqrt(1/2), sqrt(2)).

A flipped sign in the z^17 .. z^23 terms moves the result by 5 to 500 ulp there
(``tests/mutants.py noise`` checks it)."""

from __future__ import annotations

import math

import numpy as np

from quadsim.components.noise import qs_log

SEED = 20171201


def test_log_at_the_ends_of_the_reduced_interval() -> None:
    rng = np.random.default_rng(SEED)
    lo, hi = math.sqrt(0.5), math.sqrt(2.0)
    xs = np.concatenate([lo + rng.uniform(0.0, 1e-3, 2000), hi - rng.uniform(1e-12, 1e-3, 2000)])
    for x in xs:
        x = float(x)
        want = math.log(x)
        # 2 ulp of the result: the accuracy qs_log states (math.log is correctly rounded to
        # within 1 ulp on glibc)
        assert abs(qs_log(x) - want) <= 2.0 * math.ulp(want), x
