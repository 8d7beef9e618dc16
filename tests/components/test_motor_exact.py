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


def _equilibrium(p: MotorParams, regime: int, v: np.ndarray) -> np.ndarray:
    """x_ss of ``regime`` under the inputs v = (w_cmd, V): with the integral (Ki_w > 0, speed
    loop) the 3x3 solve (w = w_cmd, the integral holding the voltage); else the (i, w) block's,
    e_int = 0."""
    A, B = lti_matrices(p, regime)
    if p.Ki_w and regime == REGIME_INTERIOR:
        return -np.linalg.solve(A, B @ v)
    return np.concatenate([-np.linalg.solve(A[:2, :2], B[:2, :] @ v), [0.0]])


def _transition(p: MotorParams, regime: int, t: float) -> np.ndarray:
    """expm of the regime's augmented system over t: (x, u) -> (x(t), u), inputs held."""
    import scipy.linalg

    A, B = lti_matrices(p, regime)
    M = np.zeros((5, 5))
    M[:3, :3], M[:3, 3:] = A, B
    return scipy.linalg.expm(M * t)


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
    p = MotorParams(loop=LOOP_OPEN, supply=SUPPLY_FIXED) if regime == REGIME_FIXED_V \
        else MotorParams()
    m = Motor(p)
    u = (HOVER, V_BATT, I_AVAIL, 6.0)
    v = np.array([HOVER, 6.0])
    x_ss = _equilibrium(p, regime, v)  # Ki_w = 0: e_int stays 0
    x0 = x_ss + np.array([0.05, -1.0, 0.0])  # a small step away: stays in the region
    m.x = list(x0)
    m.set_inputs(u)
    used = exact_steps(("whole",))
    m.step(0.0, H)
    assert used["whole"] == 1  # the one whole step, not sub-steps or RK4
    E = _transition(p, regime, H)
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
    from quadsim.components.motor import _linear_of

    p = MotorParams(Ki_w=ki)
    lin = _linear_of(p)
    rng = np.random.default_rng(11)
    counts = {r: [0, 0] for r in (REGIME_INTERIOR, REGIME_FIXED_V)}  # accepted, rejected
    # the exact solution 200 times along the step
    E = {r: _transition(p, r, H / 200) for r in counts}
    for _ in range(4000):
        wc = rng.uniform(800.0, 6000.0)
        x_ss = _equilibrium(p, REGIME_INTERIOR, np.array([wc, 0.0]))
        if p.Kp_w * (wc - x_ss[1]) + ki * x_ss[2] >= V_BATT:  # the voltage pinned at V_batt
            x_ss[:2] = _equilibrium(p, REGIME_FIXED_V, np.array([wc, V_BATT]))[:2]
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


def test_exact_substep_with_the_integral_at_the_pinned_voltage() -> None:
    """With Ki_w = 0.1 V/rad (the thesis's PI) and the voltage pinned at the battery's, the
    exact sub-step (_Linear.substep) is the linear solution of that regime, the integral state
    included (e_int' = w_cmd - w while the speed lags the command), to 1e-9 relative against
    expm; and a state well inside the regime (the loop voltage tens of volts above the
    battery's, the integral adding to it) is accepted, one that leaves it within the sub-step
    is not."""
    from quadsim.components.motor import _linear_of

    p = MotorParams(Ki_w=0.1)
    lin = _linear_of(p)
    hs = 1e-4
    E = _transition(p, REGIME_FIXED_V, hs)
    wc = 4500.0
    x_ss = _equilibrium(p, REGIME_FIXED_V, np.array([wc, V_BATT]))
    u = (wc, V_BATT, I_AVAIL, 0.0)
    for e0 in (50.0, 200.0):  # the integral's share of the loop voltage: 5 V, 20 V
        x0 = x_ss + np.array([0.01, -2.0, e0])
        assert lin.regime(list(x0), u)[0] == REGIME_FIXED_V
        got = lin.substep(list(x0), u, hs)
        assert got is not None
        ref = E[:3] @ np.concatenate([x0, [wc, V_BATT]])
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=0.0)
        assert got[2] > x0[2]  # the integral grows: the speed is below the command
    # the integral holding the voltage at its limit: Kp_w (w_cmd - w) is 3 V below the
    # battery's and Ki_w e_int = 5 V lifts it 2 V above: pinned, and accepted
    x2 = np.array([x_ss[0], x_ss[1], 50.0])
    u2 = (x_ss[1] + (V_BATT - 3.0) / p.Kp_w, V_BATT, I_AVAIL, 0.0)
    assert lin.regime(list(x2), u2)[0] == REGIME_FIXED_V
    got = lin.substep(list(x2), u2, hs)
    assert got is not None
    np.testing.assert_allclose(got, E[:3] @ np.concatenate([x2, [u2[0], V_BATT]]), rtol=1e-9)
    # a command 5 rad/s above the pinned steady speed: the loop voltage starts 1 mV above the
    # battery's and falls as the rotor speeds up towards that speed, so the voltage comes off
    # its limit within the sub-step and the pinned regime's exact step is refused
    wc1 = x_ss[1] + 5.0
    x1 = np.array([x_ss[0], wc1 - V_BATT / p.Kp_w - 1e-3, 0.0])
    u1 = (wc1, V_BATT, I_AVAIL, 0.0)
    assert lin.regime(list(x1), u1)[0] == REGIME_FIXED_V
    z = E[:3] @ np.concatenate([x1, [wc1, V_BATT]])
    assert p.Kp_w * (wc1 - z[1]) + 0.1 * z[2] < V_BATT  # it does leave the regime
    assert lin.substep(list(x1), u1, hs) is None


