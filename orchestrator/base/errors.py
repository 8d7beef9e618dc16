"""The orchestrator's exceptions.

Every message is one line that names the file, component, variable or time involved, so the
command line can print it verbatim (and exit non-zero).

``SspError``
    a system description (.ssd/.ssv) cannot be read or is inconsistent with its FMUs
``SlaveError``
    one slave (FMU or in-process adapter) failed; carries the instance name and the messages the
    FMU logged
``SimulationError``
    the master stopped a run; carries the component, the time and the partial results
``ArchiveError``
    an FMU or SSP archive is not a sound ZIP file (truncated, a member outside it, a ZIP bomb)
``ResultsWriteError``, ``ResultsFormatError``
    a results file that cannot be written; a results path of an unknown format
``RunInterrupted``
    a run stopped by SIGINT or SIGTERM (a :class:`KeyboardInterrupt`);
    carries the signal, the component, the time and the partial results
``ParameterError``
    re-exported from :mod:`quadsim.components.units` (an impossible parameter value)
"""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Any, Sequence

from quadsim.components.units import ParameterError

__all__ = ["SspError", "SlaveError", "SimulationError", "ParameterError", "ArchiveError",
           "RunInterrupted", "ResultsWriteError", "ResultsFormatError", "Terminated",
           "ScenarioError", "IdentificationError", "SweepInterrupted", "SpecError", "TruthError",
           "UsageError", "CompileError"]


class SspError(ValueError):
    """An SSD or SSV file is unreadable, invalid or inconsistent.

    The message starts with the file name and names the element, e.g.
    ``quadcopter.ssd: Connection motor1.omega -> plant.omega_1: unit 'rad/s' != 'rpm'``.
    """


#: the line pythonfmu 0.7's C wrapper logs for any exception of its Python slave; it says
#: nothing the slave's own message (logged just before) does not (quadsim.fmus._interface)
PYTHONFMU_GENERIC = "Fatal py exception encountered"


def _informative(message: str, fmu_messages: Sequence[str]) -> list[str]:
    """The FMU's messages worth showing after ``message``: not empty, not already in it, and
    without pythonfmu's generic fatal line when the FMU said more."""
    shown = []
    for m in fmu_messages:
        text = m.strip()
        if text and text not in message and text not in shown:
            shown.append(text)
    specific = [m for m in shown if PYTHONFMU_GENERIC not in m]
    return specific if specific else shown


class SlaveError(RuntimeError):
    """A slave call failed.

    Parameters
    ----------
    instance_name : str
        the component instance (``motor1``, ``plant``, ...)
    message : str
        what failed (the FMI function, the variable)
    fmu_messages : sequence of str
        the messages the FMU logged before failing (most recent last)
    """

    def __init__(self, instance_name: str, message: str,
                 fmu_messages: Sequence[str] = ()) -> None:
        self.instance_name = instance_name
        self.fmu_messages = list(fmu_messages)
        detail = message
        shown = _informative(message, self.fmu_messages)
        if shown:
            detail += ": " + " | ".join(shown[-3:])
        #: the message without the instance name (for reports that name it already)
        self.detail = detail
        super().__init__(f"{instance_name}: {detail}")


class ResultsWriteError(OSError):
    """The results file could not be written (a full disk, a folder removed during the run):
    the message names the file and the reason."""


class ResultsFormatError(ValueError):
    """A results path whose extension is not one of the formats (``.csv``, ``.parquet``,
    ``.mat``: :data:`quadsim.orchestrator.cosim.recorders.FORMATS`)."""


class SimulationError(RuntimeError):
    """A co-simulation run stopped before its stop time.

    Attributes
    ----------
    component : str or None
        the instance that failed (None if the failure was not in a slave)
    time : float
        communication point at which the failing call started, s
    fmu_message : str
        the FMU's own message (or the exception text)
    results : Results or None
        everything recorded up to the last completed macro step
    """

    def __init__(self, component: str | None, time: float, fmu_message: str,
                 results: Any = None) -> None:
        self.component = component
        self.time = time
        self.fmu_message = fmu_message
        self.results = results
        where = f"component {component} failed" if component else "the run stopped"
        super().__init__(f"{where} at t={time:.6g} s: {fmu_message}")


