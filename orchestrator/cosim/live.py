"""Observers that watch a run against the wall clock: the live view's feed and real-time pacing.

Both are observers of the master (:mod:`.observers`): the time loop does not change, and the
numbers of a run are the same with or without them (they read the rows, never write them).

- :class:`LiveFeed`: the samples of a running flight for a client (the browser app's live
  tab), thread-safe, each batch numbered in order: ``since(seq)`` gives what came after.
- :class:`LiveObserver`: keeps one row in ``stride`` (at most :data:`LIVE_POINTS` rows a run)
  and hands what it kept to a :class:`LiveFeed` at most ``rate`` times a second of wall time.
  Its cost per recorded row is a counter; a block of rows from the C kernel is sliced once.
  With the kernel it is also a step observer, so the kernel's chunks are short enough for the
  updates to come at that rate.
- :class:`RealtimePacer`: a step observer that sleeps so that simulated time advances at
  ``factor`` times the wall clock, checked every :data:`PACE_SPAN` of simulated time (the C
  kernel then runs chunks of at most that span); it keeps the lag behind the wall clock and
  counts the overruns (an interval whose computation took longer than its real-time budget).
"""

from __future__ import annotations

import math
import threading
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from quadsim.orchestrator.cosim.algorithms import KERNEL_CHUNKS
from quadsim.orchestrator.cosim.observers import RunInfo

__all__ = [
    "LIVE_POINTS",
    "LIVE_RATE",
    "PACE_SPAN",
    "LiveFeed",
    "LiveObserver",
    "PacingReport",
    "RealtimePacer",
]

#: a live view keeps at most about this many rows of a run (one in ``n_rows // LIVE_POINTS``)
LIVE_POINTS = 3000
#: updates a second of wall time the live observer hands to its feed (at most)
LIVE_RATE = 20.0
#: columns a live view streams when none of those it asked for is recorded
FALLBACK_COLUMNS = 8
#: simulated time between two checks of the real-time pacer, s (the kernel's longest chunk)
PACE_SPAN = 0.01


