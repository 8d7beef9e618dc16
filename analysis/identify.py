"""Propulsion and battery identification from the thrust-stand log (Battery_Motor.slx).

The log (``orchestrator/application/data/Continuous_2017-11-01_145046_10inc_0to2000andBack.csv``, BSD-3-Clause,
Copyright (c) 2021, ravvenlabs; see ``orchestrator/application/data/README.md``) is read by column *name*, so the
column order of another export does not matter.

Per-row quantities on the trimmed rows (the thrust-stand script: 1-based rows 1000 .. N-1000), with
``omega = rpm_optical * 2*pi/60`` [rad/s], ``T = 0.001*thrust_gf`` [kgf], ``tau = torque`` [N.m]
(negative while the rotor turns) and ``i = current`` [A]:

    d   = -tau / omega^2      drag (yaw torque) coefficient, N.m/(rad/s)^2   (script: Ke_measured)
    b   =  T / omega^2        thrust coefficient, kgf/(rad/s)^2              (script: b_c)
    b_m = -tau / omega        motor viscous damping, N.m.s/rad               (script: b_damp)
    Kt  = -tau / i            torque constant, N.m/A                         (script: Kt)

The script's values are the medians. Least-squares fits use x = omega^2:
through the origin ``c = sum(x*y)/sum(x*x)``, affine fits by ordinary least squares on [x, 1].

Battery (Battery_Motor.slx, Battery_Dynamics.m): on the rows up to the current peak (1-based 1 ..
argmax(I)+1 = 5661), ``V = E - R_int*I`` by least squares; the battery block's model ``V = E0 -
R_b*I`` with ``E0 = E_full + R_b*i_nom`` (thesis section 2.5, A = K = 0) is replayed against the
log.
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np
import numpy.typing as npt

from quadsim.components import parameters as P
from quadsim.fmus._units import base_unit
from quadsim.orchestrator.ssp.namespaces import NS
from quadsim.orchestrator.application.thrust_stand import (DEFAULT_LOG_NAME, GF_TO_KGF, REQUIRED_COLUMNS,  # noqa: F401
                                              RPM_TO_RAD_S, IdentificationError,
                                              ThrustStandLog, default_log_path, read_log)

__all__ = [
    "IdentificationError", "ThrustStandLog", "Fit", "BatteryFit", "Identification",
    "DEFAULT_LOG_NAME", "default_log_path", "read_log", "trim", "medians", "fits",
    "battery_fit", "battery_replay", "identify", "ssv_values", "write_ssv", "plot_all",
    "report_lines",
]

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

TRIM_HEAD = 999        # rows dropped at the start: keep from 1-based row 1000 (as the script)
TRIM_TAIL = 1000       # rows dropped at the end (the thrust-stand script)

# battery block parameters of Battery_Motor / X_config (thesis section 2.5 table)
E_FULL_BLOCK = 11.7    # V, fully charged voltage
R_B_BLOCK = 0.11       # Ohm, internal resistance
I_NOM = 0.7            # A, nominal discharge current

SSV_NAMESPACE = NS["ssv"]
SSC_NAMESPACE = NS["ssc"]



def trim(log: ThrustStandLog, head: int = TRIM_HEAD, tail: int = TRIM_TAIL) -> ThrustStandLog:
    """The script's trimming (the thrust-stand script): drop ``head`` rows at the start and ``tail``
    at the end, then keep the rows with the rotor turning (omega > 0) and a finite, non-zero
    current.

    Raises
    ------
    IdentificationError
        if no row is left with the rotor turning
    """
    kept = log.rows(slice(head, max(log.n_rows - tail, head)))
    turning = (kept.omega > 0) & np.isfinite(kept.torque) & np.isfinite(kept.thrust_gf) \
        & np.isfinite(kept.current) & (kept.current != 0)
    if not np.any(turning):
        raise IdentificationError(
            f"{log.path}: no row with the rotor turning (optical speed > 0 and current != 0) "
            f"among rows {head + 1}..{log.n_rows - tail} of {log.n_rows}")
    if not np.all(turning):
        logger.warning("%s: %d trimmed rows without the rotor turning are ignored",
                       log.path, int(np.sum(~turning)))
    return kept.rows(turning)


def per_row(log: ThrustStandLog) -> dict[str, Array]:
    """Per-row coefficients d, b, b_m, Kt (module docstring), one value per row."""
    w = log.omega
    return {
        "d": -log.torque / w**2,
        "b": log.thrust_kgf / w**2,
        "b_m": -log.torque / w,
        "Kt": -log.torque / log.current,
    }


def medians(log: ThrustStandLog) -> dict[str, float]:
    """Median coefficients on an already trimmed log: keys d [N.m/(rad/s)^2],
    b [kgf/(rad/s)^2], b_m [N.m.s/rad], Kt [N.m/A]."""
    return {k: float(np.median(v)) for k, v in per_row(log).items()}


@dataclass(frozen=True)
class Fit:
    """A least-squares line y = slope*x + intercept (intercept 0 for a fit through the origin),
    with its coefficient of determination."""

    slope: float
    intercept: float
    r2: float


def _fit_origin(x: Array, y: Array) -> Fit:
    slope = float(np.dot(x, y) / np.dot(x, x))
    return Fit(slope, 0.0, _r2(y, slope * x))


def _fit_affine(x: Array, y: Array) -> Fit:
    A = np.column_stack([x, np.ones_like(x)])
    (slope, intercept), *_ = np.linalg.lstsq(A, y, rcond=None)
    return Fit(float(slope), float(intercept), _r2(y, slope * x + intercept))


def _r2(y: Array, y_hat: Array) -> float:
    ss_res = float(np.sum((y - y_hat) ** 2))
    ss_tot = float(np.sum((y - np.mean(y)) ** 2))
    return 1.0 - ss_res / ss_tot if ss_tot > 0 else math.nan


def fits(log: ThrustStandLog) -> dict[str, Fit]:
    """Least-squares fits on an already trimmed log: keys ``b``, ``b_affine``,
    ``d``, ``d_affine``, ``Kt``, ``b_m``."""
    x = log.omega**2
    tau = -log.torque
    return {
        "b": _fit_origin(x, log.thrust_kgf),
        "b_affine": _fit_affine(x, log.thrust_kgf),
        "d": _fit_origin(x, tau),
        "d_affine": _fit_affine(x, tau),
        "Kt": _fit_origin(log.current, tau),
        "b_m": _fit_origin(log.omega, tau),
    }


@dataclass(frozen=True)
class BatteryFit:
    """V = E - R_int*I on the up-sweep.

    Attributes
    ----------
    E : float
        open-circuit voltage, V
    R_int : float
        internal resistance, Ohm
    rms : float
        rms residual, V
    n_rows : int
        rows used (1-based 1 .. n_rows)
    """

    E: float
    R_int: float
    rms: float
    n_rows: int


def _upsweep(log: ThrustStandLog) -> ThrustStandLog:
    """Rows 1 .. (row of the maximum current), as Battery_Dynamics.m keeps (Battery_Motor.slx)."""
    peak = int(np.nanargmax(log.current))
    return log.rows(slice(0, peak + 1))


def battery_fit(log: ThrustStandLog) -> BatteryFit:
    """Least-squares open-circuit voltage and internal resistance on the up-sweep."""
    up = _upsweep(log)
    ok = np.isfinite(up.current) & np.isfinite(up.voltage)
    line = _fit_affine(up.current[ok], up.voltage[ok])
    resid = up.voltage[ok] - (line.slope * up.current[ok] + line.intercept)
    return BatteryFit(line.intercept, -line.slope, float(np.sqrt(np.mean(resid**2))), up.n_rows)


def block_open_circuit_voltage(E_full: float = E_FULL_BLOCK, R_b: float = R_B_BLOCK,
                               i_nom: float = I_NOM) -> float:
    """E0 of the Battery block with A = K = 0 (thesis section 2.5): E0 = E_full + R_b*i_nom, V."""
    return E_full + R_b * i_nom


def battery_replay(log: ThrustStandLog, E_full: float = E_FULL_BLOCK,
                   R_b: float = R_B_BLOCK) -> tuple[Array, Array, Array, float]:
    """The battery block fed the measured current (Battery_Motor.slx) on the up-sweep.

    Returns
    -------
    time, v_log, v_model : ndarray
        s, V, V
    rms : float
        rms(v_log - v_model), V (0.022 V for the shipped log)
    """
    up = _upsweep(log)
    v_model = block_open_circuit_voltage(E_full, R_b) - R_b * up.current
    rms = float(np.sqrt(np.nanmean((up.voltage - v_model) ** 2)))
    return up.time, up.voltage, v_model, rms


@dataclass(frozen=True)
class Identification:
    """Everything ``quadsim identify`` reports."""

    path: str
    n_rows: int
    n_trimmed: int
    medians: dict[str, float]
    fits: dict[str, Fit]
    battery: BatteryFit
    replay_rms: float


def identify(path: str | Path | None = None) -> Identification:
    """Read, trim and identify. Raises :class:`IdentificationError` on a bad log."""
    log = read_log(path)
    kept = trim(log)
    _, _, _, rms = battery_replay(log)
    return Identification(log.path, log.n_rows, kept.n_rows, medians(kept), fits(kept),
                          battery_fit(log), rms)


def ssv_values(ident: Identification, n_motors: int = 4) -> dict[str, tuple[float, str]]:
    """The identified parameter set, ``"instance.variable" -> (value, unit)``.

    The medians (the script's method) give b, d, b_m and Kt; the battery uses R_b = R_int and E_full
    = E - R_b*i_nom, so that the block's E0 = E_full + R_b*i_nom equals the fitted E (thesis section
    2.5 with A = K = 0). The controller's b and d follow the plant's, since it inverts the mixer
    (thesis chapter 4).
    """
    m = ident.medians
    out: dict[str, tuple[float, str]] = {
        "plant.b": (m["b"], "kgf/(rad/s)2"),
        "plant.d": (m["d"], "N.m/(rad/s)2"),
        "controller.b": (m["b"], "kgf/(rad/s)2"),
        "controller.d": (m["d"], "N.m/(rad/s)2"),
    }
    for k in range(1, n_motors + 1):
        out[f"motor{k}.b_m"] = (m["b_m"], "N.m.s/rad")
        out[f"motor{k}.Kt"] = (m["Kt"], "N.m/A")
    R_b = ident.battery.R_int
    out["battery.R_b"] = (R_b, "Ohm")
    out["battery.E_full"] = (ident.battery.E - R_b * I_NOM, "V")
    return out


def write_ssv(path: str | Path, values: Mapping[str, float | tuple[float, str]],
              name: str = "identified") -> Path:
    """Write an SSP 1.0 parameter set (.ssv): one ``ssv:Parameter`` per value, with units.

    Parameters
    ----------
    path : str or Path
        output file
    values : mapping
        ``"instance.variable" -> value`` or ``-> (value, unit)``; units must be in the module's
        unit table (they are defined in the file's ``ssv:Units``)
    name : str
        the parameter set's name
    """
    ET.register_namespace("ssv", SSV_NAMESPACE)
    ET.register_namespace("ssc", SSC_NAMESPACE)
    root = ET.Element(f"{{{SSV_NAMESPACE}}}ParameterSet", {"version": "1.0", "name": name})
    params = ET.SubElement(root, f"{{{SSV_NAMESPACE}}}Parameters")
    used: list[str] = []
    for pname, v in values.items():
        value, unit = (v if isinstance(v, tuple) else (v, ""))
        el = ET.SubElement(params, f"{{{SSV_NAMESPACE}}}Parameter", {"name": pname})
        attrs = {"value": repr(float(value))}
        if unit:
            if base_unit(unit) is None:
                raise IdentificationError(f"{path}: unit '{unit}' of {pname} has no definition")
            attrs["unit"] = unit
            if unit not in used:
                used.append(unit)
        ET.SubElement(el, f"{{{SSV_NAMESPACE}}}Real", attrs)
    if used:
        units = ET.SubElement(root, f"{{{SSV_NAMESPACE}}}Units")
        for unit in used:
            u = ET.SubElement(units, f"{{{SSC_NAMESPACE}}}Unit", {"name": unit})
            ET.SubElement(u, f"{{{SSC_NAMESPACE}}}BaseUnit", base_unit(unit).attributes())
    tree = ET.ElementTree(root)
    ET.indent(tree)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tree.write(path, encoding="UTF-8", xml_declaration=True)
    return path


def report_lines(ident: Identification) -> list[str]:
    """Human-readable summary of an identification."""
    m, f, bat = ident.medians, ident.fits, ident.battery
    return [
        f"log: {ident.path} ({ident.n_rows} rows, {ident.n_trimmed} after trimming)",
        "medians (MotorDynamics.m's method):",
        f"  d   = {m['d']:.10e} N.m/(rad/s)^2",
        f"  b   = {m['b']:.10e} kgf/(rad/s)^2  ({m['b'] * P.G:.6e} N/(rad/s)^2)",
        f"  b_m = {m['b_m']:.10e} N.m.s/rad",
        f"  Kt  = {m['Kt']:.10e} N.m/A",
        "least squares (not in the thesis scripts):",
        f"  thrust = b*w^2:     b = {f['b'].slope:.6e}  R^2 = {f['b'].r2:.6f}",
        f"  thrust = b*w^2 + c: b = {f['b_affine'].slope:.6e}  c = {f['b_affine'].intercept:.4e}",
        f"  -torque = d*w^2:    d = {f['d'].slope:.6e}",
        f"  -torque = d*w^2 + c: d = {f['d_affine'].slope:.6e}  c = {f['d_affine'].intercept:.4e}",
        f"  -torque = Kt*i:     Kt = {f['Kt'].slope:.6e}",
        f"  -torque = b_m*w:    b_m = {f['b_m'].slope:.6e}",
        f"battery (least squares, rows 1..{bat.n_rows} as Battery_Dynamics.m): E = {bat.E:.4f} V, "
        f"R_int = {bat.R_int:.5f} Ohm, rms {bat.rms:.4f} V",
        f"battery replay V = {block_open_circuit_voltage():.3f} - {R_B_BLOCK}*I: "
        f"rms {ident.replay_rms:.4f} V",
    ]


def plot_all(path: str | Path | None, out_dir: str | Path) -> list[Path]:
    """Write the identification figures (thesis Figs 2.8-2.10, 2.36, 2.37, 2.58) as PNG.

    Returns the files written.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log = read_log(path)
    kept = trim(log)
    coeffs = per_row(kept)
    med = medians(kept)
    lsq = fits(kept)
    thrust_gf = kept.thrust_gf
    written: list[Path] = []
    labels = {"b": ("thrust coefficient b", "kgf/(rad/s)$^2$", "fig2_8_b_vs_thrust.png"),
              "d": ("drag coefficient d", "N.m/(rad/s)$^2$", "fig2_9_d_vs_thrust.png"),
              "b_m": ("motor damping b_m", "N.m.s/rad", "fig2_10_bm_vs_thrust.png"),
              "Kt": ("torque constant Kt", "N.m/A", "fig2_10_kt_vs_thrust.png")}
    for key, (title, unit, fname) in labels.items():
        fig, ax = plt.subplots(figsize=(7, 4.5))
        ax.scatter(thrust_gf, coeffs[key], s=2, alpha=0.4, label="per row")
        ax.axhline(med[key], color="C3", label=f"median {med[key]:.4e}")
        ax.set_xlabel("thrust [gf]")
        ax.set_ylabel(f"{key} [{unit}]")
        ax.set_title(f"{title} against thrust (trimmed log)")
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / fname, dpi=120)
        plt.close(fig)
        written.append(out / fname)
    # measured against predicted thrust (Figs 2.36, 2.37)
    order = np.argsort(kept.omega)
    w = kept.omega[order]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    ax1.plot(w, kept.thrust_kgf[order], ".", ms=2, label="measured")
    b_unit = "kgf/(rad/s)\u00b2"
    ax1.plot(w, med["b"] * w**2, label=f"median b = {med['b']:.4e} {b_unit}")
    ax1.plot(w, lsq["b"].slope * w**2, "--",
             label=f"least squares b = {lsq['b'].slope:.4e} {b_unit}")
    ax1.plot(w, P.B_THRUST * w**2, ":", label=f"scripts' b = {P.B_THRUST:.4e} {b_unit}")
    ax1.set_xlabel("omega [rad/s]")
    ax1.set_ylabel("thrust [kgf]")
    ax1.legend(fontsize=8)
    ax1.set_title("thrust: measured and b*omega^2")
    ax2.plot(kept.thrust_kgf, med["b"] * kept.omega**2, ".", ms=2)
    lim = [0, float(np.max(kept.thrust_kgf))]
    ax2.plot(lim, lim, "k--", lw=1)
    ax2.set_xlabel("measured thrust [kgf]")
    ax2.set_ylabel("predicted thrust (median b) [kgf]")
    ax2.set_title("predicted against measured")
    fig.tight_layout()
    fname = out / "fig2_36_37_thrust_measured_vs_predicted.png"
    fig.savefig(fname, dpi=120)
    plt.close(fig)
    written.append(fname)
    # battery replay (Fig 2.58)
    t, v_log, v_model, rms = battery_replay(log)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(t, v_log, label="log")
    ax.plot(t, v_model, label=f"model {block_open_circuit_voltage():.3f} - {R_B_BLOCK}*I "
                              f"(rms {rms:.3f} V)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("battery voltage [V]")
    ax.set_title("battery replay against the thrust-stand log (up-sweep)")
    ax.legend()
    fig.tight_layout()
    fname = out / "fig2_58_battery_replay.png"
    fig.savefig(fname, dpi=120)
    plt.close(fig)
    written.append(fname)
    return written
