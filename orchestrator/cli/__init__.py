"""The ``quadsim`` command line.

::

    quadsim build [--out DIR]            build every FMU (default: fmus/)
    quadsim scenarios                    list the scenarios, one line each
    quadsim run [SCENARIO] [options]     run a scenario (default: closed_loop)
    quadsim validate [DIR]               check the FMUs and the SSDs; exit status = problems

and ``export-ssp``, ``compare``, ``truth``, ``sweep``, ``info`` and the analysis commands. One module per
command group (:data:`COMMAND_MODULES`), each with ``register(subparsers)``; shared pieces in
:mod:`.options` (exit statuses, the one ``--set`` parser) and the progress display in
:mod:`quadsim.orchestrator.cosim.observers`.

Each subcommand is an ``add_arguments(parser)`` function and a handler bound with
``parser.set_defaults(execute=...)``. Heavy modules (fmpy, the scenarios, the API) are imported
inside the handlers (the studies' modules too: ``quadsim --version`` and ``--help`` load no
numpy). Logging goes to stderr; progress too (a bar with the simulated time, the real-time
factor and the ETA, redrawn in place on a terminal; a line every 10 % otherwise; none with
``--quiet``). A failure prints one line,
``quadsim: error: <message>``, and exits 1 (2 for a malformed command line, as argparse does).
Ctrl-C (SIGINT) and SIGTERM print one line, ``quadsim: interrupted by SIGINT at t=... s (in
component ...)``, and exit 130 and 143 (:mod:`quadsim.orchestrator.base.interrupts`).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
from typing import Sequence

from quadsim.orchestrator.base import interrupts
from quadsim.orchestrator.cli.options import (EXIT_FAILURE, EXIT_OK, EXIT_SIGINT,
                                              EXIT_SIGTERM, EXIT_USAGE, Parser, UsageError,
                                              parse_set, parse_value)

__all__ = ["main", "build_parser", "parse_set", "parse_value", "UsageError"]

logger = logging.getLogger("quadsim")

PROG = "quadsim"

#: the modules whose ``register(subparsers)`` adds the subcommands, in ``--help`` order
COMMAND_MODULES = (
    "quadsim.orchestrator.cli.build",      # build, validate
    "quadsim.orchestrator.cli.run",        # scenarios, run
    "quadsim.orchestrator.cli.ssp",        # export-ssp
    "quadsim.orchestrator.cli.compare",    # compare
    "quadsim.orchestrator.cli.truth",      # truth
    "quadsim.orchestrator.cli.sweep",      # sweep
    "quadsim.orchestrator.cli.info",       # info
    "quadsim.orchestrator.cli.app",        # app (the browser app; imports quadsim.app lazily)
    "quadsim.analysis.cli",                # identify, motor-analysis, tune, inertia, ...
)

EXIT_CODES_HELP = f"""exit status:
  {EXIT_OK}    success
  {EXIT_FAILURE}    a run, a check or a file failed (one line names the file, component,
       variable or time)
  {EXIT_USAGE}    a malformed command line, or nothing to do
  {EXIT_SIGINT}  interrupted (Ctrl-C); {EXIT_SIGTERM}: terminated (SIGTERM)
  N    quadsim validate: the number of problems found (at most 255)"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    from quadsim import __version__

    parser = Parser(prog=PROG, description="Quadcopter co-simulation (FMI 2.0 "
                                     "FMUs, SSP system, fmpy master)", epilog=EXIT_CODES_HELP,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMAND_MODULES:
        importlib.import_module(module).register(sub)
    return parser


class _HeldFmuErrors(logging.Filter):
    """Holds the FMUs' error records back until the command ends.

    A component that refuses a value logs it (through the FMI logger callback, and in
    pythonfmu's own Python), then fails; the command's last line names the component, the
    time and that same message. :meth:`release` prints the held records the last line does
    not already say (pythonfmu 0.7's generic "Fatal py exception encountered" line never, when
    there is a last line), so a failure reads as one line, not three copies of it."""

    def __init__(self) -> None:
        super().__init__()
        self.held: list[logging.LogRecord] = []

    @staticmethod
    def _from_fmu(name: str) -> bool:
        return name.endswith("fmus._interface") or name == "quadsim.orchestrator.cosim.slaves"

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno >= logging.ERROR and self._from_fmu(record.name):
            self.held.append(record)
            return False
        return True

    def release(self, handler: logging.Handler, final: str = "") -> None:
        from quadsim.orchestrator.base.errors import PYTHONFMU_GENERIC

        held, self.held = self.held, []
        final = " ".join(final.split())
        for record in held:
            text = " ".join(record.getMessage().split())
            said = text.split(": ", 1)[-1]
            if final and (said in final or text in final or PYTHONFMU_GENERIC in text):
                continue
            handler.emit(record)


def _configure_logging(verbosity: int, quiet: bool) -> tuple[logging.Handler, _HeldFmuErrors]:
    level = logging.DEBUG if verbosity >= 2 else logging.INFO if verbosity == 1 or not quiet \
        else logging.WARNING
    root = logging.getLogger()
    handler = next((h for h in root.handlers if getattr(h, "_quadsim", False)), None)
    if handler is None:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        handler._quadsim = True  # type: ignore[attr-defined]
        root.addHandler(handler)
    held = next((f for f in handler.filters if isinstance(f, _HeldFmuErrors)), None)
    if held is None:
        held = _HeldFmuErrors()
        handler.addFilter(held)
    root.setLevel(level)
    return handler, held


def _report_error(message: str) -> None:
    sys.stderr.write(f"{PROG}: error: {' '.join(str(message).split())}\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``quadsim`` console script; returns the exit status.

    Whatever a command is doing when SIGINT or SIGTERM arrives (loading a library, reading a
    file, cleaning up after an earlier signal), the command ends with one line and 130 or
    143: a signal that escapes the handlers of :func:`_main` is reported here, and after the
    first report further signals are ignored until the command has returned."""
    said: list[int] = []
    try:
        # from the start (a signal while the parser is built too); the console script (argv
        # None) keeps ignoring the signals after a reported interrupt, until its process ends
        with interrupts.installed(final=argv is None):
            return _main(argv, said)
    except KeyboardInterrupt as exc:
        signum = signal.SIGTERM if isinstance(exc, interrupts.Terminated) else signal.SIGINT
        if said:  # already reported: a second signal during the clean-up changes nothing
            return interrupts.exit_status(said[0])
        return _signalled(signum)


def _ignore_signals() -> None:
    """After the one report of an interrupt: further SIGINT/SIGTERM do nothing (the handlers
    of before the command come back when :func:`interrupts.installed` ends)."""
    interrupts.state.ending = True  # and the console script's handlers are not put back
    if interrupts._main_thread():
        for s in interrupts.EXIT_STATUS:
            signal.signal(s, signal.SIG_IGN)


def _main(argv: Sequence[str] | None, said: list[int]) -> int:
    """:func:`main`'s body; ``said`` receives the signal once its line is printed."""
    from quadsim.components.units import ParameterError
    from quadsim.orchestrator.base import interrupts
    from quadsim.orchestrator.base.errors import (RunInterrupted, SimulationError, SlaveError,
                                             SspError)

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its message
        return int(exc.code) if isinstance(exc.code, int) else EXIT_USAGE
    if getattr(args, "execute", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    handler, held = _configure_logging(args.verbose, getattr(args, "quiet", False))

    def _error(message: str) -> None:
        held.release(handler, str(message))
        _report_error(message)

    with interrupts.installed(final=argv is None) as signals:  # None: the console script
        try:
            status = int(args.execute(args) or EXIT_OK)
            held.release(handler)
            return status
        except RunInterrupted as exc:  # the run stopped at the end of a macro step
            _ignore_signals()
            said.append(signal.SIGTERM if exc.exit_status == EXIT_SIGTERM else signal.SIGINT)
            _interrupted(str(exc))
            return exc.exit_status
        except KeyboardInterrupt as exc:  # Terminated (SIGTERM) is one
            _ignore_signals()
            term = isinstance(exc, interrupts.Terminated) or signals.received == signal.SIGTERM
            said.append(signal.SIGTERM if term else signal.SIGINT)  # (a sweep's own report)
            return _signalled(said[-1])
        except UsageError as exc:
            _error(str(exc))
            return EXIT_USAGE
        except (SspError, SimulationError, SlaveError, ParameterError, ValueError, KeyError,
                OSError) as exc:
            if signals.received is not None:  # a signal that an FMU or a library turned
                _ignore_signals()  # into an error: still an interrupt
                said.append(signals.received)
                return _signalled(signals.received)
            text = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
            _error(text)
            return EXIT_FAILURE
        except Exception:
            if signals.received is not None:
                _ignore_signals()
                said.append(signals.received)
                return _signalled(signals.received)
            raise
        finally:
            held.release(handler)  # whatever was not said yet (an interrupt, a traceback)


def _interrupted(message: str) -> None:
    sys.stderr.write(f"{PROG}: {' '.join(str(message).split())}\n")


def _signalled(signum: int) -> int:
    name = interrupts.signal_name(signum)
    _interrupted(f"{'interrupted' if name == 'SIGINT' else 'terminated'} by {name}")
    return interrupts.exit_status(signum)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
