"""The Optimal_PID system as a co-simulation (pilot, controller, plant, imu at 1 ms, in-process)
gives the reference optima cost of the 1-D altitude model: the roll, pitch and yaw loops stay at
rest, so the co-simulated altitude loop is the 1-D loop up to the 1 ms coupling of the measured
acceleration."""

from __future__ import annotations

import pytest

from quadsim.analysis.tune import QR_CASES, cost, cost_1d
from quadsim.orchestrator.application.api import simulate

pytestmark = pytest.mark.integration

OPTIMUM_Q1_R10 = (0.6003, 0.6642, 0.1963)  # the reference optima, (Q, R) = (1, 10)


def _cost(gains, Q: float, R: float) -> float:
    r = simulate("optimal_pid", in_process=True, overrides=dict(zip(
        ("controller.Kp_z", "controller.Ki_z", "controller.Kd_z"), gains)))
    assert len(r) == 5001  # J is defined on the 5001-sample 1 ms grid
    return cost(r["pilot.z_ref"] - r["plant.z"], r["controller.thrust_cmd"], Q, R)


@pytest.mark.parametrize("gains", [(1.0, 1.0, 1.0), OPTIMUM_Q1_R10])
def test_co_simulated_cost_equals_the_1d_model(gains) -> None:
    assert (1, 10) in QR_CASES
    j_cosim = _cost(gains, 1.0, 10.0)
    j_1d = cost_1d(gains, 1.0, 10.0)
    # measured: 46.570 vs 46.608 at x0, 44.593 vs 44.607 at the optimum; the difference is the
    # one-step coupling of Z_ddot into the estimator (0.1 % bound, 1e-4 would fail)
    assert j_cosim == pytest.approx(j_1d, rel=1e-3)
    assert j_1d == pytest.approx(46.608 if gains == (1.0, 1.0, 1.0) else 44.607, abs=1e-3)
