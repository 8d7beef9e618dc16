"""The master with fake slaves: exchange order, time without drift, decimation, failures.

Fake slaves (pure Python, the Slave protocol only):
* ``Integrator``: x(t+h) = x(t) + h*u (explicit Euler, exact for the held input), y = x;
* ``Gain``: y = K*u with direct feedthrough (y follows the latest input).

Loop integ.y -> gain.u, gain.y -> integ.u with K = -1, h = 0.1, x0 = 1:
* Gauss-Seidel, order [integ, gain]: x_{k+1} = (1 + h K) x_k -> x_k = 0.9**k, gain.y_k = -x_k;
* Jacobi: x_{k+1} = x_k + h K x_{k-1} (one step delay), with x_{-1} = x_0 from the initial
  exchange: x = 1, 0.9, 0.8, 0.71, 0.63, ...
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.orchestrator.base.errors import SimulationError
from quadsim.orchestrator.cosim.master import Master, gauss_seidel_order


class Fake:
    """Common bookkeeping: the calls, in order."""

    def __init__(self, name: str, log: list | None = None) -> None:
        self.instance_name = name
        self.calls: list[str] = []
        self.log = log if log is not None else []
        self.values: dict[str, float] = {}

    def _note(self, what: str) -> None:
        self.calls.append(what)
        self.log.append((self.instance_name, what))

    def setup_experiment(self, t0):
        self._note("setup")

    def enter_initialization_mode(self):
        self._note("enter")

    def set_values(self, values):
        self._note("values")
        self.values.update(values)

    def exit_initialization_mode(self):
        self._note("exit")

    def terminate(self):
        self._note("terminate")

    def free(self):
        self._note("free")


class Integrator(Fake):
    output_names = ("y",)

    def __init__(self, name, x0=0.0, log=None):
        super().__init__(name, log)
        self.x = x0
        self.u = 0.0
        self.steps: list[tuple[float, float]] = []

    def exit_initialization_mode(self):
        super().exit_initialization_mode()
        self.x = self.values.get("x0", self.x)
        self.u = self.values.get("u", self.u)

    def set_inputs(self, names, values):
        assert list(names) == ["u"]
        self.u = values[0]

    def get_outputs(self, names):
        return [self.x for _ in names]

    def do_step(self, t, h):
        self.steps.append((t, h))
        self.x = self.x + h * self.u


class Gain(Fake):
    output_names = ("y",)

    def __init__(self, name, K, log=None):
        super().__init__(name, log)
        self.K = K
        self.u = 0.0

    def set_inputs(self, names, values):
        self.u = values[0]

    def get_outputs(self, names):
        return [self.K * self.u]

    def do_step(self, t, h):
        pass


LOOP = [("integ", "y", "gain", "u"), ("gain", "y", "integ", "u")]
H = 0.1
N = 6


def run_loop(algorithm, order=None):
    integ, gain = Integrator("integ", x0=1.0), Gain("gain", K=-1.0)
    m = Master([integ, gain], LOOP, H, algorithm=algorithm, order=order)
    return m.run(N * H)


def test_gauss_seidel_matches_closed_form():
    res = run_loop("gauss-seidel", order=["integ", "gain"])
    k = np.arange(N + 1)
    # the same float operations as x*(1 + hK) up to rounding: 1e-15 covers 6 roundings
    np.testing.assert_allclose(res["integ.y"], 0.9 ** k, rtol=1e-14, atol=0)
    np.testing.assert_allclose(res["gain.y"], -(0.9 ** k), rtol=1e-14, atol=0)


def test_gauss_seidel_other_order_delays_gain_output():
    res = run_loop("gauss-seidel", order=["gain", "integ"])
    k = np.arange(N + 1)
    # x is the same (gain is pure feedthrough) but gain.y at t_k is -x_{k-1} (-x0 at k=0)
    np.testing.assert_allclose(res["integ.y"], 0.9 ** k, rtol=1e-14)
    expected_gain = -np.concatenate([[1.0], 0.9 ** k[:-1]])
    np.testing.assert_allclose(res["gain.y"], expected_gain, rtol=1e-14)


def test_jacobi_matches_hand_computed_sequence():
    res = run_loop("jacobi")
    x = [1.0, 1.0]  # x_{-1} = x_0 thanks to the initial exchange
    for _ in range(N):
        x.append(x[-1] + H * -1.0 * x[-2])
    # hand recurrence with identical operations: equal to rounding of each product
    np.testing.assert_allclose(res["integ.y"], x[1:], rtol=1e-14)
    np.testing.assert_allclose(res["integ.y"][:4], [1.0, 0.9, 0.8, 0.71], rtol=1e-14)
    # Jacobi gain output at t_{k+1} is -x_k (the input it read at the step start)
    np.testing.assert_allclose(res["gain.y"][1:], -np.array(x[1:-1]), rtol=1e-14)
    assert res["gain.y"][0] == -1.0  # initial exchange: gain saw x0 before the first step


def test_call_order_and_cleanup():
    log: list = []
    a, b = Integrator("a", log=log), Gain("b", 2.0, log=log)
    Master([a, b], [("a", "y", "b", "u")], 0.5, start_values={"a.x0": 3.0}, algorithm="jacobi").run(1.0)
    assert a.calls == ["setup", "enter", "values", "exit", "terminate", "free"]
    assert b.calls == ["setup", "enter", "exit", "terminate", "free"]
    # every slave is initialised before any slave leaves initialisation
    assert log.index(("b", "enter")) < log.index(("a", "exit"))


def test_initial_exchange_feeds_t0_outputs():
    # a chain a -> b -> c of gains behind an integrator with x0 = 2: after the initial
    # exchange, each input holds its source's t0 output, so the recorded t0 row is exact
    a = Integrator("a", x0=2.0)
    b, c = Gain("b", 3.0), Gain("c", 5.0)
    m = Master([c, b, a], [("a", "y", "b", "u"), ("b", "y", "c", "u")], 1.0, algorithm="jacobi")
    assert m.order == ["a", "b", "c"]  # topological, whatever the list order
    res = m.run(1.0)
    assert res["b.y"][0] == 6.0 and res["c.y"][0] == 30.0  # exact small-integer products


def test_topological_order_breaks_cycles_by_list_position():
    edges = [("a", "b"), ("b", "c"), ("c", "a"), ("d", "a")]
    # d has no predecessor, so it goes first; a, b, c form a cycle with nothing free, so the
    # cycle is broken at the first unplaced name in list order (a), then b and c follow
    assert gauss_seidel_order(["a", "b", "c", "d"], edges) == ["d", "a", "b", "c"]
    assert gauss_seidel_order(["c", "b", "a"], [("a", "b"), ("b", "c"), ("c", "a")]) == \
        ["c", "a", "b"]


class Clock(Fake):
    """Stores every communication point in a preallocated array."""

    def __init__(self, name, n):
        super().__init__(name)
        self.t = np.empty(n)
        self.h = np.empty(n)
        self.i = 0

    def set_inputs(self, names, values):
        pass

    def get_outputs(self, names):
        return []

    def do_step(self, t, h):
        self.t[self.i] = t
        self.h[self.i] = h
        self.i += 1


def test_no_time_drift_after_a_million_steps():
    n, h, t0 = 1_000_000, 1e-3, 0.5
    clock = Clock("clock", n)
    res = Master([clock], [], h, t0=t0, record=[], record_every=n, algorithm="jacobi").run(t0 + n * h)
    expected = t0 + np.arange(n) * h  # t_k = t0 + k*h, the same two float operations
    assert clock.i == n
    assert np.array_equal(clock.t, expected)  # bit for bit: no accumulation
    assert np.all(clock.h == h)
    assert res.time[-1] == t0 + n * h
    # the accumulation the master avoids drifts measurably by then (about 1e-10 s)
    acc = np.cumsum(np.full(n - 1, h)) + t0
    assert abs(acc[-1] - expected[-1]) > 1e-11


def test_decimation_steps_every_fourth_macro_step():
    slow = Integrator("slow")
    fast = Gain("fast", 1.0)
    m = Master([slow, fast], [("slow", "y", "fast", "u")], 1e-3,
               decimation={"slow": 4}, start_values={"slow.u": 1.0}, algorithm="jacobi")
    res = m.run(0.010)
    # stepped at k = 0, 4, 8 with h = 4 ms (t_k = k*1e-3 exactly)
    assert slow.steps == [(0.0, 0.004), (4 * 1e-3, 0.004), (8 * 1e-3, 0.004)]
    # its output is published at its own communication points t = 4, 8 ms and held between
    # (x = 4e-3 * u exactly: 0.004*1.0 and 0.004 + 0.004 are exact-enough sums, 1e-15)
    expected = [0, 0, 0, 0, 0.004, 0.004, 0.004, 0.004, 0.008, 0.008, 0.008]
    np.testing.assert_allclose(res["slow.y"], expected, rtol=0, atol=1e-15)
    # Jacobi: the feedthrough gain reads slow.y at the start of a step, so it lags one step
    np.testing.assert_allclose(res["fast.y"][1:], expected[:-1], rtol=0, atol=1e-15)


def test_decimation_must_be_integer():
    with pytest.raises(ValueError, match="decimation"):
        Master([Gain("g", 1.0)], [], 1e-3, decimation={"g": 2.5}, algorithm="jacobi")


class Failing(Gain):
    def do_step(self, t, h):
        if t >= 0.005 - 1e-12:
            raise RuntimeError("rotor speed is NaN")


def test_failure_keeps_partial_results_and_cleans_up():
    a = Integrator("a", x0=1.0)
    bad = Failing("bad", 1.0)
    other = Gain("other", 2.0)
    m = Master([a, bad, other], [("a", "y", "bad", "u"), ("bad", "y", "other", "u")], 1e-3,
               start_values={"a.u": 1.0}, algorithm="jacobi")
    with pytest.raises(SimulationError) as info:
        m.run(0.010)
    err = info.value
    assert err.component == "bad"
    assert err.time == 5 * 1e-3
    assert "rotor speed is NaN" in str(err) and "bad" in str(err)
    # rows for t0 and the five completed steps, time exactly k*h
    assert len(err.results) == 6
    assert not err.results.complete
    assert np.array_equal(err.results.time, np.arange(6) * 1e-3)
    # a.y = t (u = 1, exact Euler); 1e-15 covers the rounding of five additions
    np.testing.assert_allclose(err.results["a.y"], 1.0 + np.arange(6) * 1e-3, atol=1e-15)
    for s in (a, bad, other):
        assert s.calls[-2:] == ["terminate", "free"], s.instance_name


def test_progress_is_called_at_each_hundredth_of_a_fast_run():
    seen: list[float] = []
    Master([Gain("g", 1.0)], [], 1e-3, progress=seen.append, algorithm="jacobi").run(1.234)
    # 1234 fake steps take far less than PROGRESS_INTERVAL (0.25 s) each hundredth: the calls
    # are 0.0, the steps ceil(j*1234/100) for j = 1..99, and 1.0 (a wall-time call can only
    # add a step in between, on a machine that stalls for 0.25 s)
    hundredths = {-(-j * 1234 // 100) / 1234 for j in range(1, 100)}
    assert seen[0] == 0.0 and seen[-1] == 1.0 and hundredths <= set(seen)
    assert 101 <= len(seen) <= 120 and all(b > a for a, b in zip(seen, seen[1:]))


def test_record_every_and_last_row():
    res = Master([Integrator("i", x0=0.0)], [], 0.25, start_values={"i.u": 1.0},
                 record_every=3, algorithm="jacobi").run(2.0)
    # rows at t0, steps 3 and 6, and the last step 8 (0.25 multiples are exact in binary)
    assert list(res.time) == [0.0, 0.75, 1.5, 2.0]
    assert list(res["i.y"]) == [0.0, 0.75, 1.5, 2.0]


def test_stop_time_must_be_whole_steps():
    with pytest.raises(ValueError, match="integer number"):
        Master([Gain("g", 1.0)], [], 1e-3, algorithm="jacobi").n_steps(0.0105)
    assert Master([Gain("g", 1.0)], [], 1e-3, algorithm="jacobi").n_steps(150.0) == 150_000
    assert math.isclose(150_000 * 1e-3, 150.0)
    with pytest.raises(ValueError, match=r"^stop time -1.0 s is before the start time 0.0 s$"):
        Master([Gain("g", 1.0)], [], 1e-3, algorithm="jacobi").n_steps(-1.0)


class Settable(Integrator):
    """An integrator whose input ``u`` is set by actions (set_values after initialisation)."""

    def set_values(self, values):
        super().set_values(values)
        if "u" in values:
            self.u = values["u"]


def test_actions_apply_at_the_first_communication_point_at_or_after_their_time():
    """u = 1 from t = 0.25 s (h = 0.1: applies at t = 0.3, before that step), u = -2 from
    0.5 s (exactly a communication point: applies there). x is exact: the input is held."""
    s = Settable("s", x0=0.0)
    res = Master([s], [], 0.1, start_values={"s.u": 0.0}, record=["s.y"],
                 actions=[(0.5, "s", "u", -2.0), (0.25, "s", "u", 1.0)]).run(1.0)
    x = res["s.y"]
    expected = [0, 0, 0, 0, 0.1, 0.2, 0.0, -0.2, -0.4, -0.6, -0.8]
    np.testing.assert_allclose(x, expected, rtol=0, atol=1e-12)
    assert [c for c in s.calls if c == "values"] == ["values"] * 3


def test_an_action_for_an_unknown_instance_or_outside_the_run_is_refused():
    with pytest.raises(ValueError, match="no instance 'nope'"):
        Master([Settable("s")], [], 0.1, actions=[(0.2, "nope", "u", 1.0)])
    with pytest.raises(ValueError, match="not a time of the run"):
        Master([Settable("s")], [], 0.1, actions=[(float("nan"), "s", "u", 1.0)])
