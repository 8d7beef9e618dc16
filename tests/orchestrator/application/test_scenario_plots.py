"""The wind and fault plots on synthetic results: a unit on every axis, the scenario named in
the title, the fault instant marked on every panel, the closed-form references drawn."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from quadsim.components import parameters as P
from quadsim.components.sensor import CF_T
from quadsim.orchestrator.application import plots
from quadsim.orchestrator.application.scenarios import SCENARIOS

COLUMNS = ["time", "wind.wind_x", "wind.wind_y", "wind.wind_z", "plant.x", "plant.y", "plant.z",
           "plant.x_dot", "plant.y_dot", "plant.z_dot", "plant.phi", "plant.theta", "plant.psi",
           "plant.psi_dot", "pilot.z_ref", "pilot.phi_ref", "pilot.theta_ref",
           "pilot.psi_dot_ref", "imu.gyro_phi_dot", "imu.gyro_theta_dot", "imu.gyro_psi_dot",
           "imu.phi_cf", "imu.theta_cf", "battery.v_batt", "battery.soc", "battery.i_total",
           "battery.i_avail", *[f"motor{i}.omega" for i in range(1, 5)]]


def _data(t_end: float = 8.0, h: float = 0.01) -> np.ndarray:
    t = np.arange(0.0, t_end + h / 2, h)
    d = np.zeros(len(t), dtype=[(c, float) for c in COLUMNS])
    d["time"] = t
    d["wind.wind_x"] = 4.0
    d["plant.z"] = -1.0
    d["pilot.z_ref"] = -1.0
    d["plant.phi"] = -0.01 * t
    d["battery.v_batt"] = 10.7
    d["battery.soc"] = np.clip(1.0 - t / 6.0, 0.0, 1.0)
    for i in range(1, 5):
        d[f"motor{i}.omega"] = 2491.0
    return d


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions save (kept open for inspection)."""
    saved: list = []

    def keep(fig, path: Path) -> Path:
        saved.append(fig)
        return path

    monkeypatch.setattr(plots, "_save", keep)
    yield saved
    for fig in saved:
        plots._plt().close(fig)


def _visible_axes(fig) -> list:
    return [ax for ax in fig.axes if ax.get_visible()]


def _vlines_at(ax, t: float) -> int:
    return sum(1 for ln in ax.get_lines()
               if len(ln.get_xdata()) == 2 and list(ln.get_xdata()) == [t, t])


def test_the_fault_plot_marks_the_instant_and_names_scenario_and_units(figures,
                                                                      tmp_path: Path) -> None:
    sc = SCENARIOS["motor_failure"]
    t_f = sc.actions[0][0]
    out = plots.write_plots(_data(), ("fault",), tmp_path, "Motor 1 lost", scenario=sc,
                            actions=list(sc.actions))
    assert [p.name for p in out] == ["fault.png"]
    (fig,) = figures
    axes = _visible_axes(fig)
    assert sc.name in axes[0].get_title()
    for ax in axes:
        assert "[" in ax.get_ylabel() and ax.get_ylabel().endswith("]"), ax.get_ylabel()
        assert _vlines_at(ax, t_f) == 1, ax.get_ylabel()
    assert axes[-1].get_xlabel() == "time [s]"
    # the closed-form spin-down from the fault instant on the rotor panel
    rotor = next(ax for ax in axes if ax.get_ylabel().startswith("rotor speed"))
    (ref,) = [ln for ln in rotor.get_lines() if "J/b_m" in ln.get_label()]
    x, y = ref.get_xdata(), ref.get_ydata()
    assert x[0] == pytest.approx(t_f)
    tau = P.JR / P.B_M
    assert y[-1] / y[0] == pytest.approx(math.exp(-(x[-1] - x[0]) / tau), rel=1e-12)
    # motor traces in distinct styles
    styles = {(ln.get_linestyle(), ln.get_linewidth()) for ln in rotor.get_lines()
              if ln.get_label().startswith("motor")}
    assert len(styles) == 4


def test_the_fault_plot_of_a_fault_from_the_start(figures, tmp_path: Path) -> None:
    """No action: the scenario's fault values are named in the title; the instant the
    battery runs out is marked instead (soc reaches 0 at 6 s in the synthetic data)."""
    sc = SCENARIOS["weak_battery"]
    plots.write_plots(_data(), ("fault",), tmp_path, "Circle on a worn battery", scenario=sc)
    (fig,) = figures
    axes = _visible_axes(fig)
    title = axes[0].get_title()
    assert sc.name in title and "battery.capacity_fade = 0.5" in title
    assert {ax.get_ylabel() for ax in axes} >= {"V_batt [V]", "state of charge [%]",
                                                "current [A]"}
    for ax in axes:
        assert _vlines_at(ax, 6.0) == 1


def test_the_gyro_fault_plot_shows_the_filter_and_its_steady_tilt(figures,
                                                                  tmp_path: Path) -> None:
    sc = SCENARIOS["gyro_bias_step"]
    b = sc.actions[0][2]
    plots.write_plots(_data(20.0), ("fault",), tmp_path, "gyro bias", scenario=sc,
                      actions=list(sc.actions))
    (fig,) = figures
    roll = next(ax for ax in _visible_axes(fig) if ax.get_ylabel() == "roll [rad]")
    labels = [ln.get_label() for ln in roll.get_lines()]
    assert any("filter roll" in lab for lab in labels)
    (steady,) = [ln for ln in roll.get_lines() if "-b T_cf" in ln.get_label()]
    assert list(steady.get_ydata()) == [-b * CF_T, -b * CF_T]
    # only the faulted axis: no pitch panel for a roll-gyro fault
    assert not any(ax.get_ylabel() == "pitch [rad]" for ax in _visible_axes(fig))


def test_the_wind_plot_puts_the_wind_beside_the_tracking(figures, tmp_path: Path) -> None:
    sc = SCENARIOS["wind_steady"]
    out = plots.write_plots(_data(), ("wind",), tmp_path, "steady wind", scenario=sc,
                            actions=[(3.0, "wind.steady_x", 8.0)])
    assert [p.name for p in out] == ["wind.png"]
    (fig,) = figures
    assert fig._suptitle.get_text().startswith(f"{sc.name}: ")
    axes = _visible_axes(fig)
    assert len(axes) == 8
    for ax in axes:
        assert ax.get_ylabel().endswith("]"), ax.get_ylabel()
        assert _vlines_at(ax, 3.0) == 1  # an --at change of the wind is marked too
    north = axes[0]
    assert north.get_ylabel() == "north [m/s]"
    (wind_line,) = [ln for ln in north.get_lines() if ln.get_label().startswith("wind_x")]
    (vehicle,) = [ln for ln in north.get_lines() if ln.get_label().startswith("x_dot")]
    assert wind_line.get_linestyle() != vehicle.get_linestyle()
    # a flat panel (the yaw rate: 0 throughout) keeps a fixed span instead of autoscaling
    yaw = next(ax for ax in axes if ax.get_ylabel() == "yaw rate [rad/s]")
    assert yaw.get_ylim() == pytest.approx((-0.05, 0.05))


def test_plots_without_wind_columns_write_nothing(figures, tmp_path: Path) -> None:
    d = _data()
    names = [n for n in d.dtype.names if not n.startswith("wind.")]
    assert plots.plot_wind(d[names], tmp_path, "x") == []
    assert figures == []
