"""The thesis plots as interactive Plotly figures, one run or several overlaid.

Each figure takes ``runs``: ``[(label, data)]`` with ``data`` a structured results array
(``time`` then ``instance.variable``) or a mapping of column -> sequence (the live view's
samples). The first run is drawn solid, the others dashed. Every axis has its unit; the
references (``pilot.*_ref``) are drawn with the first run. The signs and units are those of
the project's static plots (:mod:`quadsim.orchestrator.application.plots`): height is -Z
(NED), rotor speeds in rpm, the state of charge in %.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

__all__ = [
    "FLIGHT_COLUMNS",
    "battery_figure",
    "figures_for",
    "has_flight",
    "motors_figure",
    "signals_figure",
    "tracking_figure",
    "trajectory_figure",
]

Runs = Sequence[tuple[str, Any]]

RPM = 60.0 / (2.0 * math.pi)  # rpm per rad/s
#: tracked loops: (actual, reference, axis title, scale)
TRACKED = (("plant.z", "pilot.z_ref", "height -Z [m]", -1.0),
           ("plant.phi", "pilot.phi_ref", "roll phi [rad]", 1.0),
           ("plant.theta", "pilot.theta_ref", "pitch theta [rad]", 1.0),
           ("plant.psi_dot", "pilot.psi_dot_ref", "yaw rate psi_dot [rad/s]", 1.0))
MOTORS = tuple(f"motor{i}.omega" for i in range(1, 5))
#: the columns the flight figures read (the live view streams these)
FLIGHT_COLUMNS = (*[c for a, r, _, _ in TRACKED for c in (a, r)], *MOTORS, "battery.v_batt",
                  "battery.soc", "plant.x", "plant.y", "plant.psi")
DASHES = ("solid", "dash", "dot", "dashdot", "longdash")
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")


def _col(data: Any, name: str) -> np.ndarray | None:
    names = data.dtype.names if isinstance(data, np.ndarray) else tuple(data)
    if name not in names:
        return None
    return np.asarray(data[name], dtype=np.float64)


def has_flight(data: Any) -> bool:
    """A run of the closed loop (the flight figures apply)."""
    return _col(data, "plant.z") is not None and _col(data, "pilot.z_ref") is not None


def _thin(t: np.ndarray, n_max: int = 4000) -> slice:
    return slice(None, None, max(1, len(t) // n_max))


def tracking_figure(runs: Runs) -> go.Figure:
    """Altitude and attitude: each loop's actual value and its reference against time."""
    fig = make_subplots(rows=4, cols=1, shared_xaxes=True, vertical_spacing=0.04)
    for i, (label, data) in enumerate(runs):
        t = _col(data, "time")
        if t is None:
            continue
        s = _thin(t)
        for row, (actual, ref, title, scale) in enumerate(TRACKED, start=1):
            y = _col(data, actual)
            if y is not None:
                fig.add_trace(go.Scatter(x=t[s], y=scale * y[s], name=f"{label}", mode="lines",
                                         legendgroup=label, showlegend=row == 1,
                                         line={"color": COLORS[i % len(COLORS)],
                                               "dash": DASHES[i % len(DASHES)]}), row, 1)
            r = _col(data, ref)
            if r is not None and i == 0:
                fig.add_trace(go.Scatter(x=t[s], y=scale * r[s], name="reference",
                                         mode="lines", legendgroup="reference",
                                         showlegend=row == 1,
                                         line={"color": "black", "width": 1, "dash": "dot"}),
                              row, 1)
            fig.update_yaxes(title_text=title, row=row, col=1)
    fig.update_xaxes(title_text="time [s]", row=4, col=1)
    fig.update_layout(height=760, title="tracking: desired vs actual", margin={"t": 50})
    return fig


def motors_figure(runs: Runs) -> go.Figure:
    """The four rotor speeds (rpm) against time."""
    fig = go.Figure()
    for i, (label, data) in enumerate(runs):
        t = _col(data, "time")
        for j, name in enumerate(MOTORS):
            w = _col(data, name)
            if t is None or w is None:
                continue
            s = _thin(t)
            fig.add_trace(go.Scatter(x=t[s], y=RPM * w[s], name=f"{label}: motor {j + 1}",
                                     mode="lines", line={"color": COLORS[j],
                                                         "dash": DASHES[i % len(DASHES)]}))
    fig.update_layout(title="motor speeds", xaxis_title="time [s]",
                      yaxis_title="rotor speed [rpm]", height=380, margin={"t": 50})
    return fig


