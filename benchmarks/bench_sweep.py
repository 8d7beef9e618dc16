"""Sweep throughput on dask.distributed with 1 and 2 worker processes.

The same small sweep (a grid on ``controller.Kp_z`` of the default closed-loop flight, in-process
path, short stop time) is run on a fresh LocalCluster of 1 worker, then of 2 workers, each into
its own temporary folder, and the table is logged side by side:

    workers  runs  start-up s  sweep s  runs/s  speed-up

``sweep s`` is from the first submission to the last result (:attr:`SweepResult.elapsed`), so
the cluster start-up is reported separately. The ideal speed-up with 2 workers is 2 on a machine
with at least 2 free cores; each run is one whole co-simulation, so the tasks are independent and
the overhead is the scheduler round trip and the result rows (a few hundred bytes).

Usage: ``python benchmarks/bench_sweep.py [--runs N] [--stop-time S] [--workers 1 2]``.
"""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
import time
from pathlib import Path

from quadsim.orchestrator.studies import sweep

logger = logging.getLogger("bench_sweep")

DEFAULT_RUNS = 8           # runs per measurement (4 per worker with 2 workers)
DEFAULT_STOP_TIME = 2.0    # s of simulated flight per run
KP_Z_RANGE = (4.0, 8.0)    # controller.Kp_z grid around the X_config 5.8


def small_spec(n_runs: int, stop_time: float) -> sweep.SweepSpec:
    """The benchmark's sweep: ``n_runs`` values of ``controller.Kp_z`` on the default flight."""
    return sweep.parse_spec({
        "name": "bench", "scenario": "closed_loop", "stop_time": stop_time, "in_process": True,
        "parameters": {"controller.Kp_z": {"linspace": [*KP_Z_RANGE, n_runs]}},
        "windows": {"altitude": [0.0, stop_time]},
    })


def measure(spec: sweep.SweepSpec, n_workers: int) -> dict[str, float]:
    """Start a LocalCluster of ``n_workers``, run ``spec`` in a fresh folder, close the cluster.

    Returns
    -------
    dict
        ``workers``, ``runs``, ``failed``, ``startup`` (s), ``elapsed`` (s), ``throughput`` (1/s)
    """
    t0 = time.perf_counter()
    client = sweep.make_client(n_workers=n_workers)
    try:
        client.wait_for_workers(n_workers)
        startup = time.perf_counter() - t0
        with tempfile.TemporaryDirectory() as tmp:
            res = sweep.run_sweep(spec, Path(tmp), client=client, plot=False)
    finally:
        sweep.close_client(client)
    return {"workers": n_workers, "runs": res.n_executed, "failed": res.n_failed,
            "startup": startup, "elapsed": res.elapsed, "throughput": res.throughput}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=DEFAULT_RUNS,
                        help=f"runs per cluster size (default {DEFAULT_RUNS})")
    parser.add_argument("--stop-time", type=float, default=DEFAULT_STOP_TIME,
                        help=f"simulated s per run (default {DEFAULT_STOP_TIME:g})")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2],
                        help="LocalCluster sizes to compare (default: 1 2)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(message)s")
    logging.getLogger("orchestrator").setLevel(logging.WARNING)
    spec = small_spec(args.runs, args.stop_time)
    rows = [measure(spec, n) for n in args.workers]
    base = rows[0]["throughput"]
    logger.info("sweep throughput: %d runs of %.1f s (closed_loop, in-process)",
                args.runs, args.stop_time)
    logger.info("%8s %5s %7s %11s %8s %7s %9s", "workers", "runs", "failed", "start-up s",
                "sweep s", "runs/s", "speed-up")
    for r in rows:
        logger.info("%8d %5d %7d %11.2f %8.2f %7.3f %9.2f", r["workers"], r["runs"], r["failed"],
                    r["startup"], r["elapsed"], r["throughput"], r["throughput"] / base)
    return 1 if any(r["failed"] for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
