"""Propeller analysis by momentum theory (the thesis appendix, reconstructed: Figs A.6 to A.8).

The appendix text is lost; the standard relations used instead:

- Ideal induced power in hover (actuator-disc momentum theory, e.g. Leishman, *Principles of
  Helicopter Aerodynamics*, ch. 2): ``P = T^1.5 / sqrt(2*rho*A)``, A = pi*D^2/4, T in N, P in W.
- Thrust from a thrust coefficient: ``T = C_T * rho * n^2 * D^4``, n in rev/s. The default C_T is
  the scripts' b (kgf/(rad/s)^2, units as wired in the thesis scripts) converted to N with g and to
  rev/s: ``C_T = g*b*(2*pi)^2 / (rho*D^4)`` for a 5-inch (0.127 m) propeller.
- Static thrust against pitch and diameter: the empirical static-thrust approximation of
  G. Staples (2013, fitted to Abbott's propeller data),
  ``T = 4.392399e-8 * RPM * D^3.5/sqrt(p) * 4.23333e-4 * RPM * p`` with D and the pitch p in
  inches and T in N (the forward-speed term is 0 in hover).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from quadsim.components import parameters as P

__all__ = ["RHO", "D_5IN", "INCH", "disc_area", "induced_power", "thrust_coefficient",
           "thrust_ct", "static_thrust_staples", "hover_thrust_per_rotor", "report_lines",
           "plot_all"]

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

RHO = 1.225              # kg/m3, ISA sea-level air density
INCH = 0.0254            # m per inch
D_5IN = 5.0 * INCH       # m, 5-inch propeller
PITCH_DEFAULT = 4.5      # in, a common 5-inch propeller pitch (5x4.5)
RPM_MAX = 20000.0        # rpm, the appendix's range (issue 5)
STAPLES_K1 = 4.392399e-8  # N/(rpm.in^2.5 ...), Staples' static-thrust constant
STAPLES_K2 = 4.23333e-4   # (m/s)/(rpm.in), pitch speed per rpm and inch
RPS_PER_RPM = 1.0 / 60.0


def disc_area(D: float = D_5IN) -> float:
    """Rotor disc area pi*D^2/4, m2."""
    return math.pi * D**2 / 4.0


def induced_power(T: npt.ArrayLike, D: float = D_5IN, rho: float = RHO) -> Array:
    """Ideal induced hover power T^1.5/sqrt(2*rho*A), W, for thrust T in N."""
    return np.asarray(T, dtype=float) ** 1.5 / math.sqrt(2.0 * rho * disc_area(D))


def thrust_coefficient(b: float = P.B_THRUST, g: float = P.G, D: float = D_5IN,
                       rho: float = RHO) -> float:
    """C_T (with n in rev/s) equivalent to T = b*omega^2 kgf (units as wired in the thesis scripts),
    dimensionless."""
    return g * b * (2.0 * math.pi) ** 2 / (rho * D**4)


def thrust_ct(rpm: npt.ArrayLike, D: float = D_5IN, C_T: float | None = None,
              rho: float = RHO) -> Array:
    """T = C_T*rho*n^2*D^4, N (C_T default: :func:`thrust_coefficient` for a 5-inch prop)."""
    ct = thrust_coefficient() if C_T is None else C_T
    n = np.asarray(rpm, dtype=float) * RPS_PER_RPM
    return ct * rho * n**2 * D**4


def static_thrust_staples(rpm: npt.ArrayLike, diameter_in: float = 5.0,
                          pitch_in: float = PITCH_DEFAULT) -> Array:
    """Staples' static-thrust approximation (module docstring), N."""
    rpm = np.asarray(rpm, dtype=float)
    return (STAPLES_K1 * rpm * diameter_in**3.5 / math.sqrt(pitch_in)
            * STAPLES_K2 * rpm * pitch_in)


def hover_thrust_per_rotor(weight: float = P.WEIGHT, g: float = P.G,
                           n_rotors: int = 4) -> float:
    """Hover thrust per rotor in N: (weight/4) kgf * g (0.071 kgf with the thesis scripts)."""
    return weight / n_rotors * g


