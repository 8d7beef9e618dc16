"""Motor frequency analysis: ODE transfer function, tf1, ARX identification (thesis section 2.4,
Motor_Dynamics.slx).

Open loop (thesis section 2.4.2), away from the i >= 0 and w >= 0 limits::

    w/V = Kt / ( L*Jr*s^2 + (L*b_m + R*Jr)*s + (R*b_m + Kt*Kemf) )

Unity speed feedback V = w_cmd - w (thesis section 2.4.3) gives w/w_cmd = G/(1 + G), characteristic
polynomial L*Jr*s^2 + (L*b_m + R*Jr)*s + (R*b_m + Kt*Kemf + Kt).

``tf1`` of MotorDynamics.m (thesis section 2.4.2), identified by the author with the System
Identification toolbox: (0.001993*s + 3.111e7)/(s^2 + 1004*s + 8.304e4).

Identification from a simulated step (as step 4 of MotorDynamics.m): the motor model in
open loop, 1 V step at t = 0, sampled every Ts = 1e-4 s; ARX [na nb nk] = [2 1 1]::

    y[k] + a1*y[k-1] + a2*y[k-2] = b1*u[k-1]     ->   H(z) = b1*z / (z^2 + a1*z + a2)

fitted by linear least squares, then mapped to continuous time by the inverse Tustin
substitution z = (1 + s*Ts/2)/(1 - s*Ts/2) (MATLAB ``d2c(..., 'tustin')``).
Frequency responses, margins and pole-zero maps use python-control.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import control
import numpy as np
import numpy.typing as npt

from quadsim.components import parameters as P
from quadsim.components.motor import LOOP_OPEN, SUPPLY_UNLIMITED, Motor, MotorParams, transfer_function

__all__ = [
    "TF1_NUM", "TF1_DEN", "TS_ARX", "motor_params", "ode_tf", "closed_loop", "tf1",
    "gain_db", "step_data", "arx_211", "tustin_to_continuous", "Identified", "identify_step",
    "plot_all", "report_lines",
]

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

TF1_NUM = (0.001993, 3.111e7)      # tf1 numerator (MotorDynamics.m)
TF1_DEN = (1.0, 1004.0, 8.304e4)   # tf1 denominator (MotorDynamics.m)
TS_ARX = 1e-4                      # s, ARX sample period (MotorDynamics.m)
STEP_VOLTS = 1.0                   # V, open-loop step amplitude (Motor_Dynamics.slx loops 1 and 6)
STEP_DURATION = 0.5                # s, simulated step length used for the fit
GAIN_FREQS = (1.0, 100.0, 1000.0)  # rad/s, the thesis's quoted frequencies (thesis section 2.4.2)
KT_LOG = 2.3657307239e-3           # N.m/A, the thrust-stand log median MotorDynamics.m simulates
V_CMD = 3                          # index of the motor's v_cmd input (components.motor.Motor)
ORIGIN_TOL = 1e-9                  # rad/s, a pole or zero this close to 0 is at the origin
W_STATE = 1                        # index of the rotor-speed state w


def motor_params(Kt: float = P.KT, **changes: Any) -> MotorParams:
    """Motor parameters of the thesis scripts with the given torque constant (and other changes)."""
    return replace(MotorParams(), Kt=Kt, **changes)


def ode_tf(p: MotorParams | None = None) -> control.TransferFunction:
    """Open-loop w/V of thesis section 2.4.2 (components.motor.transfer_function), (rad/s)/V."""
    num, den = transfer_function(p if p is not None else motor_params())
    return control.tf(list(num), list(den))


def closed_loop(G: control.TransferFunction) -> control.TransferFunction:
    """Unity feedback w/w_cmd = G/(1 + G) (thesis section 2.4.3)."""
    return control.feedback(G, 1)


def tf1() -> control.TransferFunction:
    """The author's identified transfer function (MotorDynamics.m)."""
    return control.tf(list(TF1_NUM), list(TF1_DEN))


def gain_db(G: control.TransferFunction, omega: float) -> float:
    """|G(j*omega)| in dB."""
    return float(20.0 * np.log10(abs(complex(G(1j * omega)))))


