"""Wind: the plant's drag in a steady wind (closed form), the 1-cosine gusts, and the Dryden
turbulence's variance, autocorrelation and spectrum against MIL-F-8785C."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
import scipy.linalg

from quadsim.components.plant import Plant, PlantParams
from quadsim.components.wind import (FOOT, GUST_RAMP, KNOT, Wind, WindParams, discrete_filters,
                                     dryden_autocorrelation, dryden_low_altitude, dryden_psd,
                                     gust_profile)

H = 1e-3


# ---- the plant in a steady wind ---------------------------------------------------------------
def test_drag_only_response_to_a_steady_wind_is_the_closed_form() -> None:
    """Hover thrust at zero angles (the thrust has no horizontal part: sin 0 = 0 exactly and
    U1/m = g to rounding), linear drag k on every axis (Z with Az), a steady wind W switched on
    at t = 0 from rest: each velocity obeys v' = -(k/m)(v - W_j), so

        v_j(t) = W_j (1 - exp(-c t)),   p_j(t) = W_j (t - (1 - exp(-c t))/c),   c = k/m.

    Tolerance: RK4 at h = 1 ms multiplies by the degree-4 Taylor polynomial of exp(-c h), whose
    error is below (c h)^5/120 per step; over n = t/h steps the velocity error is below
    t*c^5*h^4/120*|W| (2e-11 m/s here), the position error below t times that; plus the rounding
    of U1/m - g (1e-15 m/s2, times t^2/2) and 1e-12 for the sums of 2000 steps."""
    k = 0.1
    p = PlantParams(Ax=k, Ay=k, Az=k, drag_z_uses_Az=True)
    w_h = math.sqrt(p.m * p.g / (4.0 * p.b))  # U1 = m*g kgf as wired, so U1/m = g
    wind = (3.0, -2.0, -0.5)  # north, east, an updraft (Z up: the vehicle leaves the ground)
    m = Plant(p)
    m.set_inputs((w_h,) * 4 + wind)
    t_end = 2.0
    n = int(round(t_end / H))
    for j in range(n):
        m.step(j * H, H)
    c = k / p.m
    t = n * H
    e = math.exp(-c * t)
    bound_v = t * c ** 5 * H ** 4 / 120.0 * 3.0 + 1e-15 * t + 1e-12
    for axis, w in zip(range(3), wind):
        v = m.x[3 + axis]
        pos = m.x[axis]
        assert v == pytest.approx(w * (1.0 - e), abs=bound_v), axis
        assert pos == pytest.approx(w * (t - (1.0 - e) / c), abs=bound_v * t + 1e-12), axis
    assert m.x[6:] == [0.0] * 6  # no moment: the attitude stays exactly level


def test_wind_enters_only_through_the_drag() -> None:
    """The accelerations (instantaneous) change by exactly -(A_j/m)*(-W_j) with a wind W; with
    zero drag coefficients (the thesis's) the wind changes nothing; a zero wind is the
    4-input call to the bit."""
    p = PlantParams(Ax=0.2, Ay=0.3, accel_output=1)
    m = Plant(p)
    x = [0.0, 0.0, -1.0, 0.4, -0.3, 0.2, 0.05, -0.02, 0.1, 0.0, 0.0, 0.0]
    rotors = (2500.0, 2480.0, 2510.0, 2490.0)
    still = m.derivatives(0.0, list(x), [], rotors)
    zero = m.derivatives(0.0, list(x), [], rotors + (0.0, 0.0, 0.0))
    assert zero == still
    windy = m.derivatives(0.0, list(x), [], rotors + (1.0, 2.0, -0.5))
    for j, (a, w) in enumerate(zip((p.Ax, p.Ay, p.Ay), (1.0, 2.0, -0.5))):
        assert windy[3 + j] - still[3 + j] == pytest.approx(a / p.m * w, rel=1e-12)
    assert windy[:3] + windy[6:] == still[:3] + still[6:]
    thesis = Plant()
    assert (thesis.derivatives(0.0, list(x), [], rotors + (5.0, 5.0, 5.0))
            == thesis.derivatives(0.0, list(x), [], rotors))


# ---- gusts -----------------------------------------------------------------------------------
def _wind_series(params: WindParams, t_end: float, h: float = H) -> tuple[np.ndarray, np.ndarray]:
    """(times, outputs) after each step of ``h`` (the times the model evaluated at)."""
    w = Wind(params)
    n = int(round(t_end / h))
    out = [w.current_output()]
    times = [w.t]
    for j in range(n):
        w.step(j * h, h)
        out.append(w.current_output())
        times.append(w.t)
    return np.array(times), np.array(out)


def test_gust_is_the_one_minus_cosine_pulse_per_axis() -> None:
    """Each axis: 0 before its start and after start + length (exactly), the peak amplitude
    at the middle (exactly: cos(pi) = -1), (A/2)(1 - cos(2 pi s/L)) in between (to 2 ulp of
    the amplitude), symmetric about the middle; the steady wind adds exactly."""
    params = WindParams(gust=True, gust_start_x=0.5, gust_length_x=1.0, gust_amplitude_x=4.0,
                        gust_start_y=1.0, gust_length_y=0.5, gust_amplitude_y=-2.0,
                        gust_start_z=0.25, gust_length_z=2.0, gust_amplitude_z=1.0)
    t, y = _wind_series(params, 3.0)
    for j, (t0, L, A) in enumerate(((0.5, 1.0, 4.0), (1.0, 0.5, -2.0), (0.25, 2.0, 1.0))):
        s = t - t0
        inside = (s >= 0.0) & (s <= L)
        assert np.all(y[~inside, j] == 0.0)
        expected = A * (1.0 - np.cos(2.0 * np.pi * s[inside] / L)) / 2.0
        np.testing.assert_allclose(y[inside, j], expected, rtol=0, atol=4.5e-16 * abs(A))
        assert gust_profile(L / 2.0, A, L, 0) == A
    # symmetric: y(t0 + s) = y(t0 + L - s) on the grid (x: t0 = 0.5, L = 1, 1 ms grid)
    k0, kL = 500, 1500
    np.testing.assert_allclose(y[k0:kL + 1, 0], y[k0:kL + 1, 0][::-1], atol=1e-14)
    steady = WindParams(**{**params.__dict__, "steady": True, "steady_x": 1.5,
                           "steady_y": -0.5, "steady_z": 0.25})
    _, y2 = _wind_series(steady, 3.0)
    np.testing.assert_array_equal(y2, y + np.array([1.5, -0.5, 0.25]))


def test_mil_f_8785c_gust_ramps_and_holds() -> None:
    """gust_shape = 1: (A/2)(1 - cos(pi s/L)) over the length, then the amplitude, held."""
    params = WindParams(gust=True, gust_shape=GUST_RAMP, gust_start_x=1.0, gust_length_x=2.0,
                        gust_amplitude_x=3.0)
    t, y = _wind_series(params, 5.0)
    s = t - 1.0
    assert np.all(y[s < 0.0, 0] == 0.0)
    assert np.all(y[s > 2.0, 0] == 3.0)
    ramp = (s >= 0.0) & (s <= 2.0)
    np.testing.assert_allclose(y[ramp, 0], 3.0 * (1.0 - np.cos(np.pi * s[ramp] / 2.0)) / 2.0,
                               rtol=0, atol=1.5e-15)
    assert np.all(y[:, 1:] == 0.0)  # the other axes' amplitudes are 0


def test_defaults_are_still_air() -> None:
    t, y = _wind_series(WindParams(), 1.0)
    assert np.all(y == 0.0)


# ---- Dryden turbulence -----------------------------------------------------------------------
def test_low_altitude_scales_and_intensities() -> None:
    """MIL-F-8785C at 100 ft, W20 = 30 kt: L_u = 100/(0.177 + 0.0823)^1.2 = 505.2 ft,
    sigma_w = 3 kt, sigma_u = 3/(0.2593)^0.4 kt; below 10 ft the 10 ft values."""
    L_u, L_v, L_w, s_u, s_v, s_w = dryden_low_altitude(100.0 * FOOT, 30.0 * KNOT)
    c = 0.177 + 0.000823 * 100.0
    assert L_u / FOOT == pytest.approx(100.0 / c ** 1.2, rel=1e-14)
    assert L_u / FOOT == pytest.approx(505.2, abs=0.1)
    assert (L_v, L_w) == (L_u, pytest.approx(100.0 * FOOT, rel=1e-15))
    assert s_w == pytest.approx(3.0 * KNOT, rel=1e-15)
    assert s_u == s_v == pytest.approx(3.0 * KNOT / c ** 0.4, rel=1e-14)
    assert dryden_low_altitude(1.0, 7.0) == dryden_low_altitude(10.0 * FOOT, 7.0)


@pytest.mark.parametrize("T_over_tau", [1e-4, 0.02, 0.3, 0.5, 0.7, 3.0])
def test_sampled_filters_are_exact(T_over_tau: float) -> None:
    """The sampled second-order filter is expm of the continuous one (unit-variance state
    coordinates), and Phi Phi^T + G G^T = I (the stationary variance is kept exactly); the
    first-order one has a^2 + b^2 = 1."""
    tau = 0.8
    T = T_over_tau * tau
    a, b, fv, _ = discrete_filters(T, tau, tau, tau)
    assert a == pytest.approx(math.exp(-T_over_tau), rel=1e-15)
    assert a * a + b * b == pytest.approx(1.0, abs=2e-16)
    Phi = np.array([[fv[0], fv[1]], [fv[2], fv[3]]])
    G = np.array([[fv[4], 0.0], [fv[5], fv[6]]])
    A = np.array([[0.0, 1.0], [-1.0 / tau ** 2, -2.0 / tau]])  # companion form of 1/(1+tau s)^2
    S = np.diag([tau ** 1.5 / 2.0, tau ** 0.5 / 2.0])  # stationary standard deviations
    np.testing.assert_allclose(Phi, scipy.linalg.expm(np.linalg.solve(S, A @ S) * T),
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(Phi @ Phi.T + G @ G.T, np.eye(2), rtol=0, atol=4e-16)


# run-length choices of the statistical tests: a short tau keeps the run at a few seconds
TURB = dict(turbulence=True, turbulence_altitude=10.0 * FOOT, wind_speed_20ft=30.0 * KNOT,
            turbulence_airspeed=20.0, turbulence_period=0.01, seed=3,
            turbulence_heading=0.0)
T_SEG = 100.0    # s per segment: 87 tau_u, 660 tau_w (the segments are nearly independent)
N_SEG = 120      # segments
T_RUN = T_SEG * N_SEG  # s of turbulence (1.2e6 samples, about 5 s to generate)


@pytest.fixture(scope="module")
def turbulence_run() -> tuple[Wind, np.ndarray]:
    """The turbulence sampled at its own period (heading 0: x = u, y = v, z = w)."""
    params = WindParams(**TURB)
    w = Wind(params)
    T = params.turbulence_period
    n = int(round(T_RUN / T))
    y = np.empty((n, 3))
    step, out = w.step, w.current_output
    for j in range(n):
        y[j] = out()
        step(j * T, T)
    return w, y


def _segments_stderr(x: np.ndarray, n_seg: int) -> float:
    return float(np.std(x, ddof=1) / math.sqrt(n_seg))


@pytest.mark.slow
def test_turbulence_variance_and_autocorrelation(turbulence_run) -> None:
    """Sample variance and the autocorrelation at lags 0.1 tau .. 2 tau against MIL-F-8785C
    (R_u = s^2 exp(-r/tau), R_v = R_w = s^2 exp(-r/tau)(1 - r/(2 tau))), with the
    statistical tolerance of the run length: the run is cut into 120 segments of 100 s (87 tau_u,
    660 tau_w: nearly independent), each gives an estimate, and the mean must lie within 4.5
    standard errors of the segment scatter (a 7e-6 chance per check of failing by chance with a
    correct model; 15 checks). The standard error of a variance is sigma^2*sqrt(2 tau/T_run)
    (1.4 % for u, 0.5 % for w); it is checked below 2.5 % of sigma^2, so the test has power: a
    5 % intensity error (10 % in variance) is 7 standard errors off."""
    w, y = turbulence_run
    n_seg = N_SEG
    seg = y.reshape(n_seg, -1, 3)
    T = w.p.turbulence_period
    for j, axis in enumerate("uvw"):
        sigma, tau = w.sigmas[j], w.taus[j]
        var_seg = np.mean(seg[:, :, j] ** 2, axis=1)  # zero mean by construction
        se = _segments_stderr(var_seg, n_seg)
        assert se < 0.025 * sigma ** 2, axis
        assert abs(var_seg.mean() - sigma ** 2) < 4.5 * se, (axis, var_seg.mean(), sigma ** 2)
        for frac in (0.1, 0.5, 1.0, 2.0):
            lag = int(round(frac * tau / T))
            r_seg = np.mean(seg[:, lag:, j] * seg[:, :-lag or None, j], axis=1) if lag else \
                var_seg
            expected = float(dryden_autocorrelation(lag * T, sigma, tau, axis))
            se = _segments_stderr(r_seg, n_seg)
            assert abs(r_seg.mean() - expected) < 4.5 * se + 1e-12, (axis, frac)


@pytest.mark.slow
def test_turbulence_spectrum_is_the_dryden_spectrum(turbulence_run) -> None:
    """Band-averaged periodograms (Hann window, 120 segments of 100 s) against the one-sided
    Dryden spectrum 2*pi*Phi(2*pi*f) (per Hz) in bands from 0.1 Hz to 5 Hz. Aliasing (the
    samples are exact at T = 10 ms, so their spectrum is the Dryden one folded at 50 Hz) and
    the window's leakage stay below 1 % there, as the expected windowed periodogram of the
    Dryden autocorrelation shows (computed here exactly from R(kT)); the statistics: each band
    estimate is a mean of 120 independent segment values, compared within 4.5 of their standard
    errors (the relative error of a band of M bins over K segments is about 1/sqrt(K*M/2) with
    the Hann window's overlap of neighbouring bins: 4 % for the lowest band), and the standard
    errors are checked below 6 % of the value."""
    w, y = turbulence_run
    T = w.p.turbulence_period
    n_seg = N_SEG
    seg = y.reshape(n_seg, -1, 3)
    N = seg.shape[1]
    win = np.hanning(N)
    norm = T / np.sum(win ** 2)  # one-sided PSD per Hz: 2 * T |X|^2 / sum(w^2)
    f = np.fft.rfftfreq(N, T)
    bands = [(0.1, 0.2), (0.2, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 5.0)]
    # the window's autocorrelation, for the expected periodogram sum_k R(kT) c_w(k) e^{-iwkT}
    cw = np.correlate(win, win, mode="full")[N - 1:]
    lags = np.arange(N) * T
    for j, axis in enumerate("uvw"):
        sigma, tau = w.sigmas[j], w.taus[j]
        spec = 2.0 * norm * np.abs(np.fft.rfft(seg[:, :, j] * win, axis=1)) ** 2
        r = dryden_autocorrelation(lags, sigma, tau, axis) * cw
        for lo, hi in bands:
            sel = (f >= lo) & (f < hi)
            band_seg = spec[:, sel].mean(axis=1)
            theory = float(np.mean(2.0 * np.pi * dryden_psd(2.0 * np.pi * f[sel], sigma, tau,
                                                            axis)))
            # expected windowed periodogram: 2*norm*(R0*cw0 + 2 sum_{k>0} R_k cw_k cos(w k T))
            wk = 2.0 * np.pi * f[sel]
            expected = float(np.mean(2.0 * norm * (r[0] + 2.0 * np.cos(np.outer(wk, lags[1:]))
                                                   @ r[1:])))
            assert expected == pytest.approx(theory, rel=0.01), (axis, lo)
            se = _segments_stderr(band_seg, n_seg)
            assert se < 0.06 * theory, (axis, lo, se / theory)
            assert abs(band_seg.mean() - theory) < 4.5 * se + 0.01 * theory, (axis, lo)


def test_turbulence_axes_follow_the_heading_and_the_seed() -> None:
    """Heading 90 degrees puts u east and v south (x = -v, y = u); the same seed gives the same
    numbers, another seed others; the sample period is kept whatever the step."""
    base = WindParams(**TURB)
    turned = WindParams(**{**TURB, "turbulence_heading": math.pi / 2.0})
    _, y0 = _wind_series(base, 2.0)
    _, y1 = _wind_series(turned, 2.0)
    np.testing.assert_allclose(y1[:, 0], -y0[:, 1], atol=1e-15)
    np.testing.assert_allclose(y1[:, 1], y0[:, 0], atol=1e-15)
    np.testing.assert_array_equal(y1[:, 2], y0[:, 2])
    _, y2 = _wind_series(WindParams(**{**TURB, "seed": 4}), 2.0)
    assert not np.any(y2[:, 0] == y0[:, 0])
    # 1 ms steps and 50 ms steps see the same samples at the common instants
    _, y50 = _wind_series(base, 2.0, h=0.05)
    np.testing.assert_array_equal(y50, y0[::50])
    # held between samples: 10 equal values per 10 ms sample (t = 0 .. 9 ms are sample 0)
    assert np.all(y0[1:10] == y0[0]) and not np.all(y0[10] == y0[0])


def test_turbulence_state_save_and_restore() -> None:
    """get_state/set_state (the FMU's get/setFMUstate) continue with the same numbers."""
    w = Wind(WindParams(**TURB))
    for j in range(300):
        w.step(j * H, H)
    saved = w.get_state()
    first = []
    for j in range(300, 600):
        w.step(j * H, H)
        first.append(w.current_output())
    w.set_state(saved)
    again = []
    for j in range(300, 600):
        w.step(j * H, H)
        again.append(w.current_output())
    assert first == again


def test_turbulence_draws_come_from_the_projects_generator() -> None:
    """The five normals per sample are the project's generator's (components/noise.py, the
    same bits in C), in the documented order: the stationary initial states are the first
    five draws of NoiseGenerator(seed) and the next sample's innovations the following five."""
    from quadsim.components.noise import NoiseGenerator
    from quadsim.components.wind import D_CUR, D_NEXT, N_Z

    p = WindParams(**TURB)
    w = Wind(p)
    ref = NoiseGenerator(p.seed).normals(2 * N_Z)
    z0 = ref[:N_Z]
    assert list(w.d[D_CUR:D_CUR + N_Z]) == z0
    a_u, b_u, fv, fw = discrete_filters(p.turbulence_period, *w.taus)
    n = ref[N_Z:]
    assert w.d[D_NEXT] == a_u * z0[0] + b_u * n[0]
    assert w.d[D_NEXT + 1] == fv[0] * z0[1] + fv[1] * z0[2] + fv[4] * n[1]
    assert w.d[D_NEXT + 2] == fv[2] * z0[1] + fv[3] * z0[2] + (fv[5] * n[1] + fv[6] * n[2])
    assert w.d[D_NEXT + 3] == fw[0] * z0[3] + fw[1] * z0[4] + fw[4] * n[3]
    assert w.d[D_NEXT + 4] == fw[2] * z0[3] + fw[3] * z0[4] + (fw[5] * n[3] + fw[6] * n[4])


def test_lateral_and_vertical_filters_are_the_dryden_forms() -> None:
    """v and w come out of MIL-F-8785C's (1 + sqrt(3) tau s)/(1 + tau s)^2, not of the
    all-pass twin (1 - sqrt(3) tau s)/(1 + tau s)^2, which has the same spectrum (so the
    statistical tests cannot tell them apart): from the unit state z = (1, 0) with no
    innovations, z1 = x/sd(x), z2 = x'/sd(x') of the companion form (x(0) = sd(x), x'(0) = 0),
    the free response is x = sd(x) e^(-t/tau) (1 + t/tau), x' = -sd(x) t/tau^2 e^(-t/tau), and
    the output sigma (0.5 z1 + (sqrt(3)/2) z2) = sigma e^(-t/tau) (0.5 (1 + t/tau) - (sqrt(3)/2)
    t/tau). Tolerance 1e-13 relative to sigma: 60 exact sampled steps of about 1e-16 each."""
    w = Wind(WindParams(**TURB))
    w._draw = lambda: [0.0] * 5  # no innovations: the filters' own dynamics
    T = w.p.turbulence_period
    for axis, first in (("v", 1), ("w", 3)):
        j = "uvw".index(axis)
        sigma, tau = w.sigmas[j], w.taus[j]
        z = [0.0] * 5
        z[first] = 1.0
        for k in range(1, 61):
            z = w._advance(z)
            t = k * T
            want = sigma * math.exp(-t / tau) * (0.5 * (1.0 + t / tau)
                                                 - 0.5 * math.sqrt(3.0) * t / tau)
            assert w.turbulence_uvw(z)[j] == pytest.approx(want, rel=0, abs=1e-13 * sigma), (
                axis, k)


# ---- impossible turbulence parameters ------------------------------------------------------
# (period s, airspeed m/s, altitude m, turbulence on): the sampled filters need exp(2 T/tau),
# which overflows a double beyond T/tau = 354.89 (math.expm1 raised OverflowError in reset, the
# turbulence on or off); tau = L/V is smallest for w (L_w = h < L_v below 1000 ft)
OVERLONG = [(10.0, 1000.0, 0.0, False), (10.0, 1000.0, 0.0, True), (1e6, KNOT * 15.0, 0.0, False),
            (1e300, 0.01, 304.8, True), (4000.0, 100.0, 304.8, False), (1.17, 1000.0, 0.0, True)]


@pytest.mark.parametrize("T, V, h, on", OVERLONG)
def test_an_overlong_turbulence_period_is_a_parameter_error(T, V, h, on) -> None:
    from quadsim.components.units import ParameterError
    from quadsim.components.wind import R_MAX

    params = WindParams(turbulence_period=T, turbulence_airspeed=V, turbulence_altitude=h,
                        turbulence=on)
    with pytest.raises(ParameterError) as info:
        Wind(params)
    text = str(info.value)
    assert text.startswith(f"wind: parameter turbulence_period = {T!r} s is too long for "
                           f"turbulence_airspeed = {V!r} m/s at turbulence_altitude = {h!r} m")
    _, L_v, L_w, _, _, _ = dryden_low_altitude(h, params.wind_speed_20ft)
    tau = min(L_v, L_w) / V
    assert f"more than the {R_MAX!r}" in text and f"<= {R_MAX * tau!r} s" in text
    assert T / tau > R_MAX


def test_the_refusal_bound_lies_below_the_overflow() -> None:
    """R_MAX = 350 < 354.89, where exp(2r) leaves the doubles; at R_MAX the filters are finite
    and keep the stationary variance: Phi Phi^T + G G^T = I to 1e-12 (each entry is e^-r
    times O(r): rounding of ~1e-16 relative)."""
    from quadsim.components.wind import R_MAX

    math.expm1(2.0 * R_MAX)  # finite
    with pytest.raises(OverflowError):
        math.expm1(2.0 * 354.9)
    for T_over_tau in (R_MAX, 3.3e-9):  # the largest allowed, the smallest the ranges allow
        _, _, fv, _ = discrete_filters(T_over_tau, 1.0, 1.0, 1.0)
        p11, p12, p21, p22, g11, g21, g22 = fv
        Phi = np.array([[p11, p12], [p21, p22]])
        G = np.array([[g11, 0.0], [g21, g22]])
        np.testing.assert_allclose(Phi @ Phi.T + G @ G.T, np.eye(2), rtol=0, atol=1e-12)


def test_the_ranges_keep_every_time_constant_computable() -> None:
    """Within the declared ranges the smallest T/tau is T_min V_min / L_max = 1e-4 * 0.01 /
    304.8 = 3.3e-9, far above where f(r) ~ 4r^3/3 would underflow to 0 (r ~ 1e-103): the
    other end needs no refusal of its own."""
    f = {f.name: f.metadata for f in dataclasses.fields(WindParams)}
    r_min = (f["turbulence_period"]["min"] * f["turbulence_airspeed"]["min"]
             / (1000.0 * FOOT))
    assert r_min == pytest.approx(3.28e-9, rel=1e-2)
    Wind(WindParams(turbulence_period=f["turbulence_period"]["min"],
                    turbulence_airspeed=f["turbulence_airspeed"]["min"],
                    turbulence_altitude=1000.0 * FOOT, turbulence=True))


@pytest.mark.parametrize("changes, needle", [
    ({"turbulence_airspeed": 0.0}, "turbulence_airspeed = 0.0 must be > 0"),   # was 1/0
    ({"turbulence_period": 1e6}, "turbulence_period = 1000000.0 s is too long"),  # was overflow
    ({"turbulence_airspeed": math.nan}, "turbulence_airspeed = nan is not a finite number"),
])
def test_reset_checks_parameters_replaced_since_construction(changes, needle) -> None:
    """``Wind.reset`` on a ``p`` replaced after construction: a ParameterError naming the
    parameter (before: ZeroDivisionError for a zero airspeed, OverflowError for a long
    period), and nothing of the old state is lost before it."""
    from quadsim.components.units import ParameterError

    wind = Wind(WindParams(turbulence=True))
    wind.reset(0.0)
    filters = wind._filters
    wind.p = dataclasses.replace(wind.p, **changes)
    with pytest.raises(ParameterError, match=re.escape(needle)):
        wind.reset(0.0)
    assert wind._filters == filters
