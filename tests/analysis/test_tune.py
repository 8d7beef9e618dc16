"""Optimal PI-D (Optimal_PID) on the 1-D altitude case: the reference optima."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.analysis import tune as T
from quadsim.components import parameters as P

# the reference optima: (Q, R) -> (optimum [Kp, Ki, Kd], J(optimum)), quoted to 4 decimals / 3
# decimals
SPEC_10_6 = {
    (1.0, 10.0): ([0.6003, 0.6642, 0.1963], 44.607),
    (1.0, 1.0): ([1.2841, 1.1809, 0.2749], 6.439),
    (2.0, 1.0): ([1.6999, 1.4039, 0.3162], 8.080),
}


def test_cost_at_start_point():
    # the reference quotes J(x0) = 46.608 (3 decimals); the model is deterministic
    assert T.cost_1d(T.X0, 1.0, 10.0) == pytest.approx(46.608, abs=5e-4)


def test_cost_formula():
    # trapz with unit spacing: constant f over N samples gives 0.01*f*(N-1), exact in floats
    e = np.full(T.N_SAMPLES, 2.0)
    u = np.full(T.N_SAMPLES, -0.5)
    expected = 0.01 * (1.0 * 4.0 + 10.0 * 0.25) * (T.N_SAMPLES - 1)
    assert T.cost(e, u, 1.0, 10.0) == pytest.approx(expected, rel=1e-12)


def test_free_fall_and_ground_limit():
    # zero gains: no thrust, Z stays 0 on the ground while the altitude never goes positive
    t, z, u = T.altitude_1d((0.0, 0.0, 0.0), n=101)
    assert np.all(z == 0.0) and np.all(u == 0.0)
    # pure P with Kp = 1: at t = 0 the acceleration is g - 1/m, so Z(h) = 0.5*a*h^2
    # (RK4 is exact for a constant acceleration; Kp*Z changes u by O(h^2): 1e-3 relative)
    _, z, _ = T.altitude_1d((1.0, 0.0, 0.0), n=2)
    a0 = P.G - 1.0 / P.M_AS_WIRED
    assert z[1] == pytest.approx(0.5 * a0 * T.DT**2, rel=1e-3)


def test_simplex_like_fminsearch():
    s = T.fminsearch_simplex([1.0, 0.0, 2.0])
    # exact: 5 % on non-zero coordinates, 0.00025 on a zero one
    np.testing.assert_array_equal(s, [[1, 0, 2], [1.05, 0, 2], [1, 0.00025, 2], [1, 0, 2.1]])


@pytest.mark.slow
@pytest.mark.parametrize("qr", list(SPEC_10_6))
def test_optimum_matches_spec(qr):
    x_spec, j_spec = SPEC_10_6[qr]
    res = T.tune_altitude(*qr)
    assert res.success
    # the same algorithm and model as the reference optima: gains agree to their 4 quoted decimals
    np.testing.assert_allclose(res.x, x_spec, atol=1e-4, err_msg=str(qr))
    assert res.fun == pytest.approx(j_spec, abs=1e-3)
    # the optimum is no worse than the start point
    assert res.fun <= res.fun0


def test_closed_loop_variant_uses_simulate():
    calls = []

    def fake_simulate(scenario, *, overrides, in_process):
        calls.append((scenario, dict(overrides), in_process))
        gains = [overrides[name] for name in T.DEFAULT_GAIN_NAMES]
        t, z, u = T.altitude_1d(gains)
        out = np.zeros(t.size, dtype=[("time", float), ("plant.z", float),
                                      ("pilot.z_ref", float), ("controller.thrust_cmd", float)])
        out["time"], out["plant.z"], out["pilot.z_ref"] = t, z, T.Z_REF
        out["controller.thrust_cmd"] = u
        return out

    j = T.closed_loop_cost([1.0, 1.0, 1.0], 1.0, 10.0, simulate=fake_simulate)
    # the same samples through the structured-array path: bit-identical cost
    assert j == T.cost_1d(T.X0, 1.0, 10.0)
    assert calls == [("optimal_pid", dict(zip(T.DEFAULT_GAIN_NAMES, T.X0)), True)]
    # no simulate: defaults to the 1-D model
    assert T.closed_loop_cost(T.X0, 1.0, 10.0) == j


def test_tune_generic_quadratic():
    # any cost: a quadratic bowl has its minimum at (0.3, -0.2); Nelder-Mead with TolX 1e-4
    res = T.tune(lambda x: (x[0] - 0.3) ** 2 + (x[1] + 0.2) ** 2 + 1.0, [1.0, 1.0])
    np.testing.assert_allclose(res.x, [0.3, -0.2], atol=1e-3)
    assert res.fun == pytest.approx(1.0, abs=1e-6)


def test_plot_response(tmp_path):
    res = T.TuneResult(np.array([0.6, 0.66, 0.2]), 44.6, np.array(T.X0), 46.6, 1, 1, True)
    files = T.plot_response({(1.0, 10.0): res}, tmp_path)
    assert len(files) == 1 and files[0].stat().st_size > 1000


def test_negative_trial_gains_cost_infinity_without_a_run():
    """Nelder-Mead may step below zero; the controller refuses negative gains, so such a
    trial point is infeasible (+inf) and no co-simulation is started for it."""
    def must_not_run(*args, **kwargs):
        raise AssertionError("simulate called for an infeasible point")

    assert T.closed_loop_cost([0.6, -1e-3, 0.2], 1.0, 10.0, simulate=must_not_run) == math.inf