def step_data(p: MotorParams | None = None, Ts: float = TS_ARX,
              duration: float = STEP_DURATION,
              volts: float = STEP_VOLTS) -> tuple[Array, Array, Array]:
    """Open-loop step of the motor model (components.motor.Motor), sampled every Ts.

    The model runs in open loop (``loop = LOOP_OPEN``: the applied voltage is the ``v_cmd``
    input), with no voltage limit and no current clamp, as Motor_Model loop 6; its
    internal RK4 step ``h_int`` and the i >= 0, w >= 0 limits are those of the component.

    Returns
    -------
    t, u, y : ndarray
        time s, applied voltage V, rotor speed rad/s; shape=(n,), y[0] = 0
    """
    p = p if p is not None else motor_params()
    p = replace(p, loop=LOOP_OPEN, supply=SUPPLY_UNLIMITED, current_clamp=False)
    motor = Motor(p, name="motor_step")
    n = int(round(duration / Ts)) + 1
    u_in = list(motor.u)
    u_in[V_CMD] = volts
    motor.set_inputs(u_in)
    y = np.empty(n)
    y[0] = motor.x[W_STATE]
    for k in range(1, n):
        motor.step((k - 1) * Ts, Ts)
        y[k] = motor.x[W_STATE]
    return np.arange(n) * Ts, np.full(n, volts), y


def arx_211(u: Array, y: Array) -> tuple[float, float, float]:
    """Least-squares ARX [2 1 1]: y[k] = -a1*y[k-1] - a2*y[k-2] + b1*u[k-1].

    Returns
    -------
    a1, a2, b1 : float
    """
    Phi = np.column_stack([-y[1:-1], -y[:-2], u[1:-1]])
    coef, *_ = np.linalg.lstsq(Phi, y[2:], rcond=None)
    a1, a2, b1 = (float(c) for c in coef)
    return a1, a2, b1


def tustin_to_continuous(num_z: Any, den_z: Any, Ts: float) -> control.TransferFunction:
    """Inverse Tustin: substitute z = (1 + s*Ts/2)/(1 - s*Ts/2) in num_z(z)/den_z(z).

    Both polynomials (highest power first) are multiplied by (1 - s*Ts/2)^n, n = deg(den_z),
    so the result is proper; the denominator is normalised to be monic.
    """
    num_z = np.atleast_1d(np.asarray(num_z, dtype=float))
    den_z = np.atleast_1d(np.asarray(den_z, dtype=float))
    n = den_z.size - 1
    plus = np.array([Ts / 2.0, 1.0])     # 1 + s*Ts/2
    minus = np.array([-Ts / 2.0, 1.0])   # 1 - s*Ts/2

    def substitute(c: Array) -> Array:
        deg = c.size - 1
        out = np.zeros(1)
        for k, ck in enumerate(c):
            power = deg - k  # z^power
            term = np.array([ck])
            for _ in range(power):
                term = np.polymul(term, plus)
            for _ in range(n - power):
                term = np.polymul(term, minus)
            out = np.polyadd(out, term)
        return out

    num_s = substitute(num_z)
    den_s = substitute(den_z)
    lead = den_s[0]
    return control.tf(num_s / lead, den_s / lead)


@dataclass(frozen=True)
class Identified:
    """ARX [2 1 1] fit of a simulated step and its continuous-time equivalent."""

    a1: float
    a2: float
    b1: float
    Ts: float
    discrete: control.TransferFunction
    continuous: control.TransferFunction


def identify_step(p: MotorParams | None = None, Ts: float = TS_ARX,
                  duration: float = STEP_DURATION) -> Identified:
    """Simulate the open-loop 1 V step and identify it (module docstring)."""
    _, u, y = step_data(p, Ts, duration)
    a1, a2, b1 = arx_211(u, y)
    num_z, den_z = [b1, 0.0], [1.0, a1, a2]
    Hd = control.tf(num_z, den_z, Ts)
    return Identified(a1, a2, b1, Ts, Hd, tustin_to_continuous(num_z, den_z, Ts))


def _poles(G: control.TransferFunction) -> Array:
    return np.sort_complex(np.asarray(control.poles(G)))


