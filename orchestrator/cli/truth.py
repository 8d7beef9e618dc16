"""``quadsim truth``: the monolithic ground truth of a scenario."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from quadsim.orchestrator.base.defaults import TRUTH_STEP as DEFAULT_STEP
from quadsim.orchestrator.base.defaults import TRUTH_WALL_PER_STEP as WALL_PER_STEP
from quadsim.orchestrator.cli.options import UsageError, parse_set

logger = logging.getLogger("quadsim")


# the studies module (numpy, the models) is imported when the command runs, not when the
# command line is built: `quadsim --version` and `--help` stay light
def check_truth_horizon(*args: Any, **kwargs: Any) -> Any:
    """:func:`quadsim.orchestrator.studies.truth.check_truth_horizon`."""
    from quadsim.orchestrator.studies.truth import check_truth_horizon as check

    return check(*args, **kwargs)


def ground_truth(*args: Any, **kwargs: Any) -> Any:
    """:func:`quadsim.orchestrator.studies.truth.ground_truth`."""
    from quadsim.orchestrator.studies.truth import ground_truth as run

    return run(*args, **kwargs)


def register(subparsers: Any) -> None:
    """Add ``quadsim truth [SCENARIO] --stop-time S --step H --output FILE.csv``."""
    parser = subparsers.add_parser(
        "truth", help="monolithic ground-truth solution of a scenario (RK4, small step)",
        description="Integrate every component of a scenario as one ODE with RK4 at a small "
                    "step (outputs resolved in every stage, discrete parts at their sample "
                    "instants) and write the same CSV columns as 'quadsim run'.")
    parser.add_argument("scenario", nargs="?", default="closed_loop",
                        help="scenario name (default: closed_loop)")
    parser.add_argument("--stop-time", type=float, default=None, metavar="S",
                        help="stop time, s (default: the scenario's)")
    parser.add_argument("--step", type=float, default=DEFAULT_STEP, metavar="H",
                        help=f"RK4 step, s (default {DEFAULT_STEP:g})")
    parser.add_argument("--record-step", type=float, default=None, metavar="H",
                        help="recording period, s (default: the SSD's macro step)")
    parser.add_argument("--params", type=Path, default=None, metavar="FILE.ssv",
                        help="parameter set applied over the scenario's")
    parser.add_argument("--set", action="append", default=[], dest="set_values",
                        metavar="INSTANCE.VARIABLE=VALUE", help="override (repeatable)")
    parser.add_argument("--output", type=Path, default=None, metavar="FILE",
                        help="results file, .csv, .parquet or .mat (default: "
                        "results/SCENARIO/SCENARIO_truth.csv)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    parser.set_defaults(execute=_execute)


def _default_output(args: argparse.Namespace, name: str) -> Path:
    """``results/<scenario>/<scenario>_truth.csv`` for the scenario's own values and the
    default step; a variant (``--set``, ``--params``, ``--step``, ``--record-step``,
    ``--stop-time``) in ``results/<scenario>__<what differs>/``, as ``quadsim run`` does."""
    from quadsim.orchestrator.application.api import default_output

    parts = [] if args.params is None else [f"params_{Path(args.params).stem}"]
    sets = dict(item.partition("=")[::2] for item in args.set_values)
    parts += [f"set_{k.strip()}={v.strip()}" for k, v in sorted(sets.items())]
    if args.step != DEFAULT_STEP:
        parts.append(f"truth-step={args.step:g}")
    if args.record_step is not None:
        parts.append(f"record-step={args.record_step:g}")
    if args.stop_time is not None:
        parts.append(f"stop={args.stop_time:g}")
    return default_output(name, None, parts).with_name(f"{name}_truth.csv")


def _execute(args: argparse.Namespace) -> int:
    from quadsim.orchestrator.application.api import scenario
    from quadsim.orchestrator.cosim.observers import ProgressDisplay as Progress

    overrides = parse_set(args.set_values)
    if args.output is not None:
        from quadsim.orchestrator.cosim.recorders import ResultsFormatError, results_format

        try:
            results_format(args.output)
        except ResultsFormatError as exc:
            raise UsageError(f"--output {exc}") from None
    sc = scenario(args.scenario)
    output = args.output if args.output is not None else _default_output(args, sc.name)
    t_stop = args.stop_time if args.stop_time is not None else sc.stop_time
    n = check_truth_horizon(t_stop, args.step, args.record_step)
    logger.info("ground truth of %s: %d RK4 steps of %g s over %g s (measured on 2 cores: "
                "about %.0f s of wall time per simulated second at this step)", sc.name, n,
                args.step, t_stop, WALL_PER_STEP * (1.0 / args.step))
    ground_truth(sc.name, stop_time=args.stop_time, step=args.step,
                 record_step=args.record_step, params=args.params, overrides=overrides,
                 output=output, progress=Progress(f"{sc.name} (ground truth)",
                                                  quiet=args.quiet))
    return 0
