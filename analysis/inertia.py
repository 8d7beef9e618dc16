"""Moment-of-inertia estimate from component geometry (the thesis appendix, reconstructed).

The thesis appendix with the author's derivation is lost; this module uses the
standard rigid-body formulas (any dynamics text, e.g. Meriam & Kraige, *Engineering Mechanics:
Dynamics*, table of mass moments of inertia). About each primitive's own centre:

    solid cylinder (radius r, height h, axis e_z): I_zz = m r^2/2, I_xx = I_yy = m (3 r^2 + h^2)/12
    cuboid (sides a, b, c along x, y, z):            I_xx = m (b^2 + c^2)/12 (and cyclically)
    thin rod (length L, unit axis n):                I = m L^2/12 * (E - n n^T)
    point mass:                                      I = 0

and each is moved to the vehicle's centre of mass by the parallel-axis theorem in tensor form,
``I_O = I_C + m (|d|^2 E - d d^T)``, d the offset from the vehicle centre of mass.

Default component list (assumed, since the appendix is lost): a 0.284 kg vehicle (the thesis
scripts) in the 'x' layout with the scripts' arm l = 0.23 m (the thesis scripts), four motors with
5-inch propellers:

    motors  4 x 28 g  solid cylinders r = 14 mm, h = 20 mm (propeller mass included), at the arm
            tips, centred 10 mm above the arm plane
    ESCs    4 x 6 g   cuboids 25 x 12 x 5 mm on the arms at l/2
    arms    4 x 12 g  thin rods of length l from the centre, at 45, 135, 225, 315 degrees
    body    100 g     cuboid 75 x 75 x 30 mm at the centre (battery, flight controller, frame plate)

These give Ixx = Iyy = 3.62e-3 and Izz = 7.19e-3 kg.m2, about 0.48 and 0.55 of the
scripts' 7.5e-3 and 1.3e-2
(:func:`compare_with_scripts` reports the ratios).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import numpy.typing as npt

from quadsim.components import parameters as P

__all__ = ["Component", "cylinder", "cuboid", "rod", "point", "parallel_axis",
           "inertia_tensor", "centre_of_mass", "total_mass", "default_components",
           "compare_with_scripts", "report_lines", "group_inertia", "plot_all"]

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

# default geometry (module docstring; assumptions, the appendix is lost)
N_ROTORS = 4
MOTOR_MASS = 0.028          # kg, motor + 5-inch propeller
MOTOR_RADIUS = 0.014        # m
MOTOR_HEIGHT = 0.020        # m
MOTOR_Z = -0.010            # m, motor centre above the arm plane (NED: up is -z)
ESC_MASS = 0.006            # kg
ESC_SIZE = (0.025, 0.012, 0.005)  # m, along the arm, across, thickness
ARM_MASS = 0.012            # kg
BODY_SIZE = (0.075, 0.075, 0.030)  # m, square plan (symmetric about x and y)
BODY_MASS = P.WEIGHT - N_ROTORS * (MOTOR_MASS + ESC_MASS + ARM_MASS)  # kg, the rest: 0.100
ARM_ANGLES_DEG = (45.0, 135.0, 225.0, 315.0)  # 'x' layout (thesis eqs. 2.8-2.11)


@dataclass(frozen=True)
class Component:
    """One rigid part: mass kg, inertia about its own centre kg.m2 (3x3, vehicle axes) and the
    position of that centre m (vehicle axes, shape=(3,))."""

    name: str
    mass: float
    inertia: tuple[tuple[float, float, float], ...]
    position: tuple[float, float, float]


def _component(name: str, mass: float, I: Array, position: Sequence[float]) -> Component:
    return Component(name, float(mass), tuple(tuple(float(v) for v in row) for row in I),
                     tuple(float(v) for v in position))


def cylinder(name: str, mass: float, radius: float, height: float,
             position: Sequence[float]) -> Component:
    """Solid cylinder with its axis along the vehicle z axis."""
    i_axis = mass * radius**2 / 2.0
    i_perp = mass * (3.0 * radius**2 + height**2) / 12.0
    return _component(name, mass, np.diag([i_perp, i_perp, i_axis]), position)


def cuboid(name: str, mass: float, a: float, b: float, c: float,
           position: Sequence[float], yaw: float = 0.0) -> Component:
    """Cuboid with sides a, b, c along its x, y, z axes, turned by ``yaw`` rad about z."""
    I = np.diag([mass * (b**2 + c**2) / 12.0, mass * (a**2 + c**2) / 12.0,
                 mass * (a**2 + b**2) / 12.0])
    R = np.array([[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0],
                  [0.0, 0.0, 1.0]])
    return _component(name, mass, R @ I @ R.T, position)


def rod(name: str, mass: float, length: float, axis: Sequence[float],
        position: Sequence[float]) -> Component:
    """Thin rod of the given length along ``axis``, centred at ``position``."""
    n = np.asarray(axis, dtype=float)
    n = n / np.linalg.norm(n)
    return _component(name, mass, mass * length**2 / 12.0 * (np.eye(3) - np.outer(n, n)),
                      position)


def point(name: str, mass: float, position: Sequence[float]) -> Component:
    """Point mass."""
    return _component(name, mass, np.zeros((3, 3)), position)


def parallel_axis(inertia: Array, mass: float, offset: Sequence[float]) -> Array:
    """Inertia about a point at ``-offset`` from the centre: I + m (|d|^2 E - d d^T)."""
    d = np.asarray(offset, dtype=float)
    return np.asarray(inertia, dtype=float) + mass * (float(d @ d) * np.eye(3) - np.outer(d, d))


def total_mass(parts: Sequence[Component]) -> float:
    """Sum of the masses, kg."""
    return float(sum(p.mass for p in parts))


def centre_of_mass(parts: Sequence[Component]) -> Array:
    """Mass-weighted mean position, m, shape=(3,)."""
    return sum(p.mass * np.asarray(p.position) for p in parts) / total_mass(parts)


def inertia_tensor(parts: Sequence[Component], about: Sequence[float] | None = None) -> Array:
    """Inertia tensor of the assembly about ``about`` (default: its centre of mass), kg.m2."""
    origin = centre_of_mass(parts) if about is None else np.asarray(about, dtype=float)
    return sum(parallel_axis(np.asarray(p.inertia), p.mass, np.asarray(p.position) - origin)
               for p in parts)


def default_components(arm: float = P.ARM) -> list[Component]:
    """The assumed 5-inch, 0.284 kg quadcopter of the module docstring ('x' layout)."""
    parts: list[Component] = [cuboid("body", BODY_MASS, *BODY_SIZE, position=(0.0, 0.0, 0.0))]
    for k, deg in enumerate(ARM_ANGLES_DEG, start=1):
        a = math.radians(deg)
        u = np.array([math.cos(a), math.sin(a), 0.0])
        parts.append(rod(f"arm{k}", ARM_MASS, arm, u, 0.5 * arm * u))
        parts.append(cuboid(f"esc{k}", ESC_MASS, *ESC_SIZE, position=0.5 * arm * u, yaw=a))
        parts.append(cylinder(f"motor{k}", MOTOR_MASS, MOTOR_RADIUS, MOTOR_HEIGHT,
                              arm * u + np.array([0.0, 0.0, MOTOR_Z])))
    return parts


def compare_with_scripts(parts: Sequence[Component] | None = None) -> dict[str, float]:
    """Principal-axis estimates and their ratios to the thesis scripts' Ixx, Iyy, Izz."""
    parts = default_components() if parts is None else parts
    I = inertia_tensor(parts)
    est = {"Ixx": float(I[0, 0]), "Iyy": float(I[1, 1]), "Izz": float(I[2, 2])}
    ref = {"Ixx": P.IXX, "Iyy": P.IYY, "Izz": P.IZZ}
    out = dict(est)
    out.update({f"{k}_ratio": est[k] / ref[k] for k in est})
    out["mass"] = total_mass(parts)
    return out


