"""Mixer (thesis eqs. 2.8-2.11), its inverse (thesis chapter 4), round trip, derived constants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.components import mixer, parameters as P

SEED = 1748
B, D, L = P.B_THRUST, P.D_DRAG, P.ARM


def test_mixer_constants_spec_2_2() -> None:
    c_t, c_pq, c_y = mixer.mixer_constants(B, D, L)
    # the derived constants are quoted to 4 significant digits for 4b and 4d, 6 for the roll/pitch
    # constant
    assert c_t == pytest.approx(4.576e-8, rel=1e-12)
    assert c_pq == pytest.approx(7.44216e-9, rel=5e-7)
    assert c_y == pytest.approx(3.976e-9, rel=1e-12)


def test_mix_x_basic_cases_spec_10_1() -> None:
    # the Roll case of Basic_Simulink_Model: U1 = 0.28601144, U2 = 8.08946e-6 (printed digits)
    U1, U2, U3, U4, Wr = mixer.mix(B, D, 0.1, 2500.1, 2500.0, 2500.0, 2500.1)
    assert U1 == pytest.approx(0.28601144, rel=1e-8)
    assert U2 == pytest.approx(8.08946e-6, rel=1e-6)
    assert U3 == 0.0 and U4 == 0.0 and Wr == 0.0
    # Yaw case: U1 = 0.2888743, U4 = 2.49743e-4, Wr = 50 (printed digits)
    U1, U2, U3, U4, Wr = mixer.mix(B, D, 0.1, 2525.0, 2500.0, 2525.0, 2500.0)
    assert U1 == pytest.approx(0.2888743, rel=1e-7)
    assert U4 == pytest.approx(2.49743e-4, rel=1e-5)
    assert Wr == 50.0 and U2 == 0.0 and U3 == 0.0


def test_mix_saturates_negative_speeds() -> None:
    # OC-A: wi_s = max(wi, 0), and Wr uses the saturated speeds
    assert mixer.mix(B, D, L, -100.0, 0.0, 0.0, 0.0) == (0.0, 0.0, 0.0, 0.0, 0.0)
    U = mixer.mix(B, D, L, 1000.0, -5.0, 0.0, 0.0)
    assert U[4] == 1000.0
    assert U[0] == pytest.approx(B * 1e6, rel=1e-15)


def test_mix_plus_configuration() -> None:
    w = (1000.0, 1100.0, 1200.0, 1300.0)
    U1, U2, U3, U4, Wr = mixer.mix(B, D, L, *w, config=mixer.CONFIG_PLUS)
    s = [v * v for v in w]
    # closed forms of thesis eq. 2.4-2.7 (Optimal_PID); same arithmetic, rounding only
    assert U1 == pytest.approx(B * sum(s), rel=1e-15)
    assert U2 == pytest.approx(B * (s[3] - s[1]), rel=1e-15)
    assert U3 == pytest.approx(B * (s[0] - s[2]), rel=1e-15)
    assert U4 == pytest.approx(D * (-s[0] + s[1] - s[2] + s[3]), rel=1e-15)
    assert Wr == pytest.approx(-200.0, rel=1e-15)
    with pytest.raises(ValueError):
        mixer.mix(B, D, L, *w, config=7)


def test_flip_roll_pitch() -> None:
    U = mixer.mix(B, D, L, 1000.0, 1100.0, 1200.0, 1300.0)
    F = mixer.flip_roll_pitch(U)
    assert F == (U[0], -U[1], -U[2], U[3], U[4])
    # OC-C written out (thesis eqs. 2.8-2.11): U2 = b sin(pi/4)(-w1^2 + w2^2 + w3^2 - w4^2)
    s = [1e6, 1.21e6, 1.44e6, 1.69e6]
    assert F[1] == pytest.approx(B * mixer.SIN_45 * (-s[0] + s[1] + s[2] - s[3]), rel=1e-12)
    assert F[2] == pytest.approx(B * mixer.SIN_45 * (-s[0] - s[1] + s[2] + s[3]), rel=1e-12)


def test_signed_sqrt() -> None:
    assert mixer.signed_sqrt(4.0) == 2.0
    assert mixer.signed_sqrt(-9.0) == -3.0
    assert mixer.signed_sqrt(0.0) == 0.0


def test_round_trip_spec_10_8() -> None:
    rng = np.random.default_rng(SEED)
    c_t, c_pq, c_y = mixer.mixer_constants(B, D, L)
    checked = 0
    for _ in range(2000):
        T = rng.uniform(0.0, 1.2e7)               # (rad/s)^2 per rotor
        P_, Q_, Y_ = rng.uniform(-0.3, 0.3, 3) * T  # keeps most squares >= 0
        if min(T + P_ + Q_ + Y_, T - P_ + Q_ - Y_, T - P_ - Q_ + Y_, T + P_ - Q_ - Y_) < 0:
            continue
        u_phi, u_th, u_psi = P_ * c_pq, Q_ * c_pq, Y_ * c_y
        w = mixer.invert(B, D, L, T, u_phi, u_th, u_psi)
        U1, U2, U3, U4, _ = mixer.mix(B, D, L, *w)
        scale = 4 * B * T
        # 1e-12 relative to the thrust: sqrt then square loses a few ulp per rotor;
        # differences of squares are bounded by the sum, hence the common scale
        assert abs(U1 - scale) <= 1e-12 * scale
        assert abs(L * U2 - u_phi) <= 1e-12 * scale * L
        assert abs(L * U3 - u_th) <= 1e-12 * scale * L
        assert abs(U4 - u_psi) <= 1e-12 * 4 * D * T
        checked += 1
    assert checked > 1000  # the filter kept most samples


def test_invert_negative_square_gives_negative_command() -> None:
    # thesis chapter 4: a negative Omega^2 demand gives a negative speed command
    c_t, c_pq, c_y = mixer.mixer_constants(B, D, L)
    w = mixer.invert(B, D, L, 0.0, c_pq * 100.0, 0.0, 0.0)
    np.testing.assert_allclose(w, (10.0, -10.0, -10.0, 10.0), rtol=1e-15)
    # the hover command: T = m*g/(4b) gives sqrt(T) = 2491.2434 rad/s (derived from the thesis
    # scripts)
    T = P.M_AS_WIRED * P.G / c_t
    assert mixer.invert(B, D, L, T, 0.0, 0.0, 0.0)[0] == pytest.approx(2491.2434, abs=5e-5)
    assert math.isclose(mixer.mix(B, D, L, *mixer.invert(B, D, L, T, 0, 0, 0))[0],
                        0.284, rel_tol=1e-14)
