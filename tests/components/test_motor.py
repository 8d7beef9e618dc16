"""Motor (thesis section 2.4; Motor_Dynamics.slx): DC gains, transfer function and every point of
the motor's reference values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.components import parameters as P
from quadsim.components.motor import (LOOP_OPEN, SUPPLY_BATTERY, SUPPLY_FIXED, SUPPLY_UNLIMITED, Motor,
                              MotorParams, dc_gain, transfer_function)
from quadsim.components.units import ParameterError

H = 1e-3                # s, communication step
# N.m/A, the thrust-stand median MotorDynamics.m computes and simulates with (the thrust-stand log);
# the reference values for Kt = 0.0023657 (transfer function, step points) are computed with these
# full digits (parameters.KT_LOG_MEDIAN is rounded to 0.0023657, which moves num and den by 1.4e-5)
KT_LOG = 2.3657307239e-3
V_BATT = 11.777         # V, the X_config battery at zero current (thesis section 2.5)
I_AVAIL = 84.0          # A, PD*Amps (thesis section 2.5.2)
TAU_COAST = P.JR / P.B_M  # s, 0.269151 (derived from the thesis scripts)
OMEGA, CURRENT, VOLTAGE = 0, 1, 2


def _inputs(w_cmd: float = 0.0, v_cmd: float = 0.0, v_batt: float = V_BATT,
            i_avail: float = I_AVAIL) -> tuple[float, float, float, float]:
    return (w_cmd, v_batt, i_avail, v_cmd)


def _advance(m: Motor, t: float, t_end: float, h: float) -> float:
    """Step from t to t_end with steps h (integer count); returns t_end."""
    n = int(round((t_end - t) / h))
    for k in range(n):
        m.step(t + k * h, h)
    return t_end


def test_dc_gains_and_transfer_function() -> None:
    p = MotorParams()
    # derived from the thesis scripts, printed to 6 significant digits (5e-6 relative rounding)
    assert dc_gain(p) == pytest.approx(375.826, rel=5e-6)
    assert dc_gain(MotorParams(Kt=KT_LOG)) == pytest.approx(374.611, rel=5e-6)
    # steady current per volt b_m/(R*b_m + Kt*Kemf) (the motor's reference values: 0.355929 A)
    assert p.b_m * dc_gain(p) / p.Kt == pytest.approx(0.355929, rel=5e-6)
    num, den = transfer_function(p)
    # the open-loop transfer function (thesis section 2.4.2): 3.35306e7/(s^2 + 1003.72 s + 89218.3),
    # printed to 6 digits
    np.testing.assert_allclose(num, [3.35306e7], rtol=5e-6)
    np.testing.assert_allclose(den, [1.0, 1003.72, 89218.3], rtol=5e-6)
    # poles -98.57 and -905.15 rad/s (printed to 0.01)
    np.testing.assert_allclose(np.sort(np.roots(den).real), [-905.15, -98.57], atol=5e-3)
    # the DC gain is num/den at s = 0 (same formula, two routes: rounding only)
    assert num[0] / den[-1] == pytest.approx(dc_gain(p), rel=1e-14)
    num, den = transfer_function(MotorParams(Kt=KT_LOG))
    np.testing.assert_allclose(num, [3.11076e7], rtol=5e-6)
    np.testing.assert_allclose(den, [1.0, 1003.72, 83039.7], rtol=5e-6)
    np.testing.assert_allclose(np.sort(np.roots(den).real), [-912.74, -90.98], atol=5e-3)


@pytest.mark.parametrize("kt, points", [
    (KT_LOG, {0.005: 111.03, 0.010: 207.10, 0.020: 307.17, 0.050: 370.21, 0.200: 374.611}),
    (P.KT, {0.010: 218.44, 0.050: 372.77, 0.200: 375.826}),
])
def test_open_loop_step_spec_10_2(kt: float, points: dict) -> None:
    """Loop 1 of Motor_Dynamics.slx: 1 V applied at t = 0, default h_int = 5e-5 s."""
    p = MotorParams(Kt=kt, loop=LOOP_OPEN, supply=SUPPLY_UNLIMITED, current_clamp=False)
    m = Motor(p)
    m.set_inputs(_inputs(v_cmd=1.0))
    t = 0.0
    for tp, w_ref in sorted(points.items()):
        t = _advance(m, t, tp, H)
        # the motor's reference values: "checked to 1e-4 relative"
        assert m.x[1] == pytest.approx(w_ref, rel=1e-4), f"w({tp})"
    y = m.current_output()
    assert y[VOLTAGE] == 1.0
    # at 200 ms the slow pole (-91 rad/s) has decayed to 1e-8: the closed-form steady current
    i_ss = p.b_m / (p.R * p.b_m + p.Kt * p.Kemf)
    assert y[CURRENT] == pytest.approx(i_ss, rel=1e-6)
    # the reference values print the steady current per volt: 0.382413 A / 0.355929 A (6 digits)
    assert y[CURRENT] == pytest.approx(0.382413 if kt == KT_LOG else 0.355929, rel=5e-6)


def test_loop2_unity_feedback_no_limit() -> None:
    """Loop 2: V = 1000 - w, no voltage limit, no current clamp; Kt = 0.0023657.
    h = h_int = 1 us for the first ms (to place the 0.565 ms peak), then 1 ms steps with
    h_int = 1 us as well (the coast is exact for RK4 at any small step)."""
    p = MotorParams(Kt=KT_LOG, supply=SUPPLY_UNLIMITED, current_clamp=False, h_int=1e-6)
    m = Motor(p)
    m.set_inputs(_inputs(w_cmd=1000.0))
    hf = 1e-6
    w_peak, t_peak, i_peak = 0.0, 0.0, 0.0
    t_zero = w_zero = None
    for k in range(1000):
        m.step(k * hf, hf)
        i, w = m.x[0], m.x[1]
        if w > w_peak:
            w_peak, t_peak = w, (k + 1) * hf
        i_peak = max(i_peak, i)
        if t_zero is None and k > 10 and i == 0.0:
            t_zero, w_zero = (k + 1) * hf, w
    # the motor's reference values: peak 1748.5 rad/s at 0.565 ms, peak current 1340 A (printed
    # digits)
    assert w_peak == pytest.approx(1748.5, abs=0.05)
    assert t_peak == pytest.approx(0.565e-3, abs=1.5e-6)  # 1 us sampling
    assert i_peak == pytest.approx(1340.0, abs=0.5)
    assert t_zero is not None
    _advance(m, 1e-3, 0.05, H)
    w50 = m.x[1]
    assert w50 == pytest.approx(1455.1, abs=0.05)
    # after the current reaches 0 the rotor coasts: w = w0*exp(-(t - t0)*b_m/Jr), and the current
    # stays 0 (V - Kemf*w < 0 while w > 997): RK4 reproduces the exponential to 1e-9
    assert m.x[0] == 0.0
    assert w50 == pytest.approx(w_zero * math.exp(-(0.05 - t_zero) / TAU_COAST), rel=1e-9)


def _loop3(h_int: float, t_stop: float, fine_window=None) -> dict:
    """Loop 3: PI (Kp = 1, Ki = 0.1) with the 12 V limit, Kt = 0.0023657, no current clamp;
    command 1000 rad/s, then 500 rad/s from t = 2 s (changed between Model.step calls)."""
    p = MotorParams(Kt=KT_LOG, supply=SUPPLY_FIXED, Ki_w=0.1, current_clamp=False, h_int=h_int)
    m = Motor(p)
    m.set_inputs(_inputs(w_cmd=1000.0))
    out: dict = {"w_min": (math.inf, 0.0)}
    t, k = 0.0, 0
    while t < t_stop - 1e-12:
        # 10 us sampling around the sharp minimum, 0.1 ms during the start, 1 ms elsewhere
        h = 1e-5 if (fine_window and fine_window[0] <= t < fine_window[1]) else (
            1e-4 if t < 0.01 else H)
        if abs(t - 2.0) < 1e-9:
            m.set_inputs(_inputs(w_cmd=500.0))
        w0 = m.x[1]
        m.step(t, h)
        k += 1
        t = round(t + h, 10)
        w1 = m.x[1]
        if "t_1000" not in out and w1 >= 1000.0:
            out["t_1000"] = t - h + h * (1000.0 - w0) / (w1 - w0)
        if t > 2.0:
            if "t_500" not in out and w1 < 500.0 <= w0:
                out["t_500"] = t - h + h * (w0 - 500.0) / (w0 - w1)
            if w1 < out["w_min"][0]:
                out["w_min"] = (w1, t)
        for tt in (1.9, 2.0, 2.1, 4.0):
            if abs(t - tt) < 1e-9:
                out[tt] = w1
    return out


def test_loop3_pi_with_12V_limit() -> None:
    """h_int = 1e-5 s: converged to 1e-4 rad/s against h_int = 1e-6 s (measured)."""
    r = _loop3(1e-5, 4.0, fine_window=(2.188, 2.190))
    # the motor's reference values (printed digits; half a unit of the last digit as tolerance, plus
    # 1e-3)
    assert r["t_1000"] == pytest.approx(3.9e-3, abs=0.05e-3)
    assert r[1.9] == pytest.approx(997.68, abs=0.006)
    assert r[2.1] == pytest.approx(688.15, abs=0.006)
    assert r["t_500"] == pytest.approx(2.186, abs=6e-4)
    # coast law: 2 + Jr/b_m*ln(w(2)/500) = 2.1859 s; the current takes ~0.1 ms to reach 0
    assert r["t_500"] == pytest.approx(2.0 + TAU_COAST * math.log(r[2.0] / 500.0), abs=1e-4)
    w_min, t_min = r["w_min"]
    assert w_min == pytest.approx(494.66, abs=0.006)
    assert t_min == pytest.approx(2.189, abs=6e-4)
    assert r[4.0] == pytest.approx(495.78, abs=0.006)


def test_loop3_default_h_int_is_accurate() -> None:
    """The default h_int (5e-5 s) stays within 2e-5 relative of h_int = 1e-5 s (measured
    1.3e-5 at 2.1 s, just after the step; 3e-6 elsewhere)."""
    fine = _loop3(1e-5, 2.1)
    coarse = _loop3(MotorParams().h_int, 2.1)
    for key in (1.9, 2.0, 2.1):
        assert coarse[key] == pytest.approx(fine[key], rel=2e-5)


def test_mb_constant_2000() -> None:
    """M-B at a constant 2000 rad/s command, Kt = Kemf = 0.00255, V_batt not limiting."""
    p = MotorParams()
    m = Motor(p)
    m.set_inputs(_inputs(w_cmd=2000.0))
    _advance(m, 0.0, 0.3, H)
    w, i, v = m.current_output()
    # steady state of the unity loop: 2000 - w = Kemf*w + R*b_m*w/Kt (closed form);
    # the loop poles (-502 +/- 5777j) have decayed to 1e-60 by 0.3 s
    w_ss = 2000.0 / (1.0 + p.Kemf + p.R * p.b_m / p.Kt)
    assert w == pytest.approx(w_ss, rel=1e-10)
    assert i == pytest.approx(p.b_m * w_ss / p.Kt, rel=1e-9)
    assert v == pytest.approx(2000.0 - w_ss, rel=1e-9)
    # the motor's reference values (printed digits)
    assert w == pytest.approx(1994.69, abs=0.005)
    assert i == pytest.approx(1.88909, abs=5e-6)
    assert v == pytest.approx(5.3075, abs=5e-5)


def test_current_clamp_windup() -> None:
    """I_avail = 1 A per motor: the reported current is clamped, the state winds up (3.5.1)."""
    p = MotorParams()
    m = Motor(p)
    m.set_inputs(_inputs(w_cmd=2000.0, i_avail=1.0))
    _advance(m, 0.0, 6.0, 10 * H)
    w, i_out, v = m.current_output()
    assert i_out == 1.0
    assert m.x[0] > 100.0  # the current state keeps integrating (V - Kemf*w - R*1 > 0)
    # Jr dw/dt = Kt*1 - b_m*w: w -> Kt/b_m; after 6 s = 22 time constants the rest is 2e-10
    assert w == pytest.approx(p.Kt * 1.0 / p.b_m, rel=1e-8)
    assert v == V_BATT  # speed error 944 rad/s, clamped to the battery voltage


def test_voltage_limits() -> None:
    cases = [(SUPPLY_BATTERY, 20.0, V_BATT), (SUPPLY_FIXED, 20.0, P.V_MOTOR_MAX),
             (SUPPLY_UNLIMITED, 20.0, 20.0), (SUPPLY_BATTERY, -3.0, 0.0),
             (SUPPLY_UNLIMITED, -3.0, -3.0)]
    for supply, v_cmd, expected in cases:
        m = Motor(MotorParams(loop=LOOP_OPEN, supply=supply))
        m.set_inputs(_inputs(v_cmd=v_cmd))
        assert m.current_output()[VOLTAGE] == expected
    # the speed loop ignores v_cmd; V = Kp*(w_cmd - w) clamped to [0, v_batt]
    m = Motor(MotorParams(Kp_w=0.5))
    m.set_inputs(_inputs(w_cmd=10.0, v_cmd=99.0))
    assert m.current_output()[VOLTAGE] == 5.0
    # negative command: V clamped at 0 and nothing moves (i, w >= 0 limits)
    m = Motor()
    m.set_inputs(_inputs(w_cmd=-500.0))
    _advance(m, 0.0, 0.01, H)
    assert m.x == [0.0, 0.0, 0.0]


def test_parameter_constraints() -> None:
    with pytest.raises(ParameterError):
        Motor(MotorParams(R=0.0))
    with pytest.raises(ParameterError):
        Motor(MotorParams(h_int=2e-3))
    with pytest.raises(ParameterError):
        Motor(MotorParams(supply=5))


def test_state_save_restore_is_exact() -> None:
    # FMI get/setFMUstate relies on Model.get_state: a restored run repeats bit for bit
    m = Motor(MotorParams(Ki_w=0.1))
    m.set_inputs(_inputs(w_cmd=1500.0))
    _advance(m, 0.0, 0.005, H)
    saved = m.get_state()
    _advance(m, 0.005, 0.010, H)
    first = (list(m.x), m.current_output())
    m.set_state(saved)
    _advance(m, 0.005, 0.010, H)
    assert (list(m.x), m.current_output()) == first


def test_drained_battery_clamp_is_exact_closed_form(motor_rk4_counter) -> None:
    """A drained battery (i_avail = 0 A) with the speed error pinned at V_up: the rotor sees no
    current and coasts, w(t) = w0*exp(-t*b_m/Jr), while the state i winds up as
    i(t) = i0 + (V_up*t - Kemf*w0*(Jr/b_m)*(1 - exp(-t*b_m/Jr)))/L (as wired). The clamped
    regime is stepped exactly (no RK4 sub-step at all), so after 2 s (2000 steps) the states
    equal the closed form to rounding: 1e-12 relative (each step adds a few ulp to a value
    that grows to 4e4 A)."""
    p = MotorParams()
    m = Motor(p)
    w0, i0 = 1500.0, 3.0
    m.x = [i0, w0, 0.0]
    m.set_inputs(_inputs(w_cmd=2000.0, i_avail=0.0))
    with motor_rk4_counter() as counts:
        _advance(m, 0.0, 2.0, H)
    t = 2.0
    a = p.b_m / p.Jr
    w = w0 * math.exp(-a * t)
    i = i0 + (V_BATT * t - p.Kemf * w0 * (1.0 - math.exp(-a * t)) / a) / p.L
    assert m.x[1] == pytest.approx(w, rel=1e-12)
    assert m.x[0] == pytest.approx(i, rel=1e-12)
    omega, current, voltage = m.current_output()
    assert current == 0.0 and voltage == V_BATT
    assert sum(n for _, n in counts) == 0


@pytest.mark.parametrize("w0, inputs", [
    (1500.0, dict(w_cmd=2000.0, i_avail=1.0)),  # clamp at 1 A, V pinned at v_batt
    (2500.0, dict(w_cmd=2510.0, i_avail=1.0, v_batt=30.0)),  # V_c between the limits, then
    #                                                          pinned as the rotor slows
    (2500.0, dict(w_cmd=900.0, i_avail=0.0)),   # drained, V = 0: i falls to its limit 0
])
def test_clamped_exact_equals_rk4_reference(w0: float, inputs: dict, exact_steps) -> None:
    """The exact steps on the current clamp against the all-RK4 reference path
    (exact_linear = False, 5e-5 s sub-steps) over 1 s from a spun-up motor, through the
    regime's every case (V pinned at v_batt, V_c between the limits, V = 0, the current's
    limit i = 0 and coasting): on the clamp w is a first-order decay with the rotor's 0.27 s
    time constant and i its integral, where RK4's truncation error at h*b_m/Jr = 1.9e-4 is
    below 1e-16 per step, so the two agree to rounding: measured 2e-14 relative, asserted
    1e-12 on states that wind up to 2e5 A."""
    runs = []
    used = exact_steps(("clamped",))
    for exact in (True, False):
        m = Motor(MotorParams(exact_linear=exact))
        m.x = [4.0, w0, 0.0]
        m.set_inputs(_inputs(**inputs))
        _advance(m, 0.0, 1.0, H)
        runs.append(list(m.x))
    # the exact clamp step made most of the 1000 steps (measured 749-1018 calls that returned a
    # state): an exact path that fell back to RK4 would agree with the reference too
    assert used["clamped"] >= 700
    assert runs[0][1] == pytest.approx(runs[1][1], rel=1e-12)
    assert runs[0][0] == pytest.approx(runs[1][0], rel=1e-12)
