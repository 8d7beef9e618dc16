"""Controller: the terms the other controller tests leave at zero (thesis chapter 4,
Digital_Controller_Plant).

Each test isolates one term: every other gain 0 or its signal 0, so the output is that term
alone and a flipped sign gives a different number (``tests/mutants.py controller`` checks it)."""

from __future__ import annotations

import math

import pytest

from quadsim.components.controller import (CONTINUOUS, DISCRETE, Controller, ControllerParams,
                                           S_PHI, S_TH, S_Z)
from quadsim.components.mixer import mix

from test_controller import B, D, H, L, inputs, loop_outputs

S_VZ = 2        # the vz_s estimator (state order phi_s, theta_s, vz_s, z_s, I_z, ...)
S_IPHI, S_ITH, S_IPSI = 5, 6, 7
ZERO = dict(Kp_z=0.0, Ki_z=0.0, Kd_z=0.0, Kp_phi=0.0, Ki_phi=0.0, Kd_phi=0.0, Kp_theta=0.0,
            Ki_theta=0.0, Kd_theta=0.0, Kp_psi=0.0, Ki_psi=0.0, Kd_psi=0.0)


def gains(**kw) -> ControllerParams:
    return ControllerParams(**{**ZERO, **kw})


def test_altitude_d_term_acts_on_the_vertical_velocity_estimate() -> None:
    """u_z = -Kd_z*vz_s: descending (vz_s > 0, NED) asks for more upward thrust
    (thrust_cmd < 0); climbing saturates to no thrust. Level, so no tilt division."""
    c = Controller(gains(Kd_z=2.0))
    c.set_inputs(inputs())
    c.x[S_VZ] = 0.5
    assert c.current_output()[4] == pytest.approx(-1.0, rel=1e-15)
    c.x[S_VZ] = -0.5
    assert c.current_output()[4] == 0.0


def test_altitude_terms_one_at_a_time() -> None:
    """Kp_z on z_ref - z_s, Ki_z on I_z, each alone (exact: one product each)."""
    c = Controller(gains(Kp_z=3.0))
    c.set_inputs(inputs(z_ref=-2.0))
    c.x[S_Z] = -0.5
    assert c.current_output()[4] == pytest.approx(3.0 * (-2.0 + 0.5), rel=1e-15)
    c = Controller(gains(Ki_z=0.7))
    c.set_inputs(inputs())
    c.x[4] = -3.0
    assert c.current_output()[4] == pytest.approx(0.7 * -3.0, rel=1e-15)


def test_integral_derivatives_use_the_attitude_estimate() -> None:
    """Continuous mode: I_phi' = phi_ref - phi_s, I_theta' = theta_ref - theta_s, I_psi' =
    psi_dot_ref - psi_dot_meas, with non-zero estimates (the integral test has them at 0)."""
    c = Controller(ControllerParams(mode=CONTINUOUS))
    x = [0.0] * len(c.x)
    x[S_PHI], x[S_TH] = 0.2, -0.1
    u = inputs(phi_ref=0.05, theta_ref=0.3, psi_dot_ref=0.4, psi_dot=0.1)
    dx = c.derivatives(0.0, x, list(c.d), u)
    assert dx[S_IPHI] == pytest.approx(0.05 - 0.2, rel=1e-15)
    assert dx[S_ITH] == pytest.approx(0.3 + 0.1, rel=1e-15)
    assert dx[S_IPSI] == pytest.approx(0.4 - 0.1, rel=1e-15)


