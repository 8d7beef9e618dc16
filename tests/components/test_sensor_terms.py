"""IMU: the channels and filters on every axis (thesis section 3.3, the Sensors models).

The other sensor tests excite one axis at a time (accel X, gyro roll) or sit in hover, where the
other axes' terms are zero. Here all six channels move at once, with distinct values, so a flipped
sign on any axis changes its output (``tests/mutants.py sensor`` checks it)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.components.frames import R_WB
from quadsim.components.sensor import Sensor, SensorParams

H = 1e-3
ACCEL = (1.0, -2.0, 3.0)     # m/s2, plant (NED) accelerations
RATES = (0.5, -0.25, 0.75)   # rad/s
ANGLES = (0.1, 0.2, 0.3)     # rad


def test_lag_on_all_six_channels() -> None:
    """200/(s+200) on each channel: y = v*(1 - exp(-200 t)); RK4 at h*200 = 0.2 keeps the
    per-step factor within 3e-6 of exp(-0.2), so 1e-5 times the value holds over 60 steps (as
    the single-axis lag test states for a unit step)."""
    s = Sensor(SensorParams(lag=True, angles_from_plant=True))
    s.set_inputs(ACCEL + RATES + (0.0, 0.0, 0.0))
    want = ACCEL + RATES
    for k in range(60):
        y = s.current_output()
        f = 1.0 - math.exp(-200.0 * k * H)
        for i, v in enumerate(want):
            assert y[i] == pytest.approx(v * f, abs=1e-5 * abs(v)), (k, i)
        s.step(k * H, H)


def test_biases_add_to_every_channel() -> None:
    """Noise off, no lag: accel = Accel_bias + R_WB^T a, gyro = Gyro_bias + rate, per axis
    (1e-14: a 3x3 product of O(1) numbers and one addition)."""
    p = SensorParams(angles_from_plant=True, Accel_bias=0.02, Gyro_bias=0.01)
    s = Sensor(p)
    s.set_inputs(ACCEL + RATES + ANGLES)
    y = s.current_output()
    body = R_WB(*ANGLES).T @ np.array(ACCEL)
    assert y[:3] == pytest.approx(list(0.02 + body), abs=1e-14)
    assert y[3:6] == pytest.approx([0.01 + r for r in RATES], abs=1e-15)


def test_complementary_filter_specific_force_while_accelerating() -> None:
    """With cf_specific_force the filter's accelerometer angles come from g_body - a_body:
    phi' = (atan2(gy - ay, gz - az) + T*p - phi_cf)/T and theta' = (atan2(-(gx - ax), gz - az) +
    T*q - theta_cf)/T, from a zero filter state (1e-13: the rotations and atan2 round)."""
    p = SensorParams(angles_from_plant=True, cf_specific_force=True)
    s = Sensor(p)
    s.set_inputs(ACCEL + RATES + ANGLES)
    dx = s.derivatives(0.0, list(s.x), list(s.d), s.u)
    R = R_WB(*ANGLES).T
    gx, gy, gz = R @ np.array([0.0, 0.0, p.g])
    ax, ay, az = R @ np.array(ACCEL)
    T = p.cf_T
    want_phi = (math.atan2(gy - ay, gz - az) + T * RATES[0]) / T
    want_th = (math.atan2(-(gx - ax), gz - az) + T * RATES[1]) / T
    assert dx[9:11] == pytest.approx([want_phi, want_th], rel=1e-13)


def test_noise_sample_held_between_instants() -> None:
    """Noise drawn every noise_period and held (Simulink's Random Number): with a 4 ms period
    and 1 ms steps the six channels at rest are constant on [4m, 4m + 4) ms and change at each
    instant, where the output already holds the instant's sample (exact: the same drawn
    numbers are returned, nothing is computed between the instants)."""
    from quadsim.components.sensor import record_at_rest

    out = record_at_rest(Sensor(SensorParams(noise=True, noise_period=4e-3, seed=3)), 0.02)
    for m in range(5):
        block = out[4 * m:4 * m + 4]
        np.testing.assert_array_equal(block, np.repeat(block[:1], 4, axis=0))
        if m:
            assert (block[0] != out[4 * m - 1]).all()  # a new sample at t = 4m ms
