"""Hover linearisation against the plant's own derivatives, and the loop transfer functions."""

from __future__ import annotations

import control
import numpy as np
import pytest

from quadsim.analysis import linear as L
from quadsim.components import parameters as P
from quadsim.components.plant import Plant, PlantParams


def _f(plant, x, u):
    return np.array(plant.derivatives(0.0, list(x), [], tuple(u)))


@pytest.mark.parametrize("params", [PlantParams(), PlantParams(Ax=0.1, Ay=0.1, Az=0.1, l=0.1)])
def test_jacobian_matches_analytic(params):
    plant = Plant(params)
    A, B, B_U = L.state_space(params)
    wh = L.hover_speed(params)
    x0 = np.zeros(12)
    x0[2] = L.HOVER_Z
    u0 = np.full(4, wh)
    # hover is an equilibrium (the basic plants' reference values: to 1e-12)
    np.testing.assert_allclose(_f(plant, x0, u0), 0.0, atol=1e-12)
    eps = 1e-6
    J = np.column_stack([(_f(plant, x0 + eps * e, u0) - _f(plant, x0 - eps * e, u0)) / (2 * eps)
                         for e in np.eye(12)])
    du = eps * wh
    Ju = np.column_stack([(_f(plant, x0, u0 + du * e) - _f(plant, x0, u0 - du * e)) / (2 * du)
                          for e in np.eye(4)])
    # central differences: truncation O(eps^2) of second derivatives ~1e2 and rounding
    # 1e-16/eps: 1e-8 absolute on entries of size up to 10 (measured 2e-12)
    np.testing.assert_allclose(J, A, atol=1e-8)
    np.testing.assert_allclose(Ju, B, atol=1e-8 * np.abs(B).max())


def test_analytic_entries():
    A, B, B_U = L.state_space()
    # closed forms of the module docstring, exact in floats
    assert A[3, 7] == -P.G and A[4, 6] == P.G
    assert B_U[5, 0] == -1.0 / P.M_AS_WIRED
    assert B_U[9, 1] == P.ARM / P.IXX
    # B = B_U @ dU/dw; the total-thrust derivative is 2*b*w_h per rotor
    np.testing.assert_allclose(B[5], -2 * P.B_THRUST * L.hover_speed() / P.M_AS_WIRED
                               * np.ones(4), rtol=1e-14)
    # derived from the thesis scripts: w_h = 2491.2434 rad/s (quoted to 1e-4)
    assert L.hover_speed() == pytest.approx(2491.2434, abs=1e-4)


def test_loop_closed_forms():
    lp = L.loops()
    # altitude closed-loop characteristic polynomial m s^3 + Kd s^2 + Kp s + Ki (exact algebra);
    # its roots compared with the minreal'd closed loop to 1e-9 relative
    char = np.roots([P.M_AS_WIRED, 2.0, 5.8, 0.5])
    np.testing.assert_allclose(np.sort_complex(control.poles(lp["altitude"].closed)),
                               np.sort_complex(char), rtol=1e-9)
    # roll: Ixx s^3 + Kd s^2 + Kp s + Ki with (2, 2, 0.1) of thesis chapter 4
    char = np.roots([P.IXX, 0.1, 2.0, 2.0])
    np.testing.assert_allclose(np.sort_complex(control.poles(lp["roll"].closed)),
                               np.sort_complex(char), rtol=1e-9)
    # yaw rate: Izz s^2 + Kp s + Ki with (0.1, 0.1)
    char = np.roots([P.IZZ, 0.1, 0.1])
    np.testing.assert_allclose(np.sort_complex(control.poles(lp["yaw_rate"].closed)),
                               np.sort_complex(char), rtol=1e-9)
    # integral action: unit DC gain of every closed loop (exact up to rounding)
    for name, loop in lp.items():
        assert float(loop.closed.dcgain()) == pytest.approx(1.0, rel=1e-9), name


def test_margins():
    gm, pm, _, wcp = L.margins(L.loops()["roll"])
    # |L(j wcp)| = 1 at the gain crossover (definition; solver tolerance 1e-6)
    assert abs(complex(L.loops()["roll"].loop(1j * wcp))) == pytest.approx(1.0, rel=1e-6)
    # measured 41.74 deg; 0.01 deg is the printed precision
    assert pm == pytest.approx(41.74, abs=0.01)


def test_plots(tmp_path):
    files = L.plot_all(tmp_path)
    assert len(files) == 4 and all(f.stat().st_size > 1000 for f in files)


@pytest.mark.parametrize("name", ["altitude", "roll"])
def test_gain_range_bounds_stability(name):
    """The reported lower gain factor is where the closed loop loses stability: 1 % above it
    every closed-loop pole is in the left half plane, 1 % below it one is not."""
    import control

    lp = L.loops()[name]
    low, high = L.gain_range(lp)
    assert 0.0 < low < 1.0 and high == float("inf")

    def stable(k):
        return bool(np.all(np.real(control.poles(control.feedback(k * lp.loop, 1))) < 0))

    assert stable(1.0) and stable(1.01 * low) and stable(100.0)
    assert not stable(0.99 * low)


def test_bode_phase_starts_on_the_integrators_branch():
    """-90 deg per pole at the origin at low frequency (the principal value would read +90
    for three integrators); arctan closed form of 1/(s^3 (s + 1)) at 1e-3 rad/s."""
    import control

    from quadsim.analysis.motor_freq import _phase_deg

    sys = control.tf([1.0], [1.0, 1.0, 0.0, 0.0, 0.0])
    w = np.array([1e-3, 1.0, 1e3])
    H = np.asarray(control.frequency_response(sys, w).complex).ravel()
    expected = -270.0 - np.degrees(np.arctan(w))
    np.testing.assert_allclose(_phase_deg(sys, H), expected, atol=1e-9)
