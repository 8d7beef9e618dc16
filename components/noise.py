"""The project's random generator: the same numbers from the same seed in Python and in C.

The IMU's noise (thesis section 3.1, Simulink's "Random Number": Gaussian, a seed per channel) must
be reproducible by the Python model and by its C twin (``components/native/qs_noise.h``), so the
generator is defined here, operation by operation, instead of taken from a library:

1. Seeding, SplitMix64 (Steele, Lea and Flood 2014): from the 64-bit seed ``s``, four outputs
   ``z = (s += 0x9E3779B97F4A7C15); z = (z ^ z>>30)*0xBF58476D1CE4E5B9;
   z = (z ^ z>>27)*0x94D049BB133111EB; z ^ z>>31`` (all mod 2^64) are the state of
2. xoshiro256** (Blackman and Vigna 2018), one 64-bit integer per call:
   ``rotl(s1*5, 7)*9``, then the state update ``t = s1<<17; s2 ^= s0; s3 ^= s1; s1 ^= s2;
   s0 ^= s3; s2 ^= t; s3 = rotl(s3, 45)``.
3. Uniform on [0, 1): ``(x >> 11) * 2^-53`` (exact).
4. Standard normal, Marsaglia's polar method: ``u = 2*U1 - 1``, ``v = 2*U2 - 1`` (exact),
   ``s = u*u + v*v``; the pair is rejected, and two new uniforms drawn, while ``s >= 1`` or
   ``s == 0``; then ``f = sqrt((-2*log(s))/s)`` and the normals are ``u*f`` then ``v*f`` (the
   second one is kept for the next call).
5. ``log`` is :func:`qs_log`, written with ``+ - * /`` and ``frexp`` only (a platform's libm
   ``log`` is not correctly rounded and differs between libraries; ``sqrt`` and the four
   operations are exactly rounded by IEEE 754, so every step above gives the same bits on any
   IEEE double platform, in Python and in C compiled without floating-point contraction).

Every step is integer arithmetic or a correctly rounded double operation in a fixed order, so
the C version gives identical doubles (tests/native/test_twins_motor_sensor_controller.py checks the first outputs
of several seeds against it, and tests/components/test_noise.py pins known answers and the
statistics).

The Python generator draws normals in blocks of :data:`BLOCK` (one Python loop per block).
"""

from __future__ import annotations

import math

__all__ = ["BLOCK", "MASK64", "NoiseGenerator", "qs_log", "splitmix64_seed"]

MASK64 = 0xFFFFFFFFFFFFFFFF
GOLDEN = 0x9E3779B97F4A7C15       # SplitMix64 increment
MIX1 = 0xBF58476D1CE4E5B9
MIX2 = 0x94D049BB133111EB
TWO_M53 = 1.0 / 9007199254740992.0  # 2^-53, exact
BLOCK = 64                         # normals drawn per refill of the Python buffer

# qs_log constants: ln 2 split so that e*LN2_HI is exact for |e| < 2^11 (fdlibm's split)
LN2_HI = 6.93147180369123816490e-01
LN2_LO = 1.90821492927058770002e-10
SQRT_HALF = 0.70710678118654752440
# 1/(2k+1), k = 1..11, each a correctly rounded division (the C header computes the same)
_C = tuple(1.0 / (2 * k + 1) for k in range(1, 12))
(_C3, _C5, _C7, _C9, _C11, _C13, _C15, _C17, _C19, _C21, _C23) = _C


def splitmix64_seed(seed: int) -> tuple[int, int, int, int]:
    """The xoshiro256** state of ``seed`` (taken mod 2^64): four SplitMix64 outputs."""
    s = int(seed) & MASK64
    out = []
    for _ in range(4):
        s = (s + GOLDEN) & MASK64
        z = s
        z = ((z ^ (z >> 30)) * MIX1) & MASK64
        z = ((z ^ (z >> 27)) * MIX2) & MASK64
        out.append(z ^ (z >> 31))
    return out[0], out[1], out[2], out[3]


