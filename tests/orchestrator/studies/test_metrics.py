"""Step-response and flight metrics against closed forms (orchestrator.studies.metrics)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.orchestrator.studies import metrics

DT = 1e-3      # s, the 1 ms logging period of the thesis runs
TAU = 0.5      # s, first-order time constant
T_END = 20 * TAU  # s, so that the tail exp(-20) of the IAE integral is negligible (2e-9)


def _record(t: np.ndarray, **columns: np.ndarray) -> np.ndarray:
    names = ["time", *columns]
    arr = np.zeros(t.size, dtype=[(n, "f8") for n in names])
    arr["time"] = t
    for k, v in columns.items():
        arr[k] = v
    return arr


def _second_order(t: np.ndarray, zeta: float, wn: float) -> np.ndarray:
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), 0 < zeta < 1."""
    wd = wn * math.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * wn * t) / math.sqrt(1 - zeta**2) * np.sin(wd * t + math.acos(zeta))


@pytest.mark.parametrize("amplitude", [1.0, -1.0, 0.2])
def test_first_order_closed_forms(amplitude):
    t = np.arange(0.0, T_END + DT / 2, DT)
    y = amplitude * (1 - np.exp(-t / TAU))
    m = metrics.step_metrics(t, y, np.full_like(t, amplitude))
    # linear interpolation between 1 ms samples: error O(DT^2/TAU) ~ 1e-6 s, well below 1e-5
    assert m.rise_time == pytest.approx(TAU * math.log(9), abs=1e-5)
    assert m.settling_time == pytest.approx(TAU * math.log(50), abs=1e-5)
    # a monotone response has no overshoot: exactly 0 by the max(0, .) definition
    assert m.overshoot == 0.0
    # trapezoid rule error DT^2/12 * |A|/TAU over the record ~ 2e-7 relative; tail 2e-9
    assert m.iae == pytest.approx(abs(amplitude) * TAU, rel=1e-5)


def test_ned_altitude_climb_is_a_positive_step():
    """z from 0 to z_ref = -1 m (1 m up, NED): same metrics as a unit step."""
    t = np.arange(0.0, T_END + DT / 2, DT)
    res = _record(t, **{"plant.z": -(1 - np.exp(-t / TAU)), "pilot.z_ref": np.full_like(t, -1.0)})
    m = metrics.loop_metrics(res, "plant.z", "pilot.z_ref", (0.0, T_END))
    # same interpolation bound as the first-order test
    assert m.rise_time == pytest.approx(TAU * math.log(9), abs=1e-5)
    assert m.settling_time == pytest.approx(TAU * math.log(50), abs=1e-5)
    assert m.iae == pytest.approx(TAU, rel=1e-5)


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.7])
def test_second_order_overshoot(zeta):
    wn = 6.0  # rad/s
    t = np.arange(0.0, 10.0 + DT / 2, DT)
    m = metrics.step_metrics(t, _second_order(t, zeta, wn), np.ones_like(t))
    expected = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    # the sampled peak misses the true peak by at most ~wn^2*DT^2/8 ~ 5e-6 of the step = 5e-4 %
    assert m.overshoot == pytest.approx(expected, abs=1e-3)


def test_window_and_delayed_step():
    """A step at t0 = 2 s measured over [2, 12]: times are relative to the window start."""
    t = np.arange(0.0, 12.0 + DT / 2, DT)
    t0 = 2.0
    on = t >= t0 - 1e-12
    y = np.where(on, 0.2 * (1 - np.exp(-(t - t0) / TAU)), 0.0)
    r = np.where(on, 0.2, 0.0)
    res = _record(t, **{"plant.phi": y, "pilot.phi_ref": r, "plant.theta": np.zeros_like(t)})
    m = metrics.flight_metrics(res, {"roll": (t0, 12.0)})
    # interpolation bound as above
    assert m["roll_rise_time"] == pytest.approx(TAU * math.log(9), abs=1e-5)
    assert m["roll_settling_time"] == pytest.approx(TAU * math.log(50), abs=1e-5)
    assert m["roll_iae"] == pytest.approx(0.2 * TAU, rel=1e-5)
    # loops without columns and missing battery are NaN, not errors
    assert math.isnan(m["altitude_rise_time"]) and math.isnan(m["final_soc"])
    # largest tilt with theta = 0 is max |phi| = 0.2 (1 - exp(-20)), exact up to rounding
    assert m["max_tilt"] == pytest.approx(0.2 * (1 - math.exp(-10 / TAU)), rel=1e-12)