def report_lines(Kt_values: tuple[float, ...] = (P.KT, KT_LOG)) -> list[str]:
    """The numbers ``quadsim motor-analysis`` prints."""
    lines = []
    for Kt in Kt_values:
        p = motor_params(Kt)
        G = ode_tf(p)
        num = np.asarray(G.num[0][0])
        den = np.asarray(G.den[0][0])
        lines.append(f"ODE (Kt = {Kt:g}): w/V = {num[-1]:.6g}/(s^2 + {den[1]:.6g} s + "
                     f"{den[2]:.6g}), DC gain {float(G.dcgain()):.6g} (rad/s)/V, "
                     f"poles {np.round(_poles(G).real, 2).tolist()}")
        Gc = closed_loop(G)
        lines.append(f"  closed loop poles {np.round(_poles(Gc), 2).tolist()}, "
                     f"DC gain {float(Gc.dcgain()):.6g}")
        ident = identify_step(p)
        Gi = ident.continuous
        lines.append(f"  ARX[2 1 1] + Tustin: DC gain {float(Gi.dcgain()):.6g}, poles "
                     f"{np.round(_poles(Gi), 2).tolist()}")
    T1 = tf1()
    gains = ", ".join(f"{gain_db(T1, w):.2f} dB at {w:g} rad/s" for w in GAIN_FREQS)
    lines.append(f"tf1: DC gain {float(T1.dcgain()):.6g}, poles "
                 f"{np.round(_poles(T1).real, 3).tolist()}; {gains}")
    gm, pm, wcg, wcp = control.margin(T1)
    lines.append(f"tf1 margins: gain {gm:.4g}, phase {pm:.4g} deg at {wcp:.5g} rad/s")
    return lines


def _phase_deg(sys: Any, H: npt.ArrayLike) -> np.ndarray:
    """Unwrapped phase of the response ``H`` in degrees, on the branch that starts at the
    low-frequency asymptote -90 deg per pole at the origin (+90 per zero there): a loop
    with three integrators starts at -270 deg, not at the +90 of the principal value."""
    phase = np.degrees(np.unwrap(np.angle(np.asarray(H))))
    at_origin = (int(np.sum(np.abs(control.poles(sys)) < ORIGIN_TOL))
                 - int(np.sum(np.abs(control.zeros(sys)) < ORIGIN_TOL)))
    return phase + 360.0 * np.round((-90.0 * at_origin - phase[0]) / 360.0)


def _poly_text(c: Array) -> str:
    """``s^2 + 1004 s + 8.304e+04`` of the coefficients ``c`` (highest power first)."""
    c = np.asarray(c, dtype=float).ravel()
    n = len(c) - 1
    terms = []
    for k, a in enumerate(c):
        power = n - k
        if a == 0.0:
            continue
        mag = f"{abs(a):.4g}"
        var = "" if power == 0 else ("s" if power == 1 else "s\u00b2" if power == 2
                                     else f"s^{power}")
        body = var if (var and mag == "1") else (f"{mag} {var}".strip())
        terms.append(("- " if a < 0 else "+ ") + body)
    text = " ".join(terms) or "0"
    return text[2:] if text.startswith("+ ") else "-" + text[2:]


def tf_text(sys: Any) -> str:
    """A transfer function as one line: ``(0.001993 s + 3.111e+07)/(s² + 1004 s + 8.304e+04)``."""
    num, den = (np.asarray(x, dtype=float).ravel() for x in control.tfdata(sys))
    num = np.trim_zeros(num, "f")
    n, d = _poly_text(num), _poly_text(den)
    return f"({n})/({d})" if len(num) > 1 else f"{n}/({d})"


#: pole-zero map: the view spans this many times the largest pole magnitude
PZ_VIEW = 1.35


