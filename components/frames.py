"""Frames, Euler angles, rotation matrices and quaternions: the convention, stated once.

Convention (thesis sections 2.1.5 and 3.1)
------------------------------------------------
- World frame W: local NED (X north, Y east, Z down); flying means Z < 0. Body frame B: X forward,
  Y right, Z down.
- Euler angles phi (roll, about X), theta (pitch, about Y), psi (yaw, about Z), in rad, applied in
  the ZYX (yaw, then pitch, then roll) order, so the body-to-world rotation is

      R_WB(phi, theta, psi) = Rz(psi) @ Ry(theta) @ Rx(phi)          (variant W-1)

  with the right-handed elementary rotations Rx, Ry, Rz of thesis section 3.1. A vector's world
  coordinates are ``v_W = R_WB @ v_B``; ``R_WB.T`` maps world to body.
- Quaternions are unit, **scalar first**, ``q = (q0, q1, q2, q3)``, and represent the same
  rotation as R_WB (Hamilton product, active rotation ``v_W = q * v_B * conj(q)``):

      q0 = c(phi/2) c(theta/2) c(psi/2) + s(phi/2) s(theta/2) s(psi/2)
      q1 = s(phi/2) c(theta/2) c(psi/2) - c(phi/2) s(theta/2) s(psi/2)
      q2 = c(phi/2) s(theta/2) c(psi/2) + s(phi/2) c(theta/2) s(psi/2)
      q3 = c(phi/2) c(theta/2) s(psi/2) - s(phi/2) s(theta/2) c(psi/2)

  and back (thesis 2.1.5), with R = quaternion_to_rotation(q):

      phi   = atan2(2 (q0 q1 + q2 q3), 1 - 2 (q1^2 + q2^2))
      theta = atan2(-R[2,0], hypot(R[0,0], R[1,0]))       (= asin(2 (q0 q2 - q1 q3)))
      psi   = atan2(2 (q0 q3 + q1 q2), 1 - 2 (q2^2 + q3^2))

  The atan2/hypot form of theta is used instead of asin because it keeps full precision near
  |theta| = pi/2 (the ZYX singularity, where phi and psi are not separable).
- Angle wrapping (Simulink semantics, "Wrapped integrator"): ``wrap(a)`` maps to [-pi, pi).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

__all__ = ["wrap", "Rx", "Ry", "Rz", "R_WB", "world_to_body_zyx", "euler_to_quaternion",
           "quaternion_to_euler", "quaternion_to_rotation"]

TWO_PI = 2.0 * math.pi
Matrix3 = npt.NDArray[np.float64]


def wrap(a: float) -> float:
    """Wrap an angle to [-pi, pi): crossing +pi subtracts 2 pi, crossing -pi adds 2 pi (Simulink).

    Parameters
    ----------
    a : float
        angle, rad

    Returns
    -------
    float
        the equivalent angle in [-pi, pi), rad
    """
    r = (a + math.pi) % TWO_PI - math.pi
    # float rounding of the modulo can land exactly on +pi; keep the interval half-open
    if r >= math.pi:
        r -= TWO_PI
    return r


def Rx(a: float) -> Matrix3:
    """Right-handed rotation about X by ``a`` rad (thesis section 3.1), shape (3, 3)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def Ry(a: float) -> Matrix3:
    """Right-handed rotation about Y by ``a`` rad (thesis section 3.1), shape (3, 3)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def Rz(a: float) -> Matrix3:
    """Right-handed rotation about Z by ``a`` rad (thesis section 3.1), shape (3, 3)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def R_WB(phi: float, theta: float, psi: float) -> Matrix3:
    """Body-to-world rotation ``Rz(psi) @ Ry(theta) @ Rx(phi)`` (ZYX, NED; variant W-1).

    Parameters
    ----------
    phi, theta, psi : float
        roll, pitch, yaw, rad

    Returns
    -------
    numpy.ndarray
        rotation matrix, shape (3, 3); ``v_W = R_WB @ v_B``
    """
    return Rz(psi) @ Ry(theta) @ Rx(phi)


def world_to_body_zyx(phi: float, theta: float, psi: float,
                      v: "tuple[float, float, float] | list[float]") -> tuple[float, float, float]:
    """``R_WB(phi, theta, psi).T @ v`` in scalar arithmetic: a world (NED) vector in the body
    frame (thesis section 3.1, variant W-1, the matrix written out there). About 6 times faster than
    the numpy product for one vector, which matters in the IMU's per-step path; tests check it
    against :func:`R_WB` to 1e-14."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    a0, a1, a2 = v[0], v[1], v[2]
    # columns of R_WB = rows of its transpose
    return (cp * ct * a0 + sp * ct * a1 - st * a2,
            (-sp * cf + cp * st * sf) * a0 + (cp * cf + st * sp * sf) * a1 + ct * sf * a2,
            (sp * sf + cp * st * cf) * a0 + (-cp * sf + st * sp * cf) * a1 + ct * cf * a2)


def euler_to_quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """Unit quaternion (scalar first) of the ZYX Euler angles (thesis 2.1.5).

    Parameters
    ----------
    phi, theta, psi : float
        roll, pitch, yaw, rad

    Returns
    -------
    tuple of 4 float
        (q0, q1, q2, q3), dimensionless, q0 the scalar part
    """
    cf, sf = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cp, sp = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (cf * ct * cp + sf * st * sp,
            sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp)


def quaternion_to_rotation(q: tuple[float, float, float, float]) -> Matrix3:
    """Rotation matrix of a quaternion (scalar first); equals R_WB of the same rotation.

    Parameters
    ----------
    q : sequence of 4 float
        (q0, q1, q2, q3); normalised here, so any non-zero quaternion is accepted

    Returns
    -------
    numpy.ndarray
        rotation matrix, shape (3, 3)

    Raises
    ------
    ValueError
        if the quaternion has zero norm
    """
    q0, q1, q2, q3 = (float(v) for v in q)
    n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    if n == 0.0:
        raise ValueError("quaternion_to_rotation: zero quaternion has no rotation")
    q0, q1, q2, q3 = q0 / n, q1 / n, q2 / n, q3 / n
    return np.array([
        [1.0 - 2.0 * (q2 * q2 + q3 * q3), 2.0 * (q1 * q2 - q0 * q3), 2.0 * (q1 * q3 + q0 * q2)],
        [2.0 * (q1 * q2 + q0 * q3), 1.0 - 2.0 * (q1 * q1 + q3 * q3), 2.0 * (q2 * q3 - q0 * q1)],
        [2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2)],
    ])


def quaternion_to_euler(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """ZYX Euler angles of a quaternion (scalar first; thesis 2.1.5).

    Parameters
    ----------
    q : sequence of 4 float
        (q0, q1, q2, q3); normalised here

    Returns
    -------
    tuple of 3 float
        (phi, theta, psi), rad; phi and psi in [-pi, pi], theta in [-pi/2, pi/2]
    """
    R = quaternion_to_rotation(q)
    phi = math.atan2(R[2, 1], R[2, 2])
    theta = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    psi = math.atan2(R[1, 0], R[0, 0])
    return phi, theta, psi
