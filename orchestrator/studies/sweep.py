"""Parameter sweeps and Monte Carlo studies on dask.distributed (issue 6).

A study is a TOML file (read with :mod:`tomllib`)::

    scenario = "closed_loop"      # a name of orchestrator.scenarios.SCENARIOS
    stop_time = 10.0              # s (default: the scenario's)
    step_size = 1e-3              # s, macro step
    algorithm = "jacobi"
    in_process = true             # the in-process fast path (default); false = the FMUs
    seed = 2017                   # top-level seed of every random draw
    n_samples = 50                # Monte Carlo samples per grid point (default 1)
    metrics = ["altitude_rise_time", "max_tilt"]   # columns kept (default: all)

    [parameters]                  # "instance.variable" -> one of
    "imu.noise" = true                                   # a constant (every run)
    "controller.Kp_z" = [4.0, 5.8, 8.0]                  # a grid axis (explicit list)
    "controller.Kd_z" = { grid = [1.0, 2.0] }            # the same, as a table
    "controller.Ki_z" = { linspace = [0.0, 1.0, 5] }     # grid axis: numpy.linspace(a, b, n)
    "imu.Accel_bias" = { dist = "normal", mean = 0.0, std = 0.05 }
    "imu.noise_variance" = { dist = "uniform", low = 0.0, high = 4e-4 }
    "plant.m" = { dist = "uniform", nominal = 0.02895, percent = 10, relative = true }
    "plant.Ixx" = { dist = "normal", nominal = 7.5e-3, std = 5, relative = true }
    "imu.seed" = { dist = "run_seed" }                   # the run's own integer seed

    [windows]                     # loop -> [t_start, t_end] s (orchestrator.metrics)
    altitude = [0.0, 10.0]

Relative draws (``relative = true``) read ``mean``/``std``/``low``/``high``/``percent`` in percent
of ``nominal``: ``value = nominal * (1 + X / 100)``. ``percent = p`` is ``low = -p, high = p``.

Expansion (:func:`expand`) is deterministic: the cartesian product of the grid axes (in the order
written, last axis fastest), each point repeated ``n_samples`` times; run ``i`` gets the child
``numpy.random.SeedSequence(seed).spawn(N)[i]``; its generator draws the random parameters in the
order written, and its integer seed (``run_seed``, < 2**30) is recorded. ``run_id`` is the first
16 hex digits of the SHA-256 of the canonical JSON of everything that determines the result
(scenario, stop time, step, algorithm, path, parameter values), so a rerun recognises finished
runs whatever their order, and a changed spec gets new ids.

Execution (:func:`run_sweep`): one dask task per run, each a whole co-simulation in a worker
process (``LocalCluster(n_workers=os.cpu_count(), threads_per_worker=1, processes=True)`` by
default, or ``Client(address)``). A task returns a row: parameters, the metrics of
:func:`quadsim.orchestrator.studies.metrics.flight_metrics`, ``wall_time`` (s) and ``error`` (empty when the run
succeeded; an exception becomes its ``"Type: message"`` and NaN metrics, the sweep goes on).
Rows are gathered with ``as_completed`` and the table ``results.parquet`` + ``results.csv`` is
rewritten atomically (temporary file then :func:`os.replace`) at most every
``FLUSH_INTERVAL`` s and at the end, also on an interruption. A rerun reads the table and skips
every run_id already in it (``retry_failed`` reruns the failed ones). ``summary.png`` plots each
metric against each varied parameter, plus a histogram.

The run function is injectable: ``run_fn(scenario, overrides, stop_time, in_process) ->
structured array`` (``time`` then ``instance.variable`` columns); the default
:class:`SimulateRun` calls :func:`quadsim.orchestrator.api.simulate`.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import math
import os
import socket
import time
import tomllib
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.studies import metrics as _metrics
from quadsim.orchestrator.atomic import atomic_write

__all__ = [
    "SpecError", "Draw", "SweepSpec", "Run", "SweepResult", "SimulateRun", "RunFn",
    "load_spec", "parse_spec", "expand", "execute_run", "run_sweep", "read_table",
    "plot_summary", "make_client", "close_client", "write_table",
    "TABLE_CSV", "TABLE_PARQUET", "SUMMARY_PNG", "FLUSH_INTERVAL",
]

logger = logging.getLogger(__name__)

RunFn = Callable[[str, dict, "float | None", bool], np.ndarray]

TABLE_CSV = "results.csv"
TABLE_PARQUET = "results.parquet"
SUMMARY_PNG = "summary.png"
FLUSH_INTERVAL = 2.0        # s, longest time between two table writes while runs complete
RUN_ID_DIGITS = 16          # hex digits of SHA-256 kept as run_id (64 bits)
SEED_BITS = 30              # run seeds < 2**30: a signed 32-bit FMI Integer (imu.seed) with
                            # headroom, since the sensor adds its channel offsets 1..6 (spec 3.8)
PERCENT = 100.0             # relative draws are written in percent of the nominal value
PROGRESS_FRACTION = 20      # default progress line every 1/20 of the runs
MAX_PLOT_METRICS = 6        # rows of the summary plot
MAX_PLOT_PARAMS = 6         # scatter columns of the summary plot
DEFAULT_OUT = "sweep_results"  # parent folder of the default output directory (one per spec)
DEFAULT_METRICS_PLOTTED = ("altitude_rise_time", "altitude_overshoot", "altitude_settling_time",
                           "altitude_iae", "max_tilt", "final_soc")

_TOP_KEYS = {"name", "scenario", "stop_time", "step_size", "algorithm", "in_process", "seed",
             "n_samples", "metrics", "parameters", "windows", "description"}
_DISTS = {"normal": {"mean", "std"}, "uniform": {"low", "high", "percent"},
          "integers": {"low", "high"}, "run_seed": set()}
_FIXED_COLUMNS = ("run_index", "run_id", "seed")
_TAIL_COLUMNS = ("wall_time", "error", "worker")
_FLAG_METRICS = ("lifted_off", "ground_contact", "crashed")


class SpecError(ValueError):
    """A sweep spec is invalid; the message names the file and the key."""


# --------------------------------------------------------------------------------------
# spec
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Draw:
    """One random parameter.

    Attributes
    ----------
    dist : str
        ``"normal"``, ``"uniform"``, ``"integers"`` (``low <= k < high``) or ``"run_seed"``
    args : dict
        the distribution's numbers (``mean``, ``std``, ``low``, ``high``), already converted to
        percent bounds when ``percent`` was given
    nominal : float or None
        the value the relative draw scales
    relative : bool
        ``value = nominal * (1 + X/100)`` instead of ``value = X``
    """

    dist: str
    args: Mapping[str, float]
    nominal: float | None = None
    relative: bool = False

    def sample(self, rng: np.random.Generator, run_seed: int) -> Any:
        """One value drawn from ``rng`` (``run_seed`` for ``dist = "run_seed"``)."""
        a = self.args
        if self.dist == "run_seed":
            return int(run_seed)
        if self.dist == "integers":
            return int(rng.integers(int(a["low"]), int(a["high"])))
        if self.dist == "normal":
            x = float(rng.normal(a.get("mean", 0.0), a["std"]))
        else:
            x = float(rng.uniform(a["low"], a["high"]))
        if self.relative:
            return float(self.nominal) * (1.0 + x / PERCENT)
        return x


@dataclass(frozen=True)
class SweepSpec:
    """A parsed study (see the module docstring for the TOML keys).

    Attributes
    ----------
    name : str
        study name (default: the file stem); the default output folder
    scenario : str
        scenario name for the run function
    stop_time : float or None
        s; None = the scenario's
    step_size : float
        macro step, s
    algorithm : str
        ``"jacobi"`` or ``"gauss-seidel"``
    in_process : bool
        in-process fast path (True) or the FMUs through fmpy
    seed : int
        top-level seed
    n_samples : int
        runs per grid point
    constants, grid, random : dict
        ``"instance.variable"`` -> constant value / list of grid values / :class:`Draw`
    order : tuple of str
        every parameter name in the order written (the table's column order)
    metrics : tuple of str or None
        metric columns kept (None: all)
    windows : dict
        loop -> (t_start, t_end), s
    """

    name: str
    scenario: str = "closed_loop"
    stop_time: float | None = None
    step_size: float = 1e-3
    algorithm: str = "jacobi"
    in_process: bool = True
    seed: int = 0
    n_samples: int = 1
    constants: Mapping[str, Any] = field(default_factory=dict)
    grid: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    random: Mapping[str, Draw] = field(default_factory=dict)
    order: tuple[str, ...] = ()
    metrics: tuple[str, ...] | None = None
    windows: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    @property
    def varied(self) -> tuple[str, ...]:
        """Names of the grid and random parameters, in the order written."""
        return tuple(n for n in self.order if n in self.grid or n in self.random)

    @property
    def n_runs(self) -> int:
        """Number of runs of the full expansion."""
        return math.prod(len(v) for v in self.grid.values()) * self.n_samples

    def metric_columns(self) -> list[str]:
        """The metric columns of the table."""
        return list(self.metrics) if self.metrics is not None else _metrics.metric_names()


def _python(value: Any, where: str) -> Any:
    """A TOML scalar as a plain Python bool/int/float/str."""
    if isinstance(value, (bool, int, float, str)):
        return value
    raise SpecError(f"{where}: expected a number, boolean or string, got {value!r}")


def _number(table: Mapping[str, Any], key: str, where: str) -> float:
    if key not in table:
        raise SpecError(f"{where}: missing '{key}'")
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{where}.{key}: expected a number, got {value!r}")
    return float(value)


def _parse_draw(table: Mapping[str, Any], where: str) -> Draw:
    dist = table["dist"]
    if dist not in _DISTS:
        raise SpecError(f"{where}.dist: {dist!r} is not one of {sorted(_DISTS)}")
    relative = bool(table.get("relative", False))
    allowed = _DISTS[dist] | {"dist", "relative", "nominal"}
    unknown = set(table) - allowed
    if unknown:
        raise SpecError(f"{where}: unknown key(s) {sorted(unknown)} for dist = {dist!r}")
    args: dict[str, float] = {}
    if dist == "normal":
        args["mean"] = _number(table, "mean", where) if "mean" in table else 0.0
        args["std"] = _number(table, "std", where)
        if args["std"] < 0:
            raise SpecError(f"{where}.std: must be >= 0, got {args['std']}")
    elif dist == "uniform":
        if "percent" in table:
            if not relative:
                raise SpecError(f"{where}: 'percent' needs relative = true")
            p = _number(table, "percent", where)
            args["low"], args["high"] = -p, p
        else:
            args["low"], args["high"] = _number(table, "low", where), _number(table, "high", where)
        if args["high"] < args["low"]:
            raise SpecError(f"{where}: high < low")
    elif dist == "integers":
        args["low"], args["high"] = _number(table, "low", where), _number(table, "high", where)
        if args["high"] <= args["low"]:
            raise SpecError(f"{where}: integers needs high > low")
    nominal = None
    if relative:
        if dist in ("integers", "run_seed"):
            raise SpecError(f"{where}: relative = true applies to normal and uniform draws only")
        nominal = _number(table, "nominal", where)
    return Draw(dist=dist, args=args, nominal=nominal, relative=relative)


def _parse_parameter(name: str, value: Any, where: str):
    """-> ("constant", v) | ("grid", list) | ("random", Draw)."""
    if "." not in name:
        raise SpecError(f"{where}: parameter names are 'instance.variable', got {name!r}")
    if isinstance(value, list):
        if not value:
            raise SpecError(f"{where}: empty grid")
        return "grid", [_python(v, where) for v in value]
    if isinstance(value, dict):
        keys = set(value)
        if "dist" in keys:
            return "random", _parse_draw(value, where)
        if keys in ({"grid"}, {"values"}):
            return _parse_parameter(name, value[keys.pop()], where)
        if keys == {"linspace"}:
            lin = value["linspace"]
            if not (isinstance(lin, list) and len(lin) == 3 and isinstance(lin[2], int)):
                raise SpecError(f"{where}.linspace: expected [start, stop, n] with integer n")
            return "grid", [float(v) for v in np.linspace(float(lin[0]), float(lin[1]), lin[2])]
        raise SpecError(f"{where}: a table needs 'dist', 'grid', 'values' or 'linspace', "
                        f"got keys {sorted(keys)}")
    return "constant", _python(value, where)


def parse_spec(data: Mapping[str, Any], source: str = "<spec>",
               name: str | None = None) -> SweepSpec:
    """A :class:`SweepSpec` from the decoded TOML mapping.

    Parameters
    ----------
    data : mapping
        the TOML document
    source : str
        file name used in error messages
    name : str, optional
        study name if the document has no ``name`` (default ``"sweep"``)

    Raises
    ------
    SpecError
        unknown key, bad parameter table, unknown metric or loop
    """
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise SpecError(f"{source}: unknown key(s) {sorted(unknown)}; allowed {sorted(_TOP_KEYS)}")
    constants: dict[str, Any] = {}
    grid: dict[str, list] = {}
    random: dict[str, Draw] = {}
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise SpecError(f"{source}: [parameters] must be a table")
    for pname, pvalue in params.items():
        kind, parsed = _parse_parameter(pname, pvalue, f"{source}: parameters.{pname}")
        {"constant": constants, "grid": grid, "random": random}[kind][pname] = parsed
    n_samples = data.get("n_samples", 1)
    if not isinstance(n_samples, int) or isinstance(n_samples, bool) or n_samples < 1:
        raise SpecError(f"{source}: n_samples must be an integer >= 1, got {n_samples!r}")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise SpecError(f"{source}: seed must be a non-negative integer, got {seed!r}")
    kept = data.get("metrics")
    if kept is not None:
        known = _metrics.metric_names()
        bad = [m for m in kept if m not in known]
        if bad:
            raise SpecError(f"{source}: unknown metric(s) {bad}; known: {known}")
        kept = tuple(kept)
    windows = {}
    for loop, win in data.get("windows", {}).items():
        if loop not in _metrics.LOOPS:
            raise SpecError(f"{source}: windows.{loop}: unknown loop; known {list(_metrics.LOOPS)}")
        if not (isinstance(win, list) and len(win) == 2 and float(win[1]) > float(win[0])):
            raise SpecError(f"{source}: windows.{loop}: expected [t_start, t_end] with t_end > "
                            f"t_start, got {win!r}")
        windows[loop] = (float(win[0]), float(win[1]))
    stop_time = data.get("stop_time")
    try:
        return SweepSpec(
            name=str(data.get("name", name or "sweep")),
            scenario=str(data.get("scenario", "closed_loop")),
            stop_time=None if stop_time is None else float(stop_time),
            step_size=float(data.get("step_size", 1e-3)),
            algorithm=str(data.get("algorithm", "jacobi")),
            in_process=bool(data.get("in_process", True)),
            seed=seed, n_samples=n_samples, constants=constants, grid=grid, random=random,
            order=tuple(params), metrics=kept, windows=windows)
    except (TypeError, ValueError) as exc:
        raise SpecError(f"{source}: {exc}") from exc


def load_spec(path: str | os.PathLike) -> SweepSpec:
    """Read a study TOML file (name defaults to the file stem).

    Raises
    ------
    SpecError
        unreadable TOML or an invalid spec (the message names the file)
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: {exc}") from exc
    return parse_spec(data, source=str(path), name=path.stem)


# --------------------------------------------------------------------------------------
# expansion
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Run:
    """One run of a sweep.

    Attributes
    ----------
    index : int
        position in the full expansion
    run_id : str
        stable hash of everything that determines the result
    seed : int
        the run's integer seed (< 2**30), from ``SeedSequence(seed).spawn(N)[index]``
    values : dict
        ``"instance.variable"`` -> value: the overrides passed to the run function
    """

    index: int
    run_id: str
    seed: int
    values: Mapping[str, Any]


def _run_id(spec: SweepSpec, values: Mapping[str, Any]) -> str:
    doc = {"scenario": spec.scenario, "stop_time": spec.stop_time, "step_size": spec.step_size,
           "algorithm": spec.algorithm, "in_process": spec.in_process,
           "parameters": {k: values[k] for k in sorted(values)}}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:RUN_ID_DIGITS]