def test_clamp_step_is_taken_only_where_the_clamp_holds() -> None:
    """The contract of the exact step on the current clamp (_Linear.clamped, the regime of a
    drained battery): when it returns a state, that is the closed form at the step's end (the
    rotor under the constant current i_avail: w = w_ss + (w0 - w_ss) exp(-b_m t/Jr); i the
    integral of (V - Kemf w - R i_avail)/L, V = Kp_w (w_cmd - w) between the limits or pinned at
    0 or at the battery's), to 1e-9 relative, and the state current stays above i_avail all
    along the step (evaluated at 2000 instants). 6000 seeded states, many just above the
    clamp with the current falling, so that it dips under i_avail within the step and comes
    back: those steps must be refused. Both outcomes must occur. Then 400 steps built to dip:
    the current falls under i_avail and comes back above it within the step, with the voltage
    pinned or between its limits: each must be refused; and beside each, one where the current
    falls all along but stays above i_avail: each must be taken."""
    from quadsim.components.motor import _linear_of

    p = MotorParams()
    lin = _linear_of(p)
    rng = np.random.default_rng(5)
    a = p.b_m / p.Jr
    ts = np.linspace(0.0, H, 2001)
    accepted = rejected = 0
    for _ in range(6000):
        ia = rng.uniform(0.0, 5.0)
        w0 = rng.uniform(0.0, 5000.0)
        wc = rng.uniform(0.0, 5000.0)
        v_batt = rng.choice([V_BATT, 30.0])
        i0 = ia + 10.0 ** rng.uniform(-7.0, 0.0)
        u = (wc, v_batt, ia, 0.0, 1.0)  # health 1
        got = lin.clamped([i0, w0, 0.0], u, H)
        if got is None:
            rejected += 1
            continue
        accepted += 1
        w_ss = p.Kt * ia / p.b_m
        w = w_ss + (w0 - w_ss) * np.exp(-a * ts)
        v = np.clip(p.Kp_w * (wc - w), 0.0, v_batt)
        di = (v - p.Kemf * w - p.R * ia) / p.L
        i = i0 + np.concatenate([[0.0], np.cumsum(0.5 * (di[1:] + di[:-1]) * np.diff(ts))])
        assert got[1] == pytest.approx(w[-1], rel=1e-9)
        # the trapezoid's error: (h^3/12) max|d3i/dt3| per interval, far below 1e-6 A here
        assert got[0] == pytest.approx(i[-1], rel=1e-9, abs=1e-6)
        assert (i[1:] > ia - 1e-9).all(), (ia, i.min(), i0, w0, wc)
    assert accepted > 1000 and rejected > 1000, (accepted, rejected)
    # the steps where the current falls and comes back: di/dt = (V - Kemf w - R i_avail)/L
    # rises as the rotor slows (w0 above w_ss), by D over the step; with di/dt(0) = -f*D
    # (0 < f < 1/2) the current dips under i_avail (it starts 1e-9 A above) and ends above it
    n_dips = n_falls = 0
    for _ in range(400):
        ia = rng.uniform(0.5, 5.0)
        w_ss = p.Kt * ia / p.b_m
        w0 = w_ss + rng.uniform(100.0, 3000.0)
        w1 = w_ss + (w0 - w_ss) * math.exp(-a * H)
        pinned = rng.random() < 0.5
        k = p.Kemf if pinned else p.Kemf + p.Kp_w  # the drop of di/dt * L per rad/s of w
        di0 = -rng.uniform(0.05, 0.45) * k * (w0 - w1) / p.L
        if pinned:  # V pinned at the battery's, the command far above
            v_batt = di0 * p.L + p.Kemf * w0 + p.R * ia
            u = (w0 + 10.0 * v_batt / p.Kp_w, v_batt, ia, 0.0, 1.0)
        else:  # V = Kp_w (w_cmd - w) between the limits
            wc = (di0 * p.L + k * w0 + p.R * ia) / p.Kp_w
            u = (wc, 1e4, ia, 0.0, 1.0)
        assert lin.clamped([ia + 1e-9, w0, 0.0], u, H) is None, (pinned, ia, w0, u)
        n_dips += 1
        # the same with di/dt(0) = -(1 + f) D: the current falls all along the step; started
        # far enough above i_avail (twice the fall) it stays above: that step is exact
        di0 = di0 / 0.25 - k * (w0 - w1) / p.L  # below -D: di/dt < 0 at both ends
        fall = -H * di0
        if pinned:
            v_batt = di0 * p.L + p.Kemf * w0 + p.R * ia
            u = (w0 + 10.0 * v_batt / p.Kp_w, v_batt, ia, 0.0, 1.0)
        else:
            u = ((di0 * p.L + k * w0 + p.R * ia) / p.Kp_w, 1e4, ia, 0.0, 1.0)
        if u[1] <= 0.0 or u[0] <= w0:
            continue
        got = lin.clamped([ia + 2.0 * fall, w0, 0.0], u, H)
        assert got is not None and ia < got[0] < ia + 2.0 * fall, (pinned, ia, w0, u, got)
        n_falls += 1
    assert n_dips == 400 and n_falls > 200, (n_dips, n_falls)


