"""End-to-end runs through the real built FMUs (fmpy) and the real ``quadsim`` command line.

Checks (issue 3, item 6):

* the default scenario (closed loop X_config, "Input Signals", Gauss-Seidel in the causal order)
  reproduces the closed loop's reference values to their own 1 % tolerance, and the 1 s battery
  voltage converges toward 10.55 V as the macro step shrinks (the spin-up currents are coupled by a
  zero-order hold, so the 1 ms run is off by 1.5 %);
* the four basic open-loop plants reproduce their reference table at 10 s and its exact initial
  thrusts and accelerations;
* ``quadsim run`` with no scenario flies ``closed_loop`` and writes the CSV (``time`` first, then
  ``instance.variable``) and the five flight plots.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quadsim.orchestrator.application.api import simulate
from quadsim.orchestrator.cli import main
from quadsim.orchestrator.cosim.results import read_csv

pytestmark = pytest.mark.integration

#: the closed loop's reference tolerance ("about 1 %": the source uses a variable-step solver)
SPEC_10_4_RTOL = 0.01
#: the spin-up's >250 A current samples are coupled through a 1 ms hold: V_batt(1 s) is 1.5 %
#: off at 1 ms (measured 10.704 V) and converges toward 10.56 V at 0.25 ms (measured 10.564 V)
V1_RTOL_AT_1MS = 0.02
FINE_STEP = 2.5e-4  # s
HOVER_OMEGA = (2491.2, 2491.4)  # rad/s, the closed loop's reference values
FLIGHT_PLOTS = ("tracking.png", "motor_rpm.png", "trajectory.png", "battery.png",
                "sensor_position.png")




def _at(r: np.ndarray, column: str, t: float) -> float:
    """Value of ``column`` at the recorded row nearest ``t`` (rows are 1 ms apart)."""
    return float(r[column][int(np.argmin(np.abs(r["time"] - t)))])


@pytest.fixture(scope="module")
def default_flight(fmu_dir: Path) -> np.ndarray:
    """The default scenario through the FMUs, 8 s (about 4 s wall)."""
    return simulate("closed_loop", stop_time=8.0, fmu_dir=fmu_dir)


# --------------------------------------------------------------------------------------------
# the default flight against the closed loop's reference values
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("column, t, expected", [
    ("plant.z", 1.0, -1.017), ("plant.z", 2.0, -0.995), ("plant.z", 8.0, -0.9965),
    ("plant.y", 3.0, 0.29), ("plant.y", 5.0, 6.19), ("plant.y", 8.0, 23.8),
    ("battery.i_total", 8.0, 9.44), ("battery.v_batt", 8.0, 10.71),
])
def test_default_flight_reproduces_spec_10_4(default_flight: np.ndarray, column: str, t: float,
                                             expected: float) -> None:
    # measured: z = -1.0189/-0.9954/-0.9965, y = 0.289/6.191/23.815, i = 9.437 A, V = 10.761 V
    assert _at(default_flight, column, t) == pytest.approx(expected, rel=SPEC_10_4_RTOL)


def test_default_flight_hover_speed(default_flight: np.ndarray) -> None:
    """Every rotor at 8 s within 1 % of the reference 2491.2-2491.4 rad/s hover band (measured
    2491.06: the altitude integral is still converging, the closed loop's reference values)."""
    for i in range(1, 5):
        w = _at(default_flight, f"motor{i}.omega", 8.0)
        assert HOVER_OMEGA[0] * (1 - SPEC_10_4_RTOL) <= w <= HOVER_OMEGA[1] * (1 + SPEC_10_4_RTOL)
    # the hover current per motor is a quarter of the total (2.36 A, the closed loop's reference
    # values); 1 % as above
    assert _at(default_flight, "motor1.current", 8.0) == pytest.approx(2.36, rel=SPEC_10_4_RTOL)


def test_default_flight_runs_the_full_horizon_at_1ms(default_flight: np.ndarray) -> None:
    t = default_flight["time"]
    assert len(t) == 8001
    # integer-tick time: t_k = k*h exactly up to float rounding of k*1e-3
    np.testing.assert_allclose(t, np.arange(8001) * 1e-3, rtol=0, atol=1e-12)


def test_battery_voltage_at_1s_converges_with_the_macro_step(default_flight: np.ndarray,
                                                             fmu_dir: Path) -> None:
    v_ref = 10.55  # V at 1 s, the closed loop's reference values
    v_1ms = _at(default_flight, "battery.v_batt", 1.0)
    assert v_1ms == pytest.approx(v_ref, rel=V1_RTOL_AT_1MS)  # measured 10.704 (1.5 %)
    fine = simulate("closed_loop", stop_time=1.0, step_size=FINE_STEP, fmu_dir=fmu_dir)
    assert fine["time"][-1] == pytest.approx(1.0, abs=1e-12)
    v_fine = float(fine["battery.v_batt"][-1])
    # the coupling error must shrink with h (measured 10.564 V at 0.25 ms): at least halved
    assert abs(v_fine - v_ref) < 0.5 * abs(v_1ms - v_ref)
    # and the finer run lands within 1 % of 10.55 V
    assert v_fine == pytest.approx(v_ref, rel=SPEC_10_4_RTOL)


# --------------------------------------------------------------------------------------------
# the basic open-loop plants against their reference values
# --------------------------------------------------------------------------------------------
#: the reference table prints 6 significant digits (half a unit: <= 5e-6 relative); the plant's RK4
#: at 1 ms meets the exact solution to ~5e-7 (measured), so 1e-5 relative holds with margin
SPEC_10_1_RTOL = 1e-5
#: states that stay exactly 0 by symmetry (rotor speeds balanced on that axis)
ZERO_ATOL = 1e-12

BASIC_10S = {  # case: (X, Y, Z, phi, theta, psi) at 10 s, the basic plants' reference values
    "thrust": (0.0, 0.0, -3.45423, 0.0, 0.0, 0.0),
    "roll": (0.0, 0.443998, -3.47351, 0.00539298, 0.0, 0.0),
    "pitch": (1.02119, 0.0, -3.47145, 0.0, -0.0124038, 0.0),
    "yaw": (0.0, 0.0, -8.41847, 0.0, 0.0, 0.960548),
}
BASIC_INITIAL = {  # case: (U1 kgf, Z_ddot(0) m/s2), reference values (exact closed forms)
    "thrust": (0.286, -0.0690845),
    "roll": (0.28601144, -0.0694797),
    "pitch": (0.28601144, -0.0694797),
    "yaw": (0.2888743, -0.168369),
}
STATES = ("x", "y", "z", "phi", "theta", "psi")


@pytest.mark.parametrize("case", list(BASIC_10S))
def test_basic_scenarios_match_spec_10_1(case: str, fmu_dir: Path) -> None:
    r = simulate(f"basic_{case}", stop_time=10.0, fmu_dir=fmu_dir)
    assert r["time"][-1] == pytest.approx(10.0, abs=1e-12)
    for name, expected in zip(STATES, BASIC_10S[case]):
        got = float(r[f"plant.{name}"][-1])
        if expected == 0.0:
            assert abs(got) <= ZERO_ATOL, f"{case}: plant.{name} = {got}"
        else:
            assert got == pytest.approx(expected, rel=SPEC_10_1_RTOL), f"{case}: plant.{name}"
    u1, z_ddot0 = BASIC_INITIAL[case]
    # the first recorded row (t = 0, after the initial exchange) carries the exact closed-form
    # thrust; the acceleration outputs are step averages, 0 at t0 (at rest before the start),
    # and the first step's average is Z_ddot(0): the angles move by < 1e-7 rad in 1 ms, so
    # the average equals the closed form to far better than its printed 6 digits (1e-5)
    assert float(r["plant.U1"][0]) == pytest.approx(u1, rel=SPEC_10_1_RTOL)
    assert float(r["plant.z_ddot"][0]) == 0.0
    assert float(r["plant.z_ddot"][1]) == pytest.approx(z_ddot0, rel=SPEC_10_1_RTOL)


# --------------------------------------------------------------------------------------------
# the command line writes the CSV and the plots
# --------------------------------------------------------------------------------------------
def test_quadsim_run_without_scenario_flies_closed_loop(fmu_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out.csv"
    status = main(["run", "--stop-time", "0.5", "--fmu-dir", str(fmu_dir), "--output", str(out),
                   "--quiet"])
    assert status == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[0] == "time"
    assert all(len(c.split(".")) == 2 and all(c.split(".")) for c in header[1:])
    # the closed loop's instances are all recorded (closed_loop, not another scenario)
    instances = {c.split(".")[0] for c in header[1:]}
    assert instances == {"pilot", "controller", "motor1", "motor2", "motor3", "motor4",
                         "battery", "plant", "imu"}
    r = read_csv(out)
    assert len(r["time"]) == 501  # 0 .. 0.5 s at the SSD's 1 ms step
    assert float(r["time"][-1]) == pytest.approx(0.5, abs=1e-12)
    # the CSV holds the same numbers the API returns: 17 digits round-trip float64 exactly
    ref = simulate("closed_loop", stop_time=0.5, fmu_dir=fmu_dir)
    np.testing.assert_array_equal(r["plant.z"], ref["plant.z"])
    np.testing.assert_array_equal(r["battery.v_batt"], ref["battery.v_batt"])
    for name in FLIGHT_PLOTS:
        png = tmp_path / name
        assert png.is_file(), name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