def expand(spec: SweepSpec) -> list[Run]:
    """The deterministic list of runs of ``spec`` (see the module docstring).

    Two runs with identical values (e.g. ``n_samples > 1`` with nothing random) would give the
    same result; only the first is kept, with a warning.
    """
    axes = list(spec.grid)
    points = list(itertools.product(*(spec.grid[a] for a in axes)))
    children = np.random.SeedSequence(spec.seed).spawn(len(points) * spec.n_samples)
    runs: list[Run] = []
    seen: set[str] = set()
    index = 0
    for point in points:
        for _ in range(spec.n_samples):
            child = children[index]
            run_seed = int(child.generate_state(1, np.uint32)[0]) % (1 << SEED_BITS)
            rng = np.random.default_rng(child)
            drawn = {n: d.sample(rng, run_seed) for n, d in spec.random.items()}
            by_name = {**spec.constants, **dict(zip(axes, point)), **drawn}
            values = {n: by_name[n] for n in spec.order}
            rid = _run_id(spec, values)
            if rid in seen:
                logger.warning("sweep %s: run %d repeats the values of an earlier run, skipped",
                               spec.name, index)
            else:
                seen.add(rid)
                runs.append(Run(index=index, run_id=rid, seed=run_seed, values=values))
            index += 1
    return runs


