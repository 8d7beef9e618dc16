"""The progress a person follows: the bar on a terminal (simulated time, real-time factor,
ETA), a line every tenth elsewhere, nothing with --quiet, and the reporter's calls about every
PROGRESS_INTERVAL s of wall time, which never change what a run computes."""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np
import pytest

from quadsim.orchestrator.cosim import observers
from quadsim.orchestrator.cosim.observers import (PROGRESS_INTERVAL, ProgressDisplay,
                                                  ProgressReporter, RunInfo)


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


class FakeClock:
    """``clock()``: the time a test sets."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


BAR = re.compile(r"\rflight:\s+(\d+\.\d) % \[([#.]{20})\]  t = (\d+\.\d) / 150\.0 s  "
                 r"(\d+(?:\.\d+)?)x real time  ETA (\d+:\d\d)")


def test_a_terminal_shows_a_bar_with_the_simulated_time_the_speed_and_the_eta() -> None:
    clock = FakeClock()
    stream = Terminal()
    display = ProgressDisplay("flight", stream=stream, span=150.0, clock=clock)
    display(0.0)  # the run starts: the wall clock starts here
    clock.now += 10.0
    display(0.4)  # 60 s simulated in 10 s of wall time: 6x real time, 15 s left
    line = stream.getvalue().split("\r")[-1]
    m = BAR.match("\r" + line)
    assert m, line
    assert m.group(1) == "40.0" and m.group(2) == "#" * 8 + "." * 12
    assert m.group(3) == "60.0" and float(m.group(4)) == 6.0 and m.group(5) == "0:15"
    assert "\n" not in stream.getvalue()  # rewritten in place
    clock.now += 0.05  # less than REDRAW (0.1 s) later: not redrawn
    display(0.41)
    assert stream.getvalue().count("\r") == 2
    clock.now += 14.95  # 25 s in all: 150 s / 25 s = 6x
    display(1.0)  # the end: the line is finished, with the wall time taken
    assert stream.getvalue().endswith("\n")
    assert "100.0 % [" + "#" * 20 + "]  t = 150.0 / 150.0 s  6x real time  in 0:25" \
        in stream.getvalue()


def test_elsewhere_a_line_every_tenth_and_nothing_when_quiet() -> None:
    stream, quiet = io.StringIO(), io.StringIO()
    clock = FakeClock()
    display = ProgressDisplay("flight", stream=stream, span=150.0, clock=clock)
    silent = ProgressDisplay("flight", stream=quiet, span=150.0, quiet=True, clock=clock)
    for k in range(1001):  # a call every 0.1 % of the run
        clock.now += 0.01
        display(k / 1000)
        silent(k / 1000)
    lines = stream.getvalue().splitlines()
    assert [line.split("%")[0] for line in lines] == [
        f"flight: {10.0 * j:5.1f} " for j in range(1, 11)]
    assert "[" not in stream.getvalue() and "\r" not in stream.getvalue()
    assert "t = 15.0 / 150.0 s" in lines[0] and "ETA" in lines[0] and "in 0:10" in lines[-1]
    assert quiet.getvalue() == ""


def _reporter_calls(n: int, wall_per_step: float) -> list[tuple[float, float]]:
    """Drive a reporter as the execution does over ``n`` steps taking ``wall_per_step`` s each:
    the (wall time, fraction) of every call."""
    clock = FakeClock()
    seen: list[tuple[float, float]] = []
    reporter = ProgressReporter(lambda f: seen.append((clock.now, f)), clock=clock)
    reporter.start(RunInfo((), (), 0.0, 1e-3, n, 1))
    start = clock.now
    k = 0
    while k < n:
        k = min(n, reporter.next_step)
        clock.now = start + k * wall_per_step
        reporter.step_complete(k)
    reporter.finish(None)
    return seen


def test_a_slow_run_is_reported_about_every_quarter_second_of_wall_time() -> None:
    # 150 000 steps at 2 ms each (a 300 s run: a hundredth takes 3 s): after the first probes
    # (1, 5, 21, ... steps) the calls are PROGRESS_INTERVAL = 125 steps apart (a constant
    # speed: exactly; 1500 steps a hundredth is 12 intervals, so the hundredths add no call)
    seen = _reporter_calls(150_000, 2e-3)
    gaps = np.diff([t for t, _ in seen])
    assert gaps.max() <= PROGRESS_INTERVAL + 1e-9 and seen[-1][1] == 1.0
    assert 1200 <= len(seen) <= 1210  # 300 s / 0.25 s = 1200, the probes, 0.0 and 1.0
    fractions = [f for _, f in seen]
    assert all(b > a for a, b in zip(fractions, fractions[1:]))


def test_a_fast_run_is_reported_at_each_hundredth() -> None:
    seen = _reporter_calls(150_000, 1e-7)  # the whole run in 15 ms
    fractions = {f for _, f in seen}
    assert {j / 100 for j in range(101)} <= fractions and len(seen) <= 110


def test_the_reporter_ends_with_one_only_when_the_run_completed() -> None:
    seen: list[float] = []
    reporter = ProgressReporter(seen.append)
    reporter.start(RunInfo((), (), 0.0, 1e-3, 10, 1))
    reporter.finish(RuntimeError("stopped"))
    assert seen == [0.0]


# --------------------------------------------------------------------------------------------
# the compiled kernel and the command line
# --------------------------------------------------------------------------------------------
@pytest.mark.native
def test_the_progress_never_changes_the_results(monkeypatch: pytest.MonkeyPatch) -> None:
    from quadsim.orchestrator.application.api import simulate

    plain = simulate("closed_loop", flavour="compiled", stop_time=2.0)
    # a call after every step or so: the C kernel's chunks end at every one of them
    monkeypatch.setattr(observers, "PROGRESS_INTERVAL", 1e-9)
    seen: list[float] = []
    watched = simulate("closed_loop", flavour="compiled", stop_time=2.0, progress=seen.append)
    assert len(seen) > 1000  # 2000 steps: the kernel ran in more than a thousand chunks
    # bit identical (the bytes of every row): the same C calls in the same order
    assert plain.dtype == watched.dtype and plain.shape == watched.shape == (2001,)
    assert plain.tobytes() == watched.tobytes()


@pytest.mark.native
@pytest.mark.parametrize("quiet", [False, True])
def test_the_cli_logs_ten_lines_off_a_terminal_and_none_when_quiet(
        quiet: bool, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from quadsim.orchestrator.cli import main

    out = tmp_path / "run.csv"
    assert main(["run", "basic_thrust", "--compiled", "--stop-time", "0.5", "--no-plots",
                 "--output", str(out), *(["--quiet"] if quiet else [])]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines()
             if line.startswith("basic_thrust:")]
    if quiet:
        assert lines == []
        return
    assert [line.split("%")[0] for line in lines] == [
        f"basic_thrust: {10.0 * j:5.1f} " for j in range(1, 11)]
    assert "t = 0.0500 / 0.5000 s" in lines[0] and "x real time" in lines[0]


@pytest.mark.native
@pytest.mark.integration
def test_the_cli_draws_the_bar_on_a_real_terminal(tmp_path: Path) -> None:
    import os
    import pty
    import select
    import subprocess
    import sys

    main, sub = pty.openpty()
    # in-process (about 5x real time): a run of about a second, long enough for the bar to be
    # redrawn on its way (the compiled twins fly 5 s in a few milliseconds)
    proc = subprocess.Popen([sys.executable, "-m", "quadsim", "run", "closed_loop", "--in-process",
                             "--stop-time", "5", "--no-plots", "--output",
                             str(tmp_path / "run.csv")], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=sub, cwd=tmp_path)
    os.close(sub)
    seen = b""
    try:
        while select.select([main], [], [], 120)[0]:
            try:
                chunk = os.read(main, 4096)
            except OSError:  # EIO: the child closed the terminal
                break
            if not chunk:
                break
            seen += chunk
        assert proc.wait(timeout=120) == 0
    finally:
        os.close(main)
    text = seen.decode(errors="replace")
    draws = [d for d in re.split(r"[\r\n]+", text) if d.startswith("closed_loop:")]
    assert draws[0].startswith("closed_loop:   0.0 % [....................]  t = 0.000 / 5.000 s")
    assert any(re.search(r" % \[#+\.*\]  t = \d\.\d{3} / 5\.000 s  \S+x real time  ETA \d+:\d\d",
                         d) for d in draws), draws
    assert re.search(r"closed_loop: 100\.0 % \[#{20}\]  t = 5\.000 / 5\.000 s  \S+x real time  "
                     r"in \d+:\d\d *\r?\n", text), text


@pytest.mark.parametrize("quiet", [False, True])
def test_the_ground_truth_logs_its_progress_off_a_terminal_and_none_when_quiet(
        quiet: bool, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from quadsim.orchestrator.cli import main

    assert main(["truth", "basic_thrust", "--stop-time", "0.05", "--output",
                 str(tmp_path / "truth.csv"), *(["--quiet"] if quiet else [])]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines()
             if line.startswith("basic_thrust (ground truth):")]
    if quiet:
        assert lines == []
        return
    # 50 rows recorded (1 ms) after t0: a call at each row k, fraction k/51; a line at the
    # first call past each tenth (k = 6, 11, 16, ..., 46, then the end)
    assert [line.split("%")[0].split(": ")[1] for line in lines] == [
        f"{100 * k / 51:5.1f} " for k in (6, 11, 16, 21, 26, 31, 36, 41, 46)] + ["100.0 "]
    assert "t = 0.00588 / 0.05000 s" in lines[0] and "x real time" in lines[0]


def test_a_ticker_redraws_the_bar_while_nothing_is_done() -> None:
    import time

    from quadsim.orchestrator.cosim.observers import ticking

    stream = Terminal()
    display = ProgressDisplay("sweep", stream=stream)
    display(0.5)  # e.g. half of a sweep's runs, then a long run
    with ticking(display, every=0.01):
        deadline = time.monotonic() + 60
        while stream.getvalue().count("\r") < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
    drawn = stream.getvalue().count("\r")
    assert drawn >= 3  # redrawn by the ticker (at most every REDRAW = 0.1 s)
    assert all(d.startswith("sweep:  50.0 % [##########..........]")
               for d in stream.getvalue().split("\r")[1:])
    time.sleep(0.05)
    assert stream.getvalue().count("\r") == drawn  # the ticker stopped with the block
    display.close()
    assert stream.getvalue().endswith("\n")
