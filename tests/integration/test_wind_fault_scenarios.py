"""The wind and fault scenarios through the real FMUs, at short horizons, against closed forms.

- Steady wind, attitude level (``wind_steady``): every rotor gets the same command, so the
  attitude stays exactly 0 and the thrust has no horizontal part; the only horizontal force is
  the drag on the air-relative velocity, m v' = -k (v - W), so from rest
  v(t) = W (1 - exp(-t k/m)): the steady drift is the wind itself, reached with m/k = 2.84 s.
- Steady wind, leaning into it (``wind_steady_lean``): with the pitch held at theta and the
  altitude held (T cos(theta) = m g), the horizontal balance T sin(theta) = k (W - v) gives the
  steady ground speed v = W - (m g/k) tan(theta): 0 at the scenario's tan(theta) = k W/(m g).
- One motor lost in hover (``motor_failure``): health 0 takes the motor's voltage away; its
  current decays through the clamp within the first step, then J w' = -b_m w, so the rotor
  spins down as exp(-t b_m/J) (J/b_m = 0.269 s).
- A gyro bias step: the complementary filter phi_cf' = (phi_acc - phi_cf)/T + gyro at rest
  (phi_acc = 0, true rate 0) answers a bias step b with b T (1 - exp(-(t - t_f)/T)); in the
  closed loop on the filter's attitude (``gyro_bias_step``) the controller holds the filter at
  0, so right after the step the true roll runs away at -b (the accelerometer angle starts to
  move only as the drag builds up).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from quadsim.components import parameters as P
from quadsim.components.battery import BatteryParams
from quadsim.components.sensor import CF_T
from quadsim.orchestrator.application import scenarios as S
from quadsim.orchestrator.application.api import simulate
from quadsim.orchestrator.cli import main
from quadsim.orchestrator.cosim.results import read_csv
from quadsim.ssp import SSP_DIR

pytestmark = pytest.mark.integration

H = 1e-3  # s, the macro step


def _at(r: np.ndarray, column: str, t: float) -> float:
    return float(r[column][int(np.argmin(np.abs(r["time"] - t)))])


def test_level_hover_in_a_steady_wind_drifts_at_the_wind_speed(fmu_dir: Path) -> None:
    """v(t) = W (1 - exp(-t k/m)) on every recorded instant of 3 s. Tolerance 1e-9 m/s: the
    plant's RK4 at 1 ms has a relative error per step below (c h)^5/120 with c = k/m = 0.35/s
    (1e-17), and the rounding of 3000 steps stays near 1e-12; nothing else acts horizontally
    (the attitude is checked to be exactly level)."""
    r = simulate("wind_steady", stop_time=3.0, fmu_dir=fmu_dir)
    t = r["time"]
    for angle in ("plant.phi", "plant.theta", "plant.psi"):
        assert np.all(r[angle] == 0.0), angle
    assert np.all(r["wind.wind_x"] == S.WIND_STEADY)
    tau = P.MASS / P.AIR_DRAG_THESIS
    assert tau == pytest.approx(S.DRAG_TAU, rel=1e-15)
    expected = S.WIND_STEADY * -np.expm1(-t / tau)
    np.testing.assert_allclose(r["plant.x_dot"], expected, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(r["plant.y_dot"], 0.0)
    # the position is the integral: W (t - tau (1 - exp(-t/tau)))
    np.testing.assert_allclose(r["plant.x"], S.WIND_STEADY * (t + tau * np.expm1(-t / tau)),
                               rtol=0, atol=1e-9)


def test_leaning_into_a_steady_wind_holds_station(fmu_dir: Path) -> None:
    """At 10 s the pitch has settled on tan(theta) = k W/(m g) (0.1426 rad) to 1e-5 rad and
    the ground speed is 0 to 0.01 m/s (0.25 % of the 4 m/s the level vehicle reaches). The
    tolerance covers the altitude loop, still climbing at 17 mm/s at 10 s (the SI set's slow
    altitude response), which tilts the balance by tan(theta)*z_dot = 2.5 mm/s, and the lag
    (m/k)*x_ddot of the velocity behind its balance. The test has power: a 1 % error in the
    lean's tan(theta) moves the balance by (m g/k)*0.01*tan(theta) = 0.04 m/s."""
    r = simulate("wind_steady_lean", stop_time=10.0, fmu_dir=fmu_dir)
    theta = S.lean_into(S.WIND_STEADY)
    assert math.tan(theta) == pytest.approx(
        P.AIR_DRAG_THESIS * S.WIND_STEADY / (P.MASS * P.G), rel=1e-15)
    assert _at(r, "plant.theta", 10.0) == pytest.approx(theta, abs=1e-5)
    assert abs(_at(r, "plant.phi", 10.0)) == 0.0
    v_balance = S.WIND_STEADY - P.MASS * P.G / P.AIR_DRAG_THESIS * math.tan(
        _at(r, "plant.theta", 10.0))
    assert v_balance == pytest.approx(0.0, abs=3e-4)  # d v/d theta = -(m g/k)/cos^2 = -28 m/s
    assert _at(r, "plant.x_dot", 10.0) == pytest.approx(v_balance, abs=0.01)
    # and the level vehicle would be at 3.88 m/s by then
    assert S.WIND_STEADY * -math.expm1(-10.0 / S.DRAG_TAU) > 3.8


