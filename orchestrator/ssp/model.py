"""The data model of an SSP 1.0 system: components, connectors, connections, the system.

A :class:`System` is flat (no nested systems): its :class:`Component` elements are FMU
instances with declared :class:`Connector` s, its :class:`Connection` s go ``start -> end``
(an element of None is the system itself), and its parameters are ``"instance.variable"``
names with the SSP 1.0 precedence applied (:mod:`.read`). The FMU variables the connectors
stand for are :class:`Variable` (:mod:`quadsim.fmus.variables`, the project's one variable
model).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadsim.fmus.variables import Variable
from quadsim.orchestrator.base.errors import SspError

__all__ = ["Connector", "Component", "Connection", "System", "Variable", "CONNECTOR_KINDS",
           "SOURCE_KINDS", "SYSTEM_SOURCE_KINDS", "KIND_TO_CAUSALITY", "TYPE_NAMES",
           "SUPPORTED_VALUE_TYPES", "DECIMATION_TOLERANCE"]

#: the type elements of an SSP connector or parameter
TYPE_NAMES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
#: the parameter value types the reader takes
SUPPORTED_VALUE_TYPES = ("Real", "Integer", "Boolean", "String")
#: the connector kinds of SSP 1.0
CONNECTOR_KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")
#: connector kinds that may drive a connection (start side)
SOURCE_KINDS = ("output", "calculatedParameter", "inout")
#: connector kinds of the *system* that may drive a connection into its elements
SYSTEM_SOURCE_KINDS = ("input", "parameter", "inout")
#: FMI 2.0 causality that corresponds to each SSP connector kind
KIND_TO_CAUSALITY = {"input": ("input",), "output": ("output",), "parameter": ("parameter",),
                     "calculatedParameter": ("calculatedParameter",),
                     "inout": ("input", "output")}
#: relative tolerance when a component's step must be an integer multiple of the macro step
DECIMATION_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Connector:
    """A connector of a component or of the system.

    Attributes
    ----------
    name : str
        FMU variable name (components) or system port name
    kind : str
        ``input``, ``output``, ``parameter``, ``calculatedParameter`` or ``inout``
    type : str or None
        ``Real``, ``Integer``, ``Boolean``, ``String`` (None: take the FMU variable's type)
    unit : str or None
        unit string of an ``ssc:Real`` (None: take the FMU variable's unit)
    """

    name: str
    kind: str
    type: str | None = None
    unit: str | None = None


@dataclass
class Component:
    """An FMU instance of the system.

    Attributes
    ----------
    name : str
        instance name (``plant``, ``motor1``, ...)
    source : pathlib.Path
        FMU file, resolved relative to the .ssd's folder
    connectors : dict[str, Connector]
        declared connectors, by name, in file order
    step_size : float or None
        the component's own communication step from ``osp:StepSizeHint``, s (None: the macro step)
    source_uri : str
        the ``source`` attribute as written in the file
    """

    name: str
    source: Path
    connectors: dict[str, Connector] = field(default_factory=dict)
    step_size: float | None = None
    source_uri: str = ""


@dataclass(frozen=True)
class Connection:
    """A directed connection ``start -> end``; an element of None is the system itself."""

    start_element: str | None
    start_connector: str
    end_element: str | None
    end_connector: str

    @property
    def start(self) -> str:
        """``"element.connector"`` (just ``connector`` for a system connector)."""
        return _dotted(self.start_element, self.start_connector)

    @property
    def end(self) -> str:
        """``"element.connector"`` (just ``connector`` for a system connector)."""
        return _dotted(self.end_element, self.end_connector)

    def __str__(self) -> str:
        return f"Connection {self.start} -> {self.end}"


def _dotted(element: str | None, connector: str) -> str:
    return connector if element is None else f"{element}.{connector}"


@dataclass
class System:
    """A flat SSP system: components, connections, parameters and the default experiment.

    Attributes
    ----------
    name : str
        system name
    path : pathlib.Path
        the .ssd file
    components : dict[str, Component]
        by instance name, in file order
    connections : list[Connection]
        in file order
    connectors : dict[str, Connector]
        the system's own connectors
    parameters : dict[str, float | int | bool | str]
        ``"instance.variable"`` -> value from every parameter binding, precedence applied
    start_time, stop_time : float or None
        default experiment, s
    step_size : float or None
        macro step from the OSP ``FixedStepAlgorithm`` annotation, s
    parameter_sources : list[pathlib.Path]
        the .ssv files bound, in application order
    label : str or None
        how messages name the file (``archive.ssp/SystemStructure.ssd`` for an archive;
        default: the file name)
    parameter_units : dict[str, tuple[str, str]]
        ``"instance.variable"`` -> (unit, file) of the values in :attr:`parameters` that were
        written with a ``unit`` (converted to the FMU variable's unit before a run:
        :func:`~.units.convert_units`)
    """

    name: str
    path: Path
    components: dict[str, Component] = field(default_factory=dict)
    connections: list[Connection] = field(default_factory=list)
    connectors: dict[str, Connector] = field(default_factory=dict)
    parameters: dict[str, Any] = field(default_factory=dict)
    start_time: float | None = None
    stop_time: float | None = None
    step_size: float | None = None
    parameter_sources: list[Path] = field(default_factory=list)
    label: str | None = None
    parameter_units: dict[str, tuple[str, str]] = field(default_factory=dict)

    @property
    def filename(self) -> str:
        """File name used as the prefix of every message."""
        return self.label or self.path.name

    def decimation(self, step_size: float) -> dict[str, int]:
        """Integer decimation factor of every component for macro step ``step_size``.

        A component with ``step_size`` hint ``hc`` gets ``round(hc / step_size)``; the hint must
        be an integer multiple of the macro step within 1e-9 relative.
        """
        out: dict[str, int] = {}
        for comp in self.components.values():
            if comp.step_size is None:
                out[comp.name] = 1
                continue
            ratio = comp.step_size / step_size
            n = int(round(ratio))
            if n < 1 or abs(ratio - n) > DECIMATION_TOLERANCE * max(1.0, ratio):
                raise SspError(f"{self.filename}: Component {comp.name}: step size "
                               f"{comp.step_size:g} s is not an integer multiple of the macro "
                               f"step {step_size:g} s")
            out[comp.name] = n
        return out