# --------------------------------------------------------------------------------------
# one run (executed in a worker process)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SimulateRun:
    """The default run function: :func:`quadsim.orchestrator.api.simulate` with a fixed step and scheme.

    Called as ``run_fn(scenario, overrides, stop_time, in_process)``; picklable, so it travels
    to the workers, and imports the API there.
    """

    step_size: float = 1e-3
    algorithm: str = "jacobi"
    fmu_dir: str | None = None  # FMI path: the FMUs' folder (default: the project's fmus/)

    def prepare(self, scenario: str, in_process: bool) -> None:
        """Called once in the client before any run is submitted: build the scenario's
        missing or stale FMUs here (workers that each rebuilt them would race on the files;
        measured: "File is not a zip file" in half the runs of a 2-worker FMI sweep)."""
        if not in_process:
            from quadsim.orchestrator.api import prepare_fmus

            prepare_fmus(scenario, self.fmu_dir)

    def __call__(self, scenario: str, overrides: dict, stop_time: float | None,
                 in_process: bool) -> np.ndarray:
        from quadsim.orchestrator.api import simulate  # imported in the worker: the FMU stack loads there
        return simulate(scenario, stop_time=stop_time, step_size=self.step_size,
                        algorithm=self.algorithm, overrides=overrides, in_process=in_process,
                        fmu_dir=self.fmu_dir)


