"""Step-response and flight metrics of a closed-loop run (issue 6).

The metrics are computed from a results array (structured numpy array, ``time`` first, then
``instance.variable`` columns, see ``quadsim.orchestrator.cosim.results``) over a time window
``[t_start, t_end]`` that contains one step (or limited ramp) of the reference.

Definitions, with ``y`` the actual signal, ``r`` the desired one, ``y0 = y(t_start)`` and the final
reference ``r_f = r(t_end)``, the step amplitude is ``A = r_f - y0`` and the normalised response is
``s(t) = (y(t) - y0) / A``. Normalising by the signed amplitude makes every metric independent of
the sign of the step, so the NED altitude (thesis section 2.1: Z down, ``z_ref = -1`` means 1 m up)
needs no special case: a climb from 0 to -1 m is a step of amplitude -1.

- rise time ``t_r = t(s = 0.9) - t(s = 0.1)`` (first crossings, linear interpolation), s
- overshoot ``OS = 100 * max(0, max s - 1)``, %
- settling time ``t_s``: time after ``t_start`` of the last exit from the band
  ``|y - r_f| <= 0.02 |A|`` (linear interpolation); NaN if the response ends outside the band, s
- integral of the absolute error ``IAE = int |r - y| dt`` over the window (trapezoid rule),
  in the signal's unit times s

Closed forms (used by the tests): for ``s = 1 - exp(-t/tau)``, ``t_r = tau ln 9``,
``t_s = tau ln 50`` and ``IAE = tau`` (window much longer than ``tau``); for a second-order
underdamped step response, ``OS = 100 exp(-pi zeta / sqrt(1 - zeta^2))``.

Flight metrics (one dict per run, :func:`flight_metrics`):

- the four tracked loops of the closed-loop controller (thesis chapter 4, X_config): altitude
  (``plant.z`` vs ``pilot.z_ref``), roll (``plant.phi`` vs ``pilot.phi_ref``), pitch
  (``plant.theta`` vs ``pilot.theta_ref``), yaw rate (``plant.psi_dot`` vs
  ``pilot.psi_dot_ref``), each over its window; the default windows are the first step of each
  channel of the X_config "Input Signals" profile
- ``final_soc``: last ``battery.soc`` sample, 1
- ``max_tilt``: the largest angle between the body z axis and the vertical, rad. With the ZYX
  Euler angles (thesis section 2.1, ``R_WB = Rz(psi) Ry(theta) Rx(phi)``) the third column of
  ``R_WB`` has vertical component ``cos(theta) cos(phi)``, so ``tilt = arccos(cos(phi)
  cos(theta))``, independent of psi; for small angles it is ``sqrt(phi^2 + theta^2)``
- ``lifted_off``: ``z < -LIFTOFF_HEIGHT`` at some time; ``ground_contact``: ``z >= -GROUND_TOL``
  at a later time (the plant's position integrator holds ``z <= 0``, thesis section 2.3, so the
  ground is ``z = 0``); ``crashed``: ground contact, a flip (``max_tilt > pi/2``) or a non-finite
  state
- ``contact_time``: time of the first ground contact after lift-off (NaN if none), s

A metric whose columns are missing from the results, or whose window lies outside the run, is
NaN rather than an error: a sweep over a scenario without a battery still gets its loop metrics.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

__all__ = [
    "RISE_LOW", "RISE_HIGH", "SETTLING_BAND", "LIFTOFF_HEIGHT", "GROUND_TOL",
    "LOOPS", "DEFAULT_WINDOWS", "StepMetrics", "step_metrics", "loop_metrics", "max_tilt",
    "ground_contact", "flight_metrics", "metric_names", "nan_reasons",
]

logger = logging.getLogger(__name__)

RISE_LOW = 0.1          # 1, lower level of the 10-90 % rise time
RISE_HIGH = 0.9         # 1, upper level of the 10-90 % rise time
SETTLING_BAND = 0.02    # 1, half-width of the settling band relative to |A| (2 % criterion)
LIFTOFF_HEIGHT = 0.05   # m, height above ground (z < -0.05 in NED) that counts as airborne
GROUND_TOL = 1e-6       # m, z >= -GROUND_TOL counts as touching the ground (z = 0)
FLIP_TILT = math.pi / 2  # rad, a tilt beyond this is upside down (a crash)

#: loop name -> (actual column, desired column), thesis chapter 4
LOOPS: dict[str, tuple[str, str]] = {
    "altitude": ("plant.z", "pilot.z_ref"),
    "roll": ("plant.phi", "pilot.phi_ref"),
    "pitch": ("plant.theta", "pilot.theta_ref"),
    "yaw_rate": ("plant.psi_dot", "pilot.psi_dot_ref"),
}

#: loop name -> (t_start, t_end) s: the first step or ramp-and-hold of each channel of the
#: X_config "Input Signals" profile: climb to 1 m from 0 s, held until just before the 60 s step
#: (the reference is already 2 m at t = 60 s: a window ending there would measure the climb
#: against the next step), roll ramp 2-3 s held to 5 s, pitch ramp 16-17 s held to 19 s,
#: yaw-rate ramp 65-66 s held to 70 s
DEFAULT_WINDOWS: dict[str, tuple[float, float]] = {
    "altitude": (0.0, 59.9),
    "roll": (2.0, 5.0),
    "pitch": (16.0, 19.0),
    "yaw_rate": (65.0, 70.0),
}

_STEP_FIELDS = ("rise_time", "overshoot", "settling_time", "iae")

_trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy >= 2.0 renamed trapz


@dataclass(frozen=True)
class StepMetrics:
    """Step-response metrics of one loop over one window.

    Attributes
    ----------
    rise_time : float
        10-90 % rise time, s (NaN if the response never reaches 90 %)
    overshoot : float
        peak beyond the final reference, % of the step amplitude (0 if none)
    settling_time : float
        time after the window start of the last exit from the 2 % band, s (NaN if not settled)
    iae : float
        integral of |desired - actual| over the window, signal unit times s
    """

    rise_time: float
    overshoot: float
    settling_time: float
    iae: float

    @classmethod
    def nan(cls) -> "StepMetrics":
        """All metrics NaN (missing columns or an empty window)."""
        return cls(math.nan, math.nan, math.nan, math.nan)

    def as_dict(self, prefix: str = "") -> dict[str, float]:
        """The metrics as ``{prefix + "_" + field: value}`` (no underscore if no prefix)."""
        sep = "_" if prefix else ""
        return {f"{prefix}{sep}{name}": float(getattr(self, name)) for name in _STEP_FIELDS}


def _first_crossing(t: np.ndarray, s: np.ndarray, level: float) -> float:
    """Time at which ``s`` first reaches ``level`` (rising), linearly interpolated; NaN if never."""
    idx = np.flatnonzero(s >= level)
    if idx.size == 0:
        return math.nan
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    s0, s1 = s[i - 1], s[i]
    return float(t[i - 1] + (level - s0) * (t[i] - t[i - 1]) / (s1 - s0))


def _interp_crossing(t0: float, t1: float, e0: float, e1: float, level: float) -> float:
    """Time where a linear segment from ``e0`` at ``t0`` to ``e1`` at ``t1`` equals ``level``."""
    if e1 == e0:
        return t1
    return t0 + (level - e0) * (t1 - t0) / (e1 - e0)


def step_metrics(t: np.ndarray, actual: np.ndarray, desired: np.ndarray,
                 t_start: float | None = None, t_end: float | None = None) -> StepMetrics:
    """Rise time, overshoot, settling time and IAE of one step over a window.

    Parameters
    ----------
    t : numpy.ndarray
        sample times, s, increasing
    actual, desired : numpy.ndarray
        the controlled signal and its reference at ``t`` (same unit: m, rad or rad/s)
    t_start, t_end : float, optional
        window, s; default the whole record. The window is clipped to the record.

    Returns
    -------
    StepMetrics
        all NaN if the window holds fewer than two samples or the step amplitude is zero
        (IAE is still computed when the amplitude is zero)
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(actual, dtype=float)
    r = np.asarray(desired, dtype=float)
    lo = t[0] if t_start is None else t_start
    hi = t[-1] if t_end is None else t_end
    mask = (t >= lo - 1e-12) & (t <= hi + 1e-12)
    if np.count_nonzero(mask) < 2:
        return StepMetrics.nan()
    t, y, r = t[mask], y[mask], r[mask]
    iae = float(_trapezoid(np.abs(r - y), t))
    y0 = y[0]
    r_final = r[-1]
    amplitude = r_final - y0
    if amplitude == 0.0 or not np.isfinite(amplitude):
        return StepMetrics(math.nan, math.nan, math.nan, iae)
    s = (y - y0) / amplitude
    t10 = _first_crossing(t, s, RISE_LOW)
    t90 = _first_crossing(t, s, RISE_HIGH)
    rise = t90 - t10
    peak = float(np.nanmax(s))
    overshoot = 100.0 * max(0.0, peak - 1.0)
    err = np.abs(s - 1.0)       # |y - r_f| / |A|
    outside = np.flatnonzero(~(err <= SETTLING_BAND))
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == err.size - 1:
        settling = math.nan
    else:
        i = int(outside[-1])
        settling = _interp_crossing(t[i], t[i + 1], err[i], err[i + 1], SETTLING_BAND) - t[0]
    return StepMetrics(float(rise), overshoot, float(settling), iae)