def test_not_settled_and_not_risen_are_nan():
    t = np.arange(0.0, 1.0 + DT / 2, DT)
    y = 0.5 * t  # reaches only 50 % of the unit step
    m = metrics.step_metrics(t, y, np.ones_like(t))
    assert math.isnan(m.rise_time) and math.isnan(m.settling_time)
    # IAE of 1 - t/2 over [0, 1] is exactly 0.75 (trapezoid is exact for a linear integrand)
    assert m.iae == pytest.approx(0.75, rel=1e-12)


def test_max_tilt_exact_and_small_angle():
    a = 0.3
    # pure roll: the tilt is |phi| exactly
    tilt = metrics.max_tilt(np.array([0.0, -a]), np.array([0.0, 0.0]))
    assert tilt == pytest.approx(a, rel=1e-12)
    # phi = theta = a: arccos(cos^2 a), the exact ZYX tilt
    assert metrics.max_tilt(np.array([a]), np.array([a])) == pytest.approx(
        math.acos(math.cos(a) ** 2), rel=1e-12)
    # small angles: sqrt(phi^2 + theta^2) to second order (relative error ~ a^2/12 = 8e-7)
    s = 3e-3
    assert metrics.max_tilt(np.array([s]), np.array([s])) == pytest.approx(
        math.hypot(s, s), rel=1e-5)


def test_ground_contact_and_crash():
    t = np.arange(0.0, 4.0 + DT / 2, DT)
    # climb to -1 m, then fall back and sit on the ground (z = 0) from t = 3 s
    z = np.where(t < 1.0, -t, np.where(t < 2.0, -1.0, np.minimum(0.0, -1.0 + (t - 2.0))))
    res = _record(t, **{"plant.z": z, "plant.phi": np.zeros_like(t),
                        "plant.theta": np.zeros_like(t), "battery.soc": 1 - 0.01 * t})
    m = metrics.flight_metrics(res)
    assert m["lifted_off"] and m["ground_contact"] and m["crashed"]
    # z reaches 0 at t = 3 s exactly on a sample (k = 3000); one sample of slack for rounding
    assert m["contact_time"] == pytest.approx(3.0, abs=DT)
    # last SOC sample 1 - 0.01*4, exact up to rounding
    assert m["final_soc"] == pytest.approx(0.96, rel=1e-12)
    # on the ground from the start (never lifted off): no contact, no crash
    res["plant.z"] = 0.0
    m = metrics.flight_metrics(res)
    assert not m["lifted_off"] and not m["ground_contact"] and not m["crashed"]
    # flipped over (tilt > pi/2) is a crash while airborne
    res["plant.z"] = -1.0
    res["plant.phi"] = np.linspace(0, 2.0, t.size)
    m = metrics.flight_metrics(res)
    assert not m["ground_contact"] and m["crashed"]
    assert m["max_tilt"] == pytest.approx(2.0, rel=1e-12)  # pure roll: tilt = |phi| exactly


def test_metric_names_match_flight_metrics():
    t = np.arange(0.0, 1.0, DT)
    assert list(metrics.flight_metrics(_record(t))) == metrics.metric_names()
    with pytest.raises(KeyError, match="unknown loop"):
        metrics.flight_metrics(_record(t), {"altitud": (0, 1)})


def test_default_windows_hold_one_step_of_the_default_profile():
    """Each default window holds one step of the "Input Signals" profile: the reference does not
    move again inside it (the altitude's ends before the 60 s step, where the reference is
    already 2 m), so the climb to 1 m is measured against 1 m: on a first-order climb of time
    constant TAU the closed forms hold (rise TAU*ln 9, settling TAU*ln 50)."""
    from quadsim.components.pilot import reference

    for loop, (lo, hi) in metrics.DEFAULT_WINDOWS.items():
        channel = ["altitude", "roll", "pitch", "yaw_rate"].index(loop)
        t = np.arange(lo, hi + DT / 2, DT)
        refs = np.array([reference("input_signals", float(x))[channel] for x in t])
        held = refs[np.flatnonzero(t >= lo + 1.5)]  # after the ramp of the window's step
        # constant but for the interpolation's rounding (1e-12); the next step is 0.2 or more
        assert np.ptp(held) < 1e-9, loop
    t = np.arange(0.0, 61.0, DT)
    z_ref = np.array([reference("input_signals", float(x))[0] for x in t])
    z = -(1.0 - np.exp(-t / TAU))
    z[t >= 60.0] = -2.0  # whatever comes after the window
    m = metrics.flight_metrics(_record(t, **{"plant.z": z, "pilot.z_ref": z_ref}))
    assert m["altitude_rise_time"] == pytest.approx(TAU * math.log(9), abs=1e-5)
    assert m["altitude_settling_time"] == pytest.approx(TAU * math.log(50), abs=1e-5)
