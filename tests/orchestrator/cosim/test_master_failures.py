"""The master's reports of non-finite outputs and of signals, with fake slaves (issue 11).

``Ramp`` outputs y = k (its step count) until step ``bad``, where y becomes NaN; ``Echo``
passes its input to its output and, when ``strict``, refuses a non-finite input as the
project's FMUs do (fmi2Error from fmi2SetReal). With h = 0.5 s, the step from t_k = k*h is the
one in which Ramp's output turns NaN when k = bad - 1, so the run must stop with Ramp named at
t = (bad - 1)*h and the rows t_0 .. t_{bad-1} kept: exact numbers (tolerance 0, every value is
a small multiple of 0.5).

A signal is sent to this process with :func:`signal.raise_signal` from inside a slave call
(``Ramp.do_step`` at a chosen step): the run stops at the end of that step, reported as an
interrupt naming the slave and the time, never as the slave's failure.
"""

from __future__ import annotations

import math
import signal

import numpy as np
import pytest
from quadsim.orchestrator.base import interrupts
from quadsim.orchestrator.cosim.master import Master
from quadsim.orchestrator.base.errors import RunInterrupted, SimulationError, SlaveError

H = 0.5


class _Base:
    def __init__(self, name: str) -> None:
        self.instance_name = name
        self.calls: list[str] = []

    def setup_experiment(self, t0):
        pass

    def enter_initialization_mode(self):
        pass

    def set_values(self, values):
        pass

    def exit_initialization_mode(self):
        pass

    def terminate(self):
        self.calls.append("terminate")

    def free(self):
        self.calls.append("free")


class Ramp(_Base):
    output_names = ("y",)

    def __init__(self, name="ramp", bad: int | None = None, signal_at: int | None = None,
                 signum: int = signal.SIGINT, twice: bool = False) -> None:
        super().__init__(name)
        self.k = 0
        self.bad = bad
        self.signal_at = signal_at
        self.signum = signum
        self.twice = twice

    def get_outputs(self, names):
        return [math.nan if self.bad is not None and self.k >= self.bad else float(self.k)]

    def do_step(self, t, h):
        if self.signal_at is not None and self.k == self.signal_at:
            signal.raise_signal(self.signum)  # lands inside this slave call
            if self.twice:  # a second signal raises at once; a pythonfmu FMU turns that
                try:        # KeyboardInterrupt into an error status
                    signal.raise_signal(self.signum)
                except KeyboardInterrupt as exc:
                    raise SlaveError(self.instance_name, f"do_step raised {type(exc).__name__}")
        self.k += 1


class Echo(_Base):
    output_names = ("y",)

    def __init__(self, name="echo", strict: bool = False) -> None:
        super().__init__(name)
        self.u = 0.0
        self.strict = strict

    def set_inputs(self, names, values):
        if self.strict and not math.isfinite(values[0]):
            raise SlaveError(self.instance_name, f"input u = {values[0]} is not finite")
        self.u = values[0]

    def get_outputs(self, names):
        return [self.u]

    def do_step(self, t, h):
        pass


def _master(ramp, echo, algorithm="gauss-seidel"):
    return Master([ramp, echo], [("ramp", "y", "echo", "u")], H, algorithm=algorithm,
                  order=["ramp", "echo"])


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("strict", [False, True])
def test_nan_is_blamed_on_the_producer_at_its_step(algorithm: str, strict: bool) -> None:
    ramp, echo = Ramp(bad=4), Echo(strict=strict)
    with pytest.raises(SimulationError) as info:
        _master(ramp, echo, algorithm).run(10 * H)
    err = info.value
    assert err.component == "ramp"
    assert err.time == 3 * H  # the step from t_3 produced y(t_4) = NaN
    assert "output y became nan in the macro step from t=1.5 s" in str(err)
    np.testing.assert_array_equal(err.results.time, [0.0, 0.5, 1.0, 1.5])
    if strict and algorithm == "gauss-seidel":  # echo refused it in the same step
        assert "then echo failed: input u = nan is not finite" in str(err)
    assert ramp.calls == ["terminate", "free"] and echo.calls == ["terminate", "free"]


def test_nan_at_the_start_is_refused_before_any_step() -> None:
    ramp = Ramp(bad=0)
    with pytest.raises(SimulationError, match=r"component ramp failed at t=0 s: output y "
                                              r"became nan"):
        _master(ramp, Echo()).run(4 * H)


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("repeat", range(3))
def test_a_signal_inside_a_slave_call_is_an_interrupt(signum: int, status: int,
                                                      repeat: int) -> None:
    ramp, echo = Ramp(signal_at=5, signum=signum), Echo(strict=True)
    with interrupts.deferred(), pytest.raises(RunInterrupted) as info:
        _master(ramp, echo).run(20 * H)
    err = info.value
    assert (err.signal_name, err.exit_status) == (signal.Signals(signum).name, status)
    assert (err.component, err.time) == ("ramp", 5 * H)
    # the step during which it arrived completed and was recorded: t_0 .. t_6
    np.testing.assert_array_equal(err.results.time, H * np.arange(7))
    assert not err.results.complete
    assert ramp.calls == ["terminate", "free"] and echo.calls == ["terminate", "free"]
    assert str(err) == f"interrupted by {err.signal_name} at t=2.5 s (in component ramp)"
    assert interrupts.state.pending is None


def test_a_second_signal_that_a_slave_turns_into_an_error_is_still_an_interrupt() -> None:
    ramp = Ramp(signal_at=2, twice=True)
    with interrupts.deferred(), pytest.raises(RunInterrupted) as info:
        _master(ramp, Echo()).run(20 * H)
    assert (info.value.signal_name, info.value.component, info.value.time) == \
        ("SIGINT", "ramp", 2 * H)


@pytest.fixture
def python_sigint_handler():
    """Python's own SIGINT handler for the test, whatever the process inherited (a test run
    started in the background, or under nohup, begins with SIGINT ignored, and Python then
    installs no handler)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_keyboard_interrupt_without_the_handlers_keeps_the_partial_results(
        python_sigint_handler) -> None:
    """Outside :func:`interrupts.deferred` (Python's own SIGINT handler), the interrupt
    still stops the run as one, with the rows of the completed steps."""
    ramp = Ramp(signal_at=3)
    with pytest.raises(RunInterrupted) as info:
        _master(ramp, Echo()).run(20 * H)
    np.testing.assert_array_equal(info.value.results.time, H * np.arange(4))
    assert info.value.exit_status == 130
