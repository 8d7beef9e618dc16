"""The ``ramp`` coupling's fast loop (cosim.algorithms.FastLoop) with fake slaves.

Fakes (pure Python, the Slave protocol only):
* ``Clock``: x(t+h) = x(t) + h*1, y = x, so y_k = k*h (to rounding): a linear source, for which
  a first-order hold is exact, so every ramp value has a closed form;
* ``Probe``: logs (t, h, u) at every ``do_step`` and outputs y = u.

h = 0.1 s, N = 4 sub-steps. The values below are sums and products of a few floats of order 1,
so they agree with the closed forms to a few ulps: rtol = 1e-14.
"""

from __future__ import annotations

import numpy as np
import pytest
from quadsim.orchestrator.cosim.algorithms import FastLoopSpec
from quadsim.orchestrator.cosim.master import Master

H = 0.1
N = 4
STEPS = 3
RTOL = 1e-14


class Fake:
    def __init__(self, name: str) -> None:
        self.instance_name = name
        self.values: dict[str, float] = {}

    def setup_experiment(self, t0):
        pass

    def enter_initialization_mode(self):
        pass

    def set_values(self, values):
        self.values.update(values)

    def exit_initialization_mode(self):
        pass

    def terminate(self):
        pass

    def free(self):
        pass


class Clock(Fake):
    output_names = ("y",)

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.x = 0.0
        self.steps: list[tuple[float, float]] = []

    def set_inputs(self, names, values):
        pass

    def get_outputs(self, names):
        return [self.x for _ in names]

    def do_step(self, t, h):
        self.steps.append((t, h))
        self.x += h


class Probe(Fake):
    output_names = ("y",)

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.u = 0.0
        self.log: list[tuple[float, float, float]] = []

    def set_inputs(self, names, values):
        self.u = values[0]

    def get_outputs(self, names):
        return [self.u for _ in names]

    def do_step(self, t, h):
        self.log.append((t, h, self.u))


def run(algorithm: str, order: list[str], fast: tuple[str, ...], hold: tuple[str, ...] = (),
        substeps: int = N):
    clock, probe = Clock("clock"), Probe("probe")
    m = Master([clock, probe], [("clock", "y", "probe", "u")], H, algorithm=algorithm,
               order=order, fast_loop=FastLoopSpec(fast, substeps, hold))
    res = m.run(STEPS * H)
    return clock, probe, res


def expected(theta_of, k_range=range(STEPS)):
    """(t, h, u) of the probe's sub-steps for u = theta_of(k, j)."""
    return [(k * H + j * (H / N), H / N, theta_of(k, j)) for k in k_range for j in range(N)]


def check(log, want):
    np.testing.assert_allclose(np.array(log), np.array(want), rtol=RTOL, atol=1e-16)


def test_gauss_seidel_interpolates_a_source_that_has_stepped():
    # clock before the loop: it has published y_{k+1}; the probe's sub-step j of step k sees
    # the straight line between y_k and y_{k+1} at its end, t_k + (j+1)*h/N: exact here
    clock, probe, res = run("gauss-seidel", ["clock", "probe"], ("probe",))
    check(probe.log, expected(lambda k, j: (k + (j + 1) / N) * H))
    assert clock.steps == [(k * H, H) for k in range(STEPS)]  # the slow slave: once per step
    # the results are the true outputs at the communication points, not the ramp
    np.testing.assert_allclose(res["clock.y"], np.arange(STEPS + 1) * H, rtol=RTOL)
    np.testing.assert_allclose(res["probe.y"][1:], np.arange(1, STEPS + 1) * H, rtol=RTOL)


def test_jacobi_extrapolates_from_the_last_two_points_and_holds_on_the_first_step():
    _, probe, _ = run("jacobi", ["clock", "probe"], ("probe",))
    # step 0: no previous point, the ramp is flat at y_0 = 0; then y_k + theta*(y_k - y_{k-1})
    # = (k + theta)*h, exact for the linear source
    check(probe.log, expected(lambda k, j: 0.0 if k == 0 else (k + (j + 1) / N) * H))


def test_gauss_seidel_extrapolates_a_source_later_in_the_order():
    _, probe, _ = run("gauss-seidel", ["probe", "clock"], ("probe",))
    check(probe.log, expected(lambda k, j: 0.0 if k == 0 else (k + (j + 1) / N) * H))


def test_held_sources_are_not_ramped():
    _, probe, _ = run("gauss-seidel", ["clock", "probe"], ("probe",), hold=("clock",))
    check(probe.log, expected(lambda k, j: (k + 1) * H))  # y_{k+1}, as under Gauss-Seidel
    _, probe, _ = run("jacobi", ["clock", "probe"], ("probe",), hold=("clock",))
    check(probe.log, expected(lambda k, j: k * H))         # y_k, as under Jacobi