def _nan_metrics(names: Iterable[str]) -> dict[str, Any]:
    return {n: (None if n in _FLAG_METRICS else math.nan) for n in names}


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
        row.update(_nan_metrics(keep))
        error = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    row["wall_time"] = time.perf_counter() - t0
    row["error"] = error
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


# --------------------------------------------------------------------------------------
# table I/O
# --------------------------------------------------------------------------------------
def _frame(rows: list[dict[str, Any]], columns: Sequence[str]):
    import pandas as pd
    df = pd.DataFrame(rows)
    extra = [c for c in df.columns if c not in columns]
    df = df.reindex(columns=[*columns, *extra])
    for flag in _FLAG_METRICS:
        if flag in df.columns:
            df[flag] = df[flag].astype("boolean")
    if "error" in df.columns:
        df["error"] = df["error"].fillna("").astype(str)
    if "run_index" in df.columns and len(df):
        df = df.sort_values("run_index", kind="stable").reset_index(drop=True)
    return df


def write_table(df, out_dir: Path) -> None:
    """Write ``df`` as ``results.parquet`` then ``results.csv`` in ``out_dir``, each atomically."""
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write(out_dir / TABLE_PARQUET, lambda p: df.to_parquet(p, index=False))
    atomic_write(out_dir / TABLE_CSV, lambda p: df.to_csv(p, index=False))


