"""What watches a run: recorders of the results, and the progress.

The execution (:mod:`.execution`) hands every recorded row to each :class:`Observer` of the
run: ``start`` once with the column names, ``sample`` at ``t0`` and after every
``record_every``-th macro step (and the last one), or ``sample_block`` for many rows at once
(the C kernel's), ``finish`` once, with the exception that stopped the run or None (after
``stopped(t)`` when it stopped early). A *step observer* also keeps ``next_step`` and gets
``step_complete(k)`` once ``k`` macro steps are done. A new results format or a live plot is a
new observer; the time loop does not change.

- :class:`MemoryRecorder`: rows in a preallocated array, the :class:`~.results.Results` that
  :meth:`Master.run` returns; with ``keep_rows=False`` only the last row (a run whose rows go
  to a file: memory stays flat whatever the horizon).
- :class:`ProgressReporter`: a step observer calling ``progress(fraction)`` about every
  :data:`PROGRESS_INTERVAL` s of wall time (and at each hundredth of the run).
- :class:`ProgressDisplay`: the one progress display of the command line (a bar with the
  simulated time, the real-time factor and the ETA, redrawn in place on a terminal; a line
  every tenth otherwise), called with the fraction done.
"""

from __future__ import annotations

import contextlib
import math
import sys
import threading
import time as _time
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Protocol, Sequence, TextIO

import numpy as np

from quadsim.orchestrator.cosim.results import Results

__all__ = ["RunInfo", "Observer", "MemoryRecorder", "ProgressDisplay", "ProgressReporter",
           "rows_recorded", "ticking", "PROGRESS_CALLS", "PROGRESS_INTERVAL"]

#: a :class:`ProgressReporter` reports at least at every 1/PROGRESS_CALLS of a run (and more
#: often when that takes longer than :data:`PROGRESS_INTERVAL`)
PROGRESS_CALLS = 100
#: s of wall time a :class:`ProgressReporter` aims at between two calls (a terminal's display is
#: then redrawn 4 times a second)
PROGRESS_INTERVAL = 0.25


@dataclass(frozen=True)
class RunInfo:
    """What an observer learns at the start of a run.

    Attributes
    ----------
    columns : tuple of str
        ``"instance.variable"`` of every numeric column after ``time`` (Real, Integer and
        Boolean values, as float64)
    string_columns : tuple of str
        the recorded String variables (their values come as a tuple per row)
    t0, step_size : float
        start time and macro step, s
    n_steps : int
        macro steps of the run
    record_every : int
        a row every this many macro steps (and after the last)
    """

    columns: tuple[str, ...]
    string_columns: tuple[str, ...]
    t0: float
    step_size: float
    n_steps: int
    record_every: int

    @property
    def n_rows(self) -> int:
        """Rows of a complete run (the ``t0`` row included)."""
        return rows_recorded(self.n_steps, self.record_every)


def rows_recorded(n_steps: int, record_every: int) -> int:
    """Rows a complete run of ``n_steps`` macro steps records: t0, every ``record_every``-th
    step and the last one."""
    return 1 + n_steps // record_every + (1 if n_steps % record_every else 0)


class Observer(Protocol):
    """Receives the rows of a run."""

    def start(self, info: RunInfo) -> None:
        """Called once before the first row."""

    def sample(self, t: float, row: np.ndarray, strings: tuple[str, ...]) -> None:
        """One row: time ``t`` (s), the numeric values (a view: copy what you keep) and the
        String values."""

    def finish(self, error: BaseException | None) -> None:
        """Called once at the end; ``error`` is what stopped the run early, else None.

        An observer may also define ``stopped(t)``: the execution calls it just before
        ``finish(error)`` of a run that stopped early, with the time the run reached (s).
        The results files are observers too (:mod:`.recorders`)."""


