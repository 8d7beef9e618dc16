"""Parameter sweeps and Monte Carlo studies on dask.distributed.

A study is a TOML file::

    scenario = "closed_loop"      # a name of orchestrator.scenarios.SCENARIOS
    stop_time = 10.0              # s (default: the scenario's)
    step_size = 1e-3              # s, macro step (default: the system's, else 1 ms)
    algorithm = "gauss-seidel"    # or "jacobi" (default: orchestrator.defaults.ALGORITHM)
    in_process = true             # the in-process fast path (default); false = the FMUs
                                  # (or instead: path = "auto" | a flavour: "compiled",
                                  # "in-process", "pythonfmu" (also read as "fmi"), "native")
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

    [windows]                     # loop -> [t_start, t_end] s (orchestrator.studies.metrics)
    altitude = [0.0, 10.0]

Relative draws (``relative = true``) read ``mean``/``std``/``low``/``high``/``percent`` in percent
of ``nominal``: ``value = nominal * (1 + X / 100)``. ``percent = p`` is ``low = -p, high = p``.

The package, one module per concern:

- :mod:`.spec`: the TOML file -> a checked :class:`SweepSpec` (:class:`SpecError` names the file
  and the key: unknown keys, bad tables, a stop time or step that is not a positive finite number
  of seconds, an unknown algorithm, metric or loop).
- :mod:`.expand`: the runs, lazily. Run ``i`` is the grid point ``i // n_samples`` (cartesian
  product of the axes in the order written, last axis fastest) with the child seed
  ``numpy.random.SeedSequence(seed).spawn(N)[i]``, whose generator draws the random parameters in
  the order written; its integer seed (``run_seed``, < 2**30) is recorded. ``run_id`` is the first
  16 hex digits of the SHA-256 of the canonical JSON of everything that determines the result
  (scenario, stop time, step, algorithm, path, parameter values), so a rerun recognises finished
  runs whatever their order, and a changed spec gets new ids. Counting runs allocates none.
- :mod:`.execute`: one dask task per run, each a whole co-simulation in a worker process
  (``LocalCluster(n_workers=os.cpu_count(), threads_per_worker=1, processes=True)`` by default,
  or ``Client(address)``). Before any worker starts, the run function checks one run's set-up.
  A task returns a row: parameters, the metrics of
  :func:`quadsim.orchestrator.studies.metrics.flight_metrics`, ``wall_time`` (s) and ``error``
  (empty when the run succeeded; an exception becomes its ``"Type: message"`` and NaN metrics,
  the sweep goes on). A rerun skips every run_id already in the table (``retry_failed`` reruns
  the failed ones); Ctrl-C or SIGTERM saves the table, closes the cluster (whose workers
  ignore both signals) and raises :class:`SweepInterrupted` naming the signal.
- :mod:`.tables`: ``results.parquet`` + ``results.csv``, rewritten atomically at most every
  ``FLUSH_INTERVAL`` s, at the end and on an interruption.
- :mod:`.plots`: ``summary.png``, each metric against each varied parameter, plus a histogram.

The run function is injectable: ``run_fn(scenario, overrides, stop_time, in_process) ->
structured array`` (``time`` then ``instance.variable`` columns); the default
:class:`SimulateRun` calls :func:`quadsim.orchestrator.application.api.simulate`.
"""

from __future__ import annotations

from typing import Any

#: public name -> the submodule defining it; each submodule is imported on first use (PEP 562),
#: so ``import quadsim.orchestrator.studies.sweep.tables`` or the CLI's registration loads
#: neither Dask nor matplotlib
_SOURCES = {
    **dict.fromkeys(("FLUSH_INTERVAL", "PROGRESS_FRACTION", "RunFn", "RunFunction",
                     "SimulateRun", "SweepInterrupted", "SweepResult", "close_client",
                     "execute_run", "make_client", "run_sweep"), "execute"),
    **dict.fromkeys(("RUN_ID_DIGITS", "SEED_BITS", "Expansion", "Run", "expand", "iter_runs",
                     "run_id"), "expansion"),
    **dict.fromkeys(("SUMMARY_PNG", "plot_summary"), "plots"),
    **dict.fromkeys(("PERCENT", "Draw", "Linspace", "SpecError", "SweepSpec", "load_spec",
                     "parse_spec"), "spec"),
    **dict.fromkeys(("DEFAULT_OUT", "TABLE_CSV", "TABLE_PARQUET", "read_table", "write_table"),
                    "tables"),
}

__all__ = [
    "SpecError", "Draw", "Linspace", "SweepSpec", "load_spec", "parse_spec", "PERCENT",
    "Run", "Expansion", "expand", "iter_runs", "run_id", "SEED_BITS", "RUN_ID_DIGITS",
    "RunFn", "RunFunction", "SimulateRun", "SweepResult", "SweepInterrupted", "execute_run",
    "run_sweep", "make_client", "close_client", "FLUSH_INTERVAL", "PROGRESS_FRACTION",
    "TABLE_CSV", "TABLE_PARQUET", "DEFAULT_OUT", "read_table", "write_table",
    "SUMMARY_PNG", "plot_summary",
]


def __getattr__(name: str) -> Any:
    module = _SOURCES.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
