"""Thesis-style plots of a results array (matplotlib, Agg backend: no screen needed).

Each plot kind is a function ``plot_<kind>(data, outdir, title) -> list[Path]`` that reads the
columns it needs (``"instance.variable"``) and skips a panel whose columns are missing. Angles are
shown in rad, as in the thesis figures; rotor speeds in rpm (the thesis's ``RPM_1..4`` logs);
altitude as height above ground (-Z, NED).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

log = logging.getLogger(__name__)

RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def project_units(columns: "Sequence[str]") -> dict[str, str]:
    """Units of ``instance.variable`` columns of the project's own system (``plant.z`` -> m),
    from the adapters' model descriptions, for results files that carry none (an older CSV
    without its sidecar); ``time`` is in s. Columns it does not know are left out."""
    from quadsim.orchestrator.application.assemble import adapter_variables
    from quadsim.orchestrator.application.systems import SYSTEMS

    instances = SYSTEMS["quadcopter"].instances
    out = {"time": "s"} if "time" in columns else {}
    for c in columns:
        inst, _, var = c.partition(".")
        fmu = instances.get(inst)
        if fmu is None:
            continue
        v = adapter_variables(fmu).get(var)
        if v is not None and v.unit:
            out[c] = v.unit
    return out


def axis_label(column: str, units: "Mapping[str, str] | None", prefix: str = "") -> str:
    """``plant.z [m]`` (``[-]`` for a dimensionless ``1``; no brackets when unknown)."""
    unit = (units or {}).get(column, "")
    if unit == "1":
        unit = "-"
    return f"{prefix}{column} [{unit}]" if unit else f"{prefix}{column}"


#: (colour, line style, width) of traces that may lie on top of each other (the four motors
#: in hover): the first is widest, so every later one stays visible on it
OVERLAP_STYLES = (("tab:blue", "-", 2.6), ("tab:orange", "--", 1.9), ("tab:green", "-.", 1.4),
                  ("tab:red", ":", 1.4), ("tab:purple", "-", 0.8), ("tab:brown", "--", 0.8))


def overlap_style(i: int) -> dict:
    """Line keywords of the ``i``-th of several traces that may coincide."""
    color, ls, lw = OVERLAP_STYLES[i % len(OVERLAP_STYLES)]
    return {"color": color, "linestyle": ls, "lw": lw, "zorder": 2 + i}


def figure_title(name: str, description: str) -> str:
    """A figure title naming the scenario: ``closed_loop: Closed loop X_config ...`` (the
    description's head, without its references to the model specification)."""
    import re

    head = description.split(":")[0]
    head = re.sub(r"\s*\((?:spec|Q\d)[^)]*\)", "", head).strip()
    return f"{name}: {head}" if head else name


def _has(data: np.ndarray, *names: str) -> bool:
    return all(n in data.dtype.names for n in names)


def _save(fig, path: Path) -> Path:
    """Write the figure atomically (an interrupt leaves the earlier PNG or none, never half a
    file or a temporary) and close it."""
    from quadsim.orchestrator.base.atomic import atomic_write

    try:
        atomic_write(Path(path), lambda tmp: fig.savefig(tmp, dpi=110, bbox_inches="tight",
                                                         format="png"))
    finally:
        _plt().close(fig)
    return Path(path)


def _tracking(data, outdir: Path, title: str, stem: str,
              panels: list[tuple[str, str, str, float]]) -> list[Path]:
    """Desired vs actual panels: (actual column, desired column, label, sign)."""
    plt = _plt()
    panels = [p for p in panels if _has(data, p[0])]
    if not panels:
        return []
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.4 * len(panels)), sharex=True,
                             squeeze=False)
    t = data["time"]
    for ax, (actual, desired, label, sign) in zip(axes[:, 0], panels):
        if _has(data, desired):
            ax.plot(t, sign * data[desired], "--", color="tab:red", lw=1.2, label="desired")
        ax.plot(t, sign * data[actual], color="tab:blue", lw=1.0, label="actual")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].set_title(title)
    return [_save(fig, outdir / f"{stem}.png")]


