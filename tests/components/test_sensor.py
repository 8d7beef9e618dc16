"""IMU (thesis sections 3.1 and 3.3, the Sensors models): bias procedure, exact noise cancellation,
rotations, lag, complementary filter, noise sample-and-hold timing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.components.frames import R_WB, Rx, Ry, Rz
from quadsim.components.noise import NoiseGenerator
from quadsim.components.sensor import (BIAS_NAMES, CHANNEL_SEEDS, S_CFPHI, Sensor, SensorParams,
                               bias_procedure, record_at_rest, world_to_body)

G = 9.81
H = 1e-3
N = 50001                     # samples of the 50 s run at 1 ms, t = 0 included (the Sensors models)
SIGMA = 0.01                  # noise std (variance 1e-4)
BAND = 5 * SIGMA / math.sqrt(N)   # 2.2e-4, the bias procedure's reference bound
AT_REST = (0.0, 0.0, G, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _noise(channel: int, n: int = N, seed: int = 0) -> np.ndarray:
    """The noise sequence of a channel (0..5), regenerated from its seed."""
    g = NoiseGenerator(CHANNEL_SEEDS[channel] + seed)
    return np.array([SIGMA * g.normal() for _ in range(n)])


@pytest.fixture(scope="module")
def biased() -> tuple[dict, np.ndarray]:
    """The bias procedure's estimates and the biased run's samples (same model, same seeds)."""
    est = bias_procedure()
    samples = record_at_rest(Sensor(SensorParams(rotation=2, noise=True, lag=True,
                                                 Gyro_bias=0.6, Accel_bias=1.0)), 50.0)
    return est, samples


def test_spec_10_5_bias_estimates(biased) -> None:
    """Biased run: gyro biases 0.6 and accel X/Y 1.0 within 5 sigma/sqrt(N); Z_dot_dot_bias =
    1 + 9.81*(1 - S/N), S = 1/(1 - exp(-0.2)), = 10.80892 within the same band."""
    est, samples = biased
    assert samples.shape == (N, 6)
    np.testing.assert_allclose(samples.mean(axis=0), [est[k] for k in BIAS_NAMES], rtol=0,
                               atol=1e-15)  # the procedure is this average
    for name in ("Phi_dot_bias", "Theta_dot_bias", "Psi_dot_bias"):
        assert abs(est[name] - 0.6) < BAND, name
    for name in ("X_dot_dot_bias", "Y_dot_dot_bias"):
        assert abs(est[name] - 1.0) < BAND, name
    S = 1.0 / (1.0 - math.exp(-0.2))
    z_expected = 1.0 + G * (1.0 - S / N)
    assert z_expected == pytest.approx(10.80892, abs=5e-6)  # the reference value, rounded
    assert abs(est["Z_dot_dot_bias"] - z_expected) < BAND


def test_bias_estimates_minus_regenerated_noise_are_deterministic(biased) -> None:
    """Removing the channel's own noise mean leaves the deterministic part: 0.6, 1.0 (rounding,
    1e-12) and 1 + 9.81*(1 - S/N) (RK4's lag at h*200 = 0.2 deviates from exp(-0.2 k) by
    < 1e-5 per sample over ~50 samples: < 1e-7 on the mean)."""
    est, _ = biased
    for j, name in enumerate(BIAS_NAMES):
        det = est[name] - _noise(j).mean()
        if j == 2:
            S = 1.0 / (1.0 - math.exp(-0.2))
            assert det == pytest.approx(1.0 + G * (1.0 - S / N), abs=1e-7)
        else:
            assert det == pytest.approx(0.6 if j >= 3 else 1.0, abs=1e-12), name


def test_spec_10_5_unbiased_run_cancels_exactly(biased) -> None:
    """Un-biased run (W-1, subtract) with the same seeds: each sample is the biased sample minus
    the constant terms; means 0 and -9.81 for Z as wired; std 0.01."""
    est, raw = biased
    p = SensorParams(rotation=1, noise=True, lag=True, Gyro_bias=0.6, Accel_bias=1.0,
                     subtract=True, **est)
    ub = record_at_rest(Sensor(p), 50.0)
    shift = np.array([est[k] for k in BIAS_NAMES]) + np.array([0, 0, G, 0, 0, 0])
    # same noise and lag samples, one subtraction each: float rounding of ~10 (1e-13)
    np.testing.assert_allclose(ub, raw - shift, rtol=0, atol=1e-13)
    means = ub.mean(axis=0)
    # exact cancellation up to summation rounding over 50001 samples
    np.testing.assert_allclose(means, [0, 0, -G, 0, 0, 0], rtol=0, atol=1e-10)
    # sample std of N normal draws: sigma*(1 +- 5/sqrt(2N)) (the Z channel also carries the
    # lag's start-up transient, so it is not pure noise and is left out)
    std = ub[:, [0, 1, 3, 4, 5]].std(axis=0)
    assert np.all(np.abs(std - SIGMA) < 5 * SIGMA / math.sqrt(2 * N)), std


def test_fix_gravity_reads_plus_g() -> None:
    """Gravity fix: the un-biased Z channel reads +9.81 at rest (any run length: the cancellation is
    exact, rounding only, 1e-10)."""
    est = bias_procedure(duration=2.0)
    p = SensorParams(rotation=1, noise=True, lag=True, Gyro_bias=0.6, Accel_bias=1.0,
                     subtract=True, fix_gravity=True, **est)
    ub = record_at_rest(Sensor(p), 2.0)
    np.testing.assert_allclose(ub.mean(axis=0), [0, 0, G, 0, 0, 0], rtol=0, atol=1e-10)


def test_rotations() -> None:
    """W-1, W-2, W-3 agree at zero angles; W-1 is the inverse of R_WB; W-2 and W-3 per the Sensors
    and vectorized models."""
    a = (0.3, -1.2, 9.0)
    for r in (1, 2, 3):
        s = Sensor(SensorParams(rotation=r, angles_from_plant=True))
        s.set_inputs(a + (0.0,) * 6)
        assert s.current_output()[:3] == a
    ang = (0.3, -0.4, 2.0)
    v = np.array(a)
    outs = {}
    for r in (1, 2, 3):
        s = Sensor(SensorParams(rotation=r, angles_from_plant=True))
        s.set_inputs(a + (0.0, 0.0, 0.0) + ang)
        outs[r] = np.array(s.current_output()[:3])
    M = Rx(ang[0]) @ Ry(ang[1]) @ Rz(ang[2])
    # 3x3 products of O(10) numbers: 1e-14 absolute
    np.testing.assert_allclose(R_WB(*ang) @ outs[1], v, atol=1e-14)
    np.testing.assert_allclose(M @ outs[2], v, atol=1e-14)
    np.testing.assert_allclose(M.T @ outs[3], v, atol=1e-14)
    # the scalar W-1 path equals the frames matrix
    np.testing.assert_allclose(world_to_body(1, *ang, a), R_WB(*ang).T @ v, atol=1e-14)
    with pytest.raises(ValueError):
        world_to_body(4, *ang, a)


def test_imu_angles_integrate_true_rates() -> None:
    """IMU angles are integrals of the rates (phi, theta wrapped): after 1 s at 0.2 rad/s roll,
    the accelerometer sees R_WB(0.2, 0, 0)^T a."""
    s = Sensor()
    a = (0.0, 0.0, G)
    s.set_inputs(a + (0.2, 0.0, 0.0, 0.0, 0.0, 0.0))
    for k in range(1000):
        s.step(k * H, H)
    assert s.x[0] == pytest.approx(0.2, rel=1e-12)  # RK4 exact for a constant rate
    np.testing.assert_allclose(s.current_output()[:3], R_WB(0.2, 0, 0).T @ np.array(a),
                               atol=1e-12)


def test_lag_step_response() -> None:
    """200/(s+200): accel 1 - exp(-200 t), gyro 0.5*(1 - exp(-200 t)). RK4 at h*200 = 0.2 has a
    per-step factor within 3e-6 of exp(-0.2): error < 1e-5."""
    s = Sensor(SensorParams(lag=True, angles_from_plant=True))
    s.set_inputs((1.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0))
    for k in range(60):
        t = k * H
        y = s.current_output()
        assert y[0] == pytest.approx(1.0 - math.exp(-200.0 * t), abs=1e-5), k
        assert y[3] == pytest.approx(0.5 * (1.0 - math.exp(-200.0 * t)), abs=1e-5), k
        s.step(t, H)


def test_complementary_filter_static_tilt() -> None:
    """Static tilt, rates 0: the filter converges to angle_acc, as (1 - exp(-t/T)); a state at
    angle_acc stays there. RK4 at h/T = 5e-4: error ~ 1e-15 per step, 1e-9 covers 1e4 steps."""
    phi, th = 0.1, 0.15
    s = Sensor(SensorParams(angles_from_plant=True))
    s.set_inputs((0.0, 0.0, G, 0.0, 0.0, 0.0, phi, th, 0.3))
    phi_acc = phi                                          # atan2(g s_phi c_th, g c_phi c_th)
    th_acc = math.atan(math.tan(th) / math.cos(phi))       # atan2(g s_th, g c_phi c_th)
    n = 10000
    for k in range(n):
        s.step(k * H, H)
    y = s.current_output()
    f = 1.0 - math.exp(-n * H / 2.0)
    assert y[7] == pytest.approx(phi_acc * f, rel=1e-9)
    assert y[8] == pytest.approx(th_acc * f, rel=1e-9)
    # steady state exactly: start on angle_acc
    s.reset()  # also resets the inputs to their start values
    s.set_inputs((0.0, 0.0, G, 0.0, 0.0, 0.0, phi, th, 0.3))
    s.x[S_CFPHI], s.x[S_CFPHI + 1] = phi_acc, th_acc
    for k in range(100):
        s.step(k * H, H)
    assert s.x[S_CFPHI] == pytest.approx(phi_acc, abs=1e-15)
    assert s.x[S_CFPHI + 1] == pytest.approx(th_acc, abs=1e-15)


def test_complementary_filter_rate_step() -> None:
    """angle_acc = 0 and a rate step: angle = T*rate*(1 - exp(-t/T)) (3.3), same tolerance."""
    s = Sensor(SensorParams(angles_from_plant=True))
    s.set_inputs((0.0, 0.0, G, 0.1, -0.05, 0.0, 0.0, 0.0, 0.0))
    n = 3000
    for k in range(n):
        s.step(k * H, H)
    f = 2.0 * (1.0 - math.exp(-n * H / 2.0))
    y = s.current_output()
    assert y[7] == pytest.approx(0.1 * f, rel=1e-9)
    assert y[8] == pytest.approx(-0.05 * f, rel=1e-9)


def test_cf_specific_force_in_hover() -> None:
    """Hover (world acceleration 0): the accelerometer reads 0, but with cf_specific_force the
    filter sees the body-frame gravity, so phi_acc = phi exactly."""
    s = Sensor(SensorParams(angles_from_plant=True, cf_specific_force=True))
    s.set_inputs((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2, 0.0, 0.0))
    s.x[S_CFPHI] = 0.2
    s.step(0.0, H)
    assert s.x[S_CFPHI] == pytest.approx(0.2, abs=1e-15)


def test_noise_sample_and_hold_timing() -> None:
    """Output at t = k ms carries sample k of the channel's generator; the integrals over
    [t_k, t_k+1) see sample k (x_sensor = n_0 h^2/2 after one step: RK4 exact)."""
    seed = 5
    s = Sensor(SensorParams(noise=True, seed=seed))
    s.set_inputs((0.0,) * 9)
    n = 20
    ys = []
    for k in range(n):
        ys.append(s.current_output())
        s.step(k * H, H)
        if k == 0:
            n0 = ys[0][0]
            assert s.x[12] == pytest.approx(n0 * H * H / 2.0, rel=1e-12)  # x_sensor
    ys = np.array(ys)
    for j in range(6):
        np.testing.assert_array_equal(ys[:, j], _noise(j, n, seed))
    # z_ddot_ned passes the plant's z_ddot through (0 here), not the noisy accel_z
    assert np.all(ys[:, 6] == 0.0)


def test_state_save_restore_repeats_noise() -> None:
    """get_state/set_state deep-copies the generators: the same samples follow."""
    s = Sensor(SensorParams(noise=True, lag=True))
    s.set_inputs(AT_REST)
    for k in range(5):
        s.step(k * H, H)
    saved = s.get_state()
    a = []
    for k in range(5, 10):
        s.step(k * H, H)
        a.append(s.current_output())
    s.set_state(saved)
    b = []
    for k in range(5, 10):
        s.step(k * H, H)
        b.append(s.current_output())
    assert a == b


def test_sensor_position_and_z_switch() -> None:
    """x_sensor = a t^2/2 for a constant accel (RK4 exact); z_pass_through off gives accel_z."""
    s = Sensor(SensorParams(z_pass_through=False, angles_from_plant=True))
    s.set_inputs((0.4, -0.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.2, 0.0))
    for k in range(500):
        s.step(k * H, H)
    y = s.current_output()
    a_b = R_WB(0.0, 0.2, 0.0).T @ np.array([0.4, -0.2, 1.5])
    assert y[9] == pytest.approx(0.5 * a_b[0] * 0.25, rel=1e-12)
    assert y[10] == pytest.approx(0.5 * a_b[1] * 0.25, rel=1e-12)
    assert y[6] == y[2] == pytest.approx(a_b[2], rel=1e-14)
