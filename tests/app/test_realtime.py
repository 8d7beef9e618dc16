"""Real-time pacing (``quadsim run --realtime [FACTOR]``): the run keeps to the wall clock, its
lag and overruns are reported, and its numbers do not change."""

from __future__ import annotations

import logging
import time

import numpy as np
import pytest
from quadsim.orchestrator.cosim.live import PACE_SPAN, RealtimePacer
from quadsim.orchestrator.cosim.observers import RunInfo

import quadsim


class FakeClock:
    """A wall clock the test advances: ``sleep`` moves it, as does the work of a step."""

    def __init__(self) -> None:
        self.now = 100.0
        self.slept = 0.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, dt: float) -> None:
        self.slept += dt
        self.now += dt


def _drive(pacer: RealtimePacer, clock: FakeClock, work: list[float], h: float) -> None:
    """A run of ``len(work)`` pacing intervals; interval i computes for ``work[i]`` s."""
    every = int(round(PACE_SPAN / h))
    pacer.start(RunInfo(("x",), (), 0.0, h, every * len(work), 1))
    pacer.sample(0.0, np.zeros(1), ())
    for i, w in enumerate(work, start=1):
        clock.now += w
        assert pacer.next_step == every * i  # the execution calls it every 10 ms simulated
        pacer.step_complete(every * i)
    pacer.finish(None)


def test_a_fast_run_is_slowed_to_the_wall_clock_with_no_lag() -> None:
    clock = FakeClock()
    pacer = RealtimePacer(1.0, clock=clock, sleep=clock.sleep)
    _drive(pacer, clock, [0.001] * 200, 1e-3)  # 2 s simulated, 0.2 s of work
    rep = pacer.report
    assert rep.wall == pytest.approx(2.0, abs=1e-12) and rep.simulated == pytest.approx(2.0)
    assert clock.slept == pytest.approx(1.8, abs=1e-9)  # the rest of each 10 ms budget
    assert (rep.overruns, rep.max_lag, rep.final_lag, rep.checks) == (0, 0.0, 0.0, 200)
    assert "no overrun" in rep.text()


def test_a_slow_interval_is_an_overrun_and_the_lag_is_caught_up() -> None:
    clock = FakeClock()
    pacer = RealtimePacer(2.0, clock=clock, sleep=clock.sleep)  # budget 5 ms an interval
    work = [0.001] * 10 + [0.030] + [0.001] * 10
    _drive(pacer, clock, work, 1e-3)
    rep = pacer.report
    assert rep.overruns == 1 and rep.worst_overrun == pytest.approx(0.025)
    assert rep.first_overrun_at == pytest.approx(0.10)  # the 11th interval starts at 0.1 s
    # 11 intervals of 5 ms are due at 55 ms; the slow one ends at 10*5 + 30 = 80 ms: 25 ms late
    assert rep.max_lag == pytest.approx(0.025)
    # the lag shrinks by 4 ms an interval after it (1 ms of work in a 5 ms budget): gone by 7
    assert rep.final_lag == 0.0 and rep.wall == pytest.approx(21 * 0.005)
    assert "1 overrun(s)" in rep.text()


def test_the_factor_must_be_positive() -> None:
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="positive"):
            RealtimePacer(bad)


@pytest.mark.native
def test_a_2_s_run_at_real_time_takes_2_s_and_keeps_its_numbers() -> None:
    reports = []
    started = time.perf_counter()
    paced = quadsim.simulate("closed_loop", stop_time=2.0, flavour="compiled",
                             observers=[RealtimePacer(1.0, on_report=reports.append)])
    outer = time.perf_counter() - started
    rep = reports[0]
    # the pacer never lets the run ahead of the clock: >= 2 s from the first row to the last;
    # behind it only by what the last interval's work and the OS's wake-up add (the kernel
    # makes 10 ms of flight in well under 1 ms here): within 0.25 s on a loaded 2-core machine
    assert 2.0 <= rep.wall <= 2.25, rep.text()
    assert rep.simulated == pytest.approx(2.0) and rep.checks == 200
    assert rep.final_lag <= 0.25
    assert outer >= 2.0  # the whole call includes the paced span
    plain = quadsim.simulate("closed_loop", stop_time=2.0, flavour="compiled")
    for name in plain.dtype.names:
        np.testing.assert_array_equal(paced[name], plain[name], err_msg=name)


@pytest.mark.native
def test_the_command_line_reports_the_lag(tmp_path, caplog, monkeypatch) -> None:
    from quadsim.orchestrator.cli import main

    monkeypatch.chdir(tmp_path)
    with caplog.at_level(logging.INFO, logger="quadsim"):
        status = main(["run", "closed_loop", "--compiled", "--stop-time", "1", "--realtime",
                       "2", "--no-plots", "--quiet", "--output", str(tmp_path / "r.csv")])
    assert status == 0
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("real time")]
    assert len(lines) == 1
    assert lines[0].startswith("real time x2: 1 s simulated in 0.")  # 1 s at x2: 0.5 s wall
    assert "lag at the end" in lines[0]
