"""Controller (thesis chapter 4, Digital_Controller_Plant, RW_Simulink_Controller): P exact,
integrals, hover, tilt, stick mode, mixer round trip and the discrete incremental form."""

from __future__ import annotations

import math

import pytest

from quadsim.components import parameters as P
from quadsim.components.controller import (CONTINUOUS, DISCRETE, STICK, Controller, ControllerParams,
                                   S_IZ, S_PHI, S_TH, S_Z)
from quadsim.components.mixer import SIN_45, mix

B, D, L = P.B_THRUST, P.D_DRAG, P.ARM
H = 1e-3  # s, the macro step


def inputs(z_ddot=0.0, phi_dot=0.0, theta_dot=0.0, psi_dot=0.0, phi_meas=0.0, theta_meas=0.0,
           z_ref=0.0, phi_ref=0.0, theta_ref=0.0, psi_dot_ref=0.0, throttle=0.0, stick_roll=0.0,
           stick_pitch=0.0, stick_yaw=0.0) -> list[float]:
    return [z_ddot, phi_dot, theta_dot, psi_dot, phi_meas, theta_meas, z_ref, phi_ref,
            theta_ref, psi_dot_ref, throttle, stick_roll, stick_pitch, stick_yaw]


def loop_outputs(y: tuple) -> tuple[float, float, float, float]:
    """(U1, l*U2, l*U3, U4) from the commands through the OC-A mixer (thesis eqs. 2.8-2.11)."""
    U1, U2, U3, U4, _ = mix(B, D, L, *y[:4])
    return U1, L * U2, L * U3, U4


def hand_commands(T: float, u_phi: float, u_th: float, u_psi: float) -> list[float]:
    """thesis chapter 4 inversion written out with the thesis scripts' constants."""
    kpq = 4.0 * B * SIN_45 * L
    Pp, Qq, Yy = u_phi / kpq, u_th / kpq, u_psi / (4.0 * D)
    args = (T + Pp + Qq + Yy, T - Pp + Qq - Yy, T - Pp - Qq + Yy, T + Pp - Qq - Yy)
    return [math.copysign(math.sqrt(abs(a)), a) for a in args]


def test_pure_p_exact() -> None:
    """Ki = Kd = 0: the commands are the inversion of the P terms alone, exactly."""
    p = ControllerParams(Ki_z=0.0, Kd_z=0.0, Ki_phi=0.0, Kd_phi=0.0, Ki_theta=0.0, Kd_theta=0.0,
                         Ki_psi=0.0)
    c = Controller(p)
    c.set_inputs(inputs(z_ref=-1.0, phi_ref=0.1, theta_ref=-0.05, psi_dot_ref=0.3,
                        phi_dot=0.7, psi_dot=0.1))
    y = c.current_output()
    u_z = 5.8 * (-1.0 - 0.0)
    expected = hand_commands(-u_z / (4.0 * B), 2.0 * 0.1, 2.0 * -0.05, 0.1 * (0.3 - 0.1))
    # same float operations in a different order: rounding only (1e-13 relative)
    assert y[:4] == pytest.approx(expected, rel=1e-13)
    assert y[4] == pytest.approx(u_z, rel=1e-15)


