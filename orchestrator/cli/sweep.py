"""``quadsim sweep SPEC.toml``: parameter sweeps and Monte Carlo studies on Dask."""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from pathlib import Path
from typing import Any

from quadsim.orchestrator.cli.options import EXIT_FAILURE, EXIT_OK, EXIT_USAGE, UsageError
from quadsim.orchestrator.base.errors import SpecError, SweepInterrupted
from quadsim.orchestrator.studies.sweep.tables import DEFAULT_OUT, TABLE_CSV

logger = logging.getLogger("quadsim")

#: option -> (attribute, smallest value allowed)
COUNTS = {"--workers": ("workers", 1), "--max-runs": ("max_runs", 0),
          "--progress-every": ("progress_every", 1)}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``sweep`` subcommand's options."""
    parser.add_argument("spec", type=Path, metavar="SPEC.toml", help="study file (see sweeps/)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="address of a running dask scheduler (default: a LocalCluster)")
    parser.add_argument("--out", metavar="DIR", type=Path, default=None,
                        help=f"output folder (default: {DEFAULT_OUT}/<spec name>)")
    parser.add_argument("--workers", metavar="N", type=int, default=None,
                        help="LocalCluster worker processes, N >= 1 (default: the CPU count)")
    parser.add_argument("--max-runs", metavar="N", type=int, default=None,
                        help="run at most N >= 0 of the pending runs, then stop (resumable); "
                             "0 checks the study and runs nothing")
    parser.add_argument("--retry-failed", action="store_true",
                        help="rerun the runs recorded with an error")
    parser.add_argument("--progress-every", metavar="N", type=int, default=None,
                        help="progress line every N >= 1 runs (default: every 5 %%); on a "
                             "terminal, a progress bar instead")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bar or lines (warnings and errors only)")


def check_counts(args: argparse.Namespace) -> None:
    """Raise :class:`UsageError` naming the option if a count is below its minimum."""
    for option, (attr, low) in COUNTS.items():
        value = getattr(args, attr, None)
        if value is not None and value < low:
            raise UsageError(f"{option} {value}: must be >= {low}")


def _execute(args: argparse.Namespace) -> int:
    """Handler of ``quadsim sweep``: 0 if every run succeeded, 1 if some failed, 2 a bad
    command line or spec (checked before any worker starts), 130 interrupted by Ctrl-C
    (SIGINT), 143 by SIGTERM (one line: the signal, the runs finished, how to resume)."""
    from quadsim.orchestrator.studies.sweep import load_spec, run_sweep

    check_counts(args)
    try:
        spec = load_spec(args.spec)
    except (OSError, SpecError) as exc:
        logger.error("%s", exc)
        return EXIT_USAGE
    out = args.out if args.out is not None else Path(DEFAULT_OUT) / spec.name
    progress = None  # off a terminal: the progress lines (every 5 %, --progress-every)
    ticker: Any = contextlib.nullcontext()
    if sys.stderr.isatty() and not getattr(args, "quiet", False):
        from quadsim.orchestrator.cosim.observers import ProgressDisplay, ticking

        progress = ProgressDisplay(f"sweep {spec.name}")
        ticker = ticking(progress)  # redrawn every second, whatever a run takes
    try:
        with ticker:
            result = run_sweep(spec, out, scheduler=args.scheduler, n_workers=args.workers,
                               max_runs=args.max_runs, retry_failed=args.retry_failed,
                               progress_every=args.progress_every, progress=progress)
    except SpecError as exc:
        logger.error("%s", exc)
        return EXIT_USAGE
    except SweepInterrupted as exc:
        if progress is not None:  # the bar's line ends before the message
            progress.close()
        sys.stderr.write(f"quadsim: {exc}\n")
        return exc.exit_status
    finally:
        if progress is not None:
            progress.close()
    failed = int((result.table["error"] != "").sum()) if len(result.table) else 0
    logger.info("sweep %s: %d/%d runs in %s (%d failed); table %s", spec.name,
                len(result.table), result.n_total, out, failed, out / TABLE_CSV)
    return EXIT_FAILURE if failed else EXIT_OK


def register(subparsers: Any) -> None:
    """Add ``sweep SPEC.toml [--scheduler ADDR] [--out DIR] [--workers N] [--max-runs N]``."""
    parser = subparsers.add_parser(
        "sweep", help="parameter sweep or Monte Carlo study on dask.distributed",
        description="Run a TOML study (grid, lists or seeded random draws) on a dask "
                    "LocalCluster or an existing scheduler; resumable.")
    add_arguments(parser)
    parser.set_defaults(execute=_execute)
