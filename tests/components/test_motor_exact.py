"""Motor exact linear stepping (``MotorParams.exact_linear``, components/motor.py docstring)
against the RK4 reference path, on an input sequence like the closed loop's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.components.motor import (LOOP_OPEN, REGIME_FIXED_V, REGIME_INTERIOR, SUPPLY_FIXED, Motor,
                              MotorParams, lti_matrices)

H = 1e-3              # s, communication step
SEED = 20171101       # the random command sequence
HOVER = 2500.0        # rad/s, hover speed of the closed loop (measured, X_config)
V_BATT = 10.7         # V, battery voltage in hover (measured)
I_AVAIL = 84.0        # A, PD*Amps (thesis section 2.5.2)
N_STEPS = 600         # 0.6 s


def _sequence(rng: np.random.Generator) -> list[tuple[float, float, float, float]]:
    """Piecewise-constant inputs per 1 ms: a random walk around hover (the controller's
    1 ms updates: median 0.06, 90th percentile 2.7, largest 11 rad/s in the closed loop),
    +-600 rad/s jumps every 100 ms (voltage clamps at 0 and at v_batt, coasting at i = 0), a
    current-limit window."""
    out = []
    wc = HOVER
    for k in range(N_STEPS):
        wc += rng.normal(0.0, 5.0 if rng.random() < 0.1 else 0.2)
        if k % 100 == 50:
            wc += 600.0 if (k // 100) % 2 else -600.0
        i_avail = 2.0 if 300 <= k < 330 else I_AVAIL
        out.append((wc, V_BATT + rng.normal(0.0, 0.01), i_avail, 0.0))
    return out


def _run(p: MotorParams, inputs) -> np.ndarray:
    m = Motor(p)
    rows = []
    for k, u in enumerate(inputs):
        m.set_inputs(u)
        m.step(k * H, H)
        rows.append(m.current_output())
    return np.array(rows)


def test_exact_agrees_with_rk4_on_closed_loop_like_inputs(exact_steps) -> None:
    inputs = _sequence(np.random.default_rng(SEED))
    used = exact_steps(("whole", "substep", "coast"))
    exact = _run(MotorParams(), inputs)
    rk4 = _run(MotorParams(exact_linear=False), inputs)
    fine = _run(MotorParams(exact_linear=False, h_int=5e-6), inputs)
    # every exact path is exercised: whole 1 ms steps, exact sub-steps and coasting
    assert used["whole"] > N_STEPS // 3 and used["substep"] > 0 and used["coast"] > 0
    d_exact = np.max(np.abs(exact - rk4), axis=0)
    d_rk4 = np.max(np.abs(rk4 - fine), axis=0)
    # measured (seeded): omega 8.7e-4 rad/s (3e-7 of 3100 rad/s), current 1.1e-3 A; RK4's
    # own error against h_int = 5e-6 s is 0.25 rad/s and 0.32 A, ~300x larger: the exact
    # path moves the result by far less than the RK4 truncation error it removes
    assert d_exact[0] < 5e-3 and d_exact[1] < 5e-3
    assert np.all(d_exact[:2] < 0.02 * d_rk4[:2])


@pytest.mark.parametrize("regime", [REGIME_INTERIOR, REGIME_FIXED_V])
def test_exact_step_is_the_linear_solution(regime: int, exact_steps) -> None:
    # one whole 1 ms step inside a linear region equals expm of the thesis section 2.4.3 matrices
    import scipy.linalg

    p = MotorParams(loop=LOOP_OPEN, supply=SUPPLY_FIXED) if regime == REGIME_FIXED_V \
        else MotorParams()
    m = Motor(p)
    u = (HOVER, V_BATT, I_AVAIL, 6.0)
    A, B = lti_matrices(p, regime)
    v = np.array([HOVER, 6.0])
    x_ss = np.zeros(3)
    x_ss[:2] = -np.linalg.solve(A[:2, :2], B[:2, :] @ v)  # Ki_w = 0: e_int stays 0
    x0 = x_ss + np.array([0.05, -1.0, 0.0])  # a small step away: stays in the region
    m.x = list(x0)
    m.set_inputs(u)
    used = exact_steps(("whole",))
    m.step(0.0, H)
    assert used["whole"] == 1  # the one whole step, not sub-steps or RK4
    M = np.zeros((5, 5))
    M[:3, :3], M[:3, 3:] = A, B
    E = scipy.linalg.expm(M * H)
    ref = E[:3, :3] @ x0 + E[:3, 3:] @ v
    # the same expm, applied as x_ss + Phi (x - x_ss): rounding level
    assert m.x == pytest.approx(list(ref), rel=1e-12, abs=1e-12)
    assert math.isfinite(m.current_output()[2])


@pytest.mark.parametrize("health", [0.6, 0.3])
def test_weak_drive_exact_agrees_with_rk4(health: float, exact_steps) -> None:
    """A weak drive (health < 1) is the nominal motor with Kp_w, Ki_w, v_max and the
    commanded voltages scaled by health, so it steps exactly too (its own matrices). On the
    closed-loop-like inputs: the exact path, RK4 at h_int and RK4 at a tenth of it (the
    reference). Measured: at health 0.6 the exact result is 4e-4 rad/s from RK4's, whose own
    error is 0.037 rad/s (made at the clamp switches, RK4 on both paths); at 0.3 (no clamp
    switches) it is 1e-7 rad/s from the reference, RK4 2e-6."""
    inputs = [u + (health,) for u in _sequence(np.random.default_rng(SEED))]
    weak = exact_steps(("whole", "substep"), keep=lambda lin: lin.kp != 1.0)
    exact = _run(MotorParams(), inputs)
    rk4 = _run(MotorParams(exact_linear=False), inputs)
    fine = _run(MotorParams(exact_linear=False, h_int=5e-6), inputs)
    assert weak["whole"] + weak["substep"] > N_STEPS // 3
    d_exact = np.max(np.abs(exact - rk4), axis=0)
    d_rk4 = np.max(np.abs(rk4 - fine), axis=0)
    d_fine = np.max(np.abs(exact - fine), axis=0)
    # never further from the fine reference than RK4 at h_int (1 % slack), and either almost
    # RK4's result (the error is made at the clamp switches, where both take RK4 sub-steps)
    # or far closer to the reference (where the linear stretches dominate)
    assert np.all(d_fine[:2] <= 1.01 * d_rk4[:2])
    assert np.all(np.minimum(d_exact, d_fine)[:2] < 0.1 * d_rk4[:2])


@pytest.mark.parametrize("ki", [0.0, 0.1])
def test_whole_step_is_taken_only_where_the_regime_holds(ki: float) -> None:
    """The contract of the exact whole step (_Linear.whole): when it returns a state, that is
    the linear solution of its regime at the step's end (to 1e-9 relative: one expm against
    another), and along the whole step that regime holds (sampled at 200 instants of the exact
    solution): current above 0 and below the clamp, speed above 0, and the loop voltage
    between 0 and the battery's (interior) or at or above the battery's (the voltage pinned
    there). 4000 seeded states around the steady state of random commands (800 to 6000 rad/s:
    both regimes), the current limit between 1 and 3 times the steady current (the clamp
    within reach), deviations of 1e-6 to 1e-2 of the steady state (the check's ellipsoid is
    tight: the closed loop's 1 ms command changes are a few rad/s); with Ki_w = 0.1 V/rad (the
    thesis's PI) the integral state moves too. Both outcomes must occur in each regime that
    has a whole step: a check that never accepted, or accepted everything, is not tested."""
    import scipy.linalg

    from quadsim.components.motor import _linear_of

    p = MotorParams(Ki_w=ki)
    lin = _linear_of(p)
    rng = np.random.default_rng(11)
    counts = {r: [0, 0] for r in (REGIME_INTERIOR, REGIME_FIXED_V)}  # accepted, rejected
    AB = {r: lti_matrices(p, r) for r in counts}
    E = {}
    for r, (A, B) in AB.items():
        M = np.zeros((5, 5))
        M[:3, :3], M[:3, 3:] = A, B
        E[r] = scipy.linalg.expm(M * (H / 200))  # the exact solution 200 times along the step
    for _ in range(4000):
        wc = rng.uniform(800.0, 6000.0)
        A, B = AB[REGIME_INTERIOR]
        v_int = np.array([wc, 0.0])
        if ki:
            x_ss = -np.linalg.solve(A, B @ v_int)  # w = w_cmd, the integral holds the voltage
        else:
            x_ss = np.zeros(3)
            x_ss[:2] = -np.linalg.solve(A[:2, :2], B[:2, :] @ v_int)
        if p.Kp_w * (wc - x_ss[1]) + ki * x_ss[2] >= V_BATT:  # the voltage pinned at V_batt
            A, B = AB[REGIME_FIXED_V]
            x_ss[:2] = -np.linalg.solve(A[:2, :2], B[:2, :] @ np.array([wc, V_BATT]))
        scale = rng.choice([1e-6, 1e-5, 1e-4, 1e-3, 1e-2])
        x0 = x_ss * (1.0 + scale * rng.uniform(-1.0, 1.0, 3))
        if ki == 0.0:
            x0[2] = 0.0
        u = (wc, V_BATT, x_ss[0] * rng.uniform(1.0, 3.0), 0.0)
        regime, vf, _ = lin.regime(x0, u)
        if x0[0] <= 0.0 or x0[1] <= 0.0 or regime < 0 or lin.ellipsoids[regime] is None:
            continue
        got = lin.whole(list(x0), u, H)
        counts[regime][got is None] += 1
        if got is None:
            continue
        z = np.concatenate([x0, [wc, vf]])
        path = []
        for _ in range(200):
            z = E[regime] @ z
            path.append(z[:3])
        path = np.array(path)
        np.testing.assert_allclose(got, path[-1], rtol=1e-9, atol=1e-9)
        i, w, e = path.T
        vc = p.Kp_w * (wc - w) + ki * e
        assert (i > 0.0).all() and (i < u[2]).all() and (w > 0.0).all()
        if regime == REGIME_INTERIOR:
            assert (vc > 0.0).all() and (vc < V_BATT).all()
        else:
            assert (vc >= V_BATT).all()
    for regime, (accepted, rejected) in counts.items():
        if lin.ellipsoids[regime] is not None:
            assert accepted > 100 and rejected > 100, (regime, counts)
