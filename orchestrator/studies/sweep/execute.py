"""Execution on dask.distributed: one task per run, rows gathered as they complete.

Before any worker starts, :func:`run_sweep` checks the study: the spec was checked when it was
parsed; the run function then checks one run's set-up (:meth:`SimulateRun.check`: the scenario,
every parameter name and the step through :func:`quadsim.orchestrator.application.assemble.assemble`, which
reads the model descriptions and loads no FMU) and prepares (the FMI path builds missing FMUs
once, in the client). A spec that names an unknown scenario, instance or variable
fails there with one :class:`SpecError`, not once per run on the cluster.

Runs are pulled from the lazy expansion as workers free up (at most ``IN_FLIGHT_PER_THREAD``
tasks per worker thread queued), so ``max_runs`` applies before anything is expanded and a
grid of any size costs memory only for the rows it has produced. A Ctrl-C (SIGINT) or a SIGTERM
stops the sweep the same way: the rows gathered so far are written (atomically), pending tasks
cancelled, the cluster closed, its scratch folder removed, and :class:`SweepInterrupted` raised
naming the signal; the next call resumes. The LocalCluster's worker processes ignore both
signals (a signal sent to the whole process group, as a terminal's Ctrl-C or a service
manager's stop, reaches only the client, which closes them), and write their temporary files in
the cluster's own scratch folder, so a worker stopped in the middle of a run leaves nothing in
the system's temporary folder.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import os
import shutil
import signal
import socket
import tempfile
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import numpy as np

from quadsim.orchestrator.base import defaults, interrupts
from quadsim.orchestrator.base.flavour import Flavour
from quadsim.orchestrator.studies import metrics as _metrics
from quadsim.orchestrator.studies.sweep.expansion import Expansion, Run, expand
from quadsim.orchestrator.studies.sweep.plots import SUMMARY_PNG, plot_summary
from quadsim.orchestrator.studies.sweep.spec import Linspace, SpecError, SweepSpec
from quadsim.orchestrator.studies.sweep.tables import (FIXED_COLUMNS, TAIL_COLUMNS, frame,
                                                       nan_metrics, read_table, write_table)
from quadsim.orchestrator.base.errors import SweepInterrupted

__all__ = ["RunFn", "RunFunction", "SimulateRun", "SweepResult", "SweepInterrupted",
           "execute_run", "make_client", "close_client", "run_sweep", "FLUSH_INTERVAL",
           "PROGRESS_FRACTION", "IN_FLIGHT_PER_THREAD"]

logger = logging.getLogger("quadsim.orchestrator.studies.sweep")

RunFn = Callable[[str, dict, "float | None", bool], np.ndarray]

FLUSH_INTERVAL = 2.0        # s, longest time between two table writes while runs complete
PROGRESS_FRACTION = 20      # default progress line every 1/20 of the runs
IN_FLIGHT_PER_THREAD = 2    # tasks queued per worker thread: every worker has its next run
                            # ready, and the expansion is pulled no further than that
MIN_IN_FLIGHT = 4           # tasks queued when the scheduler reports no worker yet
_DASK_LOGGERS = ("distributed", "distributed.scheduler", "distributed.nanny", "distributed.core",
                 "distributed.worker", "distributed.http", "distributed.worker.state_machine")


class RunFunction:
    """Base of the run functions that can prepare and check a sweep before workers start.

    A plain callable ``run_fn(scenario, overrides, stop_time, in_process) -> structured array``
    is a run function too; deriving from this class adds the two hooks :func:`run_sweep`
    calls in the client, ``check`` then ``prepare``, before it starts the cluster.
    """

    def prepare(self, scenario: str, in_process: bool) -> None:
        """Make what every run needs and no worker should make (nothing here)."""

    def check(self, spec: SweepSpec, run: Run) -> None:
        """Raise :class:`SpecError` if ``run`` cannot be set up (nothing checked here)."""

    def __call__(self, scenario: str, overrides: dict, stop_time: float | None,
                 in_process: bool) -> np.ndarray:
        raise NotImplementedError


@dataclass(frozen=True)
class SimulateRun(RunFunction):
    """The default run function: :func:`quadsim.orchestrator.application.api.simulate` with a fixed step and
    exchange algorithm.

    Called as ``run_fn(scenario, overrides, stop_time, in_process)``; picklable, so it travels
    to the workers, and imports the API there. ``step_size`` None is the system's own step,
    else :data:`quadsim.orchestrator.base.defaults.STEP_SIZE`.
    """

    step_size: float | None = None
    algorithm: str = defaults.ALGORITHM
    fmu_dir: str | None = None  # FMI path: the FMUs' folder (default: ./fmus)
    path: str = "auto"          # spec.path: auto or a Flavour value

    def _flavour(self, scenario: str, in_process: bool) -> dict:
        if self.path == "auto":
            if not in_process:
                return {"flavour": Flavour.PYTHONFMU}
            from quadsim.orchestrator.application.api import fast_path
            return fast_path(scenario)
        return {"flavour": Flavour.parse(self.path)}

    def prepare(self, scenario: str, in_process: bool) -> None:
        """Build the scenario's missing or stale FMUs, once, in the client (workers that each
        rebuilt them would race on the files: "File is not a zip file" in half the runs of a
        2-worker FMI sweep, measured)."""
        if self._flavour(scenario, in_process)["flavour"] is Flavour.PYTHONFMU:
            from quadsim.orchestrator.application.assemble import ScenarioError, prepare_fmus

            try:
                prepare_fmus(scenario, self.fmu_dir)
            except ScenarioError as exc:
                raise SpecError(f"{exc}") from None

    def check(self, spec: SweepSpec, run: Run) -> None:
        """Assemble ``run`` as a worker would (scenario, names, values, step, algorithm checked
        against the model descriptions; no FMU loaded), then the type of every value the spec
        lists against its variable's (:func:`~quadsim.orchestrator.ssp.units.check_types`: a
        text for a Real is refused here, not in a worker); a :class:`SpecError` naming the
        spec file if it cannot be."""
        from quadsim.orchestrator.application.assemble import ScenarioError, assemble
        from quadsim.orchestrator.base.errors import SspError
        from quadsim.orchestrator.ssp.units import check_types

        try:
            assembly = assemble(spec.scenario, stop_time=spec.stop_time,
                                step_size=self.step_size, algorithm=self.algorithm,
                                overrides=dict(run.values), fmu_dir=self.fmu_dir,
                                **self._flavour(spec.scenario, spec.in_process))
            for name, axis in [*spec.grid.items(), *((k, (v,)) for k, v in
                                                     spec.constants.items())]:
                if not isinstance(axis, Linspace):  # a linspace holds floats only
                    for value in axis:
                        check_types({name: value}, assembly.variables, {}, "[parameters]")
        except SspError as exc:
            text = str(exc).replace("--set: ", "[parameters]: ", 1)
            raise SpecError(f"{spec.source}: {text}") from None
        except ScenarioError as exc:
            raise SpecError(f"{spec.source}: {exc}") from None

    def __call__(self, scenario: str, overrides: dict, stop_time: float | None,
                 in_process: bool) -> np.ndarray:
        from quadsim.orchestrator.application.api import simulate  # in the worker: the FMU stack loads there
        return simulate(scenario, stop_time=stop_time, step_size=self.step_size,
                        algorithm=self.algorithm, overrides=overrides, fmu_dir=self.fmu_dir,
                        **self._flavour(scenario, in_process))


def execute_run(run: Run, spec: SweepSpec, run_fn: RunFn) -> dict[str, Any]:
    """Run one co-simulation and return its table row (never raises for a failed run).

    Parameters
    ----------
    run : Run
        the run
    spec : SweepSpec
        the study (scenario, stop time, path, windows, metrics kept)
    run_fn : callable
        ``run_fn(scenario, overrides, stop_time, in_process) -> structured array``

    Returns
    -------
    dict
        ``run_index, run_id, seed``, the parameter values, the kept metrics, ``wall_time`` (s),
        ``error`` ("" on success, else ``"ExceptionType: message"``) and ``worker``
        (``host:pid``)
    """
    keep = spec.metric_columns()
    row: dict[str, Any] = {"run_index": run.index, "run_id": run.run_id, "seed": run.seed}
    row.update(run.values)
    t0 = time.perf_counter()
    try:
        results = run_fn(spec.scenario, dict(run.values), spec.stop_time, spec.in_process)
        found = _metrics.flight_metrics(results, spec.windows)
        row.update({k: found[k] for k in keep})
        error = ""
    except Exception as exc:  # noqa: BLE001 - a failed run is recorded, the sweep goes on
        row.update(nan_metrics(keep))
        error = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    row["wall_time"] = time.perf_counter() - t0
    row["error"] = error
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    table : pandas.DataFrame
        every row in the output table (previous and new), sorted by run_index
    out_dir : pathlib.Path
        output folder
    n_total : int
        runs in the full expansion
    n_executed, n_skipped, n_failed : int
        runs executed now, runs skipped because already in the table (when ``max_runs`` stopped
        the expansion early: the table's rows found at their index), failed among the executed
    elapsed : float
        s, from the first submission to the last result (excludes cluster start-up)
    """

    table: Any
    out_dir: Path
    n_total: int
    n_executed: int
    n_skipped: int
    n_failed: int
    elapsed: float

    @property
    def throughput(self) -> float:
        """Executed runs per second of :attr:`elapsed`."""
        return self.n_executed / self.elapsed if self.elapsed > 0 else math.nan


