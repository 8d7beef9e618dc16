"""Linearised hover model and the loop transfer functions of the PI-D controller.

Plant (thesis section 2.2, 'x' mixer, T-A, units as wired in the thesis scripts), state order of
``quadsim.components.plant.STATE_NAMES`` (X, Y, Z, X_dot, Y_dot, Z_dot, phi, theta, psi, and rates),
inputs the rotor speeds w1..w4. Hover: every angle and rate 0, Z < 0 (airborne), all rotors at
w_h = sqrt(m*g/(4*b)) (U1 = m*g kgf as wired, so U1/m = g). Around it, with a = U1/m = g:

    X_ddot   = -g*theta - (Ax/m)*X_dot          (d/dtheta of a*(s_phi s_psi - c_phi c_psi s_theta))
    Y_ddot   =  g*phi   - (Ay/m)*Y_dot
    Z_ddot   = -dU1/m   - (Ay/m)*Z_dot          (the Z drag uses Ay as wired)
    phi_ddot   = l*dU2/Ixx,  theta_ddot = l*dU3/Iyy,  psi_ddot = dU4/Izz

(the gyroscopic and rate-product terms are products of quantities that vanish at hover, and
Wr = 0). The mixer (OC-A) linearised at w_h: dU/dw_i = 2*w_h*[b, b*s*r_i, b*s*p_i, d*y_i] with
s = sin(pi/4) and the signs r = (+,-,-,+), p = (+,+,-,-), y = (+,-,+,-) of thesis eqs. 2.8-2.11.

Loops, around hover, with the controller of thesis chapter 4 (its mixer inversion makes U1 = -u_z,
l*U2 = u_phi, l*U3 = u_th, U4 = u_psi):

    altitude:  Z/u_z = 1/(m s^2),           C_z = Kp + Ki/s + Kd*s   (D on vz_s)
    roll:      phi/u_phi = 1/(Ixx s^2),     C = Kp + Ki/s + Kd*s     (D on the gyro rate)
    pitch:     theta/u_th = 1/(Iyy s^2)
    yaw rate:  psi_dot/u_psi = 1/(Izz s),   C = Kp + Ki/s            (Kd = 0)

The loop transfer L = C*G is the same whether D acts on the error or on the measurement; the
reference-to-output closed loop uses only the PI part in the numerator: (Kp + Ki/s)*G/(1 + L).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import control
import numpy as np
import numpy.typing as npt

from quadsim.components.controller import ControllerParams
from quadsim.components.plant import PlantParams

__all__ = ["hover_speed", "mixer_jacobian", "state_space", "Loop", "loops", "margins",
           "report_lines", "plot_all", "HOVER_Z"]

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

HOVER_Z = -1.0   # m, an airborne altitude (the Z <= 0 limit inactive)
S45 = math.sin(math.pi / 4.0)
ROLL_SIGNS = (1.0, -1.0, -1.0, 1.0)   # thesis eqs. 2.8-2.11, U2
PITCH_SIGNS = (1.0, 1.0, -1.0, -1.0)  # thesis eqs. 2.8-2.11, U3
YAW_SIGNS = (1.0, -1.0, 1.0, -1.0)    # thesis eqs. 2.8-2.11, U4
N_STATES = 12
IZ, IXD, IYD, IZD, IPHI, ITH, IPSI, IPHID, ITHD, IPSID = 2, 3, 4, 5, 6, 7, 8, 9, 10, 11


def hover_speed(p: PlantParams | None = None) -> float:
    """w_h = sqrt(m*g/(4*b)) rad/s (derived from the thesis scripts: 2491.2434 rad/s)."""
    p = p if p is not None else PlantParams()
    return math.sqrt(p.m * p.g / (4.0 * p.b))


def mixer_jacobian(p: PlantParams | None = None) -> Array:
    """dU/dw at hover, shape=(4, 4): rows U1..U4 (kgf, kgf, kgf, N.m per rad/s)."""
    p = p if p is not None else PlantParams()
    w = hover_speed(p)
    return 2.0 * w * np.array([
        [p.b] * 4,
        [p.b * S45 * s for s in ROLL_SIGNS],
        [p.b * S45 * s for s in PITCH_SIGNS],
        [p.d * s for s in YAW_SIGNS],
    ])


def state_space(p: PlantParams | None = None) -> tuple[Array, Array, Array]:
    """Analytic hover linearisation (module docstring).

    Returns
    -------
    A : ndarray, shape=(12, 12)
    B : ndarray, shape=(12, 4)
        with respect to the rotor speeds w1..w4, rad/s
    B_U : ndarray, shape=(12, 4)
        with respect to U1..U4 (B = B_U @ mixer_jacobian)
    """
    p = p if p is not None else PlantParams()
    A = np.zeros((N_STATES, N_STATES))
    for k in range(3):
        A[k, k + 3] = 1.0          # position rates
        A[IPHI + k, IPHID + k] = 1.0  # angle rates
    A[IXD, ITH] = -p.g
    A[IYD, IPHI] = p.g
    A[IXD, IXD] = -p.Ax / p.m
    A[IYD, IYD] = -p.Ay / p.m
    A[IZD, IZD] = -(p.Az if p.drag_z_uses_Az else p.Ay) / p.m
    B_U = np.zeros((N_STATES, 4))
    B_U[IZD, 0] = -1.0 / p.m
    B_U[IPHID, 1] = p.l / p.Ixx
    B_U[ITHD, 2] = p.l / p.Iyy
    B_U[IPSID, 3] = 1.0 / p.Izz
    return A, B_U @ mixer_jacobian(p), B_U


@dataclass(frozen=True)
class Loop:
    """One control loop around hover: plant G, controller C, loop L = C*G, closed loop T."""

    name: str
    plant: control.TransferFunction
    controller: control.TransferFunction
    loop: control.TransferFunction
    closed: control.TransferFunction


def _loop(name: str, G: control.TransferFunction, Kp: float, Ki: float,
          Kd: float) -> Loop:
    s = control.tf("s")
    C = Kp + Ki / s + Kd * s
    C_ref = Kp + Ki / s
    L = control.minreal(C * G, verbose=False)
    T = control.minreal(C_ref * G / (1 + L), verbose=False)
    return Loop(name, G, C, L, T)


def loops(p: PlantParams | None = None, c: ControllerParams | None = None) -> dict[str, Loop]:
    """The altitude, roll, pitch and yaw-rate loops (module docstring)."""
    p = p if p is not None else PlantParams()
    c = c if c is not None else ControllerParams()
    s = control.tf("s")
    return {
        "altitude": _loop("altitude", 1 / (p.m * s**2), c.Kp_z, c.Ki_z, c.Kd_z),
        "roll": _loop("roll", 1 / (p.Ixx * s**2), c.Kp_phi, c.Ki_phi, c.Kd_phi),
        "pitch": _loop("pitch", 1 / (p.Iyy * s**2), c.Kp_theta, c.Ki_theta, c.Kd_theta),
        "yaw_rate": _loop("yaw_rate", 1 / (p.Izz * s), c.Kp_psi, c.Ki_psi, c.Kd_psi),
    }


def margins(loop: Loop) -> tuple[float, float, float, float]:
    """(gain margin, phase margin deg, phase-crossover and gain-crossover frequencies rad/s)."""
    gm, pm, wcg, wcp = control.margin(loop.loop)
    return float(gm), float(pm), float(wcg), float(wcp)


def gain_range(loop: Loop) -> tuple[float, float]:
    """(lowest, highest) factor on the loop gain that keeps the closed loop stable, from every
    phase crossover: a crossover margin below 1 bounds a gain *reduction* (the loops here are
    conditionally stable: the plant's double integrator and the controller's integrator give
    -270 deg at low frequency), one above 1 an increase; none means no bound that side."""
    gms = np.atleast_1d(control.stability_margins(loop.loop, returnall=True)[0])
    gms = [float(g) for g in gms if np.isfinite(g) and g > 0]
    low = max((g for g in gms if g < 1.0), default=0.0)
    high = min((g for g in gms if g > 1.0), default=math.inf)
    return low, high


def report_lines() -> list[str]:
    """The numbers ``quadsim linearize`` prints."""
    lines = [f"hover speed {hover_speed():.4f} rad/s"]
    for name, lp in loops().items():
        _gm, pm, _, wcp = margins(lp)
        low, high = gain_range(lp)
        if low == 0.0 and math.isinf(high):
            gain = "stable for any loop-gain factor"
        else:
            gain = (f"stable for loop-gain factors from {low:.3g} to "
                    + ("any increase" if math.isinf(high) else f"{high:.3g}")
                    + (" (conditionally stable: too little gain destabilises it)"
                       if low > 0 else ""))
        poles = np.sort_complex(np.asarray(control.poles(lp.closed)))
        lines.append(f"{name}: phase margin {pm:.2f} deg at {wcp:.4g} rad/s; {gain}; "
                     f"closed-loop poles {np.round(poles, 3).tolist()}")
    return lines


def plot_all(out_dir: str | Path) -> list[Path]:
    """Bode plots of each loop transfer and closed loop. Returns the files written."""
    from .motor_freq import bode_plot

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    w = np.logspace(-2, 3, 500)
    files: list[Path] = []
    for name, lp in loops().items():
        _gm, pm, _, wcp = margins(lp)
        files.append(bode_plot({"loop L = C G": lp.loop, "closed loop": lp.closed}, w,
                               f"{name} loop at hover: phase margin {pm:.1f} deg at "
                               f"{wcp:.3g} rad/s", out / f"bode_{name}.png"))
    return files
