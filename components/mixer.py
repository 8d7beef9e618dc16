"""Rotor mixer ("Omega Calc" of the thesis models, thesis eqs. 2.8-2.11) and its inverse (thesis
chapter 4): the allocation, written once and used by both the plant and the controller.

Mixer, 'x' configuration, variant OC-A (thesis eqs. 2.8-2.11), with ``wi_s = max(wi, 0)``::

    U1 = b            * ( w1_s^2 + w2_s^2 + w3_s^2 + w4_s^2 )     thrust, kgf as wired
    U2 = b*sin(pi/4)  * ( w1_s^2 - w2_s^2 - w3_s^2 + w4_s^2 )     roll,  kgf (the plant forms l*U2)
    U3 = b*sin(pi/4)  * ( w1_s^2 + w2_s^2 - w3_s^2 - w4_s^2 )     pitch, kgf (the plant forms l*U3)
    U4 = d            * ( w1_s^2 - w2_s^2 + w3_s^2 - w4_s^2 )     yaw,   N.m
    Wr = w1_s - w2_s + w3_s - w4_s                                net rotor speed, rad/s

Mixer, '+' configuration (thesis eq. 2.4 to 2.7, the Q_M form of Optimal_PID), same saturation::

    U1 = b*sum(wi_s^2),  U2 = b*(w4_s^2 - w2_s^2),  U3 = b*(w1_s^2 - w3_s^2),
    U4 = d*(-w1_s^2 + w2_s^2 - w3_s^2 + w4_s^2),  Wr = w1_s - w2_s + w3_s - w4_s

In both configurations the moment arm ``l`` is *not* applied here: the plant multiplies U2 and U3 by
``l`` (thesis eqs. 2.16-2.21). ``mix`` takes ``l`` only so that its signature matches ``invert``.

Variant OC-C (``Model_with_Battery_X``, thesis eqs. 2.8-2.11) flips the signs of U2 and U3:
:func:`flip_roll_pitch`.

Inverse (thesis chapter 4), 'x' only, with ``T`` the per-rotor thrust demand in (rad/s)^2::

    P = u_phi / (4*b*sin(pi/4)*l),  Q = u_th / (4*b*sin(pi/4)*l),  Y = u_psi / (4*d)
    w1 = signedSqrt(T + P + Q + Y),  w2 = signedSqrt(T - P + Q - Y),
    w3 = signedSqrt(T - P - Q + Y),  w4 = signedSqrt(T + P - Q - Y)

so that OC-A applied to the result gives U1 = 4*b*T, l*U2 = u_phi, l*U3 = u_th, U4 = u_psi
whenever every argument is >= 0 (the mixer round trip).
"""

from __future__ import annotations

import math

__all__ = ["SIN_45", "CONFIG_X", "CONFIG_PLUS", "CONFIGURATIONS", "mix", "flip_roll_pitch",
           "invert", "invert_with", "signed_sqrt", "mixer_constants"]

SIN_45 = math.sin(math.pi / 4.0)  # arm projection of the 'x' frame (thesis eqs. 2.8-2.11)
CONFIG_X = 0                      # 'x' configuration, OC-A signs (thesis eqs. 2.8-2.11)
CONFIG_PLUS = 1                   # '+' configuration, thesis eq. 2.4-2.7 (Optimal_PID)
CONFIGURATIONS = {CONFIG_X: "x", CONFIG_PLUS: "+"}