@pytest.mark.parametrize("ki", [0.0, 0.1])
def test_whole_step_check_is_the_ellipsoid_bound(ki: float) -> None:
    """The whole step's check is the documented bound (components/motor.py, item 1): with d
    the deviation from the regime's equilibrium and r = sqrt(d'Pd), the state stays in the
    ellipsoid d'Pd <= r^2 (A'P + PA <= 0), over which a linear function c.d ranges within
    +-r sqrt(c'P^-1 c) (the support function of an ellipsoid); the step is taken iff current,
    speed and loop voltage stay within their limits over it: i_ss -+ r g_i in (0, i_avail),
    w_ss - r g_w > 0, V_ss -+ r g_v in (0, V_batt) (interior) or V_ss - r g_v >= V_batt
    (pinned), with c = (0, -Kp_w, Ki_w) for V_c = Kp_w (w_cmd - w) + Ki_w e_int. Here P^-1 and
    the gains are computed anew from P; the decision must agree on 4000 seeded states, a third
    of them with the current limit and a third with the battery's voltage placed within 20 %
    of the bound (so that the terms of r and of the gains decide), except within 1e-9
    (relative) of a limit, where rounding may decide."""
    from quadsim.components.motor import _linear_of

    p = MotorParams(Ki_w=ki)
    lin = _linear_of(p)
    rng = np.random.default_rng(23)
    agreed = {True: 0, False: 0}
    for _ in range(4000):
        wc = rng.uniform(800.0, 6000.0)
        x_ss = _equilibrium(p, REGIME_INTERIOR, np.array([wc, 0.0]))
        x0 = x_ss * (1.0 + rng.choice([1e-6, 1e-5, 1e-4, 1e-3]) * rng.uniform(-1.0, 1.0, 3))
        if ki == 0.0:
            x0[2] = 0.0
        u = (wc, V_BATT, x_ss[0] * rng.uniform(1.0, 3.0), 0.0, 1.0)
        regime, vf, v_up = lin.regime(x0, u)
        if regime < 0 or lin.ellipsoids[regime] is None:
            continue
        ell = lin.ellipsoids[regime]
        tight = rng.integers(3)  # 1: the current limit, 2: the battery's voltage near its bound
        S = np.array(ell[:6]).reshape(3, 2)
        e_dyn = bool(ell[6])
        p00, p01, p02, p11, p12, p22 = ell[7:13]
        m = 3 if e_dyn else 2
        P = np.array([[p00, p01, p02], [p01, p11, p12], [p02, p12, p22]])[:m, :m]
        eq = S @ np.array([wc, vf])
        if not e_dyn:
            eq[2] = x0[2]
        d = (np.array(x0) - eq)[:m]
        r = math.sqrt(max(float(d @ P @ d), 0.0))
        Pinv = np.linalg.inv(P)
        gain = lambda c: math.sqrt(float(np.array(c)[:m] @ Pinv @ np.array(c)[:m]))  # noqa: E731
        g_i, g_w, g_v = gain([1.0, 0.0, 0.0]), gain([0.0, 1.0, 0.0]), gain([0.0, -p.Kp_w, ki])
        v_ss = p.Kp_w * (wc - eq[1]) + ki * eq[2]
        if tight == 1:  # i_avail within 20 % of r g_i of the bound: the clamp term decides
            u = (wc, V_BATT, eq[0] + r * g_i * rng.uniform(0.8, 1.2), 0.0, 1.0)
        elif tight == 2 and regime == REGIME_INTERIOR:  # the battery's voltage, likewise
            u = (wc, v_ss + r * g_v * rng.uniform(0.8, 1.2), u[2], 0.0, 1.0)
            v_up = u[1]
            if lin.regime(x0, u)[0] != REGIME_INTERIOR:
                continue
        margins = [eq[0] - r * g_i, u[2] - (eq[0] + r * g_i), eq[1] - r * g_w]
        if regime == REGIME_INTERIOR:
            margins += [v_ss - r * g_v, v_up - (v_ss + r * g_v)]
        else:
            margins += [v_ss - r * g_v - v_up + 1e-300]  # >= v_up: a margin of 0 passes
        scale = max(abs(eq[0]), abs(eq[1]), abs(v_ss), v_up)
        if min(abs(x) for x in margins) < 1e-9 * scale:
            continue
        expected = min(margins) > 0.0
        assert (lin.whole(list(x0), u, H) is not None) == expected, (regime, margins)
        agreed[expected] += 1
    assert agreed[True] > 100 and agreed[False] > 100, agreed