def qs_log(x: float) -> float:
    """Natural logarithm of a positive normal double, written with ``+ - * /`` only (module
    docstring, item 5); within 2 ulp of the true value.

    ``x = m*2^e`` with ``m`` in [sqrt(1/2), sqrt(2)); ``log(m) = 2*atanh(z)``,
    ``z = (m - 1)/(m + 1)`` (``|z| < 0.172``), summed as ``2z + z*(z^2*P(z^2))`` with the
    Taylor coefficients 1/3 .. 1/23 (truncation below 1e-19 relative); then
    ``e*LN2_HI + (e*LN2_LO + log(m))``.
    """
    m, e = math.frexp(x)
    if m < SQRT_HALF:
        m = m * 2.0
        e -= 1
    f = m - 1.0
    z = f / (m + 1.0)
    w = z * z
    p = w * (_C3 + w * (_C5 + w * (_C7 + w * (_C9 + w * (_C11 + w * (_C13 + w * (
        _C15 + w * (_C17 + w * (_C19 + w * (_C21 + w * _C23))))))))))
    r = 2.0 * z + 2.0 * (z * p)
    fe = float(e)
    return fe * LN2_HI + (fe * LN2_LO + r)


class NoiseGenerator:
    """xoshiro256** seeded by SplitMix64, with uniform and polar-method normal deviates
    (module docstring). Copyable with :func:`copy.deepcopy` (plain attributes only).

    Parameters
    ----------
    seed : int
        any integer (taken mod 2^64)
    """

    __slots__ = ("_buf", "s0", "s1", "s2", "s3")

    def __init__(self, seed: int) -> None:
        self.s0, self.s1, self.s2, self.s3 = splitmix64_seed(seed)
        self._buf: list[float] = []  # normals drawn ahead, next one last

    def __deepcopy__(self, memo: dict) -> NoiseGenerator:
        g = NoiseGenerator.__new__(NoiseGenerator)
        g.s0, g.s1, g.s2, g.s3 = self.s0, self.s1, self.s2, self.s3
        g._buf = list(self._buf)
        return g

    def __getstate__(self) -> tuple:
        return (self.s0, self.s1, self.s2, self.s3, list(self._buf))

    def __setstate__(self, state: tuple) -> None:
        self.s0, self.s1, self.s2, self.s3, buf = state
        self._buf = list(buf)

    def next_u64(self) -> int:
        """The next 64-bit output of xoshiro256** (does not touch the normal buffer)."""
        s0, s1, s2, s3 = self.s0, self.s1, self.s2, self.s3
        r = (s1 * 5) & MASK64
        r = ((((r << 7) | (r >> 57)) & MASK64) * 9) & MASK64
        t = (s1 << 17) & MASK64
        s2 ^= s0
        s3 ^= s1
        s1 ^= s2
        s0 ^= s3
        s2 ^= t
        self.s0, self.s1, self.s2 = s0, s1, s2
        self.s3 = ((s3 << 45) | (s3 >> 19)) & MASK64
        return r

    def uniform(self) -> float:
        """Uniform on [0, 1): the top 53 bits of :meth:`next_u64` times 2^-53."""
        return (self.next_u64() >> 11) * TWO_M53

    def normal(self) -> float:
        """The next standard normal deviate (polar method, pairs in order)."""
        buf = self._buf
        if not buf:
            self._fill(BLOCK)
            buf = self._buf
        return buf.pop()

    def normals(self, n: int) -> list[float]:
        """The next ``n`` standard normal deviates, in order."""
        return [self.normal() for _ in range(n)]

    def _fill(self, n: int) -> None:
        """Draw ``n`` (even) normals into the buffer (stored reversed: pop() gives the next)."""
        s0, s1, s2, s3 = self.s0, self.s1, self.s2, self.s3
        M = MASK64
        out = []
        log = qs_log
        sqrt = math.sqrt
        while len(out) < n:
            # two uniforms, xoshiro256** written out (the same as next_u64)
            r = (s1 * 5) & M
            r = ((((r << 7) | (r >> 57)) & M) * 9) & M
            t = (s1 << 17) & M
            s2 ^= s0
            s3 ^= s1
            s1 ^= s2
            s0 ^= s3
            s2 ^= t
            s3 = ((s3 << 45) | (s3 >> 19)) & M
            q = (s1 * 5) & M
            q = ((((q << 7) | (q >> 57)) & M) * 9) & M
            t = (s1 << 17) & M
            s2 ^= s0
            s3 ^= s1
            s1 ^= s2
            s0 ^= s3
            s2 ^= t
            s3 = ((s3 << 45) | (s3 >> 19)) & M
            u = 2.0 * ((r >> 11) * TWO_M53) - 1.0
            v = 2.0 * ((q >> 11) * TWO_M53) - 1.0
            s = u * u + v * v
            if s >= 1.0 or s == 0.0:
                continue
            f = sqrt((-2.0 * log(s)) / s)
            out.append(u * f)
            out.append(v * f)
        self.s0, self.s1, self.s2, self.s3 = s0, s1, s2, s3
        out.reverse()
        self._buf = out + self._buf  # (empty when called from normal())
