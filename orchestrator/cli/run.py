"""``quadsim scenarios`` and ``quadsim run``."""

from __future__ import annotations

import argparse
import logging
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from quadsim.orchestrator.cli.options import EXIT_OK, UsageError, parse_at, parse_set

logger = logging.getLogger("quadsim")


def add_scenarios_arguments(parser: argparse.ArgumentParser) -> None:
    """``quadsim scenarios``."""
    parser.set_defaults(execute=run_scenarios)


def run_scenarios(args: argparse.Namespace) -> int:
    from quadsim.orchestrator.application.scenarios import SCENARIOS

    width = max((len(n) for n in SCENARIOS), default=0)
    for name, sc in SCENARIOS.items():
        description = getattr(sc, "description", "")
        figures = getattr(sc, "figures", None) or getattr(sc, "thesis_figures", None)
        if isinstance(figures, (list, tuple)):
            figures = ", ".join(str(f) for f in figures)
        tail = f" [{figures}]" if figures else ""
        sys.stdout.write(f"{name:<{width}}  {description}{tail}\n")
    return EXIT_OK


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """``quadsim run [SCENARIO] [options]``."""
    parser.add_argument("scenario", nargs="?", default=None,
                        help="scenario name (see 'quadsim scenarios'; default: closed_loop, or "
                        "with --ssd and no scenario: that system as it stands)")
    parser.add_argument("--stop-time", type=float, default=None, metavar="S",
                        help="stop time, s (default: the scenario's)")
    parser.add_argument("--step-size", type=float, default=None, metavar="H",
                        help="macro step, s (default: the SSD's, 1e-3)")
    parser.add_argument("--algorithm", choices=("jacobi", "gauss-seidel"), default=None,
                        help="exchange scheme (default: gauss-seidel in the system's causal "
                        "order; see the coupling page of the documentation)")
    parser.add_argument("--coupling", choices=("zoh", "ramp"), default=None,
                        help="zoh (default): every input held over the macro step; ramp: the "
                        "motors and battery sub-stepped on ramps of the controller's commands "
                        "(see the coupling page of the documentation)")
    parser.add_argument("--params", type=Path, default=None, metavar="FILE.ssv",
                        help="parameter set applied over the scenario's")
    parser.add_argument("--set", action="append", default=[], metavar="INSTANCE.VARIABLE=VALUE",
                        dest="set_values", help="override one parameter or start value "
                        "(repeatable)")
    parser.add_argument("--output", type=Path, default=None, metavar="FILE",
                        help="results file; the extension chooses the format: .csv (with a "
                        ".json sidecar of units and metadata), .parquet or .mat (default: "
                        "results/SCENARIO/SCENARIO.csv for the scenario's plain run; a run with "
                        "--set, --params, --at, --step-size, --algorithm, --coupling, "
                        "--in-process, --native, --compiled, --fmi-version 3, --ssd, --fmu-dir, "
                        "--stop-time or "
                        "--record-every writes to its own folder results/SCENARIO__<what "
                        "differs>/)")
    parser.add_argument("--label", default=None, metavar="NAME",
                        help="name of this run's folder: results/SCENARIO__NAME/ (instead of "
                        "the name made from the options that differ)")
    parser.add_argument("--at", action="append", default=[], dest="at_values",
                        metavar="TIME:INSTANCE.VARIABLE=VALUE", help="change a tunable "
                        "parameter or an undriven input during the run, e.g. a fault: "
                        "60:motor1.health=0 (repeatable)")
    parser.add_argument("--plots", type=Path, default=None, metavar="DIR",
                        help="folder for the scenario's plots (default: the output's folder)")
    parser.add_argument("--ssd", type=Path, default=None, metavar="FILE.ssd",
                        help="run this system file (.ssd, or an .ssp archive): alone, the system "
                        "as it stands (its parameters, DefaultExperiment and step); with a "
                        "scenario, the scenario's values on your system (e.g. a copy of "
                        "ssp/quadcopter.ssd with your own FMU)")
    parser.add_argument("--no-plots", action="store_true", help="do not draw plots")
    from quadsim.orchestrator.base.flavour import Flavour

    flavour = parser.add_mutually_exclusive_group()  # none of them: pythonfmu, the FMUs
    flavour.add_argument("--in-process", action="store_const", dest="flavour",
                         const=Flavour.IN_PROCESS,
                         help="run the pythonfmu adapter classes in-process instead of the FMUs")
    flavour.add_argument("--native", action="store_const", dest="flavour", const=Flavour.NATIVE,
                         help="run the native FMUs (C twins, fmus/native/, built when missing)")
    flavour.add_argument("--compiled", action="store_const", dest="flavour",
                         const=Flavour.COMPILED,
                         help="run the C twins linked into this process (no FMI; the fastest, "
                         "bit for bit what --native gives)")
    parser.add_argument("--fmi-version", type=int, choices=(2, 3), default=None,
                        dest="fmi_version", help="with --native: 3 runs the FMI 3.0 FMUs of the "
                        "C twins (fmus/native3/, built when missing); default 2")
    parser.add_argument("--fmu-dir", type=Path, default=None, metavar="DIR",
                        help="folder of the built FMUs (default: fmus/)")
    parser.add_argument("--record-every", type=int, default=1, metavar="N",
                        help="keep every N-th macro step in the results (default 1: every 1 ms;"
                        " the 150 s flight is then about 165 MB of CSV)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    from quadsim.orchestrator.cli.live import add_live_arguments

    add_live_arguments(parser)  # --live, --realtime: how the run is watched, not its numbers
    parser.set_defaults(execute=run_run)


LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9._=+-]*")