class MemoryRecorder:
    """Keeps the rows in memory: every row (preallocated for the whole run), or with
    ``keep_rows=False`` the last one only (its memory is one row, whatever the horizon)."""

    def __init__(self, keep_rows: bool = True) -> None:
        self.keep_rows = bool(keep_rows)
        self.info: RunInfo | None = None
        self._rows: np.ndarray = np.zeros((0, 1))
        self._strings: list[tuple[str, ...]] = []
        self._n = 0
        self.rows = 0  # rows seen (kept or not)
        self.error: BaseException | None = None

    def start(self, info: RunInfo) -> None:
        self.info = info
        n = info.n_rows if self.keep_rows else 1
        self._rows = np.empty((n, 1 + len(info.columns)), dtype=np.float64)
        self._n = 0
        self.rows = 0

    def sample(self, t: float, row: np.ndarray, strings: tuple[str, ...]) -> None:
        if self.keep_rows:
            r = self._rows[self._n]
            self._n += 1
            if strings:
                self._strings.append(strings)
        else:
            r = self._rows[0]
            self._n = 1
            if strings:
                self._strings[:] = [strings]
        r[0] = t
        r[1:] = row
        self.rows += 1

    def sample_block(self, rows: np.ndarray, strings: Sequence[tuple[str, ...]] = ()) -> None:
        """Many rows at once (time first), as the C kernel records them."""
        n = len(rows)
        self.rows += n
        if not self.keep_rows:
            if n:
                self._rows[0] = rows[-1]
                self._n = 1
                if strings:
                    self._strings[:] = [strings[-1]]
            return
        self._rows[self._n:self._n + n] = rows
        self._strings.extend(strings)
        self._n += n

    def finish(self, error: BaseException | None) -> None:
        self.error = error

    def results(self, reason: str = "") -> Results:
        """The rows recorded so far (complete unless the run failed); with
        ``keep_rows=False`` the last row."""
        info = self.info
        columns = info.columns if info is not None else ()
        complete = self.error is None
        res = Results.from_columns(columns, self._rows[:self._n].copy() if not complete
                                   else self._rows[:self._n], complete=complete,
                                   reason=reason)
        if info is not None and info.string_columns:
            res = res.with_strings(info.string_columns, self._strings[:self._n])
        return res


class ProgressDisplay:
    """Progress on a stream (default stderr): ``ProgressDisplay(label)(fraction)``.

    On a terminal, one line rewritten in place at most every :attr:`REDRAW` s (and at the end):
    ``<label>:  42.0 % [########..........]  t = 63.00 / 150.00 s  6.1x real time  ETA 0:14``;
    otherwise a plain line each time another tenth is done. Nothing when ``quiet``. ``span``
    (s, optional; set by the run when None) adds the simulated time from ``t0`` (s) and the
    real-time factor; the ETA is the elapsed wall time scaled by the fraction left. The wall
    clock starts at the first call (the run's start, not the set-up before it).
    """

    STEPS = 10  # a line each tenth when the stream is not a terminal
    REDRAW = 0.1  # s, the shortest interval between two redraws on a terminal
    BAR = 20  # characters of the bar

    def __init__(self, label: str = "run", stream: TextIO | None = None, quiet: bool = False,
                 span: float | None = None, t0: float = 0.0,
                 clock: Callable[[], float] = _time.perf_counter) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.span = span
        self.t0 = t0
        self.clock = clock
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1  # the tenth last printed (not a terminal)
        self._drawn = -math.inf  # clock of the last redraw (a terminal)
        self._open = False  # an in-place line waiting for its end
        self._start: float | None = None
        self._fraction: float | None = None  # the last one drawn (for :meth:`tick`)
        self._lock = threading.Lock()  # whole lines when a ticker thread redraws

    def _text(self, fraction: float, elapsed: float) -> str:
        text = f"{self.label}: {100 * fraction:5.1f} %"
        if self.tty:
            full = int(self.BAR * min(max(fraction, 0.0), 1.0))
            text += f" [{'#' * full}{'.' * (self.BAR - full)}]"
        if self.span:
            sim = fraction * self.span
            d = max(1, min(6, 3 - math.floor(math.log10(self.span))))  # 150 s: 0.1 s
            text += f"  t = {self.t0 + sim:.{d}f} / {self.t0 + self.span:.{d}f} s"
            if elapsed > 0 and sim > 0:
                text += f"  {sim / elapsed:.3g}x real time"
        if 0 < fraction < 1 and elapsed > 0:
            text += f"  ETA {_clock_text(elapsed * (1 - fraction) / fraction)}"
        elif fraction >= 1:
            text += f"  in {_clock_text(elapsed)}"
        return text

    def __call__(self, fraction: float) -> None:
        if self.quiet:
            return
        with self._lock:
            self._draw(fraction)

    def tick(self) -> None:
        """Redraw the last fraction on a terminal (the ETA moves on between two calls: a
        sweep's long runs); :func:`ticking` calls it every second."""
        if self.tty and not self.quiet and self._open and self._fraction is not None:
            self(self._fraction)

    def _draw(self, fraction: float) -> None:
        self._fraction = fraction
        now = self.clock()
        if self._start is None:
            self._start = now
        elapsed = now - self._start
        if self.tty:
            if fraction >= 1.0 or now - self._drawn >= self.REDRAW:
                self._drawn = now
                self._open = fraction < 1.0
                self.stream.write("\r" + self._text(fraction, elapsed).ljust(79)
                                  + ("" if self._open else "\n"))
                self.stream.flush()
            return
        step = int(self.STEPS * fraction + 1e-9)
        if step > self._last and step > 0:
            self._last = step
            self.stream.write(self._text(fraction, elapsed) + "\n")
            self.stream.flush()

    def close(self) -> None:
        """End an in-place line (after an interrupted run)."""
        with self._lock:
            if self._open:
                self._open = False
                self.stream.write("\n")
                self.stream.flush()