def test_a_motor_lost_in_hover_spins_down_with_J_over_b_m(fmu_dir: Path) -> None:
    """After the first step past the fault (where the current falls through the clamp to 0)
    w(t) = w(t1) exp(-(t - t1) b_m/J) to 1e-9 relative over 1.5 s: the motor steps exactly
    (matrix exponential) in this linear region, so only rounding remains (1e-12 measured)."""
    t_f = S.T_MOTOR_FAULT
    r = simulate("motor_failure", stop_time=t_f + 1.5, fmu_dir=fmu_dir)
    t, w = r["time"], r["motor1.omega"]
    k = int(np.searchsorted(t, t_f - 1e-9))
    assert t[k] == pytest.approx(t_f, abs=1e-12)
    # hovering before the fault: the four rotors at the same speed
    assert w[k] == r["motor3.omega"][k] and w[k] > 2400.0
    after = slice(k + 1, None)
    np.testing.assert_array_equal(r["motor1.current"][after], 0.0)
    tau = P.JR / P.B_M
    expected = w[k + 1] * np.exp(-(t[after] - t[k + 1]) / tau)
    np.testing.assert_allclose(w[after], expected, rtol=1e-9, atol=0)
    assert w[-1] / w[k + 1] == pytest.approx(math.exp(-(1.5 - H) / tau), rel=1e-9)
    # the vehicle is losing height by the end (the controller cannot hold it on three rotors)
    assert _at(r, "plant.z", t_f + 1.5) > _at(r, "plant.z", t_f) + 0.1


def test_a_gyro_bias_step_shows_in_the_filter_with_its_time_constant(fmu_dir: Path) -> None:
    """The IMU alone at rest (its system file), filter on the sensed gravity: a roll-gyro
    bias step b at t_f gives phi_cf = b T (1 - exp(-(t - t_f)/T)), T = cf_T = 2 s, checked on
    every instant of 6 s to 1e-9 rad (RK4 at 1 ms on a 2 s time constant: 1e-15 per step);
    the accelerometer angle stays 0 and the pitch filter does not move."""
    b, t_f = S.GYRO_BIAS_STEP, 1.0
    r = simulate(None, ssd=SSP_DIR / "imu.ssd", stop_time=t_f + 6.0, fmu_dir=fmu_dir,
                 overrides={"imu.cf_specific_force": True},
                 actions=[(t_f, "imu.bias_step_gyro_phi_dot", b)])
    t = r["time"]
    s = np.maximum(t - t_f, 0.0)
    np.testing.assert_allclose(r["imu.phi_cf"], -b * CF_T * np.expm1(-s / CF_T),
                               rtol=0, atol=1e-9)
    np.testing.assert_array_equal(r["imu.theta_cf"], 0.0)
    # the row at t_f is the output before the step that applies the action
    np.testing.assert_array_equal(r["imu.gyro_phi_dot"], np.where(t > t_f + 1e-9, b, 0.0))
    # one time constant after the step: 63.2 % of b T
    assert _at(r, "imu.phi_cf", t_f + CF_T) == pytest.approx(b * CF_T * (1 - math.exp(-1)),
                                                             rel=1e-9)


