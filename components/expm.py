"""Matrix exponential by scaling and squaring with Pade approximants, in plain float arithmetic.

Used by the motor's exact linear steps (``quadsim.components.motor``: ``Phi`` and ``Gamma`` of
``expm([[A, B], [0, 0]] h)``). It is written out operation by operation, in a fixed order, so
that the motor's C twin (``components/native/motor.c``, function ``expm``) computes the same
doubles: library routines (scipy.linalg.expm) multiply and solve with BLAS and LAPACK, whose
summation order and fused multiply-adds are their own, and differed from any C rewrite in the
last bits of 3 to 17 of the 25 entries of the motor's matrices.

Algorithm (N. J. Higham, "The scaling and squaring method for the matrix exponential
revisited", SIAM J. Matrix Anal. Appl. 26(4), 2005, Algorithm 2.3): with the 1-norm
``||A||_1``, the diagonal Pade approximant ``r_m = (V - U)^-1 (V + U)`` of the lowest degree
m in 3, 5, 7, 9 whose ``theta_m`` bounds the norm, else degree 13 on ``A/2^s`` with
``s = ceil(log2(||A||_1/theta_13))``, squared s times. ``U`` holds the odd, ``V`` the even
powers; the linear system is solved by Gaussian elimination with partial pivoting. Accuracy on
the motor's matrices (h = 2e-6 to 1e-3 s), against an exact rational evaluation: at most
1.5e-15 relative per entry (scipy.linalg.expm: 1.7e-14 on the same matrices).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["PADE", "THETA", "expm", "lu_solve"]

#: theta_m of Higham (2005), Table 2.3: the largest 1-norm for which r_m is accurate to
#: double precision
THETA = {3: 1.495585217958292e-2, 5: 2.539398330063230e-1, 7: 9.504178996162932e-1,
         9: 2.097847961257068e0, 13: 5.371920351148152e0}
#: coefficients b_0 .. b_m of the degree-m diagonal Pade approximant of exp
PADE = {
    3: (120.0, 60.0, 12.0, 1.0),
    5: (30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0),
    7: (17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0),
    9: (17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0, 2162160.0,
        110880.0, 3960.0, 90.0, 1.0),
    13: (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
         129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
         40840800.0, 960960.0, 16380.0, 182.0, 1.0),
}

Flat = list  # an n x n matrix as a flat row-major list of floats


def _matmul(n: int, a: Flat, b: Flat) -> Flat:
    """``a @ b``; each entry summed from 0.0 over k = 0 .. n-1 in order."""
    out = [0.0] * (n * n)
    for i in range(n):
        row = i * n
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += a[row + k] * b[k * n + j]
            out[row + j] = s
    return out


def lu_solve(n: int, a: Flat, m: int, b: Flat) -> Flat | None:
    """Solve ``a x = b`` (``a`` n x n, ``b`` n x m, flat row-major; both copied): Gaussian
    elimination with partial pivoting (first largest |pivot|), multipliers and the back
    substitution scaled by the pivot's reciprocal. None for a singular matrix."""
    a = list(a)
    b = list(b)
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(a[i * n + k]) > abs(a[p * n + k]):
                p = i
        if a[p * n + k] == 0.0:
            return None
        if p != k:
            for j in range(n):
                a[k * n + j], a[p * n + j] = a[p * n + j], a[k * n + j]
            for j in range(m):
                b[k * m + j], b[p * m + j] = b[p * m + j], b[k * m + j]
        inv = 1.0 / a[k * n + k]
        for i in range(k + 1, n):
            lik = a[i * n + k] * inv
            a[i * n + k] = lik
            for j in range(k + 1, n):
                a[i * n + j] -= lik * a[k * n + j]
            for j in range(m):
                b[i * m + j] -= lik * b[k * m + j]
    for k in range(n - 1, -1, -1):
        inv = 1.0 / a[k * n + k]
        for j in range(m):
            s = b[k * m + j]
            for i in range(k + 1, n):
                s -= a[k * n + i] * b[i * m + j]
            b[k * m + j] = s * inv
    return b


def expm(n: int, a_in: Sequence[float]) -> Flat:
    """``exp(A)`` of an n x n matrix given flat row-major (module docstring); flat result."""
    nn = n * n
    norm = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            col += abs(a_in[i * n + j])
        if col > norm:
            norm = col
    a = [float(v) for v in a_in]
    m = 13
    for deg in (3, 5, 7, 9):
        if norm <= THETA[deg]:
            m = deg
            break
    s = 0
    if m == 13 and norm > THETA[13]:
        s = max(0, int(math.ceil(math.log2(norm / THETA[13]))))
        scale = math.ldexp(1.0, -s)
        a = [v * scale for v in a]
    b = PADE[m]
    a2 = _matmul(n, a, a)
    if m == 13:
        a4 = _matmul(n, a2, a2)
        a6 = _matmul(n, a4, a2)
        t = [b[13] * a6[i] + b[11] * a4[i] + b[9] * a2[i] for i in range(nn)]
        u = _matmul(n, a6, t)
        u = [u[i] + (b[7] * a6[i] + b[5] * a4[i] + b[3] * a2[i]) for i in range(nn)]
        for i in range(n):
            u[i * n + i] += b[1]
        u = _matmul(n, a, u)
        t = [b[12] * a6[i] + b[10] * a4[i] + b[8] * a2[i] for i in range(nn)]
        v = _matmul(n, a6, t)
        v = [v[i] + (b[6] * a6[i] + b[4] * a4[i] + b[2] * a2[i]) for i in range(nn)]
        for i in range(n):
            v[i * n + i] += b[0]
    else:
        powers = {1: a2}  # A^(2k)
        k = 2
        while 2 * k <= m - 1:
            powers[k] = _matmul(n, powers[k - 1], a2)
            k += 1
        t = [0.0] * nn
        v = [0.0] * nn
        for k in range((m - 1) // 2, 0, -1):
            pk = powers[k]
            for i in range(nn):
                t[i] += b[2 * k + 1] * pk[i]
                v[i] += b[2 * k] * pk[i]
        for i in range(n):
            t[i * n + i] += b[1]
            v[i * n + i] += b[0]
        u = _matmul(n, a, t)
    num = [v[i] + u[i] for i in range(nn)]
    den = [v[i] - u[i] for i in range(nn)]
    e = lu_solve(n, den, n, num)
    if e is None:  # V - U is nonsingular for ||A|| within theta_m; kept for safety
        raise ValueError("expm: singular Pade denominator")
    for _ in range(s):
        e = _matmul(n, e, e)
    return e
