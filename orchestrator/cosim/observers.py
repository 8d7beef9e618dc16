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
- :class:`ProgressReporter`: a step observer calling ``progress(fraction)`` at most
  :data:`PROGRESS_CALLS` times a run.
- :class:`ProgressDisplay`: the one progress display of the command line (a percentage updated
  in place on a terminal, a line every quarter otherwise), called with the fraction done.
"""

from __future__ import annotations

import sys
import time as _time
from dataclasses import dataclass
from typing import Any, Callable, Protocol, Sequence, TextIO

import numpy as np

from quadsim.orchestrator.cosim.results import Results

__all__ = ["RunInfo", "Observer", "MemoryRecorder", "ProgressDisplay", "ProgressReporter",
           "rows_recorded", "PROGRESS_CALLS"]

#: a :class:`ProgressReporter` calls its callback at most this many times a run (plus 1.0)
PROGRESS_CALLS = 100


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

    On a terminal, one line ``<label>:  42 %  t = 63.0 s  6.1x real time`` rewritten in place;
    otherwise a line at each quarter. Nothing when ``quiet``. ``span`` (s, optional) adds the
    simulated time and the speed.
    """

    QUARTERS = 4

    def __init__(self, label: str = "run", stream: TextIO | None = None, quiet: bool = False,
                 span: float | None = None) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.span = span
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1
        self._start = _time.perf_counter()

    def _text(self, fraction: float) -> str:
        text = f"{self.label}: {100 * fraction:5.1f} %"
        if self.span:
            elapsed = _time.perf_counter() - self._start
            sim = fraction * self.span
            speed = f"{sim / elapsed:6.1f}x real time" if elapsed > 0 else ""
            text += f"  t = {sim:8.2f} s  {speed}"
        return text

    def __call__(self, fraction: float) -> None:
        if self.quiet:
            return
        if self.tty:
            pct = int(1000 * fraction)
            if pct != self._last:
                self._last = pct
                end = "\n" if fraction >= 1.0 else ""
                self.stream.write("\r" + self._text(fraction) + end)
                self.stream.flush()
            return
        quarter = int(self.QUARTERS * fraction + 1e-9)
        if quarter > self._last and quarter > 0:
            self._last = quarter
            self.stream.write(self._text(quarter / self.QUARTERS) + "\n")
            self.stream.flush()

    def close(self) -> None:
        """End an in-place line (after an interrupted run)."""
        if self.tty and not self.quiet and 0 <= self._last < 1000:
            self.stream.write("\n")
            self.stream.flush()


class ProgressReporter:
    """An observer calling ``progress(fraction)`` at most :data:`PROGRESS_CALLS` times a run
    (every ``ceil(n_steps/PROGRESS_CALLS)`` macro steps), and with 1.0 at the end of a run
    that completed.

    It is a step observer: besides the rows, the execution calls ``step_complete(k)`` once
    ``k >= next_step`` macro steps are done (``next_step`` is the attribute it keeps)."""

    def __init__(self, progress: Callable[[float], None]) -> None:
        self.progress = progress
        self.n_steps = 0
        self.every = 1
        self.next_step = 1

    def start(self, info: RunInfo) -> None:
        self.n_steps = info.n_steps
        self.every = max(1, -(-info.n_steps // PROGRESS_CALLS))  # ceil: <= 100 calls
        self.next_step = self.every

    def sample(self, t: float, row: np.ndarray, strings: tuple[str, ...]) -> None:
        pass

    def step_complete(self, k: int) -> None:
        self.progress(k / self.n_steps)
        self.next_step = (k // self.every + 1) * self.every

    def finish(self, error: BaseException | None) -> None:
        if error is None and self.n_steps % self.every:
            self.progress(1.0)


def observers_of(items: Sequence[Any] | None) -> list[Any]:
    """``items`` as a list (None: none)."""
    return list(items or ())