def pz_plot(systems: dict, title: str, path: str | Path) -> Path:
    """Pole-zero map of ``systems`` (label -> python-control system) scaled to the poles:
    zeros outside the view (Tustin's at +-2/Ts, tf1's far zero) are drawn as arrows on the
    edge, with their value. Returns ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    poles = {k: np.asarray(control.poles(s)) for k, s in systems.items()}
    zeros = {k: np.asarray(control.zeros(s)) for k, s in systems.items()}
    every = np.concatenate(list(poles.values()))
    r = PZ_VIEW * max(float(np.abs(every).max()), 1.0)
    im = float(np.abs(every.imag).max())
    x_lo, x_hi = -r, 0.3 * r
    y_hi = PZ_VIEW * im if im > 0.1 * r else 0.3 * r
    fig, ax = plt.subplots(figsize=(9, 6.5))
    markers = ("x", "+", "1", "2")
    for k, label in enumerate(systems):
        color = f"C{k}"
        ax.plot(poles[label].real, poles[label].imag, markers[k % 4], ms=12 - 2 * k, mew=2,
                color=color, label=f"poles of {label}", linestyle="none")
        inside = [z for z in zeros[label] if x_lo <= z.real <= x_hi and abs(z.imag) <= y_hi]
        outside = [z for z in zeros[label] if z not in inside]
        if inside:
            ax.plot([z.real for z in inside], [z.imag for z in inside], "o", mfc="none",
                    ms=9, color=color, label=f"zeros of {label}", linestyle="none")
        for j, z in enumerate(outside):
            x = min(max(z.real, x_lo), x_hi)
            y = min(max(z.imag, -y_hi), y_hi)
            arrow = ">" if z.real > x_hi else "<" if z.real < x_lo else "^" if y > 0 else "v"
            if arrow in "<>":  # one system's arrows a little above the other's
                y += 0.04 * y_hi * k
            ax.plot([x], [y], arrow, ms=10, color=color, clip_on=False,
                    label=f"zeros of {label.split(':')[0]} beyond the view"
                    if j == 0 else None, linestyle="none")
            dx = -8 if arrow == ">" else 8
            ax.annotate(f"zero at {z.real:.4g} rad/s (off scale)", (x, y),
                        xytext=(dx, 14 + 14 * (k + j)), textcoords="offset points",
                        ha="right" if arrow == ">" else "left", fontsize=8, color=color)
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(-y_hi, y_hi)
    ax.axvline(0, color="k", lw=0.8)
    ax.axhline(0, color="k", lw=0.4)
    ax.set_xlabel("real part [rad/s]")
    ax.set_ylabel("imaginary part [rad/s]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def bode_plot(systems: dict, w: npt.ArrayLike, title: str, path: str | Path) -> Path:
    """Write a Bode plot (magnitude in dB, unwrapped phase in deg) of ``systems`` (label ->
    python-control system) over the frequencies ``w`` (rad/s) to ``path``; returns it."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, sys in systems.items():
        H = np.asarray(control.frequency_response(sys, w).complex).ravel()
        ax1.semilogx(w, 20 * np.log10(np.abs(H)), label=label)
        ax2.semilogx(w, _phase_deg(sys, H), label=label)
    ax1.set_ylabel("magnitude [dB]")
    ax1.set_title(title)
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=7 if max(len(k) for k in systems) > 30 else None)
    ax2.set_ylabel("phase [deg]")
    ax2.set_xlabel("frequency [rad/s]")
    ax2.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_all(out_dir: str | Path, Kt: float = KT_LOG) -> list[Path]:
    """Bode and pole-zero plots, open and closed loop (thesis Figs 2.41-2.43, 2.47), and the
    step against tf1. Returns the files written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    p = motor_params(Kt)
    G = ode_tf(p)
    T1 = tf1()
    ident = identify_step(p)
    systems = {
        f"model ODE: {tf_text(G)}": G,
        f"author's identified tf1 (MotorDynamics.m): {tf_text(T1)}": T1,
        f"ARX [2 1 1] of a simulated step + inverse Tustin: {tf_text(ident.continuous)}":
            ident.continuous,
    }
    w = np.logspace(-1, 5, 600)
    files: list[Path] = []

    def bode(sys_map: dict, title: str, name: str) -> None:
        files.append(bode_plot(sys_map, w, title, out / name))

    def pzmap(sys_map: dict, title: str, name: str) -> None:
        files.append(pz_plot(sys_map, title, out / name))

    bode(systems, f"motor open loop \u03c9/V [(rad/s)/V] (Kt = {Kt:g} N.m/A)",
         "fig2_42_bode_open_loop.png")
    pzmap(systems, f"motor open loop \u03c9/V: poles and zeros (Kt = {Kt:g} N.m/A)",
          "fig2_43_pzmap_open_loop.png")
    closed = {}
    for k, v in systems.items():
        c = closed_loop(v)
        closed[k.split(":")[0] + ", closed loop: " + tf_text(c)] = c
    bode(closed, "motor unity-feedback closed loop \u03c9/\u03c9_cmd",
         "fig2_47_bode_closed_loop.png")
    pzmap(closed, "motor unity-feedback closed loop \u03c9/\u03c9_cmd: poles and zeros",
          "fig2_47_pzmap_closed_loop.png")
    # step response of the model against tf1 (Fig 2.41)
    t, _, y = step_data(p, duration=0.1)
    _, y1 = control.step_response(T1, T=t)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(t, y, label="motor model, 1 V step")
    ax.plot(t, np.asarray(y1).ravel(), "--", label=f"author's identified tf1: {tf_text(T1)}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("rotor speed \u03c9 [rad/s]")
    ax.set_title(f"open-loop motor, 1 V step (Kt = {Kt:g} N.m/A)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "fig2_41_step.png", dpi=120)
    plt.close(fig)
    files.append(out / "fig2_41_step.png")
    return files
