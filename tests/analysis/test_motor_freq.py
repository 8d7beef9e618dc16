"""Motor frequency analysis (thesis section 2.4, Motor_Dynamics.slx)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from quadsim.analysis import motor_freq as M
from quadsim.components import parameters as P


def _poles(G):
    return np.sort_complex(np.asarray(control.poles(G)))


@pytest.mark.parametrize("Kt, num, den1, den2, poles", [
    (P.KT, 3.35306e7, 1003.72, 89218.3, (-905.15, -98.57)),
    (M.KT_LOG, 3.11076e7, 1003.72, 83039.7, (-912.74, -90.98)),
])
def test_ode_transfer_function(Kt, num, den1, den2, poles):
    G = M.ode_tf(M.motor_params(Kt))
    # the reference transfer function (thesis section 2.4.2) is quoted to 6 significant digits: 1e-5
    # relative
    assert G.num[0][0][-1] == pytest.approx(num, rel=1e-5)
    np.testing.assert_allclose(G.den[0][0], [1.0, den1, den2], rtol=1e-5)
    # poles quoted to 0.01 rad/s
    np.testing.assert_allclose(_poles(G).real, poles, atol=0.01)


def test_dc_gains():
    # the motor's exact DC gains, quoted to 6 digits
    assert float(M.ode_tf(M.motor_params(P.KT)).dcgain()) == pytest.approx(375.826, abs=1e-3)
    assert float(M.ode_tf(M.motor_params(M.KT_LOG)).dcgain()) == pytest.approx(374.611, abs=1e-3)


def test_tf1_gains():
    T1 = M.tf1()
    # the gains are quoted to 0.01 dB (tf1 of MotorDynamics.m, thesis section 2.4.2)
    assert M.gain_db(T1, 1.0) == pytest.approx(51.47, abs=0.01)
    assert M.gain_db(T1, 100.0) == pytest.approx(47.98, abs=0.01)
    assert M.gain_db(T1, 1000.0) == pytest.approx(27.19, abs=0.01)
    # tf1 of MotorDynamics.m: DC gain 374.64, poles -90.948 and -913.05 (quoted digits)
    assert float(T1.dcgain()) == pytest.approx(374.64, abs=0.01)
    np.testing.assert_allclose(_poles(T1).real, [-913.05, -90.948], atol=0.01)
    # crossover at 5540 rad/s (tf1), quoted to 3 digits
    _, _, _, wcp = control.margin(T1)
    assert wcp == pytest.approx(5540.0, rel=1e-3)


def test_closed_loop_poles():
    Gc = M.closed_loop(M.ode_tf(M.motor_params(P.KT)))
    p = _poles(Gc)
    # the closed speed loop: -501.86 +- j5776.5, quoted to 0.01 and 0.1 rad/s
    np.testing.assert_allclose(p.real, [-501.86, -501.86], atol=0.01)
    np.testing.assert_allclose(np.sort(p.imag), [-5776.5, 5776.5], atol=0.1)


def test_step_data_matches_spec_10_2():
    t, u, y = M.step_data(M.motor_params(M.KT_LOG), duration=0.2)
    # the motor's reference step points, checked there to 1e-4 relative
    for time, w in ((5e-3, 111.03), (10e-3, 207.10), (20e-3, 307.17), (50e-3, 370.21),
                    (0.2, 374.611)):
        assert y[int(round(time / M.TS_ARX))] == pytest.approx(w, rel=1e-4), time
    assert y[0] == 0.0 and np.all(u == 1.0)


@pytest.mark.parametrize("Kt", [P.KT, M.KT_LOG])
def test_arx_identification(Kt):
    p = M.motor_params(Kt)
    G = M.ode_tf(p)
    ident = M.identify_step(p)
    Gi = ident.continuous
    # noise-free data: the least squares reproduces the DC gain (measured 1e-11 relative)
    assert float(Gi.dcgain()) == pytest.approx(float(G.dcgain()), rel=1e-8)
    pi, pg = _poles(Gi).real, _poles(G).real
    # the slow pole is matched to 1e-6 (measured); the fast one carries the structural bias of
    # nb = 1 (an exact ZOH model needs two numerator terms): 6.8e-4 measured, independent of the
    # motor's internal step h_int (1e-4 .. 1e-5 s give the same to 1e-6); 2e-3 allowed
    assert pi[1] == pytest.approx(pg[1], rel=1e-5)
    assert pi[0] == pytest.approx(pg[0], rel=2e-3)


def test_tustin_round_trip():
    # c2d(tustin) then the inverse Tustin gives back a continuous system (floating point only)
    G = control.tf([2.0, 3.0], [1.0, 5.0, 6.0])
    Gd = control.c2d(G, 0.01, method="tustin")
    Gb = M.tustin_to_continuous(Gd.num[0][0], Gd.den[0][0], 0.01)
    w = np.array([0.1, 1.0, 10.0, 100.0])
    np.testing.assert_allclose(np.asarray(Gb(1j * w)), np.asarray(G(1j * w)), rtol=1e-9)


def test_plots(tmp_path):
    files = M.plot_all(tmp_path)
    # Figs 2.41 (step), 2.42/2.43 (open loop), 2.47 (closed loop, Bode and pole-zero)
    assert len(files) == 5 and all(f.stat().st_size > 1000 for f in files)
