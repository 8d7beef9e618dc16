"""Pilot profiles (signal builders): breakpoints, midpoints, jumps, editing slips, extrapolation."""

from __future__ import annotations

import pytest

from quadsim.components import pilot
from quadsim.components.pilot import PROFILE_NAMES, Pilot, PilotParams, evaluate, reference

# Interpolation of the stored points is a single affine formula in float64: 1e-12 covers rounding.
TOL = 1e-12


@pytest.mark.parametrize("name", list(pilot.PROFILES))
def test_breakpoints_and_midpoints(name: str) -> None:
    """Every listed point is reproduced, and the midpoint of each non-degenerate segment is the
    mean of its ends (piecewise-linear, Simulink semantics)."""
    for ch, points in enumerate(pilot.PROFILES[name]):
        for j, (t, v) in enumerate(points):
            # at a repeated time the later value wins (right-continuous)
            later = [pv for pt, pv in points if pt == t][-1]
            assert reference(name, float(t))[ch] == pytest.approx(later, abs=TOL), (name, ch, t)
            if j + 1 < len(points) and points[j + 1][0] > t:
                t1, v1 = points[j + 1]
                mid = reference(name, 0.5 * (t + t1))[ch]
                assert mid == pytest.approx(0.5 * (v + v1), abs=TOL), (name, ch, t)


def test_altitude_step_at_60s() -> None:
    """Input Signals (5.2): Z_d = -1 up to 60 s, -2 from 60 s on (jump, right-continuous)."""
    assert reference("input_signals", 59.999)[0] == pytest.approx(-1.0, abs=TOL)
    assert reference("input_signals", 60.0)[0] == pytest.approx(-2.0, abs=TOL)
    assert reference(0, 100.0)[0] == pytest.approx(-2.0, abs=TOL)
    # Square (5.7): the same jump with positive altitude, 1 -> 2
    assert reference("square", 60.0 - 1e-9)[0] == pytest.approx(1.0, abs=TOL)
    assert reference("square", 60.0)[0] == pytest.approx(2.0, abs=TOL)


def test_editing_slip_117s() -> None:
    """Pitch slip (117, 0) -> (117, 0.005) -> (118, -0.2) kept as saved (X_config Input Signals)."""
    assert reference("input_signals", 117.0 - 1e-9)[2] == pytest.approx(0.0, abs=TOL)
    assert reference("input_signals", 117.0)[2] == pytest.approx(0.005, abs=TOL)
    # halfway down the ramp from 0.005 to -0.2
    assert reference("input_signals", 117.5)[2] == pytest.approx(-0.0975, abs=TOL)


def test_editing_slip_29s() -> None:
    """Input Signals3 pitch (27, 0.25) -> (29, -0.245) then a jump to -0.25 (as saved)."""
    # the ramp ends at -0.245, not -0.25: at 28.999 s the value is 0.25 - 0.495*0.9995
    assert reference("input_signals3", 28.999)[2] == pytest.approx(
        0.25 + (28.999 - 27.0) * (-0.495) / 2.0, abs=TOL)
    assert reference("input_signals3", 29.0)[2] == pytest.approx(-0.25, abs=TOL)


def test_roll_doublet_and_yaw_pulse() -> None:
    """Input Signals: roll +0.2 rad on [3, 5] s with 1 s ramps; yaw 0.5 rad/s on [66, 70] s."""
    assert reference("input_signals", 2.5)[1] == pytest.approx(0.1, abs=TOL)
    assert reference("input_signals", 4.0)[1] == pytest.approx(0.2, abs=TOL)
    assert reference("input_signals", 10.0)[1] == pytest.approx(-0.2, abs=TOL)
    assert reference("input_signals", 65.5)[3] == pytest.approx(0.25, abs=TOL)
    assert reference("input_signals", 68.0)[3] == pytest.approx(0.5, abs=TOL)


def test_extrapolation_after_last_point() -> None:
    """Linear extrapolation of the last segment after 150 s (Simulink semantics)."""
    # circle altitude: slope (-5 - -1)/149 per s beyond (150, -5)
    slope = (-5.0 + 1.0) / 149.0
    assert reference("circle", 160.0)[0] == pytest.approx(-5.0 + 10.0 * slope, abs=TOL)
    assert reference("input_signals1", 151.0)[0] == pytest.approx(-10.0 - 9.0 / 150.0, abs=TOL)
    # a flat last segment stays flat
    assert reference("input_signals", 200.0)[1] == pytest.approx(0.0, abs=TOL)


def test_constant_and_step() -> None:
    """Constant (default: the Optimal_PID reference Z_d = -1 m) and step profiles."""
    assert reference("constant", 3.0) == (-1.0, 0.0, 0.0, 0.0)
    p = PilotParams(profile=8, z_const=-2.0, phi_const=0.1, theta_const=-0.1,
                    psi_dot_const=0.3, t_step=1.5)
    assert reference(8, 1.4999, p) == (0.0, 0.0, 0.0, 0.0)
    assert reference(8, 1.5, p) == (-2.0, 0.1, -0.1, 0.3)
    with pytest.raises(KeyError):
        reference("nope", 0.0)


def test_model_outputs_follow_time() -> None:
    """The Model steps through time; outputs are the profile plus the stick constants."""
    m = Pilot(PilotParams(profile=1, throttle_const=0.25))
    assert m.name == "pilot"
    h = 1e-3
    for k in range(500):
        m.step(k * h, h)
    y = m.current_output()
    assert m.t == pytest.approx(0.5, abs=1e-12)  # 500 exact additions of 1e-3
    # circle: Z_d ramps from 0 to -1 over the first second
    assert y[0] == pytest.approx(-0.5, abs=1e-12)
    assert y[4:] == (0.25, 0.0, 0.0, 0.0)
    assert len(y) == len(Pilot.outputs)
    assert pilot.profile_names()[:2] == ("input_signals", "circle")
    assert set(PROFILE_NAMES.values()) == set(pilot.profile_names())


def test_signal_builder_semantics_of_evaluate() -> None:
    """evaluate() on a small table: the first value held before the start, the segments
    interpolated, a jump right-continuous, a final jump held after the end (no extrapolation of a
    zero-length segment), a final slope extrapolated (exact binary fractions: equality)."""
    times, values = (0.0, 1.0, 2.0, 2.0), (1.0, 3.0, 3.0, -4.0)
    assert evaluate(times, values, -1.0) == 1.0
    assert evaluate(times, values, 0.5) == 2.0
    assert evaluate(times, values, 2.0) == -4.0
    assert evaluate(times, values, 5.0) == -4.0
    assert evaluate((0.0, 2.0), (1.0, 2.0), 4.0) == 3.0


def test_model_outputs_of_a_formula_profile() -> None:
    """The step profile (no table) through the Model: its references then the stick constants."""
    p = PilotParams(profile=8, z_const=-2.0, phi_const=0.1, theta_const=-0.1, psi_dot_const=0.3,
                    t_step=0.0, throttle_const=0.5, stick_roll_const=-0.25)
    y = Pilot(p).current_output()
    assert y == (-2.0, 0.1, -0.1, 0.3, 0.5, -0.25, 0.0, 0.0)
