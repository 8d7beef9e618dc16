"""The ``quadsim`` command line (DESIGN.md section 5).

::

    quadsim build [--out DIR]            build every FMU (default: fmus/)
    quadsim scenarios                    list the scenarios, one line each
    quadsim run [SCENARIO] [options]     run a scenario (default: closed_loop)
    quadsim validate [DIR]               check the FMUs and the SSDs; exit status = problems

plus the optional subcommands that ``quadsim.analysis.cli.register(subparsers)`` and
``quadsim.orchestrator.sweep.register(subparsers)`` add when those modules provide them.

Each subcommand is an ``add_arguments(parser)`` function and a handler bound with
``parser.set_defaults(execute=...)``. Heavy modules (fmpy, the scenarios, the API) are imported
inside the handlers, so ``quadsim --help`` is fast. Logging goes to stderr; progress too (a
percentage updated in place on a terminal, a few lines otherwise). A failure prints one line,
``quadsim: error: <message>``, and exits 1 (2 for a malformed command line, as argparse does).
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path
from typing import Any, Callable, Sequence, TextIO

__all__ = ["main", "build_parser", "parse_set", "parse_value", "UsageError", "Progress"]

logger = logging.getLogger("quadsim")

PROG = "quadsim"
EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2
#: largest exit status (``validate`` caps its problem count here so it never wraps to 0)
MAX_EXIT_STATUS = 255
#: progress lines written when stderr is not a terminal (at 25, 50, 75, 100 %)
PLAIN_PROGRESS_STEPS = 4
from quadsim.ssp import SSP_DIR


class UsageError(ValueError):
    """A malformed command-line value (exit status 2)."""


# --------------------------------------------------------------------------------------------
# small parsers
# --------------------------------------------------------------------------------------------
def parse_value(text: str) -> bool | int | float:
    """``true``/``false`` -> bool, an integer literal -> int, else a finite float."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(low)
    except ValueError:
        pass
    value = float(low)  # ValueError for junk
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not finite")
    return value


def parse_set(items: Sequence[str] | None) -> dict[str, Any]:
    """``["plant.Ixx=0.01", ...]`` -> ``{"plant.Ixx": 0.01}``.

    Raises
    ------
    UsageError
        an item without ``=``, a name that is not ``instance.variable``, or a bad value
    """
    out: dict[str, Any] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        name = name.strip()
        inst, dot, var = name.partition(".")
        if not sep or not dot or not inst or not var or not value.strip():
            raise UsageError(f"--set {item!r}: expected INSTANCE.VARIABLE=VALUE "
                             "(e.g. plant.Ixx=0.0075)")
        try:
            out[name] = parse_value(value)
        except ValueError as exc:
            raise UsageError(f"--set {item!r}: {value.strip()!r} is not a number or "
                             f"true/false ({exc})") from exc
    return out


class Progress:
    """Progress reporter: ``Progress()(fraction)``.

    On a terminal, one line ``<label>: 42%`` rewritten in place; otherwise a line at each
    quarter. Nothing when ``quiet``.
    """

    def __init__(self, label: str = "run", stream: TextIO | None = None,
                 quiet: bool = False) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1

    def __call__(self, fraction: float) -> None:
        if self.quiet:
            return
        if self.tty:
            pct = int(100 * fraction)
            if pct != self._last:
                self._last = pct
                end = "\n" if fraction >= 1.0 else ""
                self.stream.write(f"\r{self.label}: {pct:3d}%{end}")
                self.stream.flush()
            return
        quarter = int(PLAIN_PROGRESS_STEPS * fraction)
        if quarter > self._last and quarter > 0:
            self._last = quarter
            self.stream.write(f"{self.label}: {100 * quarter // PLAIN_PROGRESS_STEPS}%\n")
            self.stream.flush()