def _column(results: np.ndarray, name: str) -> np.ndarray | None:
    names = results.dtype.names or ()
    if name not in names:
        return None
    return np.asarray(results[name], dtype=float)


def loop_metrics(results: np.ndarray, actual: str, desired: str,
                 window: tuple[float, float] | None = None) -> StepMetrics:
    """:func:`step_metrics` of the columns ``actual`` and ``desired`` of a results array.

    Parameters
    ----------
    results : numpy.ndarray
        structured array with a ``time`` column (s)
    actual, desired : str
        column names, e.g. ``"plant.z"``, ``"pilot.z_ref"``
    window : tuple of float, optional
        ``(t_start, t_end)`` in s; default the whole record

    Returns
    -------
    StepMetrics
        all NaN if a column is missing or the window starts after the record ends
    """
    t = _column(results, "time")
    y = _column(results, actual)
    r = _column(results, desired)
    if t is None or y is None or r is None or t.size < 2:
        logger.debug("loop %s/%s: column missing, metrics NaN", actual, desired)
        return StepMetrics.nan()
    lo, hi = window if window is not None else (t[0], t[-1])
    return step_metrics(t, y, r, lo, hi)


def max_tilt(phi: np.ndarray, theta: np.ndarray) -> float:
    """Largest tilt of the body z axis from the vertical, ``max arccos(cos phi cos theta)``, rad.

    Parameters
    ----------
    phi, theta : numpy.ndarray
        roll and pitch, rad (ZYX Euler angles, thesis section 2.1)
    """
    c = np.cos(np.asarray(phi, dtype=float)) * np.cos(np.asarray(theta, dtype=float))
    if c.size == 0:
        return math.nan
    return float(np.max(np.arccos(np.clip(c, -1.0, 1.0))))