def plot_flight(data: np.ndarray, outdir: Path, title: str) -> list[Path]:
    """The closed-loop figures of thesis 4.11-4.19 and the plots of the X_config script."""
    plt = _plt()
    out = _tracking(data, outdir, f"{title}: desired vs actual", "tracking", [
        ("plant.z", "pilot.z_ref", "altitude -Z [m]", -1.0),
        ("plant.phi", "pilot.phi_ref", "roll phi [rad]", 1.0),
        ("plant.theta", "pilot.theta_ref", "pitch theta [rad]", 1.0),
        ("plant.psi_dot", "pilot.psi_dot_ref", "yaw rate [rad/s]", 1.0),
    ])
    t = data["time"]
    motors = [f"motor{i}.omega" for i in range(1, 5) if _has(data, f"motor{i}.omega")]
    if motors:
        rpm = {m: data[m] * RAD_S_TO_RPM for m in motors}
        n_panels = 2 if len(motors) > 1 else 1
        fig, axes = plt.subplots(n_panels, 1, figsize=(9, 2.0 + 2.2 * n_panels), sharex=True,
                                 squeeze=False, height_ratios=[3, 2][:n_panels])
        ax = axes[0, 0]
        for i, m in enumerate(motors):  # the four traces coincide in hover: widest first
            ax.plot(t, rpm[m], label=m.split(".")[0], **overlap_style(i))
        ax.set_ylabel("rotor speed [rpm]")
        ax.set_title(f"{title}: motor RPM")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right", ncol=len(motors))
        if n_panels == 2:
            mean = np.mean([rpm[m] for m in motors], axis=0)
            ax2 = axes[1, 0]
            for i, m in enumerate(motors):
                ax2.plot(t, rpm[m] - mean, label=m.split(".")[0], **overlap_style(i))
            ax2.set_ylabel("minus mean of\nthe four [rpm]")
            ax2.grid(True, alpha=0.3)
            ax2.legend(fontsize=7, loc="upper right", ncol=len(motors))
        axes[-1, 0].set_xlabel("time [s]")
        out.append(_save(fig, outdir / "motor_rpm.png"))
    if _has(data, "plant.x", "plant.y", "plant.z"):
        fig = plt.figure(figsize=(13, 5.8))
        fig.subplots_adjust(wspace=0.4)
        fig.suptitle(f"{title}: trajectory (NED; {float(t[0]):g} to {float(t[-1]):g} s)")
        x, y, h = data["plant.x"], data["plant.y"], -data["plant.z"]
        ax3 = fig.add_subplot(1, 2, 1, projection="3d")
        ax3.plot(x, y, h, lw=0.9)
        ax3.scatter([x[0]], [y[0]], [h[0]], color="tab:green", s=25, label="start")
        ax3.scatter([x[-1]], [y[-1]], [h[-1]], color="tab:red", s=25, label="end")
        ax3.set_xlabel("X north [m]")
        ax3.set_ylabel("Y east [m]")
        ax3.set_zlabel("height -Z [m]")
        ax3.set_title("3-D trajectory")
        ax3.legend(fontsize=8, loc="upper left")
        ax2 = fig.add_subplot(1, 2, 2)
        ax2.plot(y, x, lw=0.9)
        ax2.plot([y[0]], [x[0]], "o", color="tab:green", ms=5, label="start")
        ax2.plot([y[-1]], [x[-1]], "s", color="tab:red", ms=5, label="end")
        ax2.set_xlabel("Y east [m]")
        ax2.set_ylabel("X north [m]")
        ax2.set_title("top-down (north up)")
        ax2.set_aspect("equal", adjustable="datalim")
        ax2.grid(True, alpha=0.3)
        ax2.legend(fontsize=8)
        out.append(_save(fig, outdir / "trajectory.png"))
    if _has(data, "battery.v_batt", "battery.soc"):
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 4.5), sharex=True)
        v = data["battery.v_batt"]
        a1.plot(t, v, lw=1.0)
        a1.set_ylabel("V_batt [V]")
        a1.grid(True, alpha=0.3)
        a1.set_title(f"{title}: battery")
        settled = v[t >= min(1.0, float(t[-1]))]
        if len(settled) and float(v.min()) < float(settled.min()) - 1.0:
            # the spin-up transient (four motors at the current clamp) would flatten the plot
            a1.set_ylim(float(settled.min()) - 0.3, float(max(v.max(), settled.max())) + 0.1)
            k = int(np.argmin(v))
            a1.annotate(f"spin-up minimum {v[k]:.2f} V at {1e3 * t[k]:.0f} ms (off scale)",
                        xy=(0.02, 0.08), xycoords="axes fraction", fontsize=8)
        a2.plot(t, 100.0 * data["battery.soc"], lw=1.0, color="tab:green")
        a2.set_ylabel("SOC [%]")
        a2.set_xlabel("time [s]")
        a2.grid(True, alpha=0.3)
        out.append(_save(fig, outdir / "battery.png"))
    out += _plant_vs_estimate(
        data, outdir / "attitude_estimate.png",
        f"{title}: attitude estimate (complementary filter, 0.5 rad/s)",
        [("plant.phi", "imu.phi_cf", "phi [rad]"), ("plant.theta", "imu.theta_cf", "theta [rad]")],
        "complementary filter")
    out += _plant_vs_estimate(
        data, outdir / "sensor_position.png",
        f"{title}: sensor vs plant position\n(double integral of the body-frame accelerometer, "
        "as the thesis logs it: it parts from the plant once yaw turns the body)",
        [("plant.x", "imu.x_sensor", "X [m]"), ("plant.y", "imu.y_sensor", "Y [m]")],
        "sensor (double integral)")
    return out