class ArchiveError(ValueError):
    """An FMU or SSP archive that is refused before anything is unpacked; the message starts
    with the archive's name and names the member (``x.ssp: member '../a' points outside the
    archive``)."""


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by a signal (SIGINT: Ctrl-C; SIGTERM), reported as such, not as a failure.

    A :class:`KeyboardInterrupt`, so that code catching ``Exception`` to carry on (a sweep's
    failed run) stops too, and code that cleans up after a Ctrl-C does so.

    Attributes
    ----------
    signal_name : str
        ``SIGINT`` or ``SIGTERM``
    exit_status : int
        130 (SIGINT) or 143 (SIGTERM): 128 + the signal number, as a shell reports it
    component : str or None
        the instance being called when the signal arrived (None: between calls)
    time : float or None
        communication point of the macro step during which it arrived, s
    results : Results or None
        everything recorded up to the last completed macro step (the last row of a run that
        kept no rows in memory: ``keep_rows=False``)
    partial_path : path or None
        where those rows were written (set by :func:`quadsim.orchestrator.application.api.simulate`)
    during : str or None
        what was being done outside the run (``writing results/x.csv``)
    """

    def __init__(self, signal_name: str, exit_status: int, component: str | None = None,
                 time: float | None = None, results: Any = None,
                 during: str | None = None) -> None:
        self.signal_name = signal_name
        self.exit_status = exit_status
        self.component = component
        self.time = time
        self.results = results
        self.during = during
        self.partial_path: Any = None
        super().__init__(signal_name)

    def __str__(self) -> str:
        text = f"interrupted by {self.signal_name}"
        if self.during:
            text += f" while {self.during}"
        if self.time is not None:
            text += f" at t={self.time:.6g} s"
        if self.component:
            text += f" (in component {self.component})"
        elif self.time is not None:
            text += " (between component calls)"
        if self.partial_path is not None and self.results is not None:
            last = self.results.last_time if len(self.results) else float("nan")
            text += f"; partial results up to t={last:.6g} s in {self.partial_path}"
        return text


class Terminated(KeyboardInterrupt):
    """Raised by the SIGTERM handler outside a deferred section (SIGINT raises
    :class:`KeyboardInterrupt`). A subclass of :class:`KeyboardInterrupt`, so that code which
    cleans up after a Ctrl-C (a sweep closing its cluster) does the same after SIGTERM; catch
    it first to tell the two apart."""


class ScenarioError(ValueError):
    """Unknown scenario, or an override that names no instance or variable."""


class IdentificationError(ValueError):
    """The log cannot be used: a required column is missing or no row has the rotor turning.
    The message names the file and the column or condition."""


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by Ctrl-C (SIGINT) or SIGTERM after saving its table (a rerun resumes it).

    Attributes
    ----------
    out_dir : pathlib."os.PathLike[str]"
        the output folder
    n_rows, n_total : int
        rows in the table now (runs finished, this call's and earlier ones), runs in the full
        expansion
    signal_name : str
        ``SIGINT`` or ``SIGTERM``
    exit_status : int
        130 (SIGINT) or 143 (SIGTERM), as :func:`quadsim.orchestrator.base.interrupts.exit_status`
    """

    def __init__(self, name: str, out_dir: Path, n_rows: int, n_total: int,
                 signum: int = signal.SIGINT):
        self.name, self.out_dir, self.n_rows, self.n_total = name, out_dir, n_rows, n_total
        self.signal_name = signal.Signals(signum).name
        self.exit_status = 128 + int(signum)
        super().__init__(f"sweep {name} interrupted by {self.signal_name}: {n_rows}/{n_total} "
                         f"runs finished, table in {out_dir}; run it again to resume")


class SpecError(ValueError):
    """A sweep spec is invalid; the message names the file and the key."""


class TruthError(ValueError):
    """A scenario the ground truth cannot build (unknown component class, bad value)."""


class UsageError(ValueError):
    """A malformed command-line value (exit status 2)."""


class CompileError(OSError):
    """The C kernel or the compiled twins could not be built (the message says what to
    install or what the compiler printed)."""
