"""Every scenario of ``quadsim scenarios`` runs and writes its CSV and plots; cheap numeric checks
of the scenarios against the reference values (issue 3, items 2 and 6).

The "every scenario runs" test goes through the real command line and the real FMUs at a short
stop time, min(scenario stop time, 1 s). The numeric checks run through the FMUs too where that
is cheap, and in-process (same adapters, same SSD, same master) for the 50 s sensor and battery
replays.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from quadsim.orchestrator.application.api import run_scenario, simulate
from quadsim.orchestrator.cli import main
from quadsim.orchestrator.cosim.results import read_csv
from quadsim.orchestrator.application.scenarios import SCENARIOS

pytestmark = pytest.mark.integration

#: the short horizon of the "runs and writes" test, s
SHORT_STOP = 1.0
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"




def _at(r: np.ndarray, column: str, t: float) -> float:
    """Value of ``column`` at the recorded row nearest ``t``."""
    return float(r[column][int(np.argmin(np.abs(r["time"] - t)))])


# --------------------------------------------------------------------------------------------
# the list and the runs
# --------------------------------------------------------------------------------------------
def test_scenarios_lists_every_scenario_with_its_figures(capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(SCENARIOS)
    for line, sc in zip(lines, SCENARIOS.values()):
        assert sc.figures in line, line


@pytest.mark.integration
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_every_scenario_runs_and_writes_csv_and_plots(name: str, fmu_dir: Path,
                                                      tmp_path: Path) -> None:
    sc = SCENARIOS[name]
    stop = min(sc.stop_time, SHORT_STOP)
    out = tmp_path / f"{name}.csv"
    status = main(["run", name, "--stop-time", repr(stop), "--fmu-dir", str(fmu_dir),
                   "--output", str(out), "--quiet"])
    assert status == 0
    # a scenario with a follow-up (the bias procedure) writes one CSV per run, next to out
    csvs = sorted(tmp_path.glob("*.csv"))
    expected = ([out] if sc.post is None else
                [tmp_path / f"{name}_biased.csv", tmp_path / f"{name}_unbiased.csv"])
    assert csvs == sorted(expected)
    for csv in csvs:
        r = read_csv(csv)
        header = csv.read_text().splitlines()[0].split(",")
        assert header[0] == "time" and len(header) > 1
        # 1 ms macro steps from 0 to the stop time (integer ticks, no drift)
        assert len(r["time"]) == round(stop / 1e-3) + 1
        assert float(r["time"][-1]) == pytest.approx(stop, abs=1e-12)
        for col in header[1:]:
            assert np.all(np.isfinite(r[col])), f"{csv.name}: {col}"
    pngs = sorted(tmp_path.rglob("*.png"))
    assert pngs, f"{name}: no plot written"
    assert all(p.read_bytes()[:8] == PNG_MAGIC for p in pngs)


# --------------------------------------------------------------------------------------------
# the stick controller
# --------------------------------------------------------------------------------------------
STICK_OMEGA = 1955.582  # rad/s, reference value (exact), printed to 3 decimals


@pytest.mark.integration
@pytest.mark.parametrize("name, sign", [("stick", -1.0), ("stick_corrected", 1.0)])
def test_stick_controller_speed(name: str, sign: float, fmu_dir: Path) -> None:
    r = simulate(name, stop_time=0.05, fmu_dir=fmu_dir)
    for i in range(1, 5):
        # exact closed form printed to 1e-3 rad/s: half a unit of the last digit
        np.testing.assert_allclose(r[f"controller.omega_cmd_{i}"], sign * STICK_OMEGA,
                                   rtol=0, atol=1e-3, err_msg=f"{name} omega_cmd_{i}")


# --------------------------------------------------------------------------------------------
# the motor
# --------------------------------------------------------------------------------------------
#: the reference values of loop 1 are checked to 1e-4 relative; the motor's RK4 at h_int = 5e-5 s is
#: exact to ~1e-6
MOTOR_OPEN_RTOL = 1e-4


@pytest.mark.integration
def test_motor_open_loop_step(fmu_dir: Path) -> None:
    r = simulate("motor_open_loop", fmu_dir=fmu_dir)
    for t, w in ((0.005, 111.03), (0.010, 207.10), (0.020, 307.17), (0.050, 370.21),
                 (0.200, 374.611)):
        assert _at(r, "motor.omega", t) == pytest.approx(w, rel=MOTOR_OPEN_RTOL), t
    # steady current per volt with Kt = 0.0023657 (exact)
    assert _at(r, "motor.current", 0.2) == pytest.approx(0.382413, rel=MOTOR_OPEN_RTOL)


@pytest.mark.integration
def test_motor_speed_loop_coast(fmu_dir: Path) -> None:
    """Loop 2: the reference 1455.1 rad/s at 50 ms needs the 0.565 ms overshoot placed precisely
    (spec checked with max step 2e-6 s); the motor's h_int = 1e-6 s does that (measured
    1455.13), the default 5e-5 s overshoots to 1751.9 and coasts from there (1460.3)."""
    r = simulate("motor_speed_loop", fmu_dir=fmu_dir, overrides={"motor.h_int": 1e-6})
    assert _at(r, "motor.omega", 0.05) == pytest.approx(1455.1, rel=1e-3)
    # the overshoot peak of the motor's reference values (1748.5 rad/s at 0.565 ms) is sampled at 1
    # ms, after 0.435 ms of coast with tau = Jr/b_m = 0.26915 s: 1748.5*exp(-0.435e-3/0.26915) =
    # 1745.68 (measured 1745.69); 2e-4 covers the peak's 5 printed digits (3e-5) and its timing
    coast = 1748.5 * math.exp(-(1e-3 - 0.565e-3) / 0.26915)
    assert float(np.max(r["motor.omega"])) == pytest.approx(coast, rel=2e-4)


# --------------------------------------------------------------------------------------------
# the sensors' bias procedure (50 s, in-process: about 3 s)
# --------------------------------------------------------------------------------------------
#: the bias procedure's reference bound: 5 sigma / sqrt(N) with sigma = 0.01, N = 50 001
BIAS_TOL = 2.2e-4
GYROS = ("imu.gyro_phi_dot", "imu.gyro_theta_dot", "imu.gyro_psi_dot")
G = 9.81


def test_sensors_bias_procedure() -> None:
    res = run_scenario("sensors", in_process=True)
    biased, unbiased = res["sensors_biased"], res["sensors_unbiased"]
    assert len(biased) == len(unbiased) == 50001
    for col in GYROS:
        assert float(np.mean(biased[col])) == pytest.approx(0.6, abs=BIAS_TOL), col
    for col in ("imu.accel_x", "imu.accel_y"):
        assert float(np.mean(biased[col])) == pytest.approx(1.0, abs=BIAS_TOL), col
    assert float(np.mean(biased["imu.accel_z"])) == pytest.approx(10.80892, abs=BIAS_TOL)
    # the un-biased run reuses the seeds: the means cancel exactly up to float rounding of a
    # 50 001-sample mean (measured |mean| < 2e-16), far inside the statistical bound
    for col in (*GYROS, "imu.accel_x", "imu.accel_y"):
        assert abs(float(np.mean(unbiased[col]))) <= 1e-12, col
    assert float(np.mean(unbiased["imu.accel_z"])) == pytest.approx(-G, abs=1e-12)  # as wired
    # noise std 0.01 added after the lag (the bias procedure's reference bound): sample std within 5
    # sigma_std (sigma_std = 0.01/sqrt(2N) = 3.2e-5) on the gyros
    for col in GYROS:
        assert float(np.std(unbiased[col])) == pytest.approx(0.01, abs=1.6e-4), col


# --------------------------------------------------------------------------------------------
# Battery_Motor.slx: the battery replay
# --------------------------------------------------------------------------------------------
def test_battery_replay_voltage_follows_the_log_current() -> None:
    """The battery sees the logged current directly (running mean off): V = 11.777 - 0.11*I
    exactly, up to float rounding (1e-9 V)."""
    r = simulate("battery_replay", in_process=True)
    assert float(r["time"][-1]) == pytest.approx(50.0, abs=1e-9)
    i_log = r["battery.current_1"]
    np.testing.assert_array_equal(r["battery.i_total"], i_log)  # only current_1 is fed
    np.testing.assert_allclose(r["battery.v_batt"], 11.777 - 0.11 * r["battery.i_total"],
                               rtol=0, atol=1e-9)
    rms = float(np.sqrt(np.mean((r["battery.v_batt"] - (11.777 - 0.11 * i_log)) ** 2)))
    assert rms <= 1e-9
    # the replay covers the up-sweep (currents up to several amperes): not a trivial 0 A run
    assert float(np.max(i_log)) > 5.0


# --------------------------------------------------------------------------------------------
# Model_with_Battery_X: the open-loop propulsion model (as saved: never lifts off)
# --------------------------------------------------------------------------------------------
#: exact steady state printed to 6 digits (<= 2.5e-6 relative); the transient (poles at
#: -502 +- 5777j rad/s) has died out by 3 s, so 1e-5 relative holds
PROP_RTOL = 1e-5


@pytest.mark.integration
def test_propulsion_open_loop_never_lifts_off(fmu_dir: Path) -> None:
    r = simulate("propulsion_open_loop", stop_time=3.0, fmu_dir=fmu_dir)
    for i in range(1, 5):
        assert _at(r, f"motor{i}.omega", 3.0) == pytest.approx(1994.69, rel=PROP_RTOL)
        assert _at(r, f"motor{i}.current", 3.0) == pytest.approx(1.88909, rel=PROP_RTOL)
    assert _at(r, "battery.i_total", 3.0) == pytest.approx(7.5564, rel=PROP_RTOL)
    # Z-up with Z >= 0: below hover thrust the vehicle stays on the ground the whole time
    np.testing.assert_array_equal(r["plant.z"], 0.0)
    # while Z_ddot = U1/m - g = -3.521 m/s2 (Model_with_Battery_X, printed to 4 digits)
    assert _at(r, "plant.z_ddot", 3.0) == pytest.approx(-3.521, rel=2e-4)