def test_integrals_and_estimators_with_explicit_step() -> None:
    """I = e*t for a constant error; vz_s = a*t and z_s = a*t^2/2 for a constant z_ddot < 0;
    RK4 integrates these polynomials exactly (rounding only, 1e-12)."""
    p = ControllerParams(Kd_z=0.0, Kp_phi=0.0, Kd_phi=0.0, Kp_theta=0.0, Kd_theta=0.0,
                         Kp_psi=0.0)
    c = Controller(p)
    a = -0.3
    c.set_inputs(inputs(z_ddot=a, z_ref=-1.0, phi_ref=0.1, theta_ref=0.02, psi_dot_ref=0.2))
    n = 250
    for k in range(n):
        c.step(k * H, H)
    t = n * H
    x = c.x
    assert x[2] == pytest.approx(a * t, rel=1e-12)              # vz_s
    assert x[S_Z] == pytest.approx(0.5 * a * t * t, rel=1e-12)  # z_s
    # I_z integrates z_ref - z_s = -1 - a t^2/2
    assert x[S_IZ] == pytest.approx(-t - a * t ** 3 / 6.0, rel=1e-12)
    assert x[5:] == pytest.approx([0.1 * t, 0.02 * t, 0.2 * t], rel=1e-12)
    # the loop outputs are the I terms (through the mixer, 10.8): Ki*I
    U1, lU2, lU3, U4 = loop_outputs(c.current_output())
    assert lU2 == pytest.approx(2.0 * 0.1 * t, rel=1e-9)
    assert lU3 == pytest.approx(2.0 * 0.02 * t, rel=1e-9)
    assert U4 == pytest.approx(0.1 * 0.2 * t, rel=1e-9)
    assert U1 == pytest.approx(-(5.8 * (-1.0 - x[S_Z]) + 0.5 * x[S_IZ]), rel=1e-9)


def test_altitude_estimator_ground_windup() -> None:
    """z_ddot > 0 on the ground: z_s stays 0 (limit), vz_s winds up (thesis section 2.3)."""
    c = Controller()
    c.set_inputs(inputs(z_ddot=9.81))
    for k in range(100):
        c.step(k * H, H)
    assert c.x[S_Z] == 0.0
    assert c.x[2] == pytest.approx(9.81 * 0.1, rel=1e-12)  # RK4 exact for a constant rate


def test_hover_equilibrium() -> None:
    """z_s = z_ref = -1, integral supplying u_z_c = -0.284 kgf: 2491.2434 rad/s on every rotor
    (derived from the thesis scripts), and it stays there (I_z' = 0, vz_s' = 0)."""
    c = Controller()
    c.x[S_Z] = -1.0
    c.x[S_IZ] = -0.284 / 0.5
    c.set_inputs(inputs(z_ref=-1.0))
    for k in range(1000):
        c.step(k * H, H)
    y = c.current_output()
    # the derived hover values are quoted to 8 significant digits
    assert y[:4] == pytest.approx([2491.2434] * 4, abs=5e-5)
    assert y[:4] == pytest.approx([math.sqrt(0.284 / (4 * B))] * 4, rel=1e-13)
    assert y[4] == pytest.approx(-0.284, rel=1e-13)


def test_tilt_compensation_and_no_descent_thrust() -> None:
    """u_z_c = u_z/(cos phi_s cos theta_s); a positive u_z gives zero thrust (thesis chapter 4)."""
    c = Controller()
    phi, th = 0.3, -0.2
    c.x[S_PHI], c.x[S_TH], c.x[S_Z] = phi, th, -1.0
    c.x[S_IZ] = -0.284 / 0.5
    c.set_inputs(inputs(z_ref=-1.0, phi_ref=phi, theta_ref=th))  # zero angle errors
    y = c.current_output()
    u_z_c = -0.284 / (math.cos(phi) * math.cos(th))
    assert y[4] == pytest.approx(u_z_c, rel=1e-14)
    U1, lU2, lU3, U4 = loop_outputs(y)
    # rounding of squares/square roots: 1e-12 relative
    assert U1 == pytest.approx(-u_z_c, rel=1e-12)
    assert (lU2, lU3, U4) == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)
    # descent command: z_ref below z_s -> u_z > 0 -> thrust 0, commands 0
    c.set_inputs(inputs(z_ref=0.0, phi_ref=phi, theta_ref=th))
    c.x[S_IZ] = 0.0
    y = c.current_output()
    assert y == (0.0, 0.0, 0.0, 0.0, 0.0)