def _plant_vs_estimate(data, path: Path, title: str, panels: list[tuple[str, str, str]],
                       label: str) -> list[Path]:
    """Stacked panels of a plant signal and its estimate: (plant column, estimate, ylabel)."""
    if not all(_has(data, a, b) for a, b, _ in panels):
        return []
    plt = _plt()
    t = data["time"]
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.25 * len(panels)), sharex=True,
                             squeeze=False)
    for ax, (actual, estimate, ylabel) in zip(axes[:, 0], panels):
        ax.plot(t, data[actual], lw=1.0, label="plant")
        ax.plot(t, data[estimate], "--", lw=0.9, label=label)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0, 0].set_title(title, fontsize=9 if "\n" in title else None)
    axes[-1, 0].set_xlabel("time [s]")
    return [_save(fig, path)]


def plot_altitude(data: np.ndarray, outdir: Path, title: str) -> list[Path]:
    """Optimal-PID response (thesis Figs 4.23-4.25): Z_d, Z and the thrust input."""
    return _tracking(data, outdir, title, "altitude", [
        ("plant.z", "pilot.z_ref", "altitude -Z [m]", -1.0),
        ("controller.thrust_cmd", "", "thrust term min(u,0) [kgf]", 1.0),
    ])


def _lines(data, outdir: Path, title: str, stem: str,
           groups: list[tuple[str, list[str], float]]) -> list[Path]:
    """Stacked panels, each plotting several columns: (ylabel, columns, scale)."""
    plt = _plt()
    groups = [(lab, [c for c in cols if _has(data, c)], s) for lab, cols, s in groups]
    groups = [g for g in groups if g[1]]
    if not groups:
        return []
    fig, axes = plt.subplots(len(groups), 1, figsize=(9, 2.3 * len(groups)), sharex=True,
                             squeeze=False)
    for ax, (label, cols, scale) in zip(axes[:, 0], groups):
        for i, c in enumerate(cols):
            style = overlap_style(i) if len(cols) > 1 else {"lw": 1.0}
            ax.plot(data["time"], scale * data[c], label=c, **style)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("time [s]")
    return [_save(fig, outdir / f"{stem}.png")]


def plot_plant(data, outdir: Path, title: str) -> list[Path]:
    """Basic open-loop models (thesis Figs 2.31-2.34): position and angles."""
    return _lines(data, outdir, title, "plant", [
        ("position [m]", ["plant.x", "plant.y", "plant.z"], 1.0),
        ("angle [rad]", ["plant.phi", "plant.theta", "plant.psi"], 1.0),
    ])


def plot_motor(data, outdir: Path, title: str) -> list[Path]:
    """Motor step responses (thesis Figs 2.39, 2.48)."""
    return _lines(data, outdir, title, "motor", [
        ("speed [rad/s]", ["motor.omega", "motor.omega_cmd"], 1.0),
        ("current [A]", ["motor.current"], 1.0),
        ("voltage [V]", ["motor.voltage"], 1.0),
    ])


