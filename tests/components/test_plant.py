"""Plant (thesis sections 2.2 and 2.3, Basic_Simulink_Model, Model_with_Battery_X): hover, free
fall, the basic plants' reference table, variants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from quadsim.components import mixer, parameters as P
from quadsim.components.frames import wrap
from quadsim.components.plant import ACCEL_INSTANT, Plant, PlantParams
from quadsim.components.units import ParameterError

H = 1e-3  # s, the communication step used by every stepping test
OUT = {port.name: i for i, port in enumerate(Plant.outputs)}

# Basic_Simulink_Model inputs and arm lengths, and the expected values of the basic plants (printed
# digits)
CASES = {
    "Thrust": ((2500.0, 2500.0, 2500.0, 2500.0), 0.23, -0.0690845,
               {10: (0, 0, -3.45423, 0, 0, 0), 30: (0, 0, -31.0880, 0, 0, 0)}),
    "Roll": ((2500.1, 2500.0, 2500.0, 2500.1), 0.1, -0.0694797,
             {10: (0, 0.443998, -3.47351, 0.00539298, 0, 0),
              30: (0, 35.9608, -30.9168, 0.0485368, 0, 0)}),
    "Pitch": ((2500.0, 2500.0, 2500.1, 2500.1), 0.23, -0.0694797,
              {10: (1.02119, 0, -3.47145, 0, -0.0124038, 0),
               30: (82.6801, 0, -29.4197, 0, -0.111635, 0)}),
    "Yaw": ((2525.0, 2500.0, 2525.0, 2500.0), 0.1, -0.168369,
            {10: (0, 0, -8.41847, 0, 0, 0.960548), 30: (0, 0, -75.7662, 0, 0, 8.64493)}),
}
# 6 printed significant digits: rounding is at most 5e-6 relative
RTOL_PRINTED = 5e-6


def _run(model: Plant, t_stop: float, snapshots=()) -> dict:
    out = {}
    n = int(round(t_stop / H))
    marks = {int(round(s / H)): s for s in snapshots}
    for k in range(n):
        model.step(k * H, H)
        if k + 1 in marks:
            out[marks[k + 1]] = model.current_output()
    return out


def _hover_speed(p: PlantParams) -> float:
    return math.sqrt(p.m * p.g / (4.0 * p.b))


def test_hover_exact() -> None:
    # instantaneous accelerations: this test reads the right-hand side after changing inputs
    p = PlantParams(accel_output=ACCEL_INSTANT)
    w = _hover_speed(p)
    assert w == pytest.approx(2491.2434, abs=5e-5)  # derived, printed to 4 decimals
    m = Plant(p)
    m.set_inputs((w,) * 4)
    y = m.current_output()
    # U1 = m*g = 0.284 kgf: one rounding of the square root and of the sum
    assert y[OUT["U1"]] == pytest.approx(0.284, rel=1e-14)
    # every acceleration 0 to 1e-12 (the basic plants' hover check)
    np.testing.assert_allclose([y[OUT[k]] for k in ("x_ddot", "y_ddot", "z_ddot")], 0.0,
                               atol=1e-12)
    np.testing.assert_allclose(m.derivatives(0.0, m.x, m.d, m.u)[9:], 0.0, atol=1e-12)
    # and it stays there: 1 s of stepping keeps every state at 0 (the residual is < 1e-12 m/s2)
    _run(m, 1.0)
    np.testing.assert_allclose(m.x, 0.0, atol=1e-12)
    # the printed 2491.2434 is 5.7e-6 rad/s low: |z_ddot| = 2*g*dw/w = 4.5e-8 m/s2
    m.set_inputs((2491.2434,) * 4)
    assert m.current_output()[OUT["z_ddot"]] == pytest.approx(
        2 * p.g * (w - 2491.2434) / w, rel=1e-3)


def test_free_fall_windup_rotors_off() -> None:
    m = Plant(PlantParams(accel_output=ACCEL_INSTANT))
    m.set_inputs((0.0,) * 4)
    res = _run(m, 2.0, snapshots=(1.0, 2.0))
    for t, y in res.items():
        # Z stays on the ground exactly, Z_dot winds up as g*t (thesis section 2.3 as wired);
        # the Euler sum of constant g over 1000 steps is exact to 1e-12
        assert y[OUT["z"]] == 0.0
        assert y[OUT["z_dot"]] == pytest.approx(P.G * t, rel=1e-12)
        assert y[OUT["z_ddot"]] == P.G


def test_free_fall_limit_z_dot_fix() -> None:
    m = Plant(PlantParams(limit_z_dot=True))
    m.set_inputs((0.0,) * 4)
    y = _run(m, 0.5, snapshots=(0.5,))[0.5]
    # windup fix: no windup on the ground, the reported acceleration is the suppressed one
    assert (y[OUT["z"]], y[OUT["z_dot"]], y[OUT["z_ddot"]]) == (0.0, 0.0, 0.0)
    # lift-off still works: above hover thrust the vehicle climbs at once
    m.set_inputs((2500.0,) * 4)
    _run(m, 10 * H)
    assert m.x[5] < 0.0 and m.x[2] < 0.0


@pytest.mark.parametrize("case", list(CASES))
def test_spec_10_1_table(case: str) -> None:
    w, l, zdd0, table = CASES[case]
    p = PlantParams(l=l)
    m = Plant(p)
    m.set_inputs(w)
    # Z_ddot(0), printed to 6 significant digits: the right-hand side at t0
    zdd = m.derivatives(0.0, m.x, m.d, m.u)[5]
    assert zdd == pytest.approx(zdd0, rel=RTOL_PRINTED)
    res = _run(m, 30.0, snapshots=(10.0, 30.0))
    names = ("x", "y", "z", "phi", "theta", "psi")
    for t, expected in table.items():
        got = [res[t][OUT[k]] for k in names]
        np.testing.assert_allclose(got, expected, rtol=RTOL_PRINTED, atol=1e-15,
                                   err_msg=f"{case} at {t} s")


def test_roll_pitch_against_quadrature() -> None:
    """The Roll and Pitch cases have constant angular acceleration: phi = 0.5*alpha*t^2, and the
    lateral and vertical positions are single quadratures of the specific thrust. RK4 at 1 ms
    matches them to 1e-10 relative (measured: 1.5e-12 at 30 s)."""
    g = P.G
    for axis, w, l in (("phi", CASES["Roll"][0], 0.1), ("theta", CASES["Pitch"][0], 0.23)):
        p = PlantParams(l=l)
        U1, U2, U3, _, _ = mixer.mix(p.b, p.d, p.l, *w)
        a = U1 / p.m
        alpha = l * U2 / p.Ixx if axis == "phi" else l * U3 / p.Iyy
        m = Plant(p)
        m.set_inputs(w)
        res = _run(m, 30.0, snapshots=(10.0, 30.0))
        for t, y in res.items():
            lat = quad(lambda s: (t - s) * a * math.sin(0.5 * alpha * s * s), 0.0, t,
                       epsabs=0.0, epsrel=1e-13, limit=200)[0]
            vert = quad(lambda s: (t - s) * (g - a * math.cos(0.5 * alpha * s * s)), 0.0, t,
                        epsabs=0.0, epsrel=1e-13, limit=200)[0]
            if axis == "phi":
                got_lat, got_ang = y[OUT["y"]], y[OUT["phi"]]
            else:
                got_lat, got_ang, lat = y[OUT["x"]], y[OUT["theta"]], -lat
            assert got_lat == pytest.approx(lat, rel=1e-10)
            assert y[OUT["z"]] == pytest.approx(vert, rel=1e-10)
            # quadratic angle: RK4 is exact up to rounding
            assert got_ang == pytest.approx(0.5 * alpha * t * t, rel=1e-11)


def test_yaw_not_wrapped_and_wrap_psi() -> None:
    w = CASES["Yaw"][0]
    m = Plant(PlantParams(l=0.1))
    m2 = Plant(PlantParams(l=0.1, wrap_psi=True))
    for model in (m, m2):
        model.set_inputs(w)
        _run(model, 30.0)
    psi = m.current_output()[OUT["psi"]]
    # psi = 8.64493 at 30 s, not wrapped (as wired)
    assert psi == pytest.approx(8.64493, rel=RTOL_PRINTED)
    # with wrap_psi the same angle modulo 2 pi (wrapping is exact, so 1e-12 absolute)
    assert m2.current_output()[OUT["psi"]] == pytest.approx(wrap(psi), abs=1e-12)


def test_plus_configuration_sanity() -> None:
    p = PlantParams(configuration=1)
    m = Plant(p)
    w = _hover_speed(p)
    m.set_inputs((w,) * 4)
    y = m.current_output()
    # the '+' hover is the same (U1 = b*sum); zero accelerations to 1e-12
    np.testing.assert_allclose([y[OUT[k]] for k in ("x_ddot", "y_ddot", "z_ddot")], 0.0,
                               atol=1e-12)
    # rotor 4 faster than rotor 2: U2 = b*(w4^2 - w2^2) > 0, phi_ddot = l*U2/Ixx
    m.set_inputs((w, w, w, w + 1.0))
    U2 = p.b * ((w + 1.0) ** 2 - w * w)
    assert m.current_output()[OUT["U2"]] == pytest.approx(U2, rel=1e-9)
    dx = m.derivatives(0.0, m.x, m.d, m.u)
    assert dx[9] == pytest.approx(p.l * U2 / p.Ixx, rel=1e-9)
    assert dx[10] == 0.0
    # rotor 1 faster than rotor 3: U3 = b*(w1^2 - w3^2) > 0 pitches up
    m.set_inputs((w + 1.0, w, w, w))
    assert m.derivatives(0.0, m.x, m.d, m.u)[10] == pytest.approx(p.l * U2 / p.Iyy, rel=1e-9)


def test_z_up_variant_spec_4_4() -> None:
    p = PlantParams(z_up=True, wrap_psi=True, accel_output=ACCEL_INSTANT)
    m = Plant(p)
    w_motor = 1994.69  # rad/s, the M-B steady speed at a 2000 rad/s command (reference)
    m.set_inputs((w_motor,) * 4)
    y = m.current_output()
    a = 4 * p.b * w_motor ** 2 / p.m
    # Model_with_Battery_X: U1/m = 6.289 m/s2 < g (printed to 4 digits), Z_ddot = -3.521 m/s2
    assert a == pytest.approx(6.289, abs=5e-4)
    assert y[OUT["z_ddot"]] == pytest.approx(-p.g + a, rel=1e-14)
    assert y[OUT["z_ddot"]] == pytest.approx(-3.521, abs=5e-4)
    res = _run(m, 2.0, snapshots=(1.0, 2.0))
    for t, yt in res.items():
        # Z >= 0 holds it on the ground; Z_dot winds up downward without limit (as wired)
        assert yt[OUT["z"]] == 0.0
        assert yt[OUT["z_dot"]] == pytest.approx((-p.g + a) * t, rel=1e-12)
    # OC-C flips the roll input: w1 fast gives U2 < 0 (OC-A would give U2 > 0)
    m.set_inputs((2000.0 + 1.0, 2000.0, 2000.0, 2000.0))
    assert m.current_output()[OUT["U2"]] < 0.0
    # T-C: Z up, so above-weight thrust gives a positive Z acceleration
    m.set_inputs((2600.0,) * 4)
    assert m.current_output()[OUT["z_ddot"]] == pytest.approx(
        -p.g + 4 * p.b * 2600.0 ** 2 / p.m, rel=1e-14)


def test_gyroscopic_signs_and_drag_switches() -> None:
    w = CASES["Yaw"][0]  # Wr = 50 rad/s
    for textbook, sign in ((False, 1.0), (True, -1.0)):
        p = PlantParams(gyro_textbook=textbook, l=0.1)
        m = Plant(p)
        m.set_inputs(w)
        x = [0.0] * 12
        x[10] = 1.0  # theta_dot = 1 rad/s
        dx = m.derivatives(0.0, x, [], m.u)
        # thesis eqs. 2.16-2.21: +Jr*theta_dot*Wr in roll as wired, minus in the textbook form
        assert dx[9] == pytest.approx(sign * p.Jr * 50.0 / p.Ixx, rel=1e-12)
        x = [0.0] * 12
        x[9] = 1.0  # phi_dot = 1 rad/s
        dx = m.derivatives(0.0, x, [], m.u)
        assert dx[10] == pytest.approx(-sign * p.Jr * 50.0 / p.Iyy, rel=1e-12)
    # the Z drag uses Ay as wired, Az with the fix
    x = [0.0] * 12
    x[2], x[5] = -1.0, 2.0  # airborne, moving down at 2 m/s
    for fix, coeff in ((False, 0.1), (True, 0.3)):
        p = PlantParams(Ay=0.1, Az=0.3, drag_z_uses_Az=fix)
        m = Plant(p)
        dx = m.derivatives(0.0, x, [], (0.0,) * 4)
        assert dx[5] == pytest.approx(p.g - coeff / p.m * 2.0, rel=1e-14)


def test_step_average_acceleration_integrates_to_velocity() -> None:
    # default coupling: after a step the acceleration outputs are (v(t+h) - v(t))/h, so a
    # downstream integrator of the held value reproduces the velocity to rounding (1e-12);
    # the instantaneous end-of-step value does not while the attitude changes within a step
    h = 1e-3
    speeds = (2600.0, 2400.0, 2400.0, 2600.0)  # a roll torque: phi and Y_ddot vary in a step
    sums = {}
    for mode in (0, ACCEL_INSTANT):
        m = Plant(PlantParams(accel_output=mode))
        # t0: at rest before the start (step average 0) / the right-hand side, rotors off
        assert m.current_output()[OUT["z_ddot"]] == (0.0 if mode == 0 else P.G)
        m.set_inputs(speeds)
        vy = 0.0
        for k in range(300):
            m.step(k * h, h)
            vy += h * m.current_output()[OUT["y_ddot"]]
        sums[mode] = (vy, m.current_output()[OUT["y_dot"]])
    vy, y_dot = sums[0]
    assert vy == pytest.approx(y_dot, abs=1e-12)
    vy_inst, y_dot_inst = sums[ACCEL_INSTANT]
    assert y_dot_inst == y_dot  # same dynamics, only the published acceleration differs
    assert abs(vy_inst - y_dot) > 1e-4  # rectangle rule on a growing Y_ddot: O(h) error


def test_parameter_constraints() -> None:
    with pytest.raises(ParameterError):
        Plant(PlantParams(m=0.0))
    with pytest.raises(ParameterError):
        Plant(PlantParams(Ixx=-1.0))
    with pytest.raises(ParameterError):
        Plant(PlantParams(configuration=3))
