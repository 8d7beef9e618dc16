"""Command-line subcommands of the analysis tools (registered by ``orchestrator.cli``).

    quadsim identify [CSV] [--plots DIR] [--ssv FILE]     spec 7 (thrust-stand log)
    quadsim motor-analysis [--plots DIR]                  spec 3.5.3, 4.2, 8
    quadsim tune [--q Q --r R | --all] [--plots DIR]      spec 4.7, 10.6
    quadsim inertia                                       thesis appendix (reconstructed)
    quadsim propeller [--plots DIR]                       thesis appendix (reconstructed)
    quadsim linearize [--plots DIR]                       hover linearisation and loop Bode plots

Each prints its numbers through :func:`report` (logging at INFO, which the main CLI routes to
stdout) and writes its plots to ``--plots`` (default ``results/<command>/``). Handlers return the
exit status.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any, Callable, Iterable

__all__ = ["register", "report"]

logger = logging.getLogger("quadsim.analysis")

RESULTS_DIR = Path("results")


def report(lines: Iterable[str]) -> None:
    """Emit report lines through the ``quadsim.analysis`` logger at INFO."""
    for line in lines:
        logger.info("%s", line)


def _plots_dir(args: argparse.Namespace, command: str) -> Path:
    return Path(args.plots) if args.plots else RESULTS_DIR / command


def _report_files(files: Iterable[Path]) -> None:
    report(f"wrote {f}" for f in files)


def _identify(args: argparse.Namespace) -> int:
    from . import identify as I
    try:
        ident = I.identify(args.csv)
        report(I.report_lines(ident))
        _report_files(I.plot_all(args.csv, _plots_dir(args, "identify")))
    except I.IdentificationError as exc:
        logger.error("%s", exc)
        return 1
    if args.ssv:
        report([f"wrote {I.write_ssv(args.ssv, I.ssv_values(ident))}"])
    return 0


def _motor(args: argparse.Namespace) -> int:
    from . import motor_freq as M
    report(M.report_lines())
    _report_files(M.plot_all(_plots_dir(args, "motor-analysis")))
    return 0


def _tune(args: argparse.Namespace) -> int:
    from . import tune as T
    if args.all:
        cases = list(T.QR_CASES)
    else:
        cases = [(args.q, args.r)]
    results = {}
    for Q, R in cases:
        res = T.tune_altitude(Q, R)
        results[(Q, R)] = res
        gains = ", ".join(f"{v:.4f}" for v in res.x)
        report([f"(Q, R) = ({Q:g}, {R:g}): J(x0) = {res.fun0:.3f}, optimum [Kp, Ki, Kd] = "
                f"[{gains}], J = {res.fun:.3f} ({res.nfev} evaluations"
                f"{'' if res.success else ', tolerance NOT met'})"])
    _report_files(T.plot_response(results, _plots_dir(args, "tune")))
    return 0 if all(r.success for r in results.values()) else 1


def _inertia(args: argparse.Namespace) -> int:
    from . import inertia
    report(inertia.report_lines())
    return 0


def _propeller(args: argparse.Namespace) -> int:
    from . import propeller
    report(propeller.report_lines())
    _report_files(propeller.plot_all(_plots_dir(args, "propeller")))
    return 0


def _linearize(args: argparse.Namespace) -> int:
    from . import linear
    report(linear.report_lines())
    _report_files(linear.plot_all(_plots_dir(args, "linearize")))
    return 0


def _add(subparsers: Any, name: str, text: str, handler: Callable[[argparse.Namespace], int],
         plots: bool = True) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(name, help=text, description=text)
    if plots:
        parser.add_argument("--plots", metavar="DIR", default=None,
                            help=f"directory for the figures (default results/{name}/)")
    parser.set_defaults(execute=handler)
    return parser


def register(subparsers: Any) -> None:
    """Add the analysis subcommands to an ``argparse`` subparsers object."""
    p = _add(subparsers, "identify", "identify the propulsion and battery from the thrust-stand "
             "log (spec 7)", _identify)
    p.add_argument("csv", nargs="?", default=None, metavar="CSV",
                   help="thrust-stand CSV (default: the packaged ravvenlabs log)")
    p.add_argument("--ssv", metavar="FILE", default=None,
                   help="write the identified values as an SSP parameter set")
    _add(subparsers, "motor-analysis", "motor transfer functions, ARX identification, Bode and "
         "pole-zero plots (spec 3.5, 4.2)", _motor)
    p = _add(subparsers, "tune", "optimal PI-D of the altitude loop by Nelder-Mead (spec 4.7)",
             _tune)
    p.add_argument("--q", type=float, default=1.0, help="tracking weight Q (default 1)")
    p.add_argument("--r", type=float, default=10.0, help="thrust weight R (default 10)")
    p.add_argument("--all", action="store_true",
                   help="the thesis's three cases (1, 1), (2, 1), (1, 10)")
    _add(subparsers, "inertia", "moment-of-inertia estimate from component geometry", _inertia,
         plots=False)
    _add(subparsers, "propeller", "propeller momentum-theory analysis (Figs A.6-A.8)",
         _propeller)
    _add(subparsers, "linearize", "hover linearisation and loop Bode plots", _linearize)