def test_complementary_filter_attitude_switch() -> None:
    """With use_cf_attitude the P terms and tilt use phi_meas, theta_meas (not phi_s)."""
    p = ControllerParams(use_cf_attitude=True, Ki_phi=0.0, Ki_theta=0.0)
    c = Controller(p)
    c.x[S_PHI] = 0.5  # ignored
    c.set_inputs(inputs(phi_meas=0.1, theta_meas=0.05, z_ref=-1.0))
    U1, lU2, lU3, _ = loop_outputs(c.current_output())
    assert lU2 == pytest.approx(-2.0 * 0.1, rel=1e-9)
    assert lU3 == pytest.approx(-2.0 * 0.05, rel=1e-9)
    assert U1 == pytest.approx(5.8 / (math.cos(0.1) * math.cos(0.05)), rel=1e-12)


def test_spec_10_7_stick_mode() -> None:
    """RW controller, throttle 0.25, all else 0: -1955.582 rad/s as wired, +1955.582 corrected."""
    c = Controller(ControllerParams(mode=STICK))
    c.set_inputs(inputs(throttle=0.25))
    for k in range(20):
        c.step(k * H, H)
    y = c.current_output()
    # the stick controller's reference value has 7 significant digits
    assert y[:4] == pytest.approx([-1955.582] * 4, abs=5e-4)
    assert y[4] == pytest.approx(0.175, rel=1e-14)  # -4 b T with the wrong sign
    c = Controller(ControllerParams(mode=STICK, rw_corrected=True))
    c.set_inputs(inputs(throttle=0.25))
    y = c.current_output()
    assert y[:4] == pytest.approx([1955.582] * 4, abs=5e-4)
    assert y[4] == pytest.approx(-0.175, rel=1e-14)


def test_stick_mode_yaw_scaling() -> None:
    """As wired the pi/4 scaling hits the gyro; corrected it hits the stick."""
    c = Controller(ControllerParams(mode=STICK))
    c.set_inputs(inputs(throttle=0.5, stick_yaw=0.2, psi_dot=2.0, stick_roll=2.0))
    # as wired T < 0, so every argument is negative: compare with the inversion written out;
    # gyro saturated at 1 before the pi/4 scaling, roll stick saturated at 1
    expected = hand_commands(-0.35 / (4.0 * B), 2.0 * math.pi / 8, 0.0,
                             0.1 * (0.2 - math.pi / 4 * 1.0))
    assert list(c.current_output()[:4]) == pytest.approx(expected, rel=1e-13)  # rounding only
    c = Controller(ControllerParams(mode=STICK, rw_corrected=True))
    c.set_inputs(inputs(throttle=0.5, stick_yaw=0.2, psi_dot=0.1))
    _, _, _, U4 = loop_outputs(c.current_output())
    assert U4 == pytest.approx(0.1 * (math.pi / 4 * 0.2 - 0.1), rel=1e-9)


def test_spec_10_8_round_trip_via_controller() -> None:
    """Commands squared through mixer.mix give back 4bT, u_phi, u_th, u_psi (round trip)."""
    c = Controller()
    c.x[S_PHI], c.x[S_TH], c.x[S_Z] = 0.05, -0.03, -0.8
    c.x[S_IZ], c.x[5], c.x[6], c.x[7] = -0.6, 0.01, -0.02, 0.3
    u = inputs(z_ddot=0.1, phi_dot=0.2, theta_dot=-0.1, psi_dot=0.05, z_ref=-1.0, phi_ref=0.1,
               theta_ref=0.02, psi_dot_ref=0.2)
    c.set_inputs(u)
    y = c.current_output()
    u_z = 5.8 * (-1.0 + 0.8) + 0.5 * -0.6 - 2.0 * c.x[2]
    u_z_c = u_z / (math.cos(0.05) * math.cos(-0.03))
    u_phi = 2.0 * (0.1 - 0.05) + 2.0 * 0.01 - 0.1 * 0.2
    u_th = 2.0 * (0.02 + 0.03) + 2.0 * -0.02 - 0.1 * -0.1
    u_psi = 0.1 * (0.2 - 0.05) + 0.1 * 0.3
    U1, lU2, lU3, U4 = loop_outputs(y)
    assert min(y[:4]) > 0.0  # every Omega^2 >= 0, the premise of 10.8
    # squares of square roots: floating-point accuracy (1e-12 relative)
    assert U1 == pytest.approx(-u_z_c, rel=1e-12)
    assert (lU2, lU3, U4) == pytest.approx((u_phi, u_th, u_psi), rel=1e-9)
    assert y[4] == pytest.approx(u_z_c, rel=1e-14)