#: what stops a sweep: ignored by its LocalCluster's workers and while it saves and closes
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def _signals_ignored() -> Iterator[None]:
    """SIGINT and SIGTERM ignored in this block (main thread only; elsewhere a no-op).

    Worker processes started here inherit the ignored signals (an ignored signal survives
    fork and exec, and Python then installs no handler), so a Ctrl-C in the terminal or a
    SIGTERM to the process group reaches only the client; the client then closes the cluster
    (the nanny stops a busy worker with SIGKILL after its timeout). A signal during the block
    itself is discarded: the cluster's start-up, and the final save and close, which a second
    signal must not cut short."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, signal.SIG_IGN) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def _positive(name: str, value: int | None, low: int) -> None:
    if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                              or value < low):
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")


def make_client(scheduler: str | None = None, n_workers: int | None = None):
    """A dask client: ``Client(scheduler)``, or a new LocalCluster of worker processes.

    Parameters
    ----------
    scheduler : str, optional
        address of a running scheduler (``tcp://host:8786``)
    n_workers : int, optional
        LocalCluster size, >= 1 (default ``os.cpu_count()``); one thread per worker process,
        since each task is a CPU-bound Python co-simulation. The workers ignore SIGINT and
        SIGTERM: a signal stops the client, which closes them. Their scratch space and
        temporary files (``TMPDIR``: the FMUs a run unpacks) are in one new folder, removed by
        :func:`close_client`.
    """
    _positive("n_workers", n_workers, 1)
    from dask.distributed import Client, LocalCluster
    if not logger.isEnabledFor(logging.DEBUG):
        # the scheduler's and workers' life-cycle messages drown the sweep's own progress
        for name in _DASK_LOGGERS:
            logging.getLogger(name).setLevel(logging.WARNING)
    if scheduler:
        return Client(scheduler)
    n = n_workers or os.cpu_count() or 1
    scratch = Path(tempfile.mkdtemp(prefix="quadsim-sweep-"))
    try:
        (scratch / "tmp").mkdir()
        with _signals_ignored():
            # no dashboard, and the scheduler's HTTP routes on a free port: a second sweep on
            # the machine would otherwise warn "Port 8787 is already in use"
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR,
                                   local_directory=str(scratch),
                                   env={"TMPDIR": str(scratch / "tmp")},
                                   scheduler_kwargs={"dashboard": False,
                                                     "dashboard_address": ":0",
                                                     "local_directory": str(scratch)})
            client = Client(cluster)
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        raise
    client._quadsim_scratch = scratch  # type: ignore[attr-defined]
    return client


def close_client(client) -> None:
    """Close ``client`` and, if it owns one, its LocalCluster, and remove the cluster's
    scratch folder (:func:`make_client`)."""
    cluster = getattr(client, "cluster", None)
    scratch = getattr(client, "_quadsim_scratch", None)
    try:
        client.close()
        if cluster is not None:
            cluster.close()
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)


def _matching_rows(rows: Iterable[dict[str, Any]], runs: Expansion) -> int:
    """Rows of the table that are runs of this expansion at their own index (one run computed
    per row, none for the rest of the expansion)."""
    n = 0
    for r in rows:
        try:
            i = int(r["run_index"])
        except (KeyError, TypeError, ValueError):
            continue
        if 0 <= i < len(runs) and runs[i].run_id == str(r["run_id"]):
            n += 1
    return n


@dataclass
class _Scan:
    """What the walk through the expansion has seen so far."""

    skipped: int = 0
    repeats: int = 0
    complete: bool = False


def _pending(runs: Iterable[Run], done: set[str], found: set[str], scan: _Scan,
             name: str) -> Iterator[Run]:
    """The runs not in ``done``, lazily; a run repeating the values of an earlier one is
    skipped with a warning."""
    queued: set[str] = set()
    for run in runs:
        if run.run_id in done:
            found.add(run.run_id)
            scan.skipped += 1
        elif run.run_id in queued:
            scan.repeats += 1
            if scan.repeats == 1:
                logger.warning("sweep %s: run %d repeats the values of an earlier run, skipped "
                               "(as every repeat; counted at the end)", name, run.index)
        else:
            queued.add(run.run_id)
            yield run
    scan.complete = True


def _window(client) -> int:
    try:
        threads = sum(client.nthreads().values())
    except Exception:  # noqa: BLE001 - a scheduler that cannot say: the minimum
        threads = 0
    return max(MIN_IN_FLIGHT, IN_FLIGHT_PER_THREAD * threads)


def run_sweep(spec: SweepSpec, out_dir: str | os.PathLike, *, client=None,
              scheduler: str | None = None, n_workers: int | None = None,
              max_runs: int | None = None, run_fn: RunFn | None = None,
              retry_failed: bool = False, progress_every: int | None = None,
              plot: bool = True, progress: Callable[[float], None] | None = None
              ) -> SweepResult:
    """Run (or resume) a sweep on dask.distributed and write its table.

    Parameters
    ----------
    spec : SweepSpec
        the study
    out_dir : path
        output folder (``results.parquet``, ``results.csv``, ``summary.png``)
    client : dask.distributed.Client, optional
        an existing client (not closed); else one is made with :func:`make_client`
    scheduler, n_workers : optional
        passed to :func:`make_client` when ``client`` is None (``n_workers`` >= 1)
    max_runs : int, optional
        execute at most this many (>= 0) of the pending runs (the rest stay pending for a
        rerun); 0 checks the set-up and runs nothing
    run_fn : callable, optional
        ``run_fn(scenario, overrides, stop_time, in_process)``; default
        :class:`SimulateRun` with the spec's step and algorithm
    retry_failed : bool
        rerun the runs recorded with an error
    progress_every : int, optional
        log a progress line every this many (>= 1) completed runs (default: N/20, at least 1)
    plot : bool
        write ``summary.png`` at the end
    progress : callable, optional
        ``progress(fraction of the planned runs done)``: 0.0 when the first run is submitted,
        then after each finished run, instead of the progress lines (e.g. a terminal's
        :class:`~quadsim.orchestrator.cosim.observers.ProgressDisplay`)

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        ``n_workers``, ``max_runs`` or ``progress_every`` out of range
    SpecError
        the run function's check of the first pending run failed (before any worker started)
    SweepInterrupted
        Ctrl-C (SIGINT) or SIGTERM: the table holds every row gathered until then, the cluster
        is closed
    """
    _positive("n_workers", n_workers, 1)
    _positive("max_runs", max_runs, 0)
    _positive("progress_every", progress_every, 1)
    out = Path(out_dir)
    fn = run_fn if run_fn is not None else SimulateRun(spec.step_size, spec.algorithm,
                                                       path=spec.path)
    runs = expand(spec)
    columns = [*FIXED_COLUMNS, *spec.order, *spec.metric_columns(), *TAIL_COLUMNS]
    previous = read_table(out)
    rows: list[dict[str, Any]] = [] if previous is None else previous.to_dict("records")
    if retry_failed:
        rows = [r for r in rows if not r.get("error")]
    done = {str(r["run_id"]) for r in rows}
    matched = _matching_rows(rows, runs)
    found: set[str] = set()
    scan = _Scan()
    source = _pending(runs, done, found, scan, spec.name)
    first = next(source, None)
    planned = 0 if first is None else max(1, len(runs) - matched)
    if max_runs is not None:
        planned = min(planned, max_runs)
    if first is not None and isinstance(fn, RunFunction):
        fn.check(spec, first)
        fn.prepare(spec.scenario, spec.in_process)
    logger.info("sweep %s: %d runs, %d already done, %d to run now", spec.name, len(runs),
                matched, planned)
    out.mkdir(parents=True, exist_ok=True)
    every = progress_every or max(1, planned // PROGRESS_FRACTION)
    n_new = n_failed = 0
    elapsed = 0.0
    if first is not None and planned > 0:
        queue: Iterator[Run] = itertools.chain([first], source)
        if max_runs is not None:
            queue = itertools.islice(queue, max_runs)
        n_new, n_failed, elapsed = _execute(spec, fn, queue, rows, columns, out, client,
                                            scheduler, n_workers, planned, every, len(runs),
                                            progress)
    table = frame(rows, columns)
    if n_new == 0 and previous is None:
        write_table(table, out)
    if scan.repeats:
        logger.warning("sweep %s: %d run(s) repeated the values of an earlier run and were "
                       "skipped (n_samples > 1 with nothing random, or a grid value written "
                       "twice)", spec.name, scan.repeats)
    n_skipped = scan.skipped if scan.complete else matched
    stale = len(done - found) if scan.complete else 0
    if stale:
        logger.warning("sweep %s: %d row(s) in %s belong to another spec; kept", spec.name,
                       stale, out)
    if plot and len(table):
        plot_summary(table, spec, out / SUMMARY_PNG)
    return SweepResult(table=table, out_dir=out, n_total=len(runs), n_executed=n_new,
                       n_skipped=n_skipped, n_failed=n_failed, elapsed=elapsed)


class _SafePoints:
    """SIGINT and SIGTERM while the client gathers results (main thread only).

    A signal is raised (:class:`KeyboardInterrupt`, or
    :class:`~quadsim.orchestrator.base.interrupts.Terminated` for SIGTERM) at once while the loop
    waits for the next finished run, inside ``as_completed``'s wait, where nothing is half done;
    anywhere else (submitting a task, reading a result, writing the table, logging) it is only
    recorded and raised at the loop's next :meth:`check`, so it never lands inside a dask call
    that would leave the client's state half-changed. Works whether or not ``quadsim``'s
    handlers (:func:`quadsim.orchestrator.base.interrupts.installed`) are there: a sweep started
    from Python is stopped by SIGTERM the same way, not killed without a word."""

    def __init__(self) -> None:
        self.pending: int | None = None
        self.waiting = False
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _SafePoints:
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._handler) for s in STOP_SIGNALS}
        return self

    def __exit__(self, *exc: object) -> None:
        for s, handler in self._old.items():
            signal.signal(s, handler)

    def _handler(self, signum: int, frame: Any) -> None:
        interrupts.state.received = signum
        if self.waiting:
            self.waiting = False
            interrupts.raise_for(signum)
        if self.pending is None:
            self.pending = signum

    def check(self) -> None:
        """Raise a signal recorded since the last check."""
        if self.pending is not None:
            interrupts.raise_for(self.pending)

    def next(self, pool: Any) -> Any:
        """The next finished future of ``pool`` (None when there is none left); a signal that
        arrives while waiting for it is raised there."""
        self.check()
        self.waiting = True
        try:
            return next(pool, None)
        finally:
            self.waiting = False


def _execute(spec: SweepSpec, fn: RunFn, queue: Iterator[Run], rows: list[dict[str, Any]],
             columns: list[str], out: Path, client, scheduler: str | None,
             n_workers: int | None, planned: int, every: int, n_total: int,
             progress: Callable[[float], None] | None = None) -> tuple[int, int, float]:
    """Submit the runs of ``queue`` as workers free up, gather their rows into ``rows`` and
    write the table; -> (runs executed, failed, elapsed s). A signal stops it at a safe point
    (:class:`_SafePoints`)."""
    from dask.distributed import as_completed

    own_client = client is None
    in_flight: set[Any] = set()
    n_new = n_failed = 0
    elapsed = 0.0
    interrupted: int | None = None  # the signal that stopped the sweep
    stack = contextlib.ExitStack()
    stop = _SafePoints()
    try:
        if own_client:
            client = make_client(scheduler, n_workers)
        stack.enter_context(stop)
        pool = as_completed()

        def submit(run: Run) -> None:
            fut = client.submit(execute_run, run, spec, fn, pure=False,
                                key=f"sweep-{run.run_id}-{uuid.uuid4().hex[:8]}")
            in_flight.add(fut)
            pool.add(fut)

        t0 = time.perf_counter()
        if progress is not None:
            progress(0.0)
        for run in itertools.islice(queue, _window(client)):
            submit(run)
        last_flush = -math.inf
        logged = 0
        while (fut := stop.next(pool)) is not None:
            in_flight.discard(fut)
            row = fut.result()
            rows.append(row)
            n_new += 1
            nxt = next(queue, None)
            if nxt is not None:
                submit(nxt)
            if row["error"]:
                n_failed += 1
                logger.warning("sweep %s: run %d (%s) failed: %s", spec.name,
                               row["run_index"], row["run_id"], row["error"])
            now = time.monotonic()
            if now - last_flush >= FLUSH_INTERVAL:
                write_table(frame(rows, columns), out)
                last_flush = now
                # workers that joined a running scheduler since: give them runs too
                for run in itertools.islice(queue, max(0, _window(client) - len(in_flight))):
                    submit(run)
            if progress is not None:
                progress(min(1.0, n_new / planned))
            elif logged != n_new and (n_new % every == 0 or n_new >= planned or not in_flight):
                dt = time.perf_counter() - t0
                rate = n_new / dt if dt > 0 else math.nan
                left = max(0, planned - n_new)
                logger.info("sweep %s: %d/%d runs done (%d failed), %.2f runs/s, ETA %.0f s",
                            spec.name, n_new, planned, n_failed, rate,
                            left / rate if rate > 0 else math.nan)
                logged = n_new
        elapsed = time.perf_counter() - t0
    except KeyboardInterrupt as exc:
        interrupted = signal.SIGTERM if isinstance(exc, interrupts.Terminated) else signal.SIGINT
    finally:
        # the table first (a second signal is ignored until the cluster is closed)
        try:
            with _signals_ignored():
                try:  # a table that cannot be written still closes the cluster (its scratch)
                    write_table(frame(rows, columns), out)
                finally:
                    _close(client if own_client else None, in_flight, interrupted is not None)
        finally:
            stack.close()  # the handlers of before the sweep
    if interrupted is None and stop.pending is not None:  # arrived in the last moments
        interrupted = stop.pending
    if interrupted is not None:
        raise SweepInterrupted(spec.name, out, len(rows), n_total, interrupted)
    return n_new, n_failed, elapsed


def _close(client, in_flight: set[Any], interrupted: bool) -> None:
    """Cancel the runs in flight; close ``client`` (None: not ours) and its cluster, quietly
    after an interrupt."""
    for fut in in_flight:
        fut.cancel()
    if client is not None:
        levels = {name: logging.getLogger(name).level for name in _DASK_LOGGERS}
        if interrupted:
            for name in _DASK_LOGGERS:  # the workers' farewells of a stopped sweep
                logging.getLogger(name).setLevel(logging.CRITICAL)
        try:
            close_client(client)
        finally:
            for name, level in levels.items():
                logging.getLogger(name).setLevel(level)