def report_lines(parts: Sequence[Component] | None = None) -> list[str]:
    """The numbers ``quadsim inertia`` prints."""
    c = compare_with_scripts(parts)
    ref = {"Ixx": P.IXX, "Iyy": P.IYY, "Izz": P.IZZ}
    lines = [f"assumed component list (thesis appendix lost): mass {c['mass']:.3f} kg"]
    for k in ("Ixx", "Iyy", "Izz"):
        lines.append(f"  {k} = {c[k]:.4e} kg.m2  (scripts {ref[k]:.4e}, ratio "
                     f"{c[k + '_ratio']:.3f})")
    return lines


#: component groups of :func:`plot_all`, by name prefix, with their colours
GROUPS = (("body", "tab:gray"), ("arm", "tab:brown"), ("esc", "tab:purple"),
          ("motor", "tab:blue"))


def group_inertia(parts: Sequence[Component] | None = None) -> dict[str, Array]:
    """Each group's share of the diagonal inertia about the vehicle's centre of mass, kg.m2
    (shape=(3,): Ixx, Iyy, Izz); the shares add up to :func:`inertia_tensor`'s diagonal."""
    parts = default_components() if parts is None else parts
    origin = centre_of_mass(parts)
    out: dict[str, Array] = {}
    for prefix, _ in GROUPS:
        mine = [p for p in parts if p.name.startswith(prefix)]
        if mine:
            out[prefix] = np.diag(inertia_tensor(mine, about=origin)).copy()
    return out