def test_a_slave_before_the_loop_gets_the_midpoint_of_its_extrapolated_output():
    # the loop is the clock; the probe steps before it (Gauss-Seidel order) or beside it
    # (Jacobi): it would hold y_k, it gets y_k + (y_k - y_{k-1})/2 = (k + 1/2)*h (y_0 at k = 0)
    for algorithm in ("gauss-seidel", "jacobi"):
        clock, probe, res = run(algorithm, ["probe", "clock"], ("clock",))
        want = [(k * H, H, 0.0 if k == 0 else (k + 0.5) * H) for k in range(STEPS)]
        np.testing.assert_allclose(np.array(probe.log), np.array(want), rtol=RTOL, atol=1e-16)
        # the loop itself steps N times per macro step, at t_k + j*h/N
        assert len(clock.steps) == N * STEPS
        np.testing.assert_allclose(np.array(clock.steps),
                                   [(k * H + j * H / N, H / N) for k in range(STEPS)
                                    for j in range(N)], rtol=RTOL, atol=1e-16)
        np.testing.assert_allclose(res["clock.y"], np.arange(STEPS + 1) * H, rtol=RTOL)


def test_one_substep_is_the_base_scheme():
    # N = 1: the ramp's only sample is theta = 1, i.e. y_{k+1} under Gauss-Seidel
    _, probe, _ = run("gauss-seidel", ["clock", "probe"], ("probe",), substeps=1)
    np.testing.assert_allclose(np.array(probe.log),
                               [(k * H, H, (k + 1) * H) for k in range(STEPS)], rtol=RTOL)


def test_loop_members_must_step_every_macro_step():
    clock, probe = Clock("clock"), Probe("probe")
    m = Master([clock, probe], [("clock", "y", "probe", "u")], H, algorithm="gauss-seidel",
               decimation={"probe": 2}, fast_loop=FastLoopSpec(("probe",)))
    with pytest.raises(Exception, match="decimation 2"):
        m.run(2 * H)
    with pytest.raises(ValueError, match="no instance motor9"):
        Master([clock], [], H, fast_loop=FastLoopSpec(("motor9",)))


# ---- the assembly's choice and the option (in process: no FMU is built or loaded)
def test_the_quadcopters_fast_loop_is_the_motors_and_the_battery():
    from quadsim.orchestrator.application.assemble import assemble

    plan = assemble("closed_loop", in_process=True, coupling="ramp")
    # the motors integrate at 50 us < 1 ms; the battery exchanges with them both ways
    assert plan.fast_loop == FastLoopSpec(("motor1", "motor2", "motor3", "motor4", "battery"),
                                          4, hold=("signals",))
    assert plan.coupling == "ramp"
    zoh = assemble("closed_loop", in_process=True)
    assert zoh.coupling == "zoh" and zoh.fast_loop is None
    # the rule is the sub-step h/N: at 4 ms (1 ms sub-steps) the plant, IMU and controller,
    # which integrate at up to 1 ms, stay out; at 0.1 ms (25 us) even the motor's 50 us is not
    # shorter, and the ramp is the hold (no loop)
    assert assemble("closed_loop", in_process=True, coupling="ramp",
                    step_size=4e-3).fast_loop.instances == plan.fast_loop.instances
    assert assemble("closed_loop", in_process=True, coupling="ramp",
                    step_size=1e-4).fast_loop is None
    # a system with no motor: no loop either
    assert assemble("optimal_pid", in_process=True, coupling="ramp").fast_loop is None


def test_an_unknown_coupling_is_refused_before_the_run():
    from quadsim.orchestrator.application.assemble import ScenarioError, assemble
    from quadsim.orchestrator.cli import main

    with pytest.raises(ScenarioError, match="unknown coupling 'foh'.*zoh, ramp"):
        assemble("closed_loop", in_process=True, coupling="foh")
    assert main(["run", "--coupling", "foh"]) == 2  # a usage error


def test_zoh_is_the_default_bit_for_bit_and_ramp_runs_through_the_api():
    from quadsim.orchestrator.application.api import simulate

    default = simulate("closed_loop", stop_time=0.2, in_process=True)
    zoh = simulate("closed_loop", stop_time=0.2, in_process=True, coupling="zoh")
    for name in default.dtype.names:
        assert np.array_equal(default[name], zoh[name]), name
    ramp = simulate("closed_loop", stop_time=0.2, in_process=True, coupling="ramp")
    assert ramp.dtype.names == default.dtype.names
    assert np.array_equal(ramp["time"], default["time"])  # the 1 ms results grid
    assert not np.array_equal(ramp["plant.z_dot"], default["plant.z_dot"])