def read_table(out_dir: str | os.PathLike):
    """The results table in ``out_dir`` (Parquet, else CSV), or None if there is none."""
    import pandas as pd
    out_dir = Path(out_dir)
    if (out_dir / TABLE_PARQUET).exists():
        return pd.read_parquet(out_dir / TABLE_PARQUET)
    if (out_dir / TABLE_CSV).exists():
        return pd.read_csv(out_dir / TABLE_CSV, keep_default_na=True,
                           dtype={"run_id": str, "error": str}).fillna({"error": ""})
    return None


# --------------------------------------------------------------------------------------
# execution
# --------------------------------------------------------------------------------------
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
        runs executed now, runs skipped because already in the table, failed among the executed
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


def make_client(scheduler: str | None = None, n_workers: int | None = None):
    """A dask client: ``Client(scheduler)``, or a new LocalCluster of worker processes.

    Parameters
    ----------
    scheduler : str, optional
        address of a running scheduler (``tcp://host:8786``)
    n_workers : int, optional
        LocalCluster size (default ``os.cpu_count()``); one thread per worker process, since
        each task is a CPU-bound Python co-simulation
    """
    from dask.distributed import Client, LocalCluster
    if not logger.isEnabledFor(logging.DEBUG):
        # the scheduler's and workers' life-cycle messages drown the sweep's own progress
        for name in ("distributed", "distributed.scheduler", "distributed.nanny",
                     "distributed.core", "distributed.worker", "distributed.http"):
            logging.getLogger(name).setLevel(logging.WARNING)
    if scheduler:
        return Client(scheduler)
    n = n_workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.WARNING)
    return Client(cluster)