def test_attitude_d_terms_on_the_measured_rates() -> None:
    """u_phi = -Kd_phi*phi_dot_meas, u_th = -Kd_theta*theta_dot_meas (continuous mode; the
    altitude demand keeps every rotor's argument of the inversion positive)."""
    c = Controller(gains(Kd_phi=0.1, Kd_theta=0.3, Kp_z=4.0))
    c.set_inputs(inputs(z_ref=-1.0, phi_dot=0.5, theta_dot=-0.4))
    _, lU2, lU3, _ = loop_outputs(c.current_output())
    # through the mixer and back: squares and roots round at 1e-12 relative
    assert lU2 == pytest.approx(-0.1 * 0.5, rel=1e-9)
    assert lU3 == pytest.approx(-0.3 * -0.4, rel=1e-9)


def test_yaw_d_term_is_the_backward_difference_of_the_error() -> None:
    """Continuous mode, Kd_psi alone: after samples with e_psi = 0.2 then 0.5, u_psi =
    Kd_psi*(0.5 - 0.2)/Ts (the other test has Kd_psi = 0 in this mode)."""
    c = Controller(gains(Kd_psi=1e-4, Kp_z=4.0))
    c.set_inputs(inputs(z_ref=-1.0, psi_dot_ref=0.2))
    c.step(0.0, H)
    c.set_inputs(inputs(z_ref=-1.0, psi_dot_ref=0.5))
    c.step(H, H)
    _, _, _, U4 = loop_outputs(c.current_output())
    assert U4 == pytest.approx(1e-4 * (0.5 - 0.2) / 1e-3, rel=1e-9)


def test_discrete_fourth_sample_reaches_the_second_difference() -> None:
    """Mode 1, sample k = 3: the D term's s[k-2] is the first non-zero past angle. With the rates
    constant, phi_s is linear and the second difference vanishes, so u[3] = u[2] + Kp*(e3 - e2)
    + Ki*Ts*e3 exactly; a wrong sign on s[k-2] adds Kd/Ts*2*phi_s[1] (0.1 in roll)."""
    p = ControllerParams(mode=DISCRETE, Ki_theta=0.1, Kd_psi=0.001)
    c = Controller(p)
    c.set_inputs(inputs(phi_dot=0.5, theta_dot=-0.2, psi_dot=0.05, z_ref=-1.0, phi_ref=0.1,
                        theta_ref=-0.05, psi_dot_ref=0.2))
    for k in range(3):
        c.step(k * H, H)
    _, lU2, lU3, _ = loop_outputs(c.current_output())
    # continuing the hand sequence of test_discrete_incremental_three_samples
    assert lU2 == pytest.approx(0.148597 + 2.0 * (-0.0005) + 2.0 * 1e-3 * 0.0985, rel=1e-9)
    assert lU3 == pytest.approx(-0.07921494 + 2.0 * 0.0002 + 0.1 * 1e-3 * -0.0494, rel=1e-9)


def test_tilt_compensation_divides_by_both_cosines() -> None:
    """u_z_c = u_z/(cos(phi_s)*cos(theta_s)) with both angles non-zero."""
    c = Controller(gains(Kp_z=1.0))
    c.set_inputs(inputs(z_ref=-1.0))
    c.x[S_PHI], c.x[S_TH] = 0.3, -0.2
    assert c.current_output()[4] == pytest.approx(-1.0 / (math.cos(0.3) * math.cos(-0.2)),
                                                  rel=1e-15)


def test_speed_commands_reproduce_the_demands() -> None:
    """All four loops at once, non-zero and distinct: the OC-A mixer of the commands gives back
    4*b*T, u_phi, u_th, u_psi (the inversion's round trip, 1e-9 after squares and roots)."""
    c = Controller(gains(Kp_z=2.0, Kp_phi=1.0, Kp_theta=1.5, Kp_psi=0.2))
    c.set_inputs(inputs(z_ref=-1.0, phi_ref=0.02, theta_ref=-0.03, psi_dot_ref=0.1))
    y = c.current_output()
    U1, U2, U3, U4, _ = mix(B, D, L, *y[:4])
    assert (U1, L * U2, L * U3, U4) == pytest.approx((2.0, 0.02, 1.5 * -0.03, 0.02), rel=1e-9)