def _set_parts(items: list[str]) -> list[str]:
    sets = {}
    for item in items:
        key, _, value = item.partition("=")
        sets[key.strip()] = value.strip()
    return [f"set_{k}={sets[k]}" for k in sorted(sets)]


#: every option of ``quadsim run`` that changes the numbers, in the order of the parts of a
#: variant's folder name: (argparse dest, the value of the plain run, its folder name parts)
VARIANT_OPTIONS: tuple[tuple[str, Any, Callable[[Any], list[str]]], ...] = (
    ("params", None, lambda v: [f"params_{Path(v).stem}"]),
    ("set_values", [], _set_parts),
    ("step_size", None, lambda v: [f"step={v:g}"]),
    ("algorithm", None, lambda v: [f"algorithm={v}"]),
    ("coupling", None, lambda v: [f"coupling={v}"]),
    ("at_values", [], lambda v: [f"at_{item.strip()}" for item in sorted(v)]),
    ("flavour", None, lambda v: [str(v)]),
    ("fmi_version", None, lambda v: [f"fmi{v}"] if v != 2 else []),
    ("fmu_dir", None, lambda v: [f"fmu-dir={Path(v).resolve().name}"]),
    ("stop_time", None, lambda v: [f"stop={v:g}"]),
    ("record_every", 1, lambda v: [f"every={v}"]),
)

#: the options that change the numbers but name the base folder instead (the scenario, and
#: ``--ssd``: ``results/<scenario>_<ssd stem>/``)
BASE_OPTIONS = ("scenario", "ssd")

#: the options that change only where and how the results are written or shown
OUTPUT_OPTIONS = ("output", "label", "plots", "no_plots", "quiet", "help", "live", "realtime")


def variant_parts(args: argparse.Namespace) -> list[str]:
    """What a run changes from the scenario's plain run, one short item per option of
    :data:`VARIANT_OPTIONS` that differs from the plain run (the name of its results folder):
    ``params_<file stem>``, ``set_<instance.variable>=<value>`` (sorted by name),
    ``step=<H>``, ``algorithm=<name>``, ``coupling=<name>``, ``at_<T>:<name>=<value>``,
    ``in-process``, ``native``, ``compiled``, ``fmi3``, ``fmu-dir=<folder>``, ``stop=<S>``,
    ``every=<N>``. ``--ssd`` is in the base name."""
    parts: list[str] = []
    for dest, plain, name in VARIANT_OPTIONS:
        value = getattr(args, dest, plain)
        if value != plain:
            parts += name(value)
    return parts


def run_run(args: argparse.Namespace) -> int:
    overrides = parse_set(args.set_values)  # before any heavy import: fast usage errors
    actions = parse_at(args.at_values)
    from quadsim.orchestrator.cosim.recorders import ResultsFormatError, results_format

    if args.output is not None and not Path(args.output).is_dir():  # a folder: said later
        try:
            results_format(args.output)
        except ResultsFormatError as exc:
            raise UsageError(f"--output {exc}") from None
    if args.label is not None and not LABEL.fullmatch(args.label):
        raise UsageError(f"--label {args.label!r}: use letters, digits and ._=+- (a folder "
                         "name under results/)")
    from quadsim.orchestrator.application.api import default_output, run_scenario, scenario
    from quadsim.orchestrator.cosim.observers import ProgressDisplay

    generic = args.scenario is None and args.ssd is not None
    variant = variant_parts(args)
    if generic:  # a system as it stands: results/<system file stem>/<stem>.csv
        name = Path(args.ssd).stem
        default = default_output(name, None, variant, args.label)
    else:
        sc = scenario(args.scenario)  # unknown scenario: one-line error before anything runs
        name = sc.name
        default = default_output(sc.name, args.ssd, variant, args.label)
    output = args.output if args.output is not None else default
    if args.output is None and (variant or args.label):
        logger.info("a variant of the plain run: results go to %s/ (the plain run's stay in "
                    "results/%s/)", default.parent, name)
    plots = None if args.no_plots else (args.plots if args.plots is not None
                                         else Path(output).parent)
    kwargs: dict[str, Any] = {
        "stop_time": args.stop_time, "params": args.params, "overrides": overrides or None,
        "flavour": args.flavour,
        "fmu_dir": args.fmu_dir, "output": output,
        "plots": plots, "ssd": args.ssd, "record_every": args.record_every,
        "actions": actions or None,
        "progress": False if args.quiet else ProgressDisplay(name),
        # the rows go to the file only: memory stays flat however long the flight
        "keep_rows": False,
    }
    if args.step_size is not None:
        kwargs["step_size"] = args.step_size
    if args.algorithm is not None:
        kwargs["algorithm"] = args.algorithm
    if args.coupling is not None:
        kwargs["coupling"] = args.coupling
    if args.fmi_version is not None:
        kwargs["fmi_version"] = args.fmi_version
    from quadsim.orchestrator.cli.live import watching

    try:
        with watching(args, name) as observers:
            if observers:
                kwargs["observers"] = observers
            results = run_scenario(None if generic else name, **kwargs)
    finally:  # a run stopped part-way ends the progress line before the message
        if kwargs["progress"]:
            kwargs["progress"].close()
    for name, data in results.items():
        logger.info("%s: simulated to t = %.6g s", name,
                    float(data["time"][-1]) if len(data) else 0.0)
    logger.info("results in %s%s", Path(output).parent,
                "" if plots is None else f", plots in {plots}")
    return EXIT_OK



def register(subparsers: Any) -> None:
    add_scenarios_arguments(subparsers.add_parser("scenarios", help="list the scenarios",
                                                  description="list the scenarios"))
    add_run_arguments(subparsers.add_parser("run", help="run a scenario or a system",
                                            description="run a scenario or a system"))