# --------------------------------------------------------------------------------------------
# build
# --------------------------------------------------------------------------------------------
def add_build_arguments(parser: argparse.ArgumentParser) -> None:
    """``quadsim build [--out DIR]``."""
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="output folder (default: fmus/, with --native fmus/native/)")
    parser.add_argument("--native", action="store_true",
                        help="build the native (C) FMUs with the system's C compiler")
    parser.set_defaults(execute=run_build)


def run_build(args: argparse.Namespace) -> int:
    from quadsim.fmus.build import FMU_DIR, build_all

    out = args.out if args.out is not None else FMU_DIR
    if args.native:
        from quadsim.fmus.native import NATIVE_DIR, build_native
    for path in (build_native(args.out or NATIVE_DIR) if args.native else build_all(out)):
        logger.info("built %s", path)
    return EXIT_OK


# --------------------------------------------------------------------------------------------
# scenarios
# --------------------------------------------------------------------------------------------
def add_scenarios_arguments(parser: argparse.ArgumentParser) -> None:
    """``quadsim scenarios``."""
    parser.set_defaults(execute=run_scenarios)


def run_scenarios(args: argparse.Namespace) -> int:
    from quadsim.orchestrator.scenarios import SCENARIOS

    width = max((len(n) for n in SCENARIOS), default=0)
    for name, sc in SCENARIOS.items():
        description = getattr(sc, "description", "")
        figures = getattr(sc, "figures", None) or getattr(sc, "thesis_figures", None)
        if isinstance(figures, (list, tuple)):
            figures = ", ".join(str(f) for f in figures)
        tail = f" [{figures}]" if figures else ""
        sys.stdout.write(f"{name:<{width}}  {description}{tail}\n")
    return EXIT_OK