def battery_figure(runs: Runs) -> go.Figure:
    """Battery voltage (V) and state of charge (%) against time."""
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08)
    for i, (label, data) in enumerate(runs):
        t = _col(data, "time")
        if t is None:
            continue
        s = _thin(t)
        style = {"color": COLORS[i % len(COLORS)], "dash": DASHES[i % len(DASHES)]}
        v, soc = _col(data, "battery.v_batt"), _col(data, "battery.soc")
        if v is not None:
            fig.add_trace(go.Scatter(x=t[s], y=v[s], name=label, legendgroup=label,
                                     mode="lines", line=style), 1, 1)
        if soc is not None:
            fig.add_trace(go.Scatter(x=t[s], y=100 * soc[s], name=label, legendgroup=label,
                                     showlegend=False, mode="lines", line=style), 2, 1)
    fig.update_yaxes(title_text="V_batt [V]", row=1, col=1)
    fig.update_yaxes(title_text="SOC [%]", row=2, col=1)
    fig.update_xaxes(title_text="time [s]", row=2, col=1)
    fig.update_layout(title="battery", height=440, margin={"t": 50})
    return fig


def _body_axes(phi: float, theta: float, psi: float) -> np.ndarray:
    """The body x axis (nose) in NED, ZYX Euler angles (rad)."""
    return np.array([math.cos(theta) * math.cos(psi), math.cos(theta) * math.sin(psi),
                     -math.sin(theta)])


def trajectory_figure(runs: Runs, arrows: int = 12) -> go.Figure:
    """The 3-D path (north, east, height -Z, m) with the vehicle's attitude: its nose (body x
    axis) drawn as cones at ``arrows`` instants of the first run."""
    fig = go.Figure()
    for i, (label, data) in enumerate(runs):
        t, x, y, z = (_col(data, c) for c in ("time", "plant.x", "plant.y", "plant.z"))
        if t is None or x is None or y is None or z is None:
            continue
        s = _thin(t)
        fig.add_trace(go.Scatter3d(x=x[s], y=y[s], z=-z[s], name=label, mode="lines",
                                   line={"color": COLORS[i % len(COLORS)], "width": 4,
                                         "dash": DASHES[i % len(DASHES)]}))
        phi, theta, psi = (_col(data, c) for c in ("plant.phi", "plant.theta", "plant.psi"))
        if i == 0 and phi is not None and theta is not None and psi is not None and len(t):
            idx = np.linspace(0, len(t) - 1, arrows).astype(int)
            nose = np.array([_body_axes(phi[k], theta[k], psi[k]) for k in idx])
            fig.add_trace(go.Cone(x=x[idx], y=y[idx], z=-z[idx], u=nose[:, 0], v=nose[:, 1],
                                  w=-nose[:, 2], sizemode="absolute", sizeref=0.3,
                                  anchor="tail", showscale=False, name="attitude (nose)",
                                  colorscale=[[0, "#555"], [1, "#555"]]))
    fig.update_layout(title="3-D trajectory and attitude", height=520, margin={"t": 50},
                      scene={"xaxis_title": "X north [m]", "yaxis_title": "Y east [m]",
                             "zaxis_title": "height -Z [m]"})
    return fig


def signals_figure(runs: Runs, columns: Sequence[str], units: Mapping[str, str]) -> go.Figure:
    """Any recorded columns against time (scenarios without a flight), each axis with its
    unit."""
    fig = make_subplots(rows=max(1, len(columns)), cols=1, shared_xaxes=True,
                        vertical_spacing=0.05)
    for i, (label, data) in enumerate(runs):
        t = _col(data, "time")
        if t is None:
            continue
        s = _thin(t)
        for row, name in enumerate(columns, start=1):
            y = _col(data, name)
            if y is None:
                continue
            fig.add_trace(go.Scatter(x=t[s], y=y[s], name=label, legendgroup=label,
                                     showlegend=row == 1, mode="lines",
                                     line={"color": COLORS[i % len(COLORS)],
                                           "dash": DASHES[i % len(DASHES)]}), row, 1)
            fig.update_yaxes(title_text=f"{name} [{units.get(name) or '1'}]", row=row, col=1)
    fig.update_xaxes(title_text="time [s]", row=max(1, len(columns)), col=1)
    fig.update_layout(height=max(300, 180 * len(columns)), title="signals", margin={"t": 50})
    return fig


def default_signals(data: np.ndarray, n: int = 4) -> list[str]:
    """The first ``n`` recorded columns (a scenario without the flight figures)."""
    return [c for c in data.dtype.names[1:] if data.dtype[c] != object][:n]


def figures_for(runs: Runs) -> dict[str, go.Figure]:
    """The figures of ``runs`` (the first decides which): the four flight figures, or the
    signals of a scenario without a flight."""
    from quadsim.orchestrator.application.plots import project_units

    if not runs:
        return {}
    first = runs[0][1]
    if has_flight(first):
        return {"tracking": tracking_figure(runs), "motors": motors_figure(runs),
                "battery": battery_figure(runs), "trajectory": trajectory_figure(runs)}
    cols = default_signals(first)
    return {"signals": signals_figure(runs, cols, project_units(cols))}