def plot_battery_replay(data, outdir: Path, title: str) -> list[Path]:
    """Battery_Motor replay (thesis Fig 2.58): simulated against measured battery voltage, the
    replayed current and the motor speed against the logged one."""
    if not _has(data, "battery.v_batt", "battery.i_total"):
        return []
    from quadsim.orchestrator.application.scenarios import replay_rows
    from quadsim.orchestrator.application.thrust_stand import read_log

    plt = _plt()
    log = read_log()
    t = data["time"]
    rows = np.minimum(np.array(replay_rows(t)), len(log.voltage) - 1)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    axes[0].plot(t, log.voltage[rows], color="0.5", lw=1.0, label="measured (log)")
    axes[0].plot(t, data["battery.v_batt"], color="tab:blue", lw=1.0, label="model")
    rms = float(np.sqrt(np.mean((log.voltage[rows] - data["battery.v_batt"]) ** 2)))
    axes[0].set_ylabel("V_batt [V]")
    axes[0].set_title(f"{title}: rms(measured - model) = {rms:.4f} V")
    axes[1].plot(t, data["battery.i_total"], lw=1.0, label="replayed log current")
    if _has(data, "motor.current"):
        axes[1].plot(t, data["motor.current"], lw=0.6, alpha=0.7, label="simulated motor current")
    axes[1].set_ylabel("current [A]")
    axes[2].plot(t, log.rpm[rows], color="0.5", lw=1.0, label="logged speed")
    if _has(data, "motor.omega"):
        axes[2].plot(t, data["motor.omega"] * RAD_S_TO_RPM, lw=0.8, label="simulated motor")
    axes[2].set_ylabel("speed [rpm]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    return [_save(fig, outdir / "battery_replay.png")]


def plot_propulsion(data, outdir: Path, title: str) -> list[Path]:
    """Plant with motors and battery, open loop (Model_with_Battery_X, thesis Fig 2.60)."""
    return _lines(data, outdir, title, "propulsion", [
        ("Z (NED, down) [m]", ["plant.z"], 1.0),
        ("rotor speed [rpm]", [f"motor{i}.omega" for i in range(1, 5)], RAD_S_TO_RPM),
        ("V_batt [V]", ["battery.v_batt"], 1.0),
        ("SOC [%]", ["battery.soc"], 100.0),
        ("available current [A]", ["battery.i_avail"], 1.0),
    ])


def plot_imu(data, outdir: Path, title: str) -> list[Path]:
    """IMU channels (thesis Figs 3.5-3.9)."""
    return _lines(data, outdir, title, "imu", [
        ("accelerometer [m/s2]", ["imu.accel_x", "imu.accel_y", "imu.accel_z"], 1.0),
        ("gyro [rad/s]", ["imu.gyro_phi_dot", "imu.gyro_theta_dot", "imu.gyro_psi_dot"], 1.0),
    ])


def plot_cf(data, outdir: Path, title: str) -> list[Path]:
    """Complementary filter on a roll chirp (thesis Fig 3.13): the true roll, the
    accelerometer angle atan2(a_by, a_bz) (noisy, right at low frequency), the integrated gyro
    (smooth, drifting with the bias) and the filter's blend of the two."""
    if not _has(data, "imu.phi", "imu.phi_cf", "imu.accel_y", "imu.accel_z",
                "imu.gyro_phi_dot"):
        return []
    plt = _plt()
    t = data["time"]
    acc = np.arctan2(data["imu.accel_y"], data["imu.accel_z"])
    gyro = np.concatenate(([0.0], np.cumsum(data["imu.gyro_phi_dot"][:-1] * np.diff(t))))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    a1.plot(t, acc, lw=0.5, color="0.7", label="accelerometer angle")
    a1.plot(t, gyro, lw=1.0, color="tab:orange", label="integrated gyro")
    a1.plot(t, data["imu.phi_cf"], lw=1.0, color="tab:blue", label="complementary filter")
    a1.plot(t, data["imu.phi"], "--", lw=0.8, color="k", label="true roll")
    a1.set_ylabel("roll [rad]")
    a1.grid(True, alpha=0.3)
    a1.legend(fontsize=7, loc="upper left")
    a1.set_title(title)
    a2.plot(t, data["imu.phi_cf"] - data["imu.phi"], lw=0.8, label="filter error")
    a2.plot(t, acc - data["imu.phi"], lw=0.4, color="0.7", label="accelerometer error")
    a2.set_ylabel("error [rad]")
    a2.set_xlabel("time [s] (chirp 0.05 -> 5 rad/s)")
    a2.set_ylim(-0.1, 0.1)
    a2.grid(True, alpha=0.3)
    a2.legend(fontsize=7, loc="upper left")
    return [_save(fig, outdir / "complementary_filter.png")]


def plot_commands(data, outdir: Path, title: str) -> list[Path]:
    """Controller speed commands in rpm (the scope of RW_Simulink_Controller)."""
    return _lines(data, outdir, title, "commands", [
        ("command [rpm]", [f"controller.omega_cmd_{i}" for i in range(1, 5)], RAD_S_TO_RPM),
    ])


# --------------------------------------------------------------------------------------------
# wind and faults: plots that also read the scenario (its name, its fault values and actions)
# --------------------------------------------------------------------------------------------
#: parameter and input names that are faults (a value set from the start is a fault too)
FAULT_NAMES = ("health", "bias_step_", "stuck_", "dropout_", "capacity_fade", "resistance_rise")
#: line styles of the fault instants (one per action, cycled)
_MARK_STYLES = (("k", "-."), ("tab:purple", ":"), ("tab:brown", "--"), ("0.4", (0, (5, 1, 1, 1))))


def _is_fault(key: str) -> bool:
    var = key.partition(".")[2]
    return any(var == n or var.startswith(n) for n in FAULT_NAMES)


def _scenario_title(title: str, scenario) -> str:
    name = getattr(scenario, "name", "")
    return f"{name}: {title}" if name and not title.startswith(name) else title


#: a panel whose traces vary less than this is shown on a fixed span (no rounding noise)
_FLAT = 1e-9


def _tidy_ylim(ax, series, span: float = 0.05) -> None:
    """A flat panel (every trace within :data:`_FLAT`) shows +-``span`` around its value
    instead of autoscaling rounding noise (1e-17 rad) to the full height."""
    values = [np.asarray(v, dtype=float) for v in series if len(v)]
    if not values:
        return
    lo = min(float(np.min(v)) for v in values)
    hi = max(float(np.max(v)) for v in values)
    if hi - lo < _FLAT:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - span, mid + span)