class LiveFeed:
    """The samples of one run at a time, for clients that poll.

    A batch is ``{"seq", "time": [...], "values": {column: [...]}}``; ``seq`` counts from 1.
    :meth:`start` begins a new run (its ``run`` number goes up), :meth:`end` marks it over
    (``error``: the message of a run that stopped early, else None)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._batches: list[dict[str, Any]] = []
        self.run = 0
        self.columns: tuple[str, ...] = ()
        self.label = ""
        self.done = False
        self.error: str | None = None
        self.fraction = 0.0
        self.t_end = 0.0
        self.delivered = 0  # the highest seq a client has been given
        self.clients = 0  # polls answered
        self.changed = threading.Condition(self._lock)

    def start(self, columns: Sequence[str], label: str = "", t_end: float = 0.0) -> None:
        with self._lock:
            self.run += 1
            self._batches = []
            self.columns = tuple(columns)
            self.label = label
            self.done = False
            self.error = None
            self.fraction = 0.0
            self.t_end = float(t_end)
            self.delivered = 0
            self.changed.notify_all()

    def publish(self, times: np.ndarray, values: np.ndarray, fraction: float) -> None:
        """One batch: ``times`` shape (n,), ``values`` shape (n, columns)."""
        with self._lock:
            cols = {c: values[:, j].tolist() for j, c in enumerate(self.columns)}
            self._batches.append({"seq": len(self._batches) + 1, "time": times.tolist(),
                                  "values": cols})
            self.fraction = float(fraction)
            self.changed.notify_all()

    def end(self, error: str | None = None) -> None:
        with self._lock:
            self.done = True
            self.error = error
            if error is None:
                self.fraction = 1.0
            self.changed.notify_all()

    @property
    def last_seq(self) -> int:
        with self._lock:
            return len(self._batches)

    def since(self, seq: int, run: int | None = None) -> dict[str, Any]:
        """What a client that has batch ``seq`` of run ``run`` is missing (a client of an
        earlier run gets the whole current run)."""
        with self._lock:
            if run is not None and run != self.run:
                seq = 0
            batches = self._batches[max(0, int(seq)):]
            last = len(self._batches)
            self.delivered = max(self.delivered, last)
            self.clients += 1
            return {"run": self.run, "label": self.label, "columns": list(self.columns),
                    "batches": batches, "seq": last, "done": self.done, "error": self.error,
                    "fraction": self.fraction, "t_end": self.t_end}

    def wait_delivered(self, timeout: float) -> bool:
        """Wait until a client has been given every batch of an ended run (or ``timeout`` s
        of wall time); True if it was."""
        deadline = _time.monotonic() + timeout
        with self._lock:
            while not (self.done and self.delivered >= len(self._batches) and self.clients):
                left = deadline - _time.monotonic()
                if left <= 0:
                    return False
                self.changed.wait(min(left, 0.05))
            return True

    def wait_client(self, timeout: float) -> bool:
        """Wait until some client has polled (or ``timeout`` s); True if one did."""
        deadline = _time.monotonic() + timeout
        with self._lock:
            while not self.clients:
                left = deadline - _time.monotonic()
                if left <= 0:
                    return False
                self.changed.wait(min(left, 0.05))
            return True


class LiveObserver:
    """Streams a decimated copy of the rows of a run to a :class:`LiveFeed`.

    Parameters
    ----------
    feed : LiveFeed
    columns : sequence of str, optional
        the recorded columns to stream (default: every one)
    rate : float
        batches a second of wall time, at most (:data:`LIVE_RATE`)
    points : int
        rows kept of a whole run, about (:data:`LIVE_POINTS`)
    """

    def __init__(self, feed: LiveFeed, columns: Sequence[str] | None = None,
                 rate: float = LIVE_RATE, points: int = LIVE_POINTS, label: str = "") -> None:
        self.feed = feed
        self.wanted = None if columns is None else tuple(columns)
        self.period = 1.0 / float(rate)
        self.points = int(points)
        self.label = label
        self.next_step: int | None = None
        self._index: np.ndarray = np.zeros(0, dtype=np.intp)
        self._rows: list[np.ndarray] = []
        self._count = 0
        self._stride = 1
        self._due = 0.0
        self._n_rows = 1
        self._every = 1
        self._step_span = 1
        self._n_steps = 0
        self._block_index: np.ndarray = np.zeros(1, dtype=np.intp)
        self._kept: np.ndarray = np.empty((0, 1))
        self._n_kept = 0

    def start(self, info: RunInfo) -> None:
        names = info.columns if self.wanted is None else \
            tuple(c for c in self.wanted if c in info.columns)
        if not names:  # none of the wanted columns (another system): its first few
            names = info.columns[:FALLBACK_COLUMNS]
        self._index = np.array([info.columns.index(c) for c in names], dtype=np.intp)
        self._block_index = np.concatenate([[0], self._index + 1])
        self._n_rows = info.n_rows
        self._stride = max(1, info.n_rows // max(1, self.points))
        self._every = info.record_every
        self._count = 0
        self._rows = []
        self._kept = np.empty((0, len(names) + 1))
        self._n_kept = 0
        self._due = _time.perf_counter() + self.period
        # the C kernel records in chunks (KERNEL_CHUNKS a run): asking for the same span
        # keeps the batches coming and adds no chunk (the Python algorithms ignore it)
        self._step_span = max(1, -(-info.n_steps // KERNEL_CHUNKS))
        self._n_steps = info.n_steps
        self.next_step = min(self._step_span, info.n_steps)
        self.feed.start(names, self.label, info.t0 + info.n_steps * info.step_size)

    def sample(self, t: float, row: np.ndarray, strings: tuple[str, ...]) -> None:
        count = self._count
        self._count = count + 1
        if count % self._stride == 0 or self._count == self._n_rows:
            kept = self._kept
            if self._n_kept == len(kept):  # room for a second of rows at the rate
                self._flush_kept()
                kept = self._kept = np.empty((64, len(self._index) + 1))
            out = kept[self._n_kept]
            out[0] = t
            row.take(self._index, out=out[1:])
            self._n_kept += 1
            now = _time.perf_counter()
            if now >= self._due:
                self._flush(now)

    def _flush_kept(self) -> None:
        if self._n_kept:
            self._rows.append(self._kept[:self._n_kept])
            self._kept = self._kept[self._n_kept:]
            self._n_kept = 0

    def sample_block(self, rows: np.ndarray, strings: Sequence[tuple[str, ...]] = ()) -> None:
        self._flush_kept()  # (the t0 row came alone, through sample)
        n = len(rows)
        first = self._count
        self._count = first + n
        offset = (-first) % self._stride  # the first row of the block on the stride
        picked = rows[offset::self._stride, self._block_index]
        if self._count == self._n_rows and n and (n - 1 < offset
                                                  or (n - 1 - offset) % self._stride):
            picked = np.vstack([picked, rows[-1:, self._block_index]])  # the run's last row
        if len(picked):
            self._rows.append(picked)
        now = _time.perf_counter()
        if now >= self._due:
            self._flush(now)

    def step_complete(self, k: int) -> None:
        self.next_step = min(k + self._step_span, self._n_steps)

    def _flush(self, now: float) -> None:
        self._due = now + self.period
        self._flush_kept()
        if not self._rows:
            return
        block = np.vstack(self._rows)
        self._rows = []
        self.feed.publish(block[:, 0], block[:, 1:], self._count / self._n_rows)

    def finish(self, error: BaseException | None) -> None:
        self._flush(_time.perf_counter())
        self.feed.end(None if error is None else (str(error) or type(error).__name__))


@dataclass
class PacingReport:
    """How a paced run kept to the wall clock.

    Attributes
    ----------
    factor : float
        simulated seconds per wall-clock second asked for
    wall : float
        wall time from the first to the last check, s
    simulated : float
        simulated time over the same span, s
    max_lag : float
        the most the run was behind the wall clock at a check, s (0: never behind)
    final_lag : float
        behind the wall clock at the end, s
    overruns : int
        intervals whose computation took longer than their real-time budget
    worst_overrun : float
        the longest of those, s of computation beyond the budget
    checks : int
        the pacer's checks
    """

    factor: float
    wall: float = 0.0
    simulated: float = 0.0
    max_lag: float = 0.0
    final_lag: float = 0.0
    overruns: int = 0
    worst_overrun: float = 0.0
    checks: int = 0
    first_overrun_at: float | None = field(default=None)

    def text(self) -> str:
        """One line for the log."""
        line = (f"real time x{self.factor:g}: {self.simulated:.6g} s simulated in "
                f"{self.wall:.6g} s wall; lag at the end {1e3 * self.final_lag:.1f} ms, "
                f"at most {1e3 * self.max_lag:.1f} ms")
        if self.overruns:
            line += (f"; {self.overruns} overrun(s) of the {self.checks} intervals (an interval "
                     f"computed slower than real time, the worst by "
                     f"{1e3 * self.worst_overrun:.1f} ms, the first at t = "
                     f"{self.first_overrun_at:.6g} s)")
        else:
            line += "; no overrun"
        return line


class RealtimePacer:
    """A step observer that paces a run to ``factor`` times the wall clock.

    Every ``span`` of simulated time (:data:`PACE_SPAN`, at least one macro step) it compares
    the simulated time reached with the wall time since the first row and sleeps off any
    lead; ``report`` (a :class:`PacingReport`) says how it went, and ``on_report`` (optional)
    gets it when the run ends."""

    def __init__(self, factor: float = 1.0, span: float = PACE_SPAN,
                 on_report: Callable[[PacingReport], None] | None = None,
                 clock: Callable[[], float] = _time.perf_counter,
                 sleep: Callable[[float], None] = _time.sleep) -> None:
        factor = float(factor)
        if not (math.isfinite(factor) and factor > 0):
            raise ValueError(f"the real-time factor must be a positive number, got {factor!r}")
        self.factor = factor
        self.span = float(span)
        self.on_report = on_report
        self.clock, self.sleep = clock, sleep
        self.report = PacingReport(factor)
        self.next_step: int | None = None
        self._every = 1
        self._h = 0.0
        self._t0 = 0.0
        self._origin: float | None = None
        self._last_wall = 0.0
        self._last_k = 0
        self._n_steps = 0

    def start(self, info: RunInfo) -> None:
        self._h = info.step_size
        self._t0 = info.t0
        self._every = max(1, int(round(self.span / info.step_size)))
        self._n_steps = info.n_steps
        self.next_step = min(self._every, info.n_steps)
        self._origin = None
        self._last_k = 0
        self.report = PacingReport(self.factor)

    def sample(self, t: float, row: np.ndarray, strings: tuple[str, ...]) -> None:
        if self._origin is None:  # the t0 row: the clock starts after the initialisation
            self._origin = self._last_wall = self.clock()

    def sample_block(self, rows: np.ndarray, strings: Sequence[tuple[str, ...]] = ()) -> None:
        if self._origin is None:
            self._origin = self._last_wall = self.clock()

    def step_complete(self, k: int) -> None:
        now = self.clock()
        if self._origin is None:
            self._origin = self._last_wall = now
        rep = self.report
        budget = (k - self._last_k) * self._h / self.factor
        used = now - self._last_wall
        if used > budget:
            rep.overruns += 1
            rep.worst_overrun = max(rep.worst_overrun, used - budget)
            if rep.first_overrun_at is None:
                rep.first_overrun_at = self._t0 + self._last_k * self._h
        target = self._origin + k * self._h / self.factor
        lag = now - target
        if lag < 0:
            self.sleep(-lag)
            now = self.clock()
            lag = max(0.0, now - target)
        rep.max_lag = max(rep.max_lag, lag)
        rep.final_lag = lag
        rep.checks += 1
        rep.simulated = k * self._h
        rep.wall = now - self._origin
        self._last_wall = now
        self._last_k = k
        self.next_step = min(k + self._every, self._n_steps)

    def finish(self, error: BaseException | None) -> None:
        if self.on_report is not None:
            self.on_report(self.report)