def ground_contact(t: np.ndarray, z: np.ndarray) -> tuple[bool, bool, float]:
    """Lift-off and later ground contact of a NED altitude record.

    Parameters
    ----------
    t : numpy.ndarray
        times, s
    z : numpy.ndarray
        NED down position, m (flying is ``z < 0``, the ground is ``z = 0``, thesis section 2.1)

    Returns
    -------
    lifted_off : bool
        ``z < -LIFTOFF_HEIGHT`` at some sample
    contact : bool
        ``z >= -GROUND_TOL`` at a sample after the first lift-off
    contact_time : float
        time of that first contact, s (NaN if none)
    """
    z = np.asarray(z, dtype=float)
    airborne = np.flatnonzero(z < -LIFTOFF_HEIGHT)
    if airborne.size == 0:
        return False, False, math.nan
    after = z[airborne[0]:]
    hits = np.flatnonzero(after >= -GROUND_TOL)
    if hits.size == 0:
        return True, False, math.nan
    return True, True, float(np.asarray(t, dtype=float)[airborne[0] + hits[0]])


def metric_names() -> list[str]:
    """Names of every metric :func:`flight_metrics` returns, in order."""
    names = [f"{loop}_{f}" for loop in LOOPS for f in _STEP_FIELDS]
    return names + ["final_soc", "max_tilt", "lifted_off", "ground_contact", "contact_time",
                    "crashed"]


