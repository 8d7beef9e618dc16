"""Brushless motor as a DC motor, in a speed loop or open loop (thesis section 2.4).

Equations (thesis section 2.4; the integrator limits as Simulink applies them)::

    L  di/dt = V - Kemf*w - R*i_out          i >= 0
    Jr dw/dt = Kt*i_out - b_m*w               w >= 0

Commanded voltage ``V_c``:

- speed loop (``loop = 0``): ``V_c = Kp_w*(w_cmd - w) + Ki_w*e_int``, ``e_int' = w_cmd - w``
  (integrated only when Ki_w > 0, no anti-windup, as wired). The defaults (Kp_w = 1 V.s/rad,
  Ki_w = 0) are the unity feedback of thesis section 2.4.3; Ki_w = 0.1 V/rad is the PI of
  loop 3 in Motor_Dynamics.slx.
- open loop (``loop = 1``): ``V_c = v_cmd`` (the input), as in Motor_Model loops 1 and 6.

Applied voltage ``V`` (the ``supply`` choice), times the input ``health`` (clamped to [0, 1];
1 nominal, 0 dead: a loss of effectiveness of the drive)::

    0, battery (M-B, thesis section 2.4.3):       V = health * min(max(V_c, 0), v_batt)
    1, fixed (M-V, the vectorized model's motor): V = health * min(max(V_c, 0), v_max)  (12 V)
    2, unlimited (Motor_Model loop 2):            V = health * V_c

Reported current: ``i_out = min(max(i, 0), i_avail)`` with ``current_clamp`` (M-B, I_avail per
motor, as wired), else ``i_out = max(i, 0)`` (M-V). R*i_out and Kt*i_out use the *clamped*
current, so the state i can wind up above i_avail (as wired).

Transfer function V -> w away from the limits (thesis section 2.4.2)::

    w/V = Kt / ( L*Jr*s^2 + (L*b_m + R*Jr)*s + (R*b_m + Kt*Kemf) )

Stepping: RK4 sub-steps of ``h_int`` (default 5e-5 s; the closed speed loop rings at
wn = 5798 rad/s, so h_int*wn must stay well below 2.8, and :meth:`Motor.validate_params`
refuses an ``h_int`` the dynamics cannot follow). With ``exact_linear`` (default on) every
span on which the motor is linear with the inputs held (speed-loop interior, pinned voltage,
coasting at i = 0, current clamp) is stepped exactly, ``x(t+h) = Phi(h) x(t) + Gamma(h) u``
with ``Phi, Gamma`` from :func:`quadsim.components.expm.expm` of ``[[A, B], [0, 0]] h``; a
whole span at once when a Lyapunov ellipsoid proves the regime holds throughout, else per
sub-step, RK4 only where a regime switches. With ``exact_linear = False`` every sub-step is
RK4. docs/design-notes.md explains the choice and the measured accuracy.

Defaults: the thesis scripts, Kt = Kemf = 0.00255 (MotorDynamics.m simulates with
Kt = 0.0023657).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np

from . import parameters as P
from .base import Model, Port
from .expm import expm, lu_solve
from .units import ParameterError, choice, si, switch

__all__ = ["MotorParams", "Motor", "transfer_function", "dc_gain", "lti_matrices",
           "REGIME_INTERIOR", "REGIME_FIXED_V", "LOOP_SPEED", "LOOP_OPEN", "SUPPLY_BATTERY",
           "SUPPLY_FIXED", "SUPPLY_UNLIMITED", "HEALTHY", "health_of"]

LOOP_SPEED = 0        # proportional (or PI) speed loop, thesis 2.4.3; Motor_Dynamics.slx loop 3
LOOP_OPEN = 1         # applied voltage = v_cmd, thesis section 2.4.2
SUPPLY_BATTERY = 0    # V clamped to [0, v_batt], M-B
SUPPLY_FIXED = 1      # V clamped to [0, v_max], M-V
SUPPLY_UNLIMITED = 2  # no voltage limit, Motor_Model loop 2
V_BATT_START = 11.777  # V, E0 - R_b*0 of the X_config battery: the input's start
I_AVAIL_START = P.PEAK_C * P.CAPACITY_AH  # A, PD*Amps = 84 (thesis section 2.5.2)
H_INT_DEFAULT = 5e-5  # s, internal RK4 step (<= 1e-4 s as the thesis models' MaxStep, 5e-5 better)
REGIME_INTERIOR = 0   # speed loop with 0 < V_c < V_up: V = V_c (linear feedback)
REGIME_FIXED_V = 1    # V a constant input: V_up (speed loop, V_c >= V_up) or clamped v_cmd
STEP_KEY_DIGITS = 12  # significant digits of a step length keying the cached Phi(h)
MAX_CACHED_STEPS = 4096  # cached step lengths per parameter set before the cache is reset
HEALTHY = 1.0         # the health input of a nominal motor (its start value)
IHEALTH = 4           # input index of health
H_INT_MAX = 1e-3      # s, the longest internal step accepted
LYAPUNOV_TOL = 1e-12  # relative: A'P + PA may exceed 0 by this much of ||P A|| (rounding)
#: the refusals of Motor.validate_params (str.format templates; the C twin's are generated
#: from them by quadsim.fmus.native)
REFUSALS = {
    "h_int": "parameter h_int = {h_int!r} must be <= 1e-3 s (the speed loop rings at about "
             "920 Hz; <= 1e-4 s is advised)",
    "unstable": "parameters L = {L!r} H, R = {R!r} Ohm, Jr = {Jr!r} kg.m2, Kp_w = {Kp_w!r} give "
                "dynamics faster than the internal step h_int = {h_int!r} s can follow "
                "(electrical time constant L/R = {tau:.3g} s, fastest eigenvalue "
                "{fastest_re:.3g}{fastest_im:+.3g}j/s): the integration would be unstable; use "
                "h_int <= {h_max:.3g} s or physically meaningful parameters"}


@dataclass(frozen=True)
class MotorParams:
    """Motor parameters (the thesis scripts, Table 2.9; loop and supply variants of thesis section
    2.4; Motor_Dynamics.slx)."""

    Jr: float = si(P.JR, "kg.m2", "rotor inertia, motor and propeller", positive=True,
                   min=1e-10, max=1e-2, source="the thesis scripts")
    b_m: float = si(P.B_M, "N.m.s/rad", "viscous damping of the rotor", positive=True,
                    min=1e-10, max=1.0, source="the thesis scripts")
    R: float = si(P.R_MOTOR, "Ohm", "winding resistance", positive=True, min=1e-4, max=100.0,
                  source="the thesis scripts")
    L: float = si(P.L_MOTOR, "H", "winding inductance", positive=True, min=1e-8, max=10.0,
                  source="the thesis scripts")
    Kemf: float = si(P.KEMF, "V.s/rad", "back-EMF constant", positive=True, min=1e-6, max=10.0,
                     source="the thesis scripts")
    Kt: float = si(P.KT, "N.m/A", "torque constant (the thesis scripts set it equal to Kemf; "
                   "the thrust-stand log gives 0.0023657)", positive=True, min=1e-6, max=10.0,
                   source="the thesis scripts; MotorDynamics.m")
    loop: int = choice(LOOP_SPEED, "what sets the motor voltage: the speed loop, or the "
                       "v_cmd input (open loop)",
                       {LOOP_SPEED: "speed loop: the speed error drives the voltage",
                        LOOP_OPEN: "open loop: the voltage is the v_cmd input"},
                       source="thesis section 2.4.3; thesis section 2.4.2",
                       labels={LOOP_SPEED: "speed_loop", LOOP_OPEN: "open_loop"})
    Kp_w: float = si(1.0, "V.s/rad", "speed-loop proportional gain (1: the speed error in rad/s "
                     "is applied as volts, as in the thesis)", nonnegative=True, max=1e3,
                     source="thesis section 2.4.3")
    Ki_w: float = si(0.0, "V/rad", "speed-loop integral gain (0.1 in the thesis's open-loop "
                     "motor study)", nonnegative=True, max=1e6, source="Motor_Dynamics.slx")
    supply: int = choice(SUPPLY_BATTERY, "voltage limit",
                         {SUPPLY_BATTERY: "battery: the voltage is kept in [0, v_batt]",
                          SUPPLY_FIXED: "fixed supply: the voltage is kept in [0, v_max]",
                          SUPPLY_UNLIMITED: "unlimited: the voltage is not limited"},
                         source="thesis 2.4.3; the vectorized model's motor; Motor_Dynamics.slx",
                         labels={SUPPLY_BATTERY: "battery", SUPPLY_FIXED: "fixed",
                                 SUPPLY_UNLIMITED: "unlimited"})
    v_max: float = si(P.V_MOTOR_MAX, "V", "fixed supply voltage (used when supply = fixed)",
                      positive=True, max=1e4, source="the vectorized model's motor")
    current_clamp: bool = switch(True, "clamp the reported current to [0, i_avail] (the "
                                 "battery-fed motor); off: only to >= 0",
                                 source="thesis section 2.4.3; the vectorized model's motor")
    h_int: float = si(H_INT_DEFAULT, "s", "internal integration step (the speed loop rings at "
                      "about 920 Hz, so it must stay well below 1 ms)", positive=True, min=1e-8,
                      max=1e-3, source="MaxStep 1e-4 s of the thesis models")
    exact_linear: bool = switch(True, "exact (matrix-exponential) steps where the motor is "
                                "linear; off: fourth-order Runge-Kutta sub-steps only",
                                source="MaxStep 1e-4 s of the thesis models")


def transfer_function(p: MotorParams) -> tuple[list[float], list[float]]:
    """Open-loop transfer function V -> w (thesis section 2.4.2), with a monic denominator.

    Parameters
    ----------
    p : MotorParams
        motor parameters

    Returns
    -------
    num, den : list of float
        ``num = [Kt/(L*Jr)]`` in rad/(V.s^3), ``den = [1, (L*b_m + R*Jr)/(L*Jr),
        (R*b_m + Kt*Kemf)/(L*Jr)]`` (1/s and 1/s^2); with the defaults
        3.35306e7 / (s^2 + 1003.72 s + 89218.3)
    """
    lj = p.L * p.Jr
    return [p.Kt / lj], [1.0, (p.L * p.b_m + p.R * p.Jr) / lj, (p.R * p.b_m + p.Kt * p.Kemf) / lj]


def dc_gain(p: MotorParams) -> float:
    """Steady speed per volt, ``Kt/(R*b_m + Kt*Kemf)`` in (rad/s)/V (derived from the thesis
    scripts; the motor's reference values)."""
    return p.Kt / (p.R * p.b_m + p.Kt * p.Kemf)


def lti_matrices(p: MotorParams, regime: int) -> tuple[np.ndarray, np.ndarray]:
    """``A`` (3x3) and ``B`` (3x2) of ``x' = A x + B u`` in a linear regime (module docstring).

    Parameters
    ----------
    p : MotorParams
        motor parameters
    regime : int
        :data:`REGIME_INTERIOR` (speed loop, V = V_c) or :data:`REGIME_FIXED_V` (V an input)

    Returns
    -------
    A, B : numpy.ndarray
        x = (i [A], w [rad/s], e_int [rad]), u = (w_cmd [rad/s], V [V]); the same
        equations as :meth:`Motor.derivatives` with every clamp and limit inactive
    """
    open_loop = p.loop == LOOP_OPEN
    integrates = p.Ki_w != 0.0 and not open_loop  # de_int/dt = w_cmd - w
    s = 1.0 if integrates else 0.0
    A = np.zeros((3, 3))
    B = np.zeros((3, 2))
    A[0, 0] = -p.R / p.L
    A[1, 0] = p.Kt / p.Jr
    A[1, 1] = -p.b_m / p.Jr
    A[2, 1] = -s
    B[2, 0] = s
    if regime == REGIME_INTERIOR:
        A[0, 1] = -(p.Kp_w + p.Kemf) / p.L
        A[0, 2] = p.Ki_w / p.L
        B[0, 0] = p.Kp_w / p.L
    else:
        A[0, 1] = -p.Kemf / p.L
        B[0, 1] = 1.0 / p.L
    return A, B


def lyapunov_p(Ad: np.ndarray) -> np.ndarray | None:
    """The symmetric ``P`` with ``Ad' P + P Ad = -diag(1/max(|Ad_ii|, 1))`` (numpy only, no
    scipy), or None when that system is singular.

    The m(m+1)/2 unknowns of the upper triangle (m = 2 or 3) form one linear system, assembled
    and solved (:func:`quadsim.components.expm.lu_solve`, plain float arithmetic) in the order
    of the motor's C twin (``components/native/motor.c``, ``ellipsoid``), so both compute the
    same doubles.
    """
    m = Ad.shape[0]
    ad = [float(v) for v in Ad.ravel()]
    idx = [[0] * m for _ in range(m)]
    nu = 0
    for i in range(m):
        for j in range(i, m):
            idx[i][j] = idx[j][i] = nu
            nu += 1
    M = [0.0] * (nu * nu)
    rhs = [0.0] * nu
    for i in range(m):
        for j in range(i, m):
            row = idx[i][j]
            for k in range(m):
                M[row * nu + idx[k][j]] += ad[k * m + i]  # (Ad')_ik P_kj
                M[row * nu + idx[i][k]] += ad[k * m + j]  # P_ik Ad_kj
            if i == j:
                dii = abs(ad[i * m + i])
                rhs[row] = -(1.0 / (dii if dii > 1.0 else 1.0))
    sol = lu_solve(nu, M, 1, rhs)
    if sol is None:
        return None
    return np.array([[sol[idx[i][j]] for j in range(m)] for i in range(m)])


def _discretise(A: np.ndarray, B: np.ndarray, h: float) -> tuple[tuple, tuple]:
    """``Phi = expm(A h)`` and ``Gamma = int_0^h expm(A s) ds B`` as row-major float tuples.

    The exponential is :func:`quadsim.components.expm.expm` (scaling and squaring Pade in
    plain float arithmetic), which the C twin reproduces bit for bit; it agrees with
    ``scipy.linalg.expm`` to 2e-14 relative per entry and is the more accurate of the two on
    these matrices (the expm module's docstring)."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    k = n + m
    E = np.array(expm(k, (M * h).ravel().tolist())).reshape(k, k)
    return (tuple(float(v) for v in E[:n, :n].ravel()),
            tuple(float(v) for v in E[:n, n:].ravel()))


def _ellipsoid(p: MotorParams, regime: int) -> tuple | None:
    """Data of the whole-span check in ``regime`` (module docstring, item 1), or None.

    Returns ``(S, e_dynamic, P, g_v, g_i, g_w)`` flattened: ``S`` (3x2, row-major) maps
    ``u`` to the equilibrium ``x_ss``; ``P`` (upper triangle p00 p01 p02 p11 p12 p22) with
    ``A'P + PA <= 0`` on the dynamic block (i, w) or (i, w, e_int); ``g_c = sqrt(c'P^-1 c)``
    for c = V_c, i, w. None when the block is not Hurwitz or e_int integrates without feeding
    back (V_c would drift: the speed loop saturated with Ki_w > 0).
    """
    A, B = lti_matrices(p, regime)
    open_loop = p.loop == LOOP_OPEN
    integrates = p.Ki_w != 0.0 and not open_loop
    if integrates and regime == REGIME_FIXED_V:
        return None
    m = 3 if integrates else 2
    Ad, Bd = A[:m, :m], B[:m, :]
    if np.max(np.linalg.eigvals(Ad).real) >= 0.0:
        return None
    if m == 2 and Ad[0, 1] < 0.0 < Ad[1, 0]:
        # no cross term: d/dt(x'Px) = 2*(a00 p0 i^2 + a11 p1 w^2) <= 0 (the loop's "energy")
        P = np.diag([Ad[1, 0], -Ad[0, 1]])
    else:
        P = lyapunov_p(Ad)
        if P is None:
            return None
    lyap = Ad.T @ P + P @ Ad
    if (np.min(np.linalg.eigvalsh(P)) <= 0.0
            or np.max(np.linalg.eigvalsh(lyap)) > LYAPUNOV_TOL * np.linalg.norm(P @ Ad)):
        return None
    S = np.zeros((3, 2))
    S[:m, :] = -np.linalg.solve(Ad, Bd)
    Pi = np.linalg.inv(P)
    c_v = np.array([0.0, -p.Kp_w, p.Ki_w])[:m]
    gains = [math.sqrt(float(c @ Pi @ c)) for c in (c_v, np.eye(m)[0], np.eye(m)[1])]
    P3 = np.zeros((3, 3))
    P3[:m, :m] = P
    upper = (P3[0, 0], P3[0, 1], P3[0, 2], P3[1, 1], P3[1, 2], P3[2, 2])
    return (tuple(float(v) for v in S.ravel()) + (integrates,)
            + tuple(float(v) for v in upper) + tuple(gains))


class _Linear:
    """The exact-update data of one parameter set: discretisations cached per (regime, h).

    Shared, not copied, by :meth:`Model.get_state` (its content is a function of ``p``)."""

    def __init__(self, p: MotorParams) -> None:
        self.p = p
        self.kp = p.Kp_w
        self.ki = p.Ki_w
        self.open_loop = p.loop == LOOP_OPEN
        self.supply = p.supply
        self.limited = p.supply != SUPPLY_UNLIMITED
        self.v_max = p.v_max
        self.clamp = p.current_clamp
        self.matrices = (lti_matrices(p, REGIME_INTERIOR), lti_matrices(p, REGIME_FIXED_V))
        self.ellipsoids = (_ellipsoid(p, REGIME_INTERIOR), _ellipsoid(p, REGIME_FIXED_V))
        self.cache: dict[tuple[int, float], tuple[tuple, tuple]] = {}
        # per regime, the last (h, (Phi, Gamma)) returned by discrete()
        self.last: list[tuple[float | None, Any]] = [(None, None), (None, None)]
        self.integrates = p.Ki_w != 0.0 and not self.open_loop
        self.kemf = p.Kemf
        self.b_over_j = p.b_m / p.Jr
        self.kt = p.Kt
        self.b_m = p.b_m
        self.r = p.R
        self.inv_l = 1.0 / p.L
        self.decay: dict[float, float] = {}

    def __deepcopy__(self, memo: dict) -> "_Linear":
        return self

    def discrete(self, regime: int, h: float) -> tuple[tuple, tuple]:
        """``(Phi, Gamma)`` of ``regime`` over ``h``. Spans such as ``(t + h) - t`` differ from
        ``h`` by rounding; they share the matrices of ``h`` rounded to
        :data:`STEP_KEY_DIGITS` significant digits (a relative change of 1e-12 in the step)."""
        last_h, last = self.last[regime]
        if h == last_h:  # the sub-steps of a span share one length: skip the look-up
            return last
        key = (regime, h)
        found = self.cache.get(key)
        if found is None:
            if len(self.cache) > MAX_CACHED_STEPS:
                self.cache.clear()
            hq = float(f"{h:.{STEP_KEY_DIGITS}e}")
            found = self.cache.get((regime, hq))
            if found is None:
                found = self.cache[(regime, hq)] = _discretise(*self.matrices[regime], hq)
            self.cache[key] = found
        self.last[regime] = (h, found)
        return found

    def coast(self, x: list, u: Sequence[float], h: float) -> list | None:
        """Exact state after ``h`` with the current on its limit ``i = 0`` (the drive cannot
        push current: ``V < Kemf*w``), ``w`` decaying as ``exp(-b_m t/Jr)``; None unless the
        integral is inactive and ``V < Kemf*w`` holds at both ends (V_c - Kemf*w rises
        monotonically as w falls, so the ends decide)."""
        i, w, e = x
        if i > 0.0 or w <= 0.0 or self.integrates:
            return None
        decay = self.decay.get(h)
        if decay is None:
            if len(self.decay) > MAX_CACHED_STEPS:
                self.decay.clear()
            decay = self.decay[h] = math.exp(-self.b_over_j * h)
        w1 = w * decay
        if self.drive(w, e, u) >= self.kemf * w or self.drive(w1, e, u) >= self.kemf * w1:
            return None
        return [i, w1, e]

    def drive(self, w: float, e: float, u: Sequence[float]) -> float:
        """Applied voltage V at speed ``w`` (the clamp of :meth:`Motor._drive`)."""
        v = u[3] if self.open_loop else self.kp * (u[0] - w) + self.ki * e
        if self.limited:
            up = u[1] if self.supply == SUPPLY_BATTERY else self.v_max
            v = 0.0 if v < 0.0 else (up if v > up else v)
        return health_of(u) * v

    def regime(self, x: Sequence[float], u: Sequence[float]) -> tuple[int, float, float]:
        """(regime or -1, the fixed voltage V, the upper voltage limit V_up) at ``x``."""
        supply = self.supply
        v_up = u[1] if supply == SUPPLY_BATTERY else (self.v_max if self.limited else math.inf)
        if self.open_loop:
            v = u[3]
            if self.limited:
                v = 0.0 if v < 0.0 else (v_up if v > v_up else v)
            return REGIME_FIXED_V, v, v_up
        vc = self.kp * (u[0] - x[1]) + self.ki * x[2]
        if vc >= v_up:
            return REGIME_FIXED_V, v_up, v_up
        if vc > 0.0 or not self.limited:
            return REGIME_INTERIOR, 0.0, v_up
        return -1, 0.0, v_up

    def whole(self, x: list, u: Sequence[float], span: float) -> list | None:
        """Exact state after ``span`` if the ellipsoid check proves the regime holds; else None."""
        regime, vf, v_up = self.regime(x, u)
        if regime < 0:
            return None
        ell = self.ellipsoids[regime]
        if ell is None:
            return None
        (s00, s01, s10, s11, s20, s21, e_dyn, p00, p01, p02, p11, p12, p22,
         g_v, g_i, g_w) = ell
        wc = u[0]
        i, w, e = x
        iss = s00 * wc + s01 * vf
        wss = s10 * wc + s11 * vf
        d0 = i - iss
        d1 = w - wss
        if e_dyn:
            ess = s20 * wc + s21 * vf
            d2 = e - ess
        else:
            ess = e
            d2 = 0.0
        q = (p00 * d0 * d0 + p11 * d1 * d1 + p22 * d2 * d2
             + 2.0 * (p01 * d0 * d1 + p02 * d0 * d2 + p12 * d1 * d2))
        r = math.sqrt(q) if q > 0.0 else 0.0
        ri = g_i * r
        if iss - ri <= 0.0 or (self.clamp and iss + ri >= u[2]) or wss - g_w * r <= 0.0:
            return None
        if not self.open_loop:
            vss = self.kp * (wc - wss) + self.ki * ess
            rv = g_v * r
            if regime == REGIME_INTERIOR:
                if self.limited and (vss - rv <= 0.0 or vss + rv >= v_up):
                    return None
            elif vss - rv < v_up:
                return None
        f0, f1, f2, f3, f4, f5, f6, f7, f8 = self.discrete(regime, span)[0]
        return [iss + f0 * d0 + f1 * d1 + f2 * d2,
                wss + f3 * d0 + f4 * d1 + f5 * d2,
                ess + f6 * d0 + f7 * d1 + f8 * d2]

    def clamped(self, x: list, u: Sequence[float], h: float) -> list | None:
        """Exact state after ``h`` on the current clamp (``i > i_avail``, reported current
        ``i_avail``): None unless it holds at both ends and in between.

        On the clamp the rotor sees the constant current ``i_avail``, so
        ``w(t) = w_ss + (w0 - w_ss) exp(-b_m t/Jr)`` with ``w_ss = Kt i_avail/b_m``, whatever
        the state ``i`` does; ``i`` integrates ``(V - Kemf w - R i_avail)/L``. Without the
        integral (Ki_w = 0, or open loop) V is a constant (open loop, or the speed error pinned
        at 0 or at V_up) or ``health*Kp_w*(w_cmd - w)`` between the limits, monotone in w and
        so in t: the ends decide which, and di/dt is affine in w, so i is monotone or has an
        interior maximum unless di/dt rises through 0 (then None). This is the regime of a
        drained battery (i_avail = 0), where the state i winds up (as wired) and the sub-steps
        would otherwise all be RK4."""
        ia = u[2]
        i0, w0, e = x
        if not self.clamp or not (i0 > ia) or not (ia >= 0.0) or self.integrates or w0 < 0.0:
            return None
        a = self.b_over_j
        wss = self.kt * ia / self.b_m
        decay = math.exp(-a * h)
        w1 = wss + (w0 - wss) * decay
        # int_0^h w dt
        wint = wss * h - (w0 - wss) * math.expm1(-a * h) / a
        health = health_of(u)
        if self.open_loop:
            vint = self.drive(w0, e, u) * h
            g = 0.0
        else:
            kp = self.kp
            wc = u[0]
            vc0 = kp * (wc - w0)
            vc1 = kp * (wc - w1)
            up = u[1] if self.supply == SUPPLY_BATTERY else self.v_max
            if not self.limited or (0.0 < vc0 < up and 0.0 < vc1 < up):
                g = health * kp  # V = g*(w_cmd - w)
                vint = g * (wc * h - wint)
            elif (vc0 >= up and vc1 >= up) or (vc0 <= 0.0 and vc1 <= 0.0):
                vint = self.drive(w0, e, u) * h
                g = 0.0
            else:
                return None
        kemf = self.kemf
        ri = self.r * ia
        inv_l = self.inv_l
        i1 = i0 + (vint - kemf * wint - ri * h) * inv_l
        if not (i1 > ia):
            return None
        if g == 0.0:
            v = vint / h
            di0 = v - kemf * w0 - ri
            di1 = v - kemf * w1 - ri
        else:
            di0 = g * (u[0] - w0) - kemf * w0 - ri
            di1 = g * (u[0] - w1) - kemf * w1 - ri
        if di0 < 0.0 < di1:
            return None  # i falls, then rises: its minimum lies inside the step
        return [i1, w1, e]

    def substep(self, x: list, u: Sequence[float], h: float) -> list | None:
        """Exact state after ``h`` if the regime holds strictly at both ends; else None."""
        i, w, e = x
        if i <= 0.0 or w <= 0.0 or (self.clamp and i >= u[2]):
            return None
        regime, vf, v_up = self.regime(x, u)
        if regime < 0:
            return None
        (f0, f1, f2, f3, f4, f5, f6, f7, f8), (g0, g1, g2, g3, g4, g5) = self.discrete(regime, h)
        wc = u[0]
        i1 = f0 * i + f1 * w + f2 * e + g0 * wc + g1 * vf
        w1 = f3 * i + f4 * w + f5 * e + g2 * wc + g3 * vf
        e1 = f6 * i + f7 * w + f8 * e + g4 * wc + g5 * vf
        if i1 <= 0.0 or w1 <= 0.0 or (self.clamp and i1 >= u[2]):
            return None
        if not self.open_loop:
            vc = self.kp * (wc - w1) + self.ki * e1
            if regime == REGIME_INTERIOR:
                if self.limited and (vc <= 0.0 or vc >= v_up):
                    return None
            elif vc < v_up:
                return None
        return [i1, w1, e1]


_LINEAR: dict[MotorParams, _Linear] = {}
MAX_CACHED_PARAMS = 256  # parameter sets kept by _linear_of (sweeps create many)


def _linear_of(p: MotorParams) -> _Linear:
    """The shared :class:`_Linear` of ``p`` (the four motors of a flight use one)."""
    lin = _LINEAR.get(p)
    if lin is None:
        if len(_LINEAR) >= MAX_CACHED_PARAMS:
            _LINEAR.clear()
        lin = _LINEAR[p] = _Linear(p)
    return lin


def _fast_eigenvalues(p: MotorParams) -> list[complex]:
    """Eigenvalues of the motor's linear regimes (speed loop closed, voltage held), the
    current clamped one included (its only dynamics is the rotor's -b_m/Jr)."""
    out: list[complex] = [complex(-p.b_m / p.Jr)]
    for regime in (REGIME_INTERIOR, REGIME_FIXED_V):
        A, _ = lti_matrices(p, regime)
        with np.errstate(all="ignore"):
            if np.all(np.isfinite(A)):
                out.extend(complex(v) for v in np.linalg.eigvals(A))
            else:
                out.append(complex(-math.inf))
    return out


def _rk4_stable(lambdas: Sequence[complex], h: float) -> bool:
    """``|1 + z + z^2/2 + z^3/6 + z^4/24| <= 1`` for ``z = h*lambda``, every stable lambda
    (a physically unstable eigenvalue, Re >= 0, is not the integrator's problem)."""
    for lam in lambdas:
        if not (lam.real < 0.0):
            if math.isinf(lam.real) or math.isnan(lam.real):
                return False
            continue
        z = h * lam
        if abs(1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0)))) > 1.0 + 1e-12:
            return False
    return True


