"""Motor: the exact stepper's building blocks term by term (thesis section 2.4, the speed loop
of MotorDynamics.m; components/motor.py's exact linear stepping).

The flight-like tests compare whole trajectories with RK4 and pass when the exact path falls back
to sub-steps; these check the pieces the fallback would hide: the Lyapunov solve, the loop's
voltage with a non-zero integral, and the regime test (``tests/mutants.py motor`` checks that a
flipped sign in them fails here)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.components.motor import (REGIME_FIXED_V, REGIME_INTERIOR, MotorParams,
                                      _fast_eigenvalues, _largest_stable_step, _linear_of,
                                      _rk4_stable, lti_matrices, lyapunov_p)

V_BATT, I_AVAIL = 10.7, 84.0  # V, A: the hover supply (thesis section 2.5.2)


def _regime_matrices() -> list[np.ndarray]:
    """The matrices the ellipsoids are made of: with the integral (Ki_w > 0, interior regime:
    3x3) and without it (both regimes, the (i, w) block: 2x2)."""
    with_integral = lti_matrices(MotorParams(Ki_w=0.02), REGIME_INTERIOR)[0]
    return [with_integral] + [lti_matrices(MotorParams(), r)[0][:2, :2]
                              for r in (REGIME_INTERIOR, REGIME_FIXED_V)]


@pytest.mark.parametrize("which", [0, 1, 2])
def test_lyapunov_solution_satisfies_its_equation(which: int) -> None:
    """Ad' P + P Ad = -diag(1/max(|Ad_ii|, 1)) and P = P' for the motor's own matrices: the
    residual is rounding of a 3x3 (or 2x2) solve of entries up to 1e4, 1e-9 of the terms."""
    A = _regime_matrices()[which]
    P = lyapunov_p(A)
    assert P is not None
    lhs = A.T @ P + P @ A
    rhs = -np.diag([1.0 / max(abs(A[i, i]), 1.0) for i in range(A.shape[0])])
    scale = np.abs(A.T @ P).max()
    np.testing.assert_allclose(lhs, rhs, atol=1e-9 * scale)
    np.testing.assert_allclose(P, P.T, atol=1e-12 * np.abs(P).max())


def test_loop_voltage_with_an_integral() -> None:
    """V = health*(Kp_w*(omega_cmd - w) + Ki_w*e) inside the clamp (both terms non-zero)."""
    p = MotorParams(Ki_w=0.5)
    lin = _linear_of(p)
    u = (104.0, V_BATT, I_AVAIL, 0.0, 0.5)
    v = lin.drive(100.0, 2.0, u)
    assert v == pytest.approx(0.5 * (p.Kp_w * 4.0 + 0.5 * 2.0), rel=1e-15)
    assert 0.0 < v / 0.5 < V_BATT  # inside the clamp, so every term counts


def test_regime_of_the_speed_loop() -> None:
    """Interior while 0 < Kp_w*(omega_cmd - w) + Ki_w*e < V_up (here the integral alone makes it
    positive), fixed at V_up above, and not provable (-1) when the clamp holds V at 0."""
    p = MotorParams(Ki_w=0.5)
    lin = _linear_of(p)
    u = (100.0, V_BATT, I_AVAIL, 0.0, 1.0)
    e = 2.0 * p.Kp_w / 0.5  # Ki_w*e = 2*Kp_w outweighs Kp_w*(100 - 101) = -Kp_w
    assert lin.regime([0.0, 101.0, e], u)[0] == REGIME_INTERIOR
    assert lin.regime([0.0, 101.0, 0.0], u)[0] == -1
    assert lin.regime([0.0, 0.0, 0.0], (1e6,) + u[1:]) == (REGIME_FIXED_V, V_BATT, V_BATT)


def test_rk4_stability_region_on_the_real_axis() -> None:
    """RK4's amplification 1 + z + z^2/2 + z^3/6 + z^4/24 stays within 1 on the real axis down to
    z = -2.785: |R(-2.7)| = 0.879, |R(-2.8)| = 1.022 (the sub-step choice rests on this)."""
    assert _rk4_stable([complex(-1.0)], 2.7)
    assert not _rk4_stable([complex(-1.0)], 2.8)
    assert _rk4_stable([complex(0.5)], 10.0)  # an unstable mode is not the integrator's problem
    # the bisection finds the limit h*|lambda| = 2.785 to its 1 %
    assert _largest_stable_step([complex(-1000.0)]) == pytest.approx(2.785e-3, rel=0.011)


def test_fast_eigenvalues_are_the_motor_modes() -> None:
    """The rotor's own -b_m/Jr first, then the eigenvalues of both regimes' matrices: none in
    the right half-plane for the thesis motor (the loop is stable; the integral's row is 0
    when Ki_w = 0, an eigenvalue 0)."""
    p = MotorParams()
    lams = _fast_eigenvalues(p)
    assert lams[0] == complex(-p.b_m / p.Jr)
    want = [complex(v) for r in (REGIME_INTERIOR, REGIME_FIXED_V)
            for v in np.linalg.eigvals(lti_matrices(p, r)[0])]
    assert lams[1:] == pytest.approx(want, rel=1e-12)
    assert all(lam.real <= 0.0 for lam in lams) and sum(lam.real < 0.0 for lam in lams) == 5
