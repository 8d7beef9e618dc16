"""Command-line subcommands of the analysis tools (registered by ``quadsim.orchestrator.cli``).

    quadsim identify [CSV] [--plots DIR] [--ssv FILE]     the thrust-stand log
    quadsim motor-analysis [--plots DIR]                  thesis section 2.4.2, Motor_Dynamics.slx
    quadsim tune [--q Q --r R | --all] [--plots DIR]      Optimal_PID (thesis section 4.3)
    quadsim inertia [--plots DIR]                         thesis appendix (reconstructed)
    quadsim propeller [--plots DIR]                       thesis appendix (reconstructed)
    quadsim linearize [--plots DIR]                       hover linearisation and loop Bode plots

Each prints its numbers through :func:`report` (logging at INFO, which the main CLI routes to
stdout) and writes its plots to ``--plots`` (default ``results/<command>/``). Handlers return the
exit status.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any, Callable, Iterable

__all__ = ["register", "report"]

logger = logging.getLogger("quadsim.analysis")

RESULTS_DIR = Path("results")
#: ``quadsim tune --scenario``: a progress line every this many co-simulations
TUNE_PROGRESS_EVERY = 20
#: ``quadsim tune`` (1-D model, about 30 ms an evaluation): a progress line every this many
TUNE_PROGRESS_EVERY_1D = 50
#: ``quadsim tune --scenario``: the gains tuned by default (the altitude PI-D, Optimal_PID)
DEFAULT_TUNE_GAINS = "controller.Kp_z,controller.Ki_z,controller.Kd_z"


def report(lines: Iterable[str]) -> None:
    """Write the command's results (the numbers) to stdout, one line each, so that they can be
    redirected; notices (files written, progress) go through the ``quadsim.analysis`` logger."""
    for line in lines:
        sys.stdout.write(f"{line}\n")
    sys.stdout.flush()


def _plots_dir(args: argparse.Namespace, command: str) -> Path:
    return Path(args.plots) if args.plots else RESULTS_DIR / command


def _report_files(files: Iterable[Path]) -> None:
    for f in files:
        logger.info("wrote %s", f)


def _identify(args: argparse.Namespace) -> int:
    from . import identify as I
    try:
        ident = I.identify(args.csv)
        report(I.report_lines(ident))
        _report_files(I.plot_all(args.csv, _plots_dir(args, "identify")))
    except I.IdentificationError as exc:
        logger.error("%s", exc)
        return 1
    ssv = Path(args.ssv) if args.ssv else _plots_dir(args, "identify") / "identified.ssv"
    report([f"wrote {I.write_ssv(ssv, I.ssv_values(ident))} "
            f"(use it with: quadsim run --params {ssv})"])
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
    if args.scenario:
        return _tune_scenario(args, cases, T)
    given = [o for o, v in (("--gains", args.gains), ("--x0", args.x0),
                            ("--stop-time", args.stop_time)) if v is not None]
    if given:
        logger.error("%s need(s) --scenario (without it the 1-D altitude reduction of the "
                     "Optimal_PID model is tuned, with its own gains and horizon)",
                     ", ".join(given))
        return 2
    results = {}
    for i, (Q, R) in enumerate(cases, start=1):
        logger.info("tune (Q, R) = (%g, %g), case %d of %d: Nelder-Mead from %s", Q, R, i,
                    len(cases), list(T.X0))
        res = T.tune_altitude(Q, R, progress=_tune_progress(f"tune (Q, R) = ({Q:g}, {R:g})",
                                                            TUNE_PROGRESS_EVERY_1D))
        results[(Q, R)] = res
        gains = ", ".join(f"{v:.4f}" for v in res.x)
        report([f"(Q, R) = ({Q:g}, {R:g}): J(x0) = {res.fun0:.3f}, optimum [Kp, Ki, Kd] = "
                f"[{gains}], J = {res.fun:.3f} ({res.nfev} evaluations"
                f"{'' if res.success else ', tolerance NOT met'})"])
    _report_files(T.plot_response(results, _plots_dir(args, "tune")))
    return 0 if all(r.success for r in results.values()) else 1


def _tune_progress(label: str, every: int) -> Callable[[int, int, float], None]:
    """A progress line every ``every`` cost evaluations (Nelder-Mead stops at its tolerance,
    usually well before the budget)."""

    def show(n: int, budget: int, best: float) -> None:
        if n % every == 0:
            logger.info("%s: %d evaluations (budget %d), best J so far %.4f", label, n, budget,
                        best)
    return show


def _tune_scenario(args: argparse.Namespace, cases: list, T: Any) -> int:
    """Tune any gains through co-simulations of a scenario (the compiled twins where they cover
    the system, else the in-process adapters)."""
    from quadsim.orchestrator.application.api import fast_path, simulate

    names = [n.strip() for n in (args.gains or DEFAULT_TUNE_GAINS).split(",") if n.strip()]
    try:
        x0 = [float(v) for v in args.x0.split(",")] if args.x0 else [1.0] * len(names)
    except ValueError:
        logger.error("--x0 %r is not a comma-separated list of numbers", args.x0)
        return 2
    if len(x0) != len(names):
        logger.error("--x0 has %d values for %d gains", len(x0), len(names))
        return 2
    out_dir = _plots_dir(args, "tune")
    ok = True
    api_logger = logging.getLogger("quadsim.orchestrator.application.api")
    fast = fast_path(args.scenario)
    logger.info("tune %s: %s", args.scenario, "compiled C twins" if fast.get("compiled")
                else "in-process adapters")
    for i, (Q, R) in enumerate(cases, start=1):
        logger.info("tune %s (Q, R) = (%g, %g), case %d of %d: Nelder-Mead over %s from %s",
                    args.scenario, Q, R, i, len(cases), ", ".join(names), x0)

        def run(scenario: str, overrides: Any = None, in_process: bool = True) -> Any:
            # the fastest path here: the compiled C twins when they cover the system, else
            # the in-process adapters (the same models; quadsim compare shows they agree)
            return simulate(scenario, overrides=overrides, stop_time=args.stop_time,
                            **(fast if in_process else {}))

        level = api_logger.level
        if getattr(args, "verbose", 0) < 2:  # one line per run only with -vv
            api_logger.setLevel(logging.WARNING)
        try:
            res = T.tune(lambda x: T.closed_loop_cost(x, Q, R, simulate=run,
                                                      scenario=args.scenario,
                                                      gain_names=names), x0,
                         progress=_tune_progress(f"tune {args.scenario} (Q, R) = "
                                                 f"({Q:g}, {R:g})", TUNE_PROGRESS_EVERY))
        finally:
            api_logger.setLevel(level)
        ok = ok and bool(res.success)
        best = dict(zip(names, (float(v) for v in res.x)))
        on_limit = [k for k, v in best.items() if v <= 1e-9]
        if on_limit:
            logger.warning("tune: %s at the optimum = 0, the non-negative limit of the gains: "
                           "the cost keeps falling towards it (a longer --stop-time, other "
                           "weights or another --x0 may move the optimum inside)",
                           ", ".join(on_limit))
        report([f"{args.scenario} (Q, R) = ({Q:g}, {R:g}): J(x0) = {res.fun0:.4f}, optimum "
                + ", ".join(f"{k} = {v:.4f}" for k, v in best.items())
                + f", J = {res.fun:.4f} ({res.nfev} runs)"])
        stem = f"{args.scenario}_Q{Q:g}_R{R:g}"
        simulate(args.scenario, overrides=best, stop_time=args.stop_time, **fast,
                 output=out_dir / f"{stem}.csv", plots=out_dir / stem)
        logger.info("wrote %s.csv and its plots in %s", out_dir / stem, out_dir / stem)
    return 0 if ok else 1


def _inertia(args: argparse.Namespace) -> int:
    from . import inertia
    report(inertia.report_lines())
    _report_files(inertia.plot_all(_plots_dir(args, "inertia")))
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
             "log (thesis Figs 2.8-2.10, 2.36-2.37, 2.58)", _identify)
    p.add_argument("csv", nargs="?", default=None, metavar="CSV",
                   help="thrust-stand CSV (default: the packaged ravvenlabs log)")
    p.add_argument("--ssv", metavar="FILE", default=None,
                   help="where to write the identified values as an SSP parameter set "
                   "(default: identified.ssv in the plots folder)")
    _add(subparsers, "motor-analysis", "motor transfer functions, ARX identification, Bode and "
         "pole-zero plots (Motor_Model, MotorDynamics.m)", _motor)
    p = _add(subparsers, "tune", "optimal PI-D of the altitude loop by Nelder-Mead (as OptPID.m)",
             _tune)
    p.add_argument("--q", type=float, default=1.0, help="tracking weight Q (default 1)")
    p.add_argument("--r", type=float, default=10.0, help="thrust weight R (default 10)")
    p.add_argument("--all", action="store_true",
                   help="the thesis's three cases (1, 1), (2, 1), (1, 10)")
    p.add_argument("--scenario", default=None, metavar="NAME",
                   help="tune through the in-process co-simulation of this scenario (e.g. "
                   "optimal_pid, closed_loop) instead of the 1-D altitude reduction of the "
                   "Optimal_PID model")
    p.add_argument("--gains", default=None, metavar="A,B,C",
                   help="the instance.variable parameters to tune (with --scenario; default: "
                   f"the altitude PI-D, {DEFAULT_TUNE_GAINS})")
    p.add_argument("--x0", default=None, metavar="A,B,C",
                   help="start point (default: 1 for every gain, as OptPID.m)")
    p.add_argument("--stop-time", type=float, default=None, metavar="S",
                   help="horizon of each run (default: the scenario's)")
    _add(subparsers, "inertia", "moment-of-inertia estimate from component geometry (and "
         "inertia.png)", _inertia)
    _add(subparsers, "propeller", "propeller momentum-theory analysis (Figs A.6-A.8)",
         _propeller)
    _add(subparsers, "linearize", "hover linearisation and loop Bode plots", _linearize)
