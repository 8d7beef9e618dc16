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
from typing import Callable

import numpy as np

log = logging.getLogger(__name__)

RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _has(data: np.ndarray, *names: str) -> bool:
    return all(n in data.dtype.names for n in names)


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    tmp.replace(path)
    _plt().close(fig)
    return path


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
    """The closed-loop figures of thesis 4.11-4.19 and the script's plots (spec 4.6)."""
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
        fig, ax = plt.subplots(figsize=(9, 3.5))
        for m in motors:
            ax.plot(t, data[m] * RAD_S_TO_RPM, lw=0.9, label=m.split(".")[0])
        ax.set_xlabel("time [s]")
        ax.set_ylabel("rotor speed [rpm]")
        ax.set_title(f"{title}: motor RPM")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        out.append(_save(fig, outdir / "motor_rpm.png"))
    if _has(data, "plant.x", "plant.y", "plant.z"):
        fig = plt.figure(figsize=(13, 5.5))
        fig.subplots_adjust(wspace=0.4)
        ax3 = fig.add_subplot(1, 2, 1, projection="3d")
        ax3.plot(data["plant.x"], data["plant.y"], -data["plant.z"], lw=0.9)
        ax3.set_xlabel("X north [m]")
        ax3.set_ylabel("Y east [m]")
        ax3.set_zlabel("height -Z [m]")
        ax3.set_title("3-D trajectory")
        ax2 = fig.add_subplot(1, 2, 2)
        ax2.plot(data["plant.y"], data["plant.x"], lw=0.9)
        ax2.set_xlabel("Y east [m]")
        ax2.set_ylabel("X north [m]")
        ax2.set_title("top-down (north up)")
        ax2.set_aspect("equal", adjustable="datalim")
        ax2.grid(True, alpha=0.3)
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
        for c in cols:
            ax.plot(data["time"], scale * data[c], lw=1.0, label=c)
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
    from quadsim.orchestrator.thrust_stand import read_log
    from quadsim.orchestrator.scenarios import replay_rows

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
    """Plant with motors and battery, open loop (spec 4.4, thesis Fig 2.60)."""
    return _lines(data, outdir, title, "propulsion", [
        ("height [m]", ["plant.z"], 1.0),
        ("rotor speed [rpm]", [f"motor{i}.omega" for i in range(1, 5)], RAD_S_TO_RPM),
        ("battery", ["battery.v_batt", "battery.soc"], 1.0),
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
    """Controller speed commands in rpm (the RW controller's scope, spec 4.10)."""
    return _lines(data, outdir, title, "commands", [
        ("command [rpm]", [f"controller.omega_cmd_{i}" for i in range(1, 5)], RAD_S_TO_RPM),
    ])


PLOTS: dict[str, Callable[[np.ndarray, Path, str], list[Path]]] = {
    "flight": plot_flight, "altitude": plot_altitude, "plant": plot_plant, "motor": plot_motor,
    "battery_replay": plot_battery_replay, "propulsion": plot_propulsion, "imu": plot_imu,
    "cf": plot_cf, "commands": plot_commands,
}


def write_plots(data: np.ndarray, kinds: tuple[str, ...], outdir: Path, title: str) -> list[Path]:
    """Write every plot of ``kinds``; returns the files written."""
    written: list[Path] = []
    for kind in kinds:
        written += PLOTS[kind](data, Path(outdir), title)
    for p in written:
        log.info("plot written: %s", p)
    return written