def test_discrete_incremental_three_samples() -> None:
    """Mode 1 (Digital_Controller_Plant) against a hand-computed sequence of samples k = 0, 1, 2.

    phi_dot = 0.5, phi_ref = 0.1: phi_s = 0, 0.0005, 0.001; e = 0.1, 0.0995, 0.099;
    u_phi = 0.2002, 0.2002 - 0.05 - 0.001 + 0.000199, then - 0.001 + 0.000198.
    theta_dot = -0.2, theta_ref = -0.05, Ki_theta = 0.1: theta_s = 0, -0.0002, -0.0004;
    u_th = -0.100005, -0.07960998, -0.07921494.
    yaw error 0.15 constant, Kd_psi = 0.001 (D on the error: kick then settle):
    u_psi = 0.165015, 0.01503, 0.015045.
    """
    p = ControllerParams(mode=DISCRETE, Ki_theta=0.1, Kd_psi=0.001)
    c = Controller(p)
    c.set_inputs(inputs(phi_dot=0.5, theta_dot=-0.2, psi_dot=0.05, z_ref=-1.0, phi_ref=0.1,
                        theta_ref=-0.05, psi_dot_ref=0.2))
    phi_s = (0.0, 0.0005, 0.001)
    th_s = (0.0, -0.0002, -0.0004)
    u_phi = (0.2002, 0.149399, 0.148597)
    u_th = (-0.100005, -0.07960998, -0.07921494)
    u_psi = (0.165015, 0.01503, 0.015045)
    for k in range(3):
        y = c.current_output()  # at t = k ms: sample k, evaluated from the present inputs
        U1, lU2, lU3, U4 = loop_outputs(y)
        # the hand values are exact decimals; squares/roots round at 1e-9 relative
        assert lU2 == pytest.approx(u_phi[k], rel=1e-9), k
        assert lU3 == pytest.approx(u_th[k], rel=1e-9), k
        assert U4 == pytest.approx(u_psi[k], rel=1e-9), k
        # continuous altitude loop: u_z = -5.8 - 0.5 t (I_z = -t exactly), tilt by the discrete
        # angles
        u_z = -5.8 - 0.5 * k * H
        assert U1 == pytest.approx(-u_z / (math.cos(phi_s[k]) * math.cos(th_s[k])), rel=1e-12)
        c.step(k * H, H)
    assert c.d[0] == 2.0  # samples 0, 1, 2 committed


def test_discrete_hold_between_samples() -> None:
    """With a 0.5 ms macro step the discrete loop outputs are held between the 1 ms samples."""
    c = Controller(ControllerParams(mode=DISCRETE))
    c.set_inputs(inputs(phi_dot=0.5, z_ref=-1.0, phi_ref=0.1))
    h = 0.5e-3
    c.step(0.0, h)  # commits sample 0, now at 0.5 ms
    _, lU2_half, _, _ = loop_outputs(c.current_output())
    assert lU2_half == pytest.approx(0.2002, rel=1e-9)  # u_phi[0], held
    c.step(h, h)    # now at 1 ms, sample 1 pending
    _, lU2_one, _, _ = loop_outputs(c.current_output())
    assert lU2_one == pytest.approx(0.149399, rel=1e-9)


def test_sample_period_is_ts() -> None:
    """sample_period follows the Ts parameter (base.Model.step reads self.sample_period)."""
    assert Controller(ControllerParams(Ts=2e-3)).sample_period == 2e-3
    assert Controller().sample_period == 1e-3
    assert Controller().name == "controller"
    assert CONTINUOUS == ControllerParams().mode
