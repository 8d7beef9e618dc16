"""The project's random generator (components/noise.py): known answers, the logarithm, the
normal's statistics, state copies. The C twin (qs_noise.h) is checked against the same numbers
in tests/native/test_twins_motor_sensor_controller.py."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

from quadsim.components.noise import NoiseGenerator, qs_log, splitmix64_seed


def test_splitmix64_known_answer() -> None:
    """SplitMix64 from seed 0: 0xE220A8397B1DCDAF is its published first output (the
    reference splitmix64.c of Vigna); the other three computed once by this module."""
    assert splitmix64_seed(0) == (0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F,
                                  0xF88BB8A8724C81EC)
    assert splitmix64_seed(2**64) == splitmix64_seed(0)  # seeds are taken mod 2^64


#: first outputs, computed once with this module and reproduced by the C header
#: (tests/native/test_twins_motor_sensor_controller.py::test_noise_generator_c_equals_python)
KNOWN_U64_SEED0 = (0x99EC5F36CB75F2B4, 0xBF6E1F784956452A, 0x1A5F849D4933E6E0,
                   0x6AA594F1262D2D2C)
KNOWN_NORMALS = {
    1: (1.884396104787977, 0.18978089448693036, 1.302090250702661, -1.9094343319583578,
        0.43832091511541, -0.7923272422638171),
    6: (-0.9457456414838284, -0.9897562810267359, 0.9647056374669378, 0.7042266625361026,
        0.26767218895528666, -0.9700174735277812),
    2**64 - 1: (0.33891515568206826, 1.513336274972966, 0.04935886182127198,
                1.6752022517644154, 0.4756069443760676, 1.6395619885679755),
}


def test_known_answers() -> None:
    """Pinned bit for bit (exact equality: every step is integer or correctly rounded)."""
    g = NoiseGenerator(0)
    assert tuple(g.next_u64() for _ in range(4)) == KNOWN_U64_SEED0
    g = NoiseGenerator(3)
    assert [g.uniform() for _ in range(3)] == [0.690638295117788, 0.6405810067354607,
                                               0.21826237328256315]
    for seed, values in KNOWN_NORMALS.items():
        g = NoiseGenerator(seed)
        assert tuple(g.normal() for _ in range(6)) == values, seed
        g = NoiseGenerator(seed)
        assert tuple(g.normals(6)) == values, seed


def test_qs_log_within_two_ulp() -> None:
    """qs_log (+ - * / only) against libm's log over (0, 1) and wider: at most 2 ulp
    (measured maximum 2.0 ulp over these 120 000 arguments; libm's own error is < 1 ulp)."""
    rng = np.random.default_rng(11)
    xs = np.concatenate([rng.random(100_000), 2.0 ** rng.uniform(-1000, 1000, 20_000)])
    worst = max(abs(qs_log(float(x)) - math.log(float(x))) / math.ulp(math.log(float(x)))
                for x in xs if x > 0.0 and x != 1.0)
    assert worst <= 2.0
    assert qs_log(1.0) == 0.0
    assert qs_log(2.0) == pytest.approx(math.log(2.0), rel=2e-16)


N_STAT = 400_000


@pytest.fixture(scope="module")
def draws() -> np.ndarray:
    return np.array(NoiseGenerator(12345).normals(N_STAT))


def test_normal_moments(draws: np.ndarray) -> None:
    """Mean 0 and variance 1 within 5 standard errors (1/sqrt(N) and sqrt(2/N)); third
    moment 0 within 5*sqrt(15/N), fourth 3 within 5*sqrt(96/N) (the moments' variances for a
    normal). Failure probability of each bound about 6e-7 for a correct generator."""
    n = len(draws)
    assert abs(draws.mean()) < 5.0 / math.sqrt(n)
    assert abs(draws.var() - 1.0) < 5.0 * math.sqrt(2.0 / n)
    assert abs(np.mean(draws ** 3)) < 5.0 * math.sqrt(15.0 / n)
    assert abs(np.mean(draws ** 4) - 3.0) < 5.0 * math.sqrt(96.0 / n)


def test_normal_distribution(draws: np.ndarray) -> None:
    """Kolmogorov-Smirnov distance to the normal CDF below 1.63/sqrt(N) (the 1% critical
    value), and tail fractions P(|z| > 2), P(|z| > 3) within 5 binomial standard errors."""
    n = len(draws)
    z = np.sort(draws)
    cdf = 0.5 * (1.0 + np.vectorize(math.erf)(z / math.sqrt(2.0)))
    k = np.arange(1, n + 1)
    d = max(np.max(k / n - cdf), np.max(cdf - (k - 1) / n))
    assert d < 1.63 / math.sqrt(n)
    for a in (2.0, 3.0):
        p = math.erfc(a / math.sqrt(2.0))
        frac = float(np.mean(np.abs(draws) > a))
        assert abs(frac - p) < 5.0 * math.sqrt(p * (1.0 - p) / n), a


def test_channels_are_independent() -> None:
    """Adjacent seeds (the IMU's channels 1..6) give uncorrelated streams: sample correlation
    within 5/sqrt(N) of 0."""
    n = 100_000
    a = np.array(NoiseGenerator(1).normals(n))
    b = np.array(NoiseGenerator(2).normals(n))
    assert abs(np.corrcoef(a, b)[0, 1]) < 5.0 / math.sqrt(n)
    # and successive values of one stream (the polar pair shares u and v's s)
    assert abs(np.corrcoef(a[:-1], a[1:])[0, 1]) < 5.0 / math.sqrt(n)


def test_copy_and_pickle_continue_the_stream() -> None:
    """A deep copy or a pickle round trip, taken mid-block, continues with the same numbers."""
    g = NoiseGenerator(9)
    g.normals(37)  # odd and mid-block
    c = copy.deepcopy(g)
    p = pickle.loads(pickle.dumps(g))
    rest = g.normals(100)
    assert c.normals(100) == rest
    assert p.normals(100) == rest