def plot_all(out_dir: str | Path, parts: Sequence[Component] | None = None) -> list[Path]:
    """``inertia.png``: the assumed layout seen from above (to scale) and each group's share of
    Ixx, Iyy, Izz against the scripts' values. Returns the files written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon, Rectangle

    parts = default_components() if parts is None else parts
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    colours = dict(GROUPS)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 6),
                                   gridspec_kw={"width_ratios": [1, 1.2]})
    mm = 1e3
    for p in parts:
        x, y = p.position[0] * mm, p.position[1] * mm
        group = next(g for g, _ in GROUPS if p.name.startswith(g))
        c = colours[group]
        if group == "motor":
            ax1.add_patch(Circle((y, x), MOTOR_RADIUS * mm, color=c, alpha=0.8))
        elif group == "arm":
            ax1.plot([0, 2 * y], [0, 2 * x], color=c, lw=3, solid_capstyle="round")
        elif group == "esc":
            a, b = ESC_SIZE[0] * mm / 2, ESC_SIZE[1] * mm / 2
            yaw = math.atan2(p.position[1], p.position[0])
            u = np.array([math.cos(yaw), math.sin(yaw)])
            v = np.array([-u[1], u[0]])
            corners = [np.array([x, y]) + s * a * u + t * b * v
                       for s, t in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
            ax1.add_patch(Polygon([(q[1], q[0]) for q in corners], color=c, alpha=0.9))
        else:
            w, h = BODY_SIZE[1] * mm, BODY_SIZE[0] * mm
            ax1.add_patch(Rectangle((y - w / 2, x - h / 2), w, h, color=c, alpha=0.6))
    reach = (P.ARM + MOTOR_RADIUS) * mm * 1.15
    ax1.set_xlim(-reach, reach)
    ax1.set_ylim(-reach, reach)
    ax1.set_aspect("equal")
    ax1.set_xlabel("Y east [mm]")
    ax1.set_ylabel("X north (forward) [mm]")
    ax1.grid(True, alpha=0.3)
    ax1.set_title(f"assumed layout, from above ('x', arm {P.ARM * mm:.0f} mm, "
                  f"{total_mass(parts) * 1e3:.0f} g)", fontsize=10)
    for group, c in GROUPS:
        ax1.plot([], [], "s", color=c, label=group + ("" if group == "body" else "s"))
    ax1.legend(fontsize=8, loc="lower right")

    shares = group_inertia(parts)
    axes_names = ("Ixx", "Iyy", "Izz")
    ref = (P.IXX, P.IYY, P.IZZ)
    xs = np.arange(3)
    bottom = np.zeros(3)
    for group, c in GROUPS:
        if group in shares:
            ax2.bar(xs, shares[group], 0.5, bottom=bottom, color=c, label=group)
            bottom += shares[group]
    for i, (est, r) in enumerate(zip(bottom, ref)):
        ax2.plot([i - 0.35, i + 0.35], [r, r], "k--", lw=1.5,
                 label="the scripts' value (thesis)" if i == 0 else None)
        ax2.annotate(f"{est:.3g}\n({est / r:.2f} of {r:.3g})", (i, est), xytext=(0, 4),
                     textcoords="offset points", ha="center", fontsize=8)
    ax2.set_xticks(xs, [f"{n}" for n in axes_names])
    ax2.set_ylabel("moment of inertia about the centre of mass [kg.m2]")
    ax2.set_title("each group's share, against the scripts' values", fontsize=10)
    ax2.set_ylim(0, 1.15 * max(max(ref), float(bottom.max())))
    ax2.grid(True, axis="y", alpha=0.3)
    ax2.legend(fontsize=8, loc="upper left")
    fig.suptitle("quadsim inertia: rigid-body estimate from an assumed component list "
                 "(the thesis appendix is lost)")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    path = out / "inertia.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return [path]