def _largest_stable_step(lambdas: Sequence[complex]) -> float:
    """The largest h (to 1 %) for which :func:`_rk4_stable` holds (bisection in log h)."""
    finite = [lam for lam in lambdas if math.isfinite(lam.real) and math.isfinite(lam.imag)]
    if len(finite) < len(lambdas) or not finite:
        return 0.0
    lo, hi = 1e-300, 1.0
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if _rk4_stable(finite, mid):
            lo = mid
        else:
            hi = mid
        if hi / lo < 1.01:
            break
    return lo


def health_of(u: Sequence[float]) -> float:
    """The ``health`` input clamped to [0, 1] (1 = nominal, 0 = dead)."""
    h = u[IHEALTH]
    return 0.0 if h < 0.0 else (HEALTHY if h > HEALTHY else h)


class Motor(Model):
    """DC motor with speed loop (thesis section 2.4; instances ``motor1`` .. ``motor4``).

    States: ``i`` (A), ``w`` (rad/s) and ``e_int`` (rad, the PI integral, constant 0 unless
    Ki_w > 0 in the speed loop). Inputs: ``omega_cmd``, ``v_batt``, ``i_avail``, ``v_cmd`` and
    the fault input ``health``. Outputs: ``omega``, ``current`` (i_out), ``voltage`` (V).
    """

    Params = MotorParams
    inputs = (
        Port("omega_cmd", "rad/s", "commanded rotor speed", 0.0),
        Port("v_batt", "V", "battery terminal voltage", V_BATT_START),
        Port("i_avail", "A", "current the battery allows (per motor)", I_AVAIL_START),
        Port("v_cmd", "V", "commanded voltage (open loop)", 0.0),
        Port("health", "1", "fraction of the voltage the drive delivers (1 nominal, 0 dead; "
             "clamped to [0, 1])", HEALTHY),
    )
    outputs = (
        Port("omega", "rad/s", "rotor speed"),
        Port("current", "A", "current drawn (after the clamp)"),
        Port("voltage", "V", "applied voltage"),
    )
    #: output -> inputs it depends on directly (thesis section 2.4.3): the speed is a state, the
    #: current is clamped by i_avail, the applied voltage is the clamped speed error
    feedthrough = {"omega": (), "current": ("i_avail",),
                   "voltage": ("omega_cmd", "v_batt", "v_cmd", "health")}
    state_names = ("i", "w", "e_int")
    state_units = ("A", "rad/s", "rad")
    max_substep = H_INT_DEFAULT

    def validate_params(self, p: Any) -> None:
        """Check the internal step against the motor's fastest dynamics (a 920 Hz speed loop).

        The RK4 sub-steps of ``h_int`` (used wherever a clamp switches, and everywhere with
        ``exact_linear`` off) are stable only if ``|R(h_int*lambda)| <= 1`` for every
        eigenvalue lambda of the linear regimes, R the RK4 stability polynomial. The
        electrical time constant L/R and the speed-loop ring (Kp_w*Kt/(L*Jr)) set the fastest
        eigenvalues: ``L = 1e-300`` makes them about -1e299/s, and the sub-steps would blow up
        to inf/NaN. Refused with the largest stable step named.
        """
        if p.h_int > H_INT_MAX:
            raise ParameterError(f"{self.name}: " + REFUSALS["h_int"].format(h_int=p.h_int))
        lambdas = _fast_eigenvalues(p)
        if _rk4_stable(lambdas, p.h_int):
            return
        fastest = max(lambdas, key=abs)
        h_max = _largest_stable_step(lambdas)
        raise ParameterError(f"{self.name}: " + REFUSALS["unstable"].format(
            L=p.L, R=p.R, Jr=p.Jr, Kp_w=p.Kp_w, h_int=p.h_int, tau=p.L / p.R,
            fastest_re=fastest.real, fastest_im=fastest.imag, h_max=h_max))

    def substep_for(self, p: Any) -> float:
        """The internal RK4 step is the parameter ``h_int``."""
        return p.h_int

    def reset(self, t0: float = 0.0) -> None:
        self._constants(self.p)
        self._lin: _Linear | None = None  # built at the first exact step
        self._lin_p: MotorParams | None = None  # the parameters self._lin was looked up for
        self._weak_p: MotorParams | None = None  # the parameters and health of _weak_lin
        self._weak_health = HEALTHY
        self._weak_lin: _Linear | None = None
        super().reset(t0)

    def _constants(self, p: MotorParams) -> None:
        """Constants of the hot loop, computed once per parameter set (the parameters are
        frozen; a tunable gain set after initialisation replaces ``p``)."""
        self._c = (1.0 / p.L, p.Kemf, p.R, 1.0 / p.Jr, p.Kt, p.b_m, p.loop == LOOP_OPEN,
                   p.Kp_w, p.Ki_w, p.Ki_w != 0.0, p.supply, p.v_max, p.current_clamp)
        self._c_p = p

    def _drive(self, i: float, w: float, e: float, u: Sequence[float]) -> tuple[float, float]:
        """Applied voltage V (V) and reported current i_out (A): thesis section 2.4.3; the
        vectorized model's motor."""
        (_, _, _, _, _, _, open_loop, kp, ki, _, supply, v_max, clamp) = self._c
        if open_loop:
            v = u[3]
        else:
            v = kp * (u[0] - w) + ki * e
        if supply != SUPPLY_UNLIMITED:
            # Saturation Dynamic min(max(v, 0), up), up = v_batt (M-B) or v_max (M-V)
            up = u[1] if supply == SUPPLY_BATTERY else v_max
            if v < 0.0:
                v = 0.0
            if v > up:
                v = up
        v = health_of(u) * v  # a failing drive (module docstring); 1.0*v is v to the bit
        i_out = i if i > 0.0 else 0.0
        if clamp and i_out > u[2]:
            i_out = u[2]  # Saturation Dynamic min(max(i, 0), i_avail)
        return v, i_out

    def derivatives(self, t: float, x: list, d: list, u: Sequence[float]) -> list:
        """(di/dt, dw/dt, de_int/dt) with the >= 0 integrator limits of Simulink semantics."""
        (inv_l, kemf, r, inv_j, kt, b_m, open_loop, _kp, _ki, has_int, _supply, _v_max,
         _clamp) = self._c
        i, w, e = x
        v, i_out = self._drive(i, w, e, u)
        di = (v - kemf * w - r * i_out) * inv_l
        if i <= 0.0 and di < 0.0:
            di = 0.0
        dw = (kt * i_out - b_m * w) * inv_j
        if w <= 0.0 and dw < 0.0:
            dw = 0.0
        de = (u[0] - w) if (has_int and not open_loop) else 0.0
        return [di, dw, de]

    def integrate(self, t: float, x: list, d: list, u: Sequence[float], span: float) -> list:
        """Exact steps where the motor is linear, RK4 sub-steps elsewhere (module docstring)."""
        p = self.p
        if self._c_p is not p:
            self._constants(p)
        if not p.exact_linear:
            return super().integrate(t, x, d, u, span)
        lin = self._lin
        if self._lin_p is not p:
            lin = self._lin = _linear_of(p)
            self._lin_p = p
        # a weak drive (0 < health < 1) is the nominal motor with the gains, the voltage
        # limit and the commanded voltages scaled by health (V = health*min(max(V_c, 0), V_up)
        # = min(max(health*V_c, 0), health*V_up)): its own linear data, the inputs scaled
        health = health_of(u)
        if health == HEALTHY:
            lin_x, u_x = lin, u
        elif health > 0.0:
            lin_x = self._weak_linear(p, health)
            u_x = (u[0], health * u[1], u[2], health * u[3], HEALTHY)
        else:
            lin_x = u_x = None  # a dead drive: coasting, the clamp, RK4
        if x[0] > 0.0:
            x_end = lin_x.whole(x, u_x, span) if lin_x is not None else None
            if x_end is None:
                x_end = lin.clamped(x, u, span)
        else:
            x_end = lin.coast(x, u, span)
        if x_end is not None:
            return x_end
        n = int(math.ceil(span / p.h_int - 1e-9))
        if n < 1:
            n = 1
        hs = span / n
        substep = lin_x.substep if lin_x is not None else None
        clamped = lin.clamped
        coast = lin.coast
        for j in range(n):
            if x[0] > 0.0:
                xn = substep(x, u_x, hs) if lin_x is not None else None
                if xn is None:
                    xn = clamped(x, u, hs)
            else:
                xn = coast(x, u, hs)
            x = xn if xn is not None else self.rk4_substeps(t + j * hs, x, d, u, 1, hs)
        return x

    def _weak_linear(self, p: MotorParams, health: float) -> _Linear:
        """The :class:`_Linear` of the nominal motor equivalent to ``p`` with a drive of
        ``health`` (0 < health < 1): Kp_w, Ki_w and v_max scaled by ``health``."""
        if self._weak_p is not p or self._weak_health != health:
            self._weak_lin = _linear_of(replace(p, Kp_w=p.Kp_w * health, Ki_w=p.Ki_w * health,
                                                v_max=p.v_max * health))
            self._weak_p = p
            self._weak_health = health
        return self._weak_lin

    def constrain(self, x: list) -> list:
        """i >= 0 and w >= 0 (integrator limits)."""
        if x[0] < 0.0:
            x[0] = 0.0
        if x[1] < 0.0:
            x[1] = 0.0
        return x

    def output(self, t: float, x: list, d: list, u: Sequence[float]) -> tuple:
        """(omega, current, voltage) at the current state and inputs (with the present
        parameters: a gain retuned since the last step counts at once)."""
        if self._c_p is not self.p:
            self._constants(self.p)
        v, i_out = self._drive(x[0], x[1], x[2], u)
        return (x[1], i_out, v)