def test_a_gyro_bias_step_in_the_loop_tilts_the_true_attitude(fmu_dir: Path) -> None:
    """The scenario (controller on the filter's attitude): before the step all is level; 0.5 s
    after it the filter still reads level (below 1 mrad) while the true roll has run away at
    -b: -b*0.5 s = -0.025 rad within 2 %, which covers the attitude loop's lag (0.4 %, the
    as-wired run with no drag) and the accelerometer angle's first response to the drag,
    k b s^3/(6 m T) = 0.7 % of b s at s = 0.5 s. (Left to run, the roll settles at -b T =
    -0.1 rad: the scenario's 60 s.)"""
    t_f, b = S.T_GYRO_FAULT, S.GYRO_BIAS_STEP
    r = simulate("gyro_bias_step", stop_time=t_f + 0.5, fmu_dir=fmu_dir)
    k = int(np.searchsorted(r["time"], t_f - 1e-9))
    assert np.all(r["plant.phi"][:k + 1] == 0.0) and np.all(r["imu.phi_cf"][:k + 1] == 0.0)
    assert abs(_at(r, "imu.phi_cf", t_f + 0.5)) < 1e-3
    assert _at(r, "plant.phi", t_f + 0.5) == pytest.approx(-b * 0.5, rel=0.02)


#: a horizon per new scenario that includes its first event (gust, fault), s
HORIZONS = {"wind_steady": 1.0, "wind_steady_lean": 1.0, "wind_gust": S.GUSTS["x"][0] + 1.5,
            "wind_turbulence_light": 1.0, "wind_turbulence_moderate": 1.0,
            "wind_turbulence_severe": 1.0, "motor_failure": S.T_MOTOR_FAULT + 0.3,
            "gyro_bias_step": S.T_GYRO_FAULT + 0.3, "weak_battery": 1.0}


def test_every_wind_and_fault_scenario_is_listed_with_a_horizon() -> None:
    new = [n for n, sc in S.SCENARIOS.items() if sc.figures == "beyond the thesis"]
    assert sorted(new) == sorted(HORIZONS)
    for name in new:
        sc = S.SCENARIOS[name]
        assert "spec" not in sc.description, name
        assert ("wind" in sc.plots) == (sc.system == "quadcopter_wind"), name


@pytest.mark.parametrize("name", sorted(HORIZONS))
def test_wind_and_fault_scenarios_run_through_their_event(name: str, fmu_dir: Path,
                                                          tmp_path: Path) -> None:
    """Each runs from the command line past its first event and writes its plots; the wind
    reaches the plant (its inputs equal the wind's outputs) and a fault takes effect."""
    sc = S.SCENARIOS[name]
    stop = HORIZONS[name]
    out = tmp_path / f"{name}.csv"
    assert main(["run", name, "--stop-time", repr(stop), "--fmu-dir", str(fmu_dir),
                 "--output", str(out), "--plots", str(tmp_path / "plots"), "--quiet"]) == 0
    r = read_csv(out)
    assert len(r["time"]) == round(stop / H) + 1
    pngs = {p.name for p in (tmp_path / "plots").glob("*.png")}
    assert ("wind.png" if "wind" in sc.plots else "fault.png") in pngs
    if sc.system == "quadcopter_wind":
        if name == "wind_gust":
            t0, amp = S.GUSTS["x"]
            assert _at(r, "wind.wind_x", t0 + S.GUST_LENGTH / 2) == pytest.approx(amp, rel=1e-12)
        if "turbulence" in name:
            assert np.std(r["wind.wind_x"]) > 0.0
    if name == "motor_failure":
        assert r["motor1.omega"][-1] < 0.4 * r["motor2.omega"][-1]
    if name == "weak_battery":  # half the capacity left: the counter starts at 1260 A.s
        capacity = BatteryParams().Amps * 3600.0 * (1.0 - S.WEAK_BATTERY["battery.capacity_fade"])
        assert capacity == 1260.0
        # the counter sums the 1 ms samples of i_total (one sample of ~10 A = 0.01 A.s apart)
        drawn = float(np.sum(r["battery.i_total"]) * H)
        assert r["battery.remaining"][-1] == pytest.approx(capacity - drawn, abs=0.02)


def test_a_run_cut_short_before_the_fault_runs_without_it(fmu_dir: Path, caplog) -> None:
    """``--stop-time`` before a scenario's action: the run goes ahead without the fault and
    says so (an ``--at`` outside the run stays an error: test_faults.py)."""
    with caplog.at_level("WARNING"):
        r = simulate("motor_failure", stop_time=0.05, fmu_dir=fmu_dir)
    assert len(r["time"]) == 51
    assert "before the scenario's action 5:motor1.health=0.0" in caplog.text
    assert r["motor1.omega"][-1] == r["motor3.omega"][-1]
