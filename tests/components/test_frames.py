"""Frames: wrapping, ZYX rotation, thesis Euler <-> quaternion conversions (Simulink semantics;
thesis section 3.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.components import frames

SEED = 20171201
N_SAMPLES = 500
THETA_MARGIN = 1e-3  # rad, keep |theta| < pi/2 strictly (the ZYX singularity)


@pytest.fixture()
def angles() -> np.ndarray:
    """Seeded random (phi, theta, psi): phi, psi in [-pi, pi), |theta| < pi/2."""
    rng = np.random.default_rng(SEED)
    phi = rng.uniform(-math.pi, math.pi, N_SAMPLES)
    theta = rng.uniform(-math.pi / 2 + THETA_MARGIN, math.pi / 2 - THETA_MARGIN, N_SAMPLES)
    psi = rng.uniform(-math.pi, math.pi, N_SAMPLES)
    return np.column_stack([phi, theta, psi])


def test_wrap_interval_and_values() -> None:
    # exact multiples of pi land on -pi (half-open interval [-pi, pi), Simulink semantics)
    assert frames.wrap(math.pi) == -math.pi
    assert frames.wrap(-math.pi) == -math.pi
    assert frames.wrap(0.0) == 0.0
    # 1e-15 absolute: one rounding of a + 2*pi*k for |a| < 10
    assert frames.wrap(3 * math.pi + 0.5) == pytest.approx(-math.pi + 0.5, abs=1e-14)
    assert frames.wrap(-7.0) == pytest.approx(-7.0 + 2 * math.pi, abs=1e-14)
    rng = np.random.default_rng(SEED)
    for a in rng.uniform(-50.0, 50.0, 1000):
        w = frames.wrap(float(a))
        assert -math.pi <= w < math.pi
        # the wrapped angle differs by a whole number of turns (1e-12: |a| <= 50 rounding)
        turns = (a - w) / (2 * math.pi)
        assert abs(turns - round(turns)) < 1e-12
    # a tiny negative angle must not round up to +pi
    assert frames.wrap(-1e-300) < math.pi


def test_elementary_rotations_are_rotations() -> None:
    a = 0.7
    for R in (frames.Rx(a), frames.Ry(a), frames.Rz(a)):
        # orthonormal with det +1 to rounding (1e-15 per entry)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-15)
    # right-handed: Rz(90 deg) maps X to Y, Rx(90 deg) maps Y to Z, Ry(90 deg) maps Z to X
    q = math.pi / 2
    np.testing.assert_allclose(frames.Rz(q) @ [1, 0, 0], [0, 1, 0], atol=1e-16)
    np.testing.assert_allclose(frames.Rx(q) @ [0, 1, 0], [0, 0, 1], atol=1e-16)
    np.testing.assert_allclose(frames.Ry(q) @ [0, 0, 1], [1, 0, 0], atol=1e-16)


def test_R_WB_matches_spec_written_out() -> None:
    # the element-by-element W-1 matrix of thesis section 3.1
    phi, th, psi = 0.3, -0.4, 1.1
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(th), math.sin(th),
                              math.cos(psi), math.sin(psi))
    M = np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * st * cf],
                  [sp * ct, cp * cf + st * sp * sf, -cp * sf + st * sp * cf],
                  [-st, ct * sf, ct * cf]])
    # same products in another order: a few ulp
    np.testing.assert_allclose(frames.R_WB(phi, th, psi), M, rtol=0, atol=1e-15)


def test_euler_quaternion_round_trip(angles: np.ndarray) -> None:
    for phi, th, psi in angles:
        q = frames.euler_to_quaternion(phi, th, psi)
        # unit norm to rounding
        assert math.fsum(v * v for v in q) == pytest.approx(1.0, abs=1e-15)
        back = frames.quaternion_to_euler(q)
        # 1e-12: atan2/hypot keep full relative precision for |theta| <= pi/2 - 1e-3
        np.testing.assert_allclose(back, (phi, th, psi), rtol=0, atol=1e-12)


def test_quaternion_rotation_equals_R_WB(angles: np.ndarray) -> None:
    for phi, th, psi in angles:
        R_q = frames.quaternion_to_rotation(frames.euler_to_quaternion(phi, th, psi))
        # both are products of unit-magnitude trig terms: agreement to a few ulp
        np.testing.assert_allclose(R_q, frames.R_WB(phi, th, psi), rtol=0, atol=1e-14)


def test_quaternion_of_known_rotation() -> None:
    # a pure yaw of psi is q = (cos(psi/2), 0, 0, sin(psi/2))
    q = frames.euler_to_quaternion(0.0, 0.0, 0.8)
    np.testing.assert_allclose(q, (math.cos(0.4), 0.0, 0.0, math.sin(0.4)), atol=1e-16)
    with pytest.raises(ValueError):
        frames.quaternion_to_rotation((0.0, 0.0, 0.0, 0.0))


def test_world_to_body_scalar_form_equals_the_matrix(angles: np.ndarray) -> None:
    """world_to_body_zyx (the IMU's scalar arithmetic) is R_WB.T @ v: every entry of the
    written-out matrix, on seeded random attitudes and vectors (1e-14 absolute: |v| <= 20,
    entries of a rotation <= 1, a few roundings)."""
    rng = np.random.default_rng(SEED + 1)
    for (phi, theta, psi), v in zip(angles, rng.uniform(-10.0, 10.0, (N_SAMPLES, 3))):
        want = frames.R_WB(phi, theta, psi).T @ v
        got = frames.world_to_body_zyx(float(phi), float(theta), float(psi), list(v))
        assert got == pytest.approx(want, abs=1e-14)
