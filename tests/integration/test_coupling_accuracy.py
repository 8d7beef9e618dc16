"""The ``ramp`` coupling against the monolithic ground truth (orchestrator.studies.truth).

The default flight (closed_loop) at a 1 ms macro step, Gauss-Seidel, in process (bit-identical
to the FMI path, test_in_process_identity.py). Compared at every macro step with the ground truth
(every component's equations in one RK4 system, no hold anywhere):

* ``ramp``: V_batt within 0.5 % at every macro step of 0..30 s, and the charge drawn
  ``Q(t) = remaining(0) - remaining(t)`` (the coulomb counter's total, i_mean*t) within 0.5 %
  at every macro step of 1..30 s. Before 1 s Q is under 11 A.s and the motors' spin-up from
  coasting at 0.87 s draws an 80 A burst whose timing moves by a fraction of a millisecond with
  the controller's 1 ms exchange, so the ratio is not a measure of the coupling there (it reaches
  4 %, 0.4 A.s, 0.016 % of the capacity); V_batt, which carries the same burst through the
  running mean, is checked from t = 0.
* ``zoh`` (the default) still shows the measured gap: V_batt 1.47 % high and the charge 12.6 %
  low at 1 s.

Why the tolerance holds. Measured against a finer truth (RK4 at 5e-5 s, itself within 0.006 %
in V_batt and 0.032 % in Q of a 2.5e-5 s truth over 0..3 s, where both are largest), the ramp's
largest errors are 0.371 % in V_batt (at 0.869 s, the spin-up) and 0.326 % in Q (at 1 s; 0.26 % after
5 s). This test's truth runs at TRUTH_STEP = 1e-4 s (10 RK4 steps per macro step) to keep the
test near a minute; its own difference from the 5e-5 s truth is at most 0.028 % in V_batt and
0.131 % in Q from 1 s (0.030 % from 5 s), and against it the ramp's errors are 0.392 % and
0.267 % (measured), so the 0.5 % bound keeps 0.11 and 0.23 points of margin, four and almost
two times the truth's own error. The next coarser truth, 2e-4 s, is 0.35 % off in Q at 1 s:
too coarse to judge a 0.5 % bound. The zero-order hold's gap (1.47 % and 12.6 %) is
three and twenty-five times the bound, whatever truth step of these.
"""

from __future__ import annotations

import numpy as np
import pytest

from quadsim.orchestrator.application.api import simulate
from quadsim.orchestrator.studies.truth import ground_truth

pytestmark = [pytest.mark.slow, pytest.mark.integration]

TRUTH_STEP = 1e-4     # s, RK4 step of the ground truth (see the module docstring)
HORIZON = 30.0        # s
TOLERANCE = 5e-3      # 0.5 %, the bound
CHARGE_FROM = 1.0     # s, the charge is compared from here on (module docstring)
ZOH_HORIZON = 2.0     # s, enough to show the zero-order hold's gap at 1 s


@pytest.fixture(scope="module")
def truth() -> np.ndarray:
    return ground_truth("closed_loop", stop_time=HORIZON, step=TRUTH_STEP)


def charge(r: np.ndarray) -> np.ndarray:
    """Charge drawn since t0, A.s."""
    return r["battery.remaining"][0] - r["battery.remaining"]


def relative_errors(r: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray]:
    """(time, |dV|/|V|, |dQ|/Q) at every macro step of ``r`` (Q from CHARGE_FROM on)."""
    ref = truth[: len(r)]
    np.testing.assert_allclose(r["time"], ref["time"], rtol=0, atol=1e-9)
    dv = np.abs(r["battery.v_batt"] - ref["battery.v_batt"]) / np.abs(ref["battery.v_batt"])
    late = r["time"] >= CHARGE_FROM - 1e-9
    dq = np.abs(charge(r)[late] - charge(ref)[late]) / charge(ref)[late]
    return r["time"], dv, dq


def test_ramp_keeps_v_batt_and_charge_within_half_a_percent_over_30_s(truth):
    r = simulate("closed_loop", stop_time=HORIZON, in_process=True, coupling="ramp")
    t, dv, dq = relative_errors(r, truth)
    assert t[-1] == pytest.approx(HORIZON)
    worst_v, worst_q = int(np.argmax(dv)), int(np.argmax(dq))
    assert dv[worst_v] <= TOLERANCE, f"V_batt {100 * dv[worst_v]:.3f} % off at {t[worst_v]} s"
    late = t[t >= CHARGE_FROM - 1e-9]
    assert dq[worst_q] <= TOLERANCE, f"charge {100 * dq[worst_q]:.3f} % off at {late[worst_q]} s"


def test_zoh_keeps_the_measured_gap(truth):
    r = simulate("closed_loop", stop_time=ZOH_HORIZON, in_process=True)
    t, dv, dq = relative_errors(r, truth)
    k = int(round(1.0 / 1e-3))
    # at 1 s: V_batt 1.47 % high, the charge 12.6 % low (measured, 5e-5 s truth); more than
    # twice the bound, so these fail if the hold ever stops being the default's coupling
    assert r["battery.v_batt"][k] > truth["battery.v_batt"][k]
    assert dv[k] > 2 * TOLERANCE
    assert charge(r)[k] < charge(truth)[k]
    assert dq[0] > 20 * TOLERANCE  # dq starts at CHARGE_FROM = 1 s