@contextlib.contextmanager
def ticking(display: ProgressDisplay, every: float = 1.0) -> Iterator[ProgressDisplay]:
    """``display.tick()`` every ``every`` s from a daemon thread while the block runs (the
    display is redrawn at least once a second even when nothing is done meanwhile)."""
    stop = threading.Event()

    def loop() -> None:
        while not stop.wait(every):
            display.tick()

    thread = threading.Thread(target=loop, name="quadsim-progress", daemon=True)
    thread.start()
    try:
        yield display
    finally:
        stop.set()
        thread.join()


def _clock_text(seconds: float) -> str:
    """``m:ss``, or ``h:mm:ss`` from an hour."""
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


class ProgressReporter:
    """An observer calling ``progress(fraction)`` with 0.0 when the run starts, then about
    every :data:`PROGRESS_INTERVAL` s of wall time and at least at each hundredth of the run
    (:data:`PROGRESS_CALLS`), and with 1.0 at the end of a run that completed.

    It is a step observer: besides the rows, the execution calls ``step_complete(k)`` once
    ``k >= next_step`` macro steps are done (``next_step`` is the attribute it keeps). The
    next call is placed by the speed measured since the last one, as a step count (the time
    loop and the C kernel never read the clock; the kernel's chunk ends there), at most 4
    times further than the last interval's steps. It never changes what the run computes."""

    def __init__(self, progress: Callable[[float], None], *,
                 interval: float = 0.0, clock: Callable[[], float] = _time.perf_counter) -> None:
        self.progress = progress
        self.interval = interval or PROGRESS_INTERVAL
        self.clock = clock
        self.n_steps = 0
        self.next_step = 1
        self._k = 0
        self._at = 0.0

    def start(self, info: RunInfo) -> None:
        self.n_steps = info.n_steps
        self.next_step = min(1, info.n_steps) or 1
        self._k, self._at = 0, self.clock()
        if info.n_steps:
            self.progress(0.0)

    def sample(self, t: float, row: np.ndarray, strings: tuple[str, ...]) -> None:
        pass

    def step_complete(self, k: int) -> None:
        n = self.n_steps
        if k < n:
            self.progress(k / n)
        now = self.clock()
        made, took = k - self._k, now - self._at
        ahead = round(made * self.interval / took) if took > 0 else 4 * made
        ahead = max(1, min(ahead, 4 * made))
        hundredth = -(-(k * PROGRESS_CALLS // n + 1) * n // PROGRESS_CALLS)  # ceil: > k
        self.next_step = min(k + ahead, hundredth, n)
        self._k, self._at = k, now

    def finish(self, error: BaseException | None) -> None:
        if error is None and self.n_steps:
            self.progress(1.0)


def observers_of(items: Sequence[Any] | None) -> list[Any]:
    """``items`` as a list (None: none)."""
    return list(items or ())