def report_lines() -> list[str]:
    """The numbers ``quadsim propeller`` prints."""
    T = hover_thrust_per_rotor()
    ct = thrust_coefficient()
    n_hover = math.sqrt(T / (ct * RHO * D_5IN**4))
    return [
        f"5-inch propeller: D = {D_5IN:.4f} m, disc area {disc_area():.5f} m2, rho = {RHO} kg/m3",
        f"hover thrust per rotor {T:.4f} N ({T / P.G:.3f} kgf): ideal induced power "
        f"{float(induced_power(T)):.3f} W",
        f"C_T from the scripts' b = {P.B_THRUST:g} kgf/(rad/s)^2: {ct:.5f}; hover at "
        f"{n_hover * 60:.0f} rpm",
        f"Staples static thrust, 5x{PITCH_DEFAULT:g} in at {RPM_MAX:.0f} rpm: "
        f"{float(static_thrust_staples(RPM_MAX)):.3f} N",
    ]


def plot_all(out_dir: str | Path) -> list[Path]:
    """Figs A.6 (power against thrust), A.7 (thrust against rpm for several pitches) and A.8
    (thrust against rpm for several diameters), 0 to 20 000 rpm. Returns the files."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rpm = np.linspace(0.0, RPM_MAX, 401)
    files: list[Path] = []

    g = P.G
    T_hover = hover_thrust_per_rotor()
    kgf_axis = (lambda n: n / g, lambda k: k * g)  # N <-> kgf with the scripts' g

    def hover_line(ax: Any, vertical: bool = False) -> None:
        text = (f"hover thrust per rotor {T_hover:.3f} N (= {T_hover / g:.4f} kgf, "
                "a quarter of the thesis's weight)")
        if vertical:
            ax.axvline(T_hover, color="k", ls=":", label=text)
        else:
            ax.axhline(T_hover, color="k", ls=":", lw=0.9, label=text)

    fig, ax = plt.subplots(figsize=(8, 5))
    T = np.linspace(0.0, 4.0 * T_hover, 200)
    ax.plot(T, induced_power(T), label="ideal induced power, 5-inch disc (momentum theory)")
    hover_line(ax, vertical=True)
    ax.set_xlabel("thrust per rotor [N]")
    ax.set_ylabel("ideal induced power [W]")
    ax.secondary_xaxis("top", functions=kgf_axis).set_xlabel("thrust per rotor [kgf]")
    ax.set_title("power against thrust: P = T^1.5 / sqrt(2 rho A), rho = 1.225 kg/m3")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    files.append(out / "figA_6_power_vs_thrust.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)

    model = thrust_ct(rpm)
    ratio = float(static_thrust_staples(RPM_MAX, 5.0, PITCH_DEFAULT) / thrust_ct(RPM_MAX))
    n_hover = 60.0 * math.sqrt(T_hover / (thrust_coefficient() * RHO * D_5IN**4))
    note = (f"Solid: Staples' static-thrust fit to measured propellers. Dashed: the thesis "
            f"model's rotor, T = b \u03c9\u00b2 with the scripts' b = {P.B_THRUST:g} "
            f"kgf/(rad/s)\u00b2\n(converted to N with g = {g:g}); it hovers at "
            f"{n_hover:.0f} rpm and gives 1/{ratio:.1f} of Staples' 5x{PITCH_DEFAULT:g} in "
            "thrust at any speed (both grow as rpm\u00b2). The thrust-stand log agrees with "
            "the scripts' b (quadsim identify), not with Staples' fit.")

    def thrust_axes(ax: Any, title: str) -> None:
        ax.plot(rpm, model, "k--", label="thesis model: T = b \u03c9\u00b2 (scripts' b)")
        hover_line(ax)
        ax.set_xlabel("speed [rpm]")
        ax.set_ylabel("static thrust per rotor [N]")
        ax.secondary_yaxis("right", functions=kgf_axis).set_ylabel("[kgf]")
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
        ax.figure.text(0.01, 0.01, note, fontsize=7, va="bottom", wrap=True)
        ax.figure.tight_layout(rect=(0, 0.1, 1, 1))

    fig, ax = plt.subplots(figsize=(8, 5.6))
    for i, pitch in enumerate((3.0, 3.5, 4.0, 4.5, 5.0)):
        ax.plot(rpm, static_thrust_staples(rpm, 5.0, pitch), color=f"C{i}",
                label=f"Staples, 5x{pitch:g} in")
    thrust_axes(ax, "static thrust against pitch, 5-inch propellers")
    files.append(out / "figA_7_thrust_vs_pitch.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 5.6))
    for i, diameter in enumerate((4.0, 5.0, 6.0, 7.0)):
        ax.plot(rpm, static_thrust_staples(rpm, diameter, PITCH_DEFAULT), color=f"C{i}",
                label=f"Staples, {diameter:g}x{PITCH_DEFAULT:g} in")
    thrust_axes(ax, f"static thrust against diameter, pitch {PITCH_DEFAULT:g} in")
    files.append(out / "figA_8_thrust_vs_diameter.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)
    return files
