"""The orchestrator's exceptions.

Every message is one line that names the file, component, variable or time involved, so the
command line can print it verbatim (DESIGN.md section 5: "Failures exit non-zero with a message
that names the file, component, variable or time involved").

``SspError``
    a system description (.ssd/.ssv) cannot be read or is inconsistent with its FMUs
``SlaveError``
    one slave (FMU or in-process adapter) failed; carries the instance name and the messages the
    FMU logged
``SimulationError``
    the master stopped a run; carries the component, the time and the partial results
``ParameterError``
    re-exported from :mod:`quadsim.components.units` (an impossible parameter value)
"""

from __future__ import annotations

from typing import Any, Sequence

from quadsim.components.units import ParameterError

__all__ = ["SspError", "SlaveError", "SimulationError", "ParameterError"]


class SspError(ValueError):
    """An SSD or SSV file is unreadable, invalid or inconsistent.

    The message starts with the file name and names the element, e.g.
    ``quadcopter.ssd: Connection motor1.omega -> plant.omega_1: unit 'rad/s' != 'rpm'``.
    """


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
        if self.fmu_messages:
            detail += ": " + " | ".join(self.fmu_messages[-3:])
        #: the message without the instance name (for reports that name it already)
        self.detail = detail
        super().__init__(f"{instance_name}: {detail}")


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
        where = f"component {component}" if component else "master"
        super().__init__(f"{where} failed at t={time:.6g} s: {fmu_message}")