def close_client(client) -> None:
    """Close ``client`` and, if it owns one, its LocalCluster."""
    cluster = getattr(client, "cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


def run_sweep(spec: SweepSpec, out_dir: str | os.PathLike, *, client=None,
              scheduler: str | None = None, n_workers: int | None = None,
              max_runs: int | None = None, run_fn: RunFn | None = None,
              retry_failed: bool = False, progress_every: int | None = None,
              plot: bool = True) -> SweepResult:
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
        passed to :func:`make_client` when ``client`` is None
    max_runs : int, optional
        execute at most this many of the pending runs (the rest stay pending for a rerun)
    run_fn : callable, optional
        ``run_fn(scenario, overrides, stop_time, in_process)``; default :class:`SimulateRun`
    retry_failed : bool
        rerun the runs recorded with an error
    progress_every : int, optional
        log a progress line every this many completed runs (default: N/20, at least 1)
    plot : bool
        write ``summary.png`` at the end

    Returns
    -------
    SweepResult
    """
    from dask.distributed import as_completed

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fn = run_fn if run_fn is not None else SimulateRun(spec.step_size, spec.algorithm)
    runs = expand(spec)
    columns = [*_FIXED_COLUMNS, *spec.order, *spec.metric_columns(), *_TAIL_COLUMNS]
    previous = read_table(out)
    rows: list[dict[str, Any]] = [] if previous is None else previous.to_dict("records")
    if retry_failed:
        rows = [r for r in rows if not r.get("error")]
    done = {str(r["run_id"]) for r in rows}
    ids = {r.run_id for r in runs}
    stale = len(done - ids)
    if stale:
        logger.warning("sweep %s: %d row(s) in %s belong to another spec; kept", spec.name, stale,
                       out)
    pending = [r for r in runs if r.run_id not in done]
    n_skipped = len(runs) - len(pending)
    if max_runs is not None:
        pending = pending[:max(0, max_runs)]
    logger.info("sweep %s: %d runs, %d already done, %d to run now", spec.name, len(runs),
                n_skipped, len(pending))
    every = progress_every or max(1, len(pending) // PROGRESS_FRACTION)
    n_failed = 0
    elapsed = 0.0
    if pending:
        prepare = getattr(fn, "prepare", None)
        if prepare is not None:
            prepare(spec.scenario, spec.in_process)
        own_client = client is None
        if own_client:
            client = make_client(scheduler, n_workers)
        futures = []
        last_flush = time.monotonic()
        n_new = 0
        t0 = time.perf_counter()
        try:
            futures = [client.submit(execute_run, r, spec, fn, pure=False,
                                     key=f"sweep-{r.run_id}-{uuid.uuid4().hex[:8]}")
                       for r in pending]
            for fut in as_completed(futures):
                row = fut.result()
                rows.append(row)
                n_new += 1
                if row["error"]:
                    n_failed += 1
                    logger.warning("sweep %s: run %d (%s) failed: %s", spec.name,
                                   row["run_index"], row["run_id"], row["error"])
                now = time.monotonic()
                if now - last_flush >= FLUSH_INTERVAL:
                    write_table(_frame(rows, columns), out)
                    last_flush = now
                if n_new % every == 0 or n_new == len(pending):
                    dt = time.perf_counter() - t0
                    rate = n_new / dt if dt > 0 else math.nan
                    logger.info("sweep %s: %d/%d runs done (%d failed), %.2f runs/s, ETA %.0f s",
                                spec.name, n_new, len(pending), n_failed, rate,
                                (len(pending) - n_new) / rate if rate > 0 else math.nan)
            elapsed = time.perf_counter() - t0
        finally:
            write_table(_frame(rows, columns), out)
            for fut in futures:
                if not fut.done():
                    fut.cancel()
            if own_client:
                close_client(client)
    table = _frame(rows, columns)
    if not pending and previous is None:
        write_table(table, out)
    if plot and len(table):
        plot_summary(table, spec, out / SUMMARY_PNG)
    return SweepResult(table=table, out_dir=out, n_total=len(runs), n_executed=len(pending),
                       n_skipped=n_skipped, n_failed=n_failed, elapsed=elapsed)


# --------------------------------------------------------------------------------------
# summary plot
# --------------------------------------------------------------------------------------
def _numeric(series) -> bool:
    import pandas as pd
    return pd.api.types.is_numeric_dtype(series) and not pd.api.types.is_bool_dtype(series)


def plot_summary(table, spec: SweepSpec, path: str | os.PathLike) -> Path:
    """Scatter of each metric against each varied parameter, plus a histogram per metric.

    Failed runs are left out; crashed runs are drawn in red. Rows: up to ``MAX_PLOT_METRICS``
    numeric metrics (the altitude ones, tilt and SOC first); columns: up to
    ``MAX_PLOT_PARAMS`` numeric varied parameters, then the histogram.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = table[table["error"] == ""] if "error" in table.columns else table
    candidates = [m for m in DEFAULT_METRICS_PLOTTED if m in spec.metric_columns()]
    candidates += [m for m in spec.metric_columns() if m not in candidates]
    shown = [m for m in candidates if m in ok.columns and _numeric(ok[m])
             and ok[m].notna().any()][:MAX_PLOT_METRICS]
    params = [p for p in spec.varied if p in ok.columns and _numeric(ok[p])
              and spec.random.get(p, Draw("normal", {})).dist != "run_seed"][:MAX_PLOT_PARAMS]
    nrows, ncols = max(1, len(shown)), len(params) + 1
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.2 * ncols, 2.4 * nrows), squeeze=False)
    crashed = (ok["crashed"].fillna(False).astype(bool).to_numpy() if "crashed" in ok.columns
               else np.zeros(len(ok), dtype=bool))
    for i, m in enumerate(shown):
        y = ok[m].to_numpy(dtype=float)
        flying = y[~crashed & np.isfinite(y)]
        # the axis spans the runs that did not crash (a crash's metrics, e.g. an overshoot of
        # 10^4 %, would flatten the others); crashed runs are drawn at its edge as red x
        lim = None
        if crashed.any() and flying.size:
            lo, hi = float(flying.min()), float(flying.max())
            pad = max(0.1 * (hi - lo), 0.02 * max(abs(lo), abs(hi))) or 1.0
            lim = (lo - pad, hi + pad)
        for j, p in enumerate(params):
            ax = axes[i][j]
            x = ok[p].to_numpy(dtype=float)
            ax.scatter(x[~crashed], y[~crashed], s=8, color="tab:blue")
            if crashed.any():
                yc = y[crashed] if lim is None else np.clip(y[crashed], *lim)
                ax.scatter(x[crashed], yc, s=14, color="tab:red", marker="x", label="crashed")
            if lim is not None:
                ax.set_ylim(*lim)
            ax.ticklabel_format(axis="y", useOffset=False)
            ax.set_xlabel(p, fontsize=8)
            ax.set_ylabel(m, fontsize=8)
        ax = axes[i][-1]
        ax.hist(flying, bins=max(5, int(math.sqrt(flying.size))) if flying.size else 5,
                color="tab:gray")
        ax.ticklabel_format(axis="x", useOffset=False)
        ax.set_xlabel(m + (" (not crashed)" if crashed.any() else ""), fontsize=8)
        ax.set_ylabel("runs", fontsize=8)
    n_err = len(table) - len(ok)
    fig.suptitle(f"{spec.name}: {len(ok)} runs ({n_err} failed, {int(crashed.sum())} crashed)",
                 fontsize=10)
    fig.tight_layout()
    path = Path(path)
    atomic_write(path, lambda p: fig.savefig(p, dpi=100, format="png"))
    plt.close(fig)
    return path