def flight_metrics(results: np.ndarray,
                   windows: Mapping[str, tuple[float, float]] | None = None) -> dict[str, float]:
    """Every metric of one closed-loop run (see the module docstring).

    Parameters
    ----------
    results : numpy.ndarray
        structured results array (``time``, ``plant.z``, ``pilot.z_ref``, ...)
    windows : mapping, optional
        loop name -> ``(t_start, t_end)`` in s, overriding :data:`DEFAULT_WINDOWS` per loop

    Returns
    -------
    dict
        ``{"altitude_rise_time": s, "altitude_overshoot": %, "altitude_settling_time": s,
        "altitude_iae": m.s, ... "final_soc": 1, "max_tilt": rad, "lifted_off": bool,
        "ground_contact": bool, "contact_time": s, "crashed": bool}``
    """
    win = dict(DEFAULT_WINDOWS)
    if windows:
        unknown = set(windows) - set(LOOPS)
        if unknown:
            raise KeyError(f"unknown loop(s) in windows: {sorted(unknown)}; known: {list(LOOPS)}")
        win.update({k: (float(v[0]), float(v[1])) for k, v in windows.items()})
    out: dict[str, float] = {}
    for loop, (actual, desired) in LOOPS.items():
        out.update(loop_metrics(results, actual, desired, win[loop]).as_dict(loop))
    soc = _column(results, "battery.soc")
    out["final_soc"] = float(soc[-1]) if soc is not None and soc.size else math.nan
    phi = _column(results, "plant.phi")
    theta = _column(results, "plant.theta")
    tilt = max_tilt(phi, theta) if phi is not None and theta is not None else math.nan
    out["max_tilt"] = tilt
    t = _column(results, "time")
    z = _column(results, "plant.z")
    if t is not None and z is not None:
        lifted, contact, t_contact = ground_contact(t, z)
        finite = all(bool(np.all(np.isfinite(c))) for c in (z, phi, theta) if c is not None)
    else:
        lifted, contact, t_contact, finite = False, False, math.nan, True
    out["lifted_off"] = lifted
    out["ground_contact"] = contact
    out["contact_time"] = t_contact
    flipped = bool(np.isfinite(tilt) and tilt > FLIP_TILT)
    out["crashed"] = bool(contact or flipped or not finite)
    return out


def nan_reasons(results: np.ndarray, windows: Mapping[str, tuple[float, float]] | None = None
                ) -> dict[str, str]:
    """Why each metric of :func:`flight_metrics` that is NaN could not be computed.

    Returns ``{metric name: reason}`` for the NaN metrics only, e.g. ``"no column
    plant.psi_dot"``, ``"window 65-70 s starts after the run ends at 40 s"``, ``"never reached
    90 % of the step"``, ``"still outside the 2 % band at the window's end (70 s)"``,
    ``"no ground contact after lift-off"``."""
    values = flight_metrics(results, windows)
    win = dict(DEFAULT_WINDOWS)
    win.update({k: (float(v[0]), float(v[1])) for k, v in (windows or {}).items()})
    t = _column(results, "time")
    out: dict[str, str] = {}
    for loop, (actual, desired) in LOOPS.items():
        names = [f"{loop}_{f}" for f in _STEP_FIELDS]
        if not any(isinstance(values[n], float) and math.isnan(values[n]) for n in names):
            continue
        lo, hi = win[loop]
        missing = [c for c in (actual, desired) if _column(results, c) is None]
        general = None
        if missing:
            general = "no column " + " or ".join(missing)
        elif t is None or t.size < 2:
            general = "fewer than two rows"
        elif lo > float(t[-1]):
            general = (f"window {lo:g}-{hi:g} s starts after the run ends at "
                       f"{float(t[-1]):g} s")
        else:
            mask = (t >= lo - 1e-12) & (t <= hi + 1e-12)
            if np.count_nonzero(mask) < 2:
                general = f"fewer than two rows in the window {lo:g}-{hi:g} s"
            else:
                y = _column(results, actual)[mask]  # type: ignore[index]
                r = _column(results, desired)[mask]  # type: ignore[index]
                amplitude = float(r[-1] - y[0])
                if amplitude == 0.0:
                    general = f"no step in the window {lo:g}-{hi:g} s (reference = start value)"
                elif not math.isfinite(amplitude):
                    general = "non-finite values in the window"
        for n in names:
            v = values[n]
            if not (isinstance(v, float) and math.isnan(v)):
                continue
            if general is not None:
                out[n] = general
            elif n.endswith("rise_time"):
                out[n] = (f"never reached {100 * RISE_HIGH:.0f} % of the step in "
                          f"{lo:g}-{min(hi, float(t[-1])):g} s")  # type: ignore[index]
            elif n.endswith("settling_time"):
                out[n] = (f"still outside the {100 * SETTLING_BAND:g} % band at the window's "
                          f"end ({min(hi, float(t[-1])):g} s)")  # type: ignore[index]
            else:
                out[n] = "not computable from these rows"
    if isinstance(values["final_soc"], float) and math.isnan(values["final_soc"]):
        out["final_soc"] = "no column battery.soc" if _column(results, "battery.soc") is None \
            else "no rows"
    if isinstance(values["max_tilt"], float) and math.isnan(values["max_tilt"]):
        out["max_tilt"] = "no column plant.phi or plant.theta"
    if isinstance(values["contact_time"], float) and math.isnan(values["contact_time"]):
        if _column(results, "plant.z") is None:
            out["contact_time"] = "no column plant.z"
        elif not values["lifted_off"]:
            out["contact_time"] = f"never lifted off (z above -{LIFTOFF_HEIGHT:g} m)"
        else:
            out["contact_time"] = "no ground contact after lift-off"
    return out