# --------------------------------------------------------------------------------------------
# run
# --------------------------------------------------------------------------------------------
def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """``quadsim run [SCENARIO] [options]``."""
    parser.add_argument("scenario", nargs="?", default="closed_loop",
                        help="scenario name (see 'quadsim scenarios'; default: closed_loop)")
    parser.add_argument("--stop-time", type=float, default=None, metavar="S",
                        help="stop time, s (default: the scenario's)")
    parser.add_argument("--step-size", type=float, default=None, metavar="H",
                        help="macro step, s (default: the SSD's, 1e-3)")
    parser.add_argument("--algorithm", choices=("jacobi", "gauss-seidel"), default=None,
                        help="exchange scheme (default: gauss-seidel in the system's causal "
                        "order; see README)")
    parser.add_argument("--params", type=Path, default=None, metavar="FILE.ssv",
                        help="parameter set applied over the scenario's")
    parser.add_argument("--set", action="append", default=[], metavar="INSTANCE.VARIABLE=VALUE",
                        dest="set_values", help="override one parameter or start value "
                        "(repeatable)")
    parser.add_argument("--output", type=Path, default=None, metavar="FILE.csv",
                        help="results CSV (default: results/SCENARIO/SCENARIO.csv)")
    parser.add_argument("--plots", type=Path, default=None, metavar="DIR",
                        help="folder for the scenario's plots (default: the output's folder)")
    parser.add_argument("--ssd", type=Path, default=None, metavar="FILE.ssd",
                        help="run this system file (.ssd, or an .ssp archive) instead of the "
                        "scenario's (e.g. a copy of ssp/quadcopter.ssd with your own FMU)")
    parser.add_argument("--no-plots", action="store_true", help="do not draw plots")
    parser.add_argument("--in-process", action="store_true",
                        help="run the adapter classes in-process instead of the FMUs")
    parser.add_argument("--fmu-dir", type=Path, default=None, metavar="DIR",
                        help="folder of the built FMUs (default: fmus/)")
    parser.add_argument("--record-every", type=int, default=1, metavar="N",
                        help="keep every N-th macro step in the results (default 1: every 1 ms;"
                        " the 150 s flight is then about 165 MB of CSV)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    parser.set_defaults(execute=run_run)


def run_run(args: argparse.Namespace) -> int:
    overrides = parse_set(args.set_values)  # before any heavy import: fast usage errors
    from quadsim.orchestrator.api import default_output, run_scenario, scenario

    sc = scenario(args.scenario)  # unknown scenario: one-line error before anything runs
    output = args.output if args.output is not None else default_output(sc.name, args.ssd)
    plots = None if args.no_plots else (args.plots if args.plots is not None
                                         else Path(output).parent)
    kwargs: dict[str, Any] = {
        "stop_time": args.stop_time, "params": args.params, "overrides": overrides or None,
        "in_process": args.in_process, "fmu_dir": args.fmu_dir, "output": output,
        "plots": plots, "ssd": args.ssd, "record_every": args.record_every,
        "progress": False if args.quiet else Progress(sc.name),
    }
    if args.step_size is not None:
        kwargs["step_size"] = args.step_size
    if args.algorithm is not None:
        kwargs["algorithm"] = args.algorithm
    results = run_scenario(sc.name, **kwargs)
    for name, data in results.items():
        logger.info("%s: %d rows up to t = %.6g s", name, len(data),
                    float(data["time"][-1]) if len(data) else 0.0)
    logger.info("results in %s%s", Path(output).parent,
                "" if plots is None else f", plots in {plots}")
    return EXIT_OK


# --------------------------------------------------------------------------------------------
# validate
# --------------------------------------------------------------------------------------------
def add_validate_arguments(parser: argparse.ArgumentParser) -> None:
    """``quadsim validate [DIR] [--ssd FILE]``."""
    parser.add_argument("dir", nargs="?", type=Path, default=None, metavar="DIR",
                        help="folder with the .fmu files (default: fmus/); the SSDs of ssp/ "
                        "and of DIR are checked against them. An .ssp archive instead checks "
                        "the archive: its FMUs and its SystemStructure.ssd")
    parser.add_argument("--ssd", type=Path, action="append", default=[], metavar="FILE",
                        help="check this system file (.ssd or .ssp) and the FMUs it names, "
                        "instead of the SSDs of ssp/ (repeatable); with DIR, DIR's FMUs of the "
                        "same file names stand in for the file's own")
    parser.set_defaults(execute=run_validate)


def validate_problems(fmu_dir: Path | None, ssd_dirs: Sequence[Path],
                      ssds: Sequence[Path] = ()) -> list[str]:
    """Every problem of the FMUs in ``fmu_dir`` and the .ssd files in ``ssd_dirs`` (and the
    system files or ``.ssp`` archives ``ssds``).

    FMUs are checked with ``fmpy.validation.validate_fmu`` (those of ``fmu_dir`` and those an
    SSD refers to outside it); each SSD with :func:`quadsim.orchestrator.system.read_ssd` and
    :func:`quadsim.orchestrator.system.check`, with an FMU of ``fmu_dir`` of the same file name
    standing in for the one the SSD refers to.
    """
    from fmpy.validation import validate_fmu

    from quadsim.orchestrator.api import foreign_components
    from quadsim.orchestrator.errors import SspError
    from quadsim.orchestrator.system import check, model_description_of, read_ssd

    problems: list[str] = []
    fmus = sorted(fmu_dir.glob("*.fmu")) if fmu_dir is not None else []
    if fmu_dir is not None and not fmus:
        problems.append(f"{fmu_dir}: no .fmu files (run 'quadsim build')")
    validated: set[Path] = set()

    def validate(fmu: Path) -> None:
        validated.add(fmu.resolve())
        try:
            found = validate_fmu(str(fmu))
        except Exception as exc:  # fmpy raises plain Exception for unreadable archives
            found = [str(exc)]
        problems.extend(f"{fmu.name}: {' '.join(str(p).split())}" for p in found)

    for fmu in fmus:
        validate(fmu)
    by_name = {f.name: f for f in fmus}
    seen: set[Path] = set()
    if fmu_dir is not None:
        logger.info("%s: %d FMU(s) validated with fmpy, %d problem(s)", fmu_dir, len(fmus),
                    len(problems))
    files = [ssd for folder in ssd_dirs for ssd in sorted(folder.glob("*.ssd"))] + list(ssds)
    for ssd in files:
        if ssd.resolve() in seen:
            continue
        seen.add(ssd.resolve())
        before = len(problems)
        try:
            system = read_ssd(ssd)
            mds = {}    # the FMUs of DIR standing in for the SSD's (matched by file name)
            known = {}  # every description at hand, to tell a user's replacement FMU
            for comp in system.components.values():
                local = by_name.get(Path(comp.source_uri).name)
                if local is not None:
                    mds[comp.name] = known[comp.name] = model_description_of(local)
                elif comp.source.is_file():
                    known[comp.name] = model_description_of(comp.source)
                    if comp.source.resolve() not in validated:  # an FMU outside DIR
                        validate(comp.source)
            problems.extend(check(system, mds, check_files=not mds,
                                  raise_on_error=False,
                                  foreign=foreign_components(known)))
        except SspError as exc:
            problems.append(str(exc))
        logger.info("%s: %d problem(s)", ssd, len(problems) - before)
    return problems


def run_validate(args: argparse.Namespace) -> int:
    from quadsim.fmus.build import FMU_DIR

    from quadsim.orchestrator.ssparchive import RESOURCES, extract_ssp

    def archive(path: Path) -> list[str]:  # its own FMUs and its SystemStructure.ssd
        return validate_problems(extract_ssp(path).parent / RESOURCES, [], [path])

    def is_archive(path: Path) -> bool:
        return path.suffix.lower() == ".ssp" and not path.is_dir()

    if args.dir is not None and is_archive(args.dir):
        problems = archive(args.dir)
    elif args.ssd:
        # each file with the FMUs it names (what `quadsim run --ssd` loads), unless DIR is
        # given: then DIR's FMUs of the same file names stand in for them
        problems = []
        for ssd in args.ssd:
            if is_archive(ssd):
                problems += archive(ssd)
            else:
                problems += validate_problems(args.dir, [], [ssd])
    else:
        fmu_dir = args.dir if args.dir is not None else FMU_DIR
        problems = validate_problems(fmu_dir, [SSP_DIR, fmu_dir])
    for p in problems:
        sys.stdout.write(p + "\n")
    logger.info("%d problem(s)", len(problems))
    return min(len(problems), MAX_EXIT_STATUS)


# --------------------------------------------------------------------------------------------
# export-ssp
# --------------------------------------------------------------------------------------------
def add_export_ssp_arguments(parser: argparse.ArgumentParser) -> None:
    """``quadsim export-ssp [--ssd FILE] [--fmu-dir DIR] [--params FILE.ssv] [--out FILE]``."""
    parser.add_argument("--ssd", type=Path, default=None, metavar="FILE",
                        help="the system to pack (default: ssp/quadcopter.ssd)")
    parser.add_argument("--fmu-dir", type=Path, default=None, metavar="DIR",
                        help="take the FMUs from DIR (by file name) instead of the SSD's paths; "
                        "the project's FMUs are built there first when missing or stale")
    parser.add_argument("--params", type=Path, action="append", default=[], metavar="FILE.ssv",
                        help="also bind this parameter set to the system (repeatable; later "
                        "ones take precedence)")
    parser.add_argument("--out", type=Path, default=None, metavar="FILE.ssp",
                        help="the archive to write (default: results/<system>.ssp)")
    parser.add_argument("--quiet", action="store_true", help="only warnings and errors")
    parser.set_defaults(execute=run_export_ssp)


def run_export_ssp(args: argparse.Namespace) -> int:
    from quadsim.orchestrator.api import ensure_fmus, fmu_paths, foreign_components
    from quadsim.orchestrator.slaves import read_description
    from quadsim.orchestrator.ssparchive import write_ssp
    from quadsim.orchestrator.system import check, read_ssd

    ssd = args.ssd if args.ssd is not None else SSP_DIR / "quadcopter.ssd"
    system = read_ssd(ssd)
    paths = fmu_paths(system, args.fmu_dir)
    ensure_fmus(paths, args.fmu_dir)
    out = args.out if args.out is not None else Path("results") / f"{ssd.stem}.ssp"
    if out.is_dir():
        out = out / f"{ssd.stem}.ssp"
    inputs = {ssd.resolve(), *(Path(p).resolve() for p in paths.values()),
              *(p.resolve() for p in system.parameter_sources),
              *(Path(p).resolve() for p in args.params)}
    if out.resolve() in inputs:
        raise UsageError(f"--out {out} is one of the files being packed")
    descriptions = {name: read_description(path, name) for name, path in paths.items()}

    def sound(packed: Any) -> None:  # what `quadsim run --ssd` checks before it loads FMUs
        check(packed, descriptions, check_files=False,
              foreign=foreign_components(descriptions))

    path = write_ssp(out, ssd, paths, args.params, check=sound)
    n = len(system.components)
    logger.info("wrote %s (%d component%s, %.1f MiB)", path, n, "" if n == 1 else "s",
                path.stat().st_size / 2**20)
    return EXIT_OK


# --------------------------------------------------------------------------------------------
# parser and main
# --------------------------------------------------------------------------------------------
COMMANDS: dict[str, tuple[Callable[[argparse.ArgumentParser], None], str]] = {
    "build": (add_build_arguments, "build every FMU"),
    "scenarios": (add_scenarios_arguments, "list the scenarios"),
    "run": (add_run_arguments, "run a scenario"),
    "validate": (add_validate_arguments, "check the FMUs and the SSDs"),
    "export-ssp": (add_export_ssp_arguments, "pack the system and its FMUs into one .ssp "
                   "archive for other SSP tools"),
}
#: modules that may add subcommands with ``register(subparsers)``
OPTIONAL_COMMAND_MODULES = ("quadsim.analysis.cli", "quadsim.orchestrator.sweep", "quadsim.orchestrator.truth",
                            "quadsim.orchestrator.compare")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand (optional ones if their module has
    ``register``)."""
    import importlib

    parser = argparse.ArgumentParser(prog=PROG, description="Quadcopter co-simulation (FMI 2.0 "
                                     "FMUs, SSP system, fmpy master)")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (add, text) in COMMANDS.items():
        add(sub.add_parser(name, help=text, description=text))
    for module in OPTIONAL_COMMAND_MODULES:
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name is not None and module.startswith(exc.name):
                continue  # the module is not there (yet)
            logger.warning("subcommands of %s unavailable: %s", module, exc)
            continue
        except Exception as exc:  # a broken optional module must not break the CLI
            logger.warning("subcommands of %s unavailable: %s", module, exc)
            continue
        register = getattr(mod, "register", None)
        if register is not None:
            register(sub)
    return parser


def _configure_logging(verbosity: int, quiet: bool) -> None:
    level = logging.DEBUG if verbosity >= 2 else logging.INFO if verbosity == 1 or not quiet \
        else logging.WARNING
    root = logging.getLogger()
    if not any(getattr(h, "_quadsim", False) for h in root.handlers):
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        handler._quadsim = True  # type: ignore[attr-defined]
        root.addHandler(handler)
    root.setLevel(level)


def _error(message: str) -> None:
    sys.stderr.write(f"{PROG}: error: {' '.join(str(message).split())}\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``quadsim`` console script; returns the exit status."""
    from quadsim.components.units import ParameterError
    from quadsim.orchestrator.errors import SimulationError, SlaveError, SspError

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its message
        return int(exc.code) if isinstance(exc.code, int) else EXIT_USAGE
    if getattr(args, "execute", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    _configure_logging(args.verbose, getattr(args, "quiet", False))
    try:
        return int(args.execute(args) or EXIT_OK)
    except UsageError as exc:
        _error(str(exc))
        return EXIT_USAGE
    except (SspError, SimulationError, SlaveError, ParameterError, ValueError, KeyError,
            OSError) as exc:
        text = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        _error(text)
        return EXIT_FAILURE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