def _tracking_panel(ax, t, data, actual: str, desired: str, label: str, sign: float) -> None:
    """Desired (dashed) and actual (solid) of one tracked signal on ``ax``."""
    if _has(data, desired):
        ax.plot(t, sign * data[desired], "--", color="tab:red", lw=1.1, label="desired")
    ax.plot(t, sign * data[actual], color="tab:blue", lw=1.0, label="actual")
    _tidy_ylim(ax, [sign * data[c] for c in (actual, desired) if _has(data, c)])
    ax.set_ylabel(label)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=7)


_TRACKED = [("plant.z", "pilot.z_ref", "height -Z [m]", -1.0),
            ("plant.phi", "pilot.phi_ref", "roll phi [rad]", 1.0),
            ("plant.theta", "pilot.theta_ref", "pitch theta [rad]", 1.0),
            ("plant.psi_dot", "pilot.psi_dot_ref", "yaw rate [rad/s]", 1.0)]


def plot_wind(data: np.ndarray, outdir: Path, title: str, *, scenario=None,
              actions=()) -> list[Path]:
    """The wind beside the tracking (``wind.png``). Left: each wind component (the air's
    velocity over the ground, NED, m/s) with the vehicle's ground velocity on the same axis,
    then the horizontal drift; right: altitude, roll, pitch and yaw rate, desired vs actual."""
    if not _has(data, "time", "wind.wind_x", "wind.wind_y", "wind.wind_z"):
        return []
    plt = _plt()
    t = data["time"]
    tracked = [p for p in _TRACKED if _has(data, p[0])]
    rows = max(4, len(tracked))
    fig, axes = plt.subplots(rows, 2, figsize=(13, 2.1 * rows), sharex=True, squeeze=False)
    for ax, axis, name, vel in zip(axes[:3, 0], "xyz", ("north", "east", "down"),
                                   ("plant.x_dot", "plant.y_dot", "plant.z_dot")):
        ax.plot(t, data[f"wind.wind_{axis}"], color="tab:green", lw=1.0,
                label=f"wind_{axis} (air)")
        if _has(data, vel):
            ax.plot(t, data[vel], "--", color="tab:blue", lw=1.0, label=f"{vel.split('.')[1]} "
                    "(vehicle)")
        ax.set_ylabel(f"{name} [m/s]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    ax = axes[3, 0]
    if _has(data, "plant.x", "plant.y"):
        ax.plot(t, data["plant.x"], color="tab:blue", lw=1.0, label="x north")
        ax.plot(t, data["plant.y"], "--", color="tab:orange", lw=1.0, label="y east")
        ax.legend(loc="upper left", fontsize=7)
    ax.set_ylabel("position [m]")
    ax.grid(True, alpha=0.3)
    for ax in axes[4:, 0]:
        ax.set_visible(False)
    for ax, panel in zip(axes[:, 1], tracked):
        _tracking_panel(ax, t, data, *panel)
    for ax in axes[len(tracked):, 1]:
        ax.set_visible(False)
    _mark_actions(axes.ravel(), actions, data)
    axes[0, 0].set_title("wind (air velocity over the ground) and vehicle ground velocity",
                         fontsize=9)
    axes[0, 1].set_title("tracking: desired vs actual", fontsize=9)
    for ax in (axes[-1, 0], axes[-1, 1]):
        ax.set_xlabel("time [s]")
    fig.suptitle(_scenario_title(title, scenario))
    fig.tight_layout()
    return [_save(fig, outdir / "wind.png")]


def _mark_actions(axes, actions, data) -> None:
    """A vertical line at each action's time on every visible panel (labelled in the first)."""
    if not len(data) or not actions:
        return
    t_end = float(data["time"][-1])
    shown = [ax for ax in axes if ax.get_visible()]
    for j, (t, key, value) in enumerate(a for a in actions if a[0] <= t_end):
        color, style = _MARK_STYLES[j % len(_MARK_STYLES)]
        for n, ax in enumerate(shown):
            ax.axvline(t, color=color, ls=style, lw=1.2,
                       label=f"{t:g} s: {key} = {value:g}" if n == 0 else None)
    if shown:
        shown[0].legend(loc="upper right", fontsize=7)


def _fault_panels(data, families: set[str], faults) -> list[tuple[str, list]]:
    """(ylabel, [(column, label, style, scale)]) panels for the families hit by faults."""
    panels: list[tuple[str, list]] = []
    failed = {k.split(".")[0] for _, k, _ in faults}
    if "motor" in families:
        lines = []
        for i in range(1, 5):
            m = f"motor{i}"
            if _has(data, f"{m}.omega"):
                hit = m in failed
                lines.append((f"{m}.omega", m + (" (fault)" if hit else ""),
                              {"lw": 2.4 if hit else 0.9, "alpha": 0.55 if hit else 1.0,
                                   "ls": "-" if hit else
                                   ("--", ":", "-.", (0, (3, 1, 1, 1)))[i - 1]}, RAD_S_TO_RPM))
        panels.append(("rotor speed [rpm]", lines))
    if "imu" in families:
        gyros = [(c, c.split(".")[1], {"lw": 0.9, "ls": s}, 1.0) for c, s in (
            ("imu.gyro_phi_dot", "-"), ("imu.gyro_theta_dot", "--"), ("imu.gyro_psi_dot", ":"))
            if _has(data, c)]
        panels.append(("gyro [rad/s]", gyros))
        keys = " ".join(k for _, k, _ in faults if k.startswith("imu."))
        hit = [a for a, names in (("roll", ("phi", "accel_y")), ("pitch", ("theta", "accel_x")))
               if any(n in keys for n in names)] or ["roll", "pitch"]
        for axis, true, est in (("roll", "plant.phi", "imu.phi_cf"),
                                ("pitch", "plant.theta", "imu.theta_cf")):
            if axis in hit:
                panels.append((f"{axis} [rad]", [
                    (true, f"true {axis} (plant)", {"lw": 1.2, "ls": "-"}, 1.0),
                    (est, f"filter {axis} (the controller's with use_cf_attitude)",
                     {"lw": 1.0, "ls": "--"}, 1.0)]))
        panels.append(("ground velocity [m/s]", [
            (c, lab, {"lw": 1.0, "ls": ls}, 1.0) for c, lab, ls in (
                ("plant.x_dot", "x_dot north", "-"), ("plant.y_dot", "y_dot east", "--"))
            if _has(data, c)]))
    if "battery" in families:
        panels.append(("V_batt [V]", [("battery.v_batt", "v_batt", {"lw": 1.0}, 1.0)]))
        panels.append(("state of charge [%]", [("battery.soc", "soc", {"lw": 1.0,
                                                "color": "tab:green"}, 100.0)]))
        panels.append(("current [A]", [
            (c, lab, {"lw": lw, "ls": ls}, 1.0) for c, lab, lw, ls in (
                ("battery.i_total", "i_total (drawn)", 1.0, "-"),
                ("battery.i_avail", "i_avail (allowed)", 1.0, "--")) if _has(data, c)]))
    if "motor" in families:
        panels.append(("angle [rad]", [
            (c, c.split(".")[1], {"lw": 1.0, "ls": ls}, 1.0) for c, ls in (
                ("plant.phi", "-"), ("plant.theta", "--"), ("plant.psi", ":"))
            if _has(data, c)]))
    return [(lab, [ln for ln in lines if _has(data, ln[0])]) for lab, lines in panels
            if any(_has(data, ln[0]) for ln in lines)]


def _clip_spin_up(ax, t, series, settle: float = 1.0) -> None:
    """Scale a battery panel to its values after ``settle`` s when the spin-up transient (the
    four motors at the current clamp in the first second) would flatten it; say so."""
    if not len(t) or float(t[-1]) <= 2.0 * settle:
        return
    after = t >= settle
    lo = min(float(np.min(v[after])) for v in series)
    hi = max(float(np.max(v[after])) for v in series)
    full_lo = min(float(np.min(v)) for v in series)
    full_hi = max(float(np.max(v)) for v in series)
    pad = 0.1 * max(hi - lo, 0.5)
    if full_lo < lo - 3 * pad or full_hi > hi + 3 * pad:
        ax.set_ylim(lo - pad, hi + pad)
        ax.annotate(f"spin-up transient in the first {settle:g} s off scale", xy=(0.01, 0.04),
                    xycoords="axes fraction", fontsize=7, color="0.3")


def _param(scenario, key: str, default: float) -> float:
    return float(getattr(scenario, "overrides", {}).get(key, default))


def _reference_curve(ax, ylabel: str, t, data, t_f: float, key: str, value, scenario) -> None:
    """The closed form a fault follows, thin and black, on its panel: a dead motor's
    spin-down w(t_f) exp(-(t - t_f) b_m/J); a gyro bias step's steady attitude -b*T_cf (the
    controller holding the filter's angle at 0 while the accelerometer angle balances it)."""
    from quadsim.components import parameters as P
    from quadsim.components.sensor import CF_T

    inst, _, var = key.partition(".")
    if var == "health" and value == 0 and ylabel.startswith("rotor speed") \
            and _has(data, f"{inst}.omega"):
        tau = _param(scenario, f"{inst}.Jr", P.JR) / _param(scenario, f"{inst}.b_m", P.B_M)
        k = int(np.searchsorted(t, t_f - 1e-9))
        sel = t >= t[k]
        ax.plot(t[sel], data[f"{inst}.omega"][k] * RAD_S_TO_RPM * np.exp(-(t[sel] - t[k]) / tau),
                color="k", lw=1.0, ls=(0, (1, 2)), zorder=5,
                label=f"w(t_f) exp(-(t - t_f) b_m/J), J/b_m = {tau:.3f} s")
    axis = {"bias_step_gyro_phi_dot": "roll", "bias_step_gyro_theta_dot": "pitch"}.get(var)
    if axis and ylabel.startswith(axis) and _param(scenario, "controller.use_cf_attitude", 0):
        level = -float(value) * _param(scenario, f"{inst}.cf_T", CF_T)
        ax.axhline(level, color="k", lw=0.8, ls=(0, (1, 2)),
                   label=f"-b T_cf = {level:g} rad (steady)")


def plot_fault(data: np.ndarray, outdir: Path, title: str, *, scenario=None,
               actions=()) -> list[Path]:
    """The traces a fault affects, with the fault instant marked (``fault.png``): the faults
    are the run's actions (the scenario's and ``--at`` ones: a vertical line each) and the
    fault values the scenario sets from the start (named in the title). Panels by the faulted
    instance: motors (every rotor speed, the failed one bold, and the attitude), the IMU (the
    gyro channels, the true attitude against the filter's, the ground velocity), the battery
    (voltage, state of charge, currents; the instant it runs out is marked); then the altitude
    tracking."""
    if not _has(data, "time"):
        return []
    timed = [(float(t), k, v) for t, k, v in actions]
    start = [(None, k, v) for k, v in getattr(scenario, "overrides", {}).items()
             if _is_fault(k)]
    faults = [*timed, *start]
    families = {k.split(".")[0].rstrip("0123456789") for _, k, _ in faults}
    panels = _fault_panels(data, families, faults)
    if _has(data, "plant.z"):
        panels.append(("height -Z [m]", [("plant.z", "actual", {"lw": 1.0, "color": "tab:blue"},
                                          -1.0)]
                       + ([("pilot.z_ref", "desired", {"lw": 1.1, "ls": "--", "color": "tab:red"},
                            -1.0)] if _has(data, "pilot.z_ref") else [])))
    if not panels:
        return []
    plt = _plt()
    t = data["time"]
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.0 * len(panels) + 0.6), sharex=True,
                             squeeze=False)
    axes = axes[:, 0]
    for ax, (ylabel, lines) in zip(axes, panels):
        for col, label, style, scale in lines:
            ax.plot(t, scale * data[col], label=label, **style)
        _tidy_ylim(ax, [scale * data[col] for col, _, _, scale in lines])
        if ylabel.startswith(("V_batt", "current")):
            _clip_spin_up(ax, t, [scale * data[col] for col, _, _, scale in lines])
        for ta, key, value in timed:
            _reference_curve(ax, ylabel, t, data, ta, key, value, scenario)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize=7)
    if "battery" in families and _has(data, "battery.soc"):
        empty = np.nonzero(data["battery.soc"] <= 0.0)[0]
        if len(empty):
            te = float(t[empty[0]])
            for ax in axes:
                ax.axvline(te, color="tab:red", ls=":", lw=1.2)
            axes[0].annotate(f"battery empty at {te:.1f} s", xy=(te, 0.5),
                             xycoords=("data", "axes fraction"), xytext=(-6, 0),
                             textcoords="offset points", ha="right", fontsize=8,
                             color="tab:red")
    t_end = float(t[-1]) if len(t) else 0.0
    for j, (ta, key, value) in enumerate(a for a in timed if a[0] <= t_end):
        color, style = _MARK_STYLES[j % len(_MARK_STYLES)]
        for ax in axes:
            ax.axvline(ta, color=color, ls=style, lw=1.3)
        axes[0].annotate(f"{key} = {value:g} at {ta:g} s", xy=(ta, 1.0 - 0.12 * (j + 1)),
                         xycoords=("data", "axes fraction"), xytext=(5, 0),
                         textcoords="offset points", fontsize=8, color=color)
    head = _scenario_title(title, scenario)
    if start:
        head += "\nfrom the start: " + ", ".join(f"{k} = {v:g}" for _, k, v in start)
    axes[0].set_title(head, fontsize=10)
    axes[-1].set_xlabel("time [s]")
    return [_save(fig, outdir / "fault.png")]


#: plot kinds that also take the scenario and the run's actions (keyword arguments)
SCENARIO_PLOTS = {"wind": plot_wind, "fault": plot_fault}

PLOTS: dict[str, Callable[[np.ndarray, Path, str], list[Path]]] = {
    "flight": plot_flight, "altitude": plot_altitude, "plant": plot_plant, "motor": plot_motor,
    "battery_replay": plot_battery_replay, "propulsion": plot_propulsion, "imu": plot_imu,
    "cf": plot_cf, "commands": plot_commands, **SCENARIO_PLOTS,
}


def write_plots(data: np.ndarray, kinds: tuple[str, ...], outdir: Path, title: str, *,
                scenario=None, actions=()) -> list[Path]:
    """Write every plot of ``kinds``; returns the files written. The kinds of
    :data:`SCENARIO_PLOTS` also get the scenario and the run's actions ``(t, "instance.variable",
    value)``."""
    written: list[Path] = []
    for kind in kinds:
        if kind in SCENARIO_PLOTS:
            written += SCENARIO_PLOTS[kind](data, Path(outdir), title, scenario=scenario,
                                            actions=actions)
            continue
        written += PLOTS[kind](data, Path(outdir), title)
    for p in written:
        log.info("plot written: %s", p)
    return written