def mix(b: float, d: float, l: float, w1: float, w2: float, w3: float, w4: float,
        config: int = CONFIG_X) -> tuple[float, float, float, float, float]:
    """Rotor speeds to the plant inputs (variant OC-A of thesis eqs. 2.8-2.11, or the '+' form).

    Parameters
    ----------
    b : float
        thrust coefficient, kgf/(rad/s)^2 as wired (units as wired in the thesis scripts)
    d : float
        drag (yaw torque) coefficient, N.m/(rad/s)^2
    l : float
        arm length, m (unused here: the plant forms l*U2 and l*U3; kept for symmetry)
    w1, w2, w3, w4 : float
        rotor speeds, rad/s (negative values are saturated to 0 first)
    config : int
        0 = 'x' (OC-A), 1 = '+'

    Returns
    -------
    tuple of 5 float
        U1 (kgf), U2 (kgf), U3 (kgf), U4 (N.m), Wr (rad/s)

    Raises
    ------
    ValueError
        for an unknown configuration
    """
    # Saturation [0, inf] on each speed (OC-A)
    if w1 < 0.0:
        w1 = 0.0
    if w2 < 0.0:
        w2 = 0.0
    if w3 < 0.0:
        w3 = 0.0
    if w4 < 0.0:
        w4 = 0.0
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    wr = w1 - w2 + w3 - w4
    if config == CONFIG_X:
        bs = b * SIN_45
        return (b * (s1 + s2 + s3 + s4), bs * (s1 - s2 - s3 + s4), bs * (s1 + s2 - s3 - s4),
                d * (s1 - s2 + s3 - s4), wr)
    if config == CONFIG_PLUS:
        return (b * (s1 + s2 + s3 + s4), b * (s4 - s2), b * (s1 - s3),
                d * (-s1 + s2 - s3 + s4), wr)
    raise ValueError(f"mix: unknown configuration {config!r}; expected one of {CONFIGURATIONS}")


def flip_roll_pitch(U: tuple[float, float, float, float, float]
                    ) -> tuple[float, float, float, float, float]:
    """Variant OC-C (``Model_with_Battery_X``): U2 and U3 with the opposite sign.

    Parameters
    ----------
    U : tuple of 5 float
        (U1, U2, U3, U4, Wr) as returned by :func:`mix`

    Returns
    -------
    tuple of 5 float
        (U1, -U2, -U3, U4, Wr)
    """
    U1, U2, U3, U4, Wr = U
    return (U1, -U2, -U3, U4, Wr)


def signed_sqrt(v: float) -> float:
    """signedSqrt: ``sign(v)*sqrt(|v|)``; a negative demand gives a negative speed."""
    return math.sqrt(v) if v >= 0.0 else -math.sqrt(-v)


def mixer_constants(b: float, d: float, l: float) -> tuple[float, float, float]:
    """The inversion's divisors: ``4*b``, ``4*b*sin(pi/4)*l``, ``4*d``.

    Parameters
    ----------
    b : float
        thrust coefficient, kgf/(rad/s)^2
    d : float
        drag coefficient, N.m/(rad/s)^2
    l : float
        arm length, m

    Returns
    -------
    tuple of 3 float
        (4*b in kgf/(rad/s)^2, 4*b*sin(pi/4)*l in kgf.m/(rad/s)^2, 4*d in N.m/(rad/s)^2)
    """
    return 4.0 * b, 4.0 * b * SIN_45 * l, 4.0 * d


def invert(b: float, d: float, l: float, T: float, u_phi: float, u_th: float,
           u_psi: float) -> tuple[float, float, float, float]:
    """Mixer inversion, 'x' configuration (thesis chapter 4).

    Parameters
    ----------
    b : float
        thrust coefficient, kgf/(rad/s)^2
    d : float
        drag coefficient, N.m/(rad/s)^2
    l : float
        arm length, m
    T : float
        per-rotor thrust demand, (rad/s)^2 (thesis chapter 4: ``min(u_z_c, 0)/(-4*b)``)
    u_phi, u_th : float
        roll and pitch torque demands, kgf.m as wired (the l*U2, l*U3 the plant forms)
    u_psi : float
        yaw torque demand, N.m

    Returns
    -------
    tuple of 4 float
        speed commands w1_cmd .. w4_cmd, rad/s (negative where a square demand is negative)
    """
    _, k_pq, k_y = mixer_constants(b, d, l)
    return invert_with(k_pq, k_y, T, u_phi, u_th, u_psi)


def invert_with(k_pq: float, k_y: float, T: float, u_phi: float, u_th: float,
                u_psi: float) -> tuple[float, float, float, float]:
    """:func:`invert` with its divisors ``k_pq = 4*b*sin(pi/4)*l`` and ``k_y = 4*d``
    (:func:`mixer_constants`) computed beforehand, once per parameter set (the controller's
    per-step path).

    Returns
    -------
    tuple of 4 float
        speed commands w1_cmd .. w4_cmd, rad/s
    """
    P = u_phi / k_pq
    Q = u_th / k_pq
    Y = u_psi / k_y
    return (signed_sqrt(T + P + Q + Y), signed_sqrt(T - P + Q - Y),
            signed_sqrt(T - P - Q + Y), signed_sqrt(T + P - Q - Y))
