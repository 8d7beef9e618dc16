"""Checking a system against its FMUs' model descriptions.

:func:`check` reports: an FMU file that does not exist or cannot be read; a connector whose
FMU variable is unknown, or whose kind, type or unit disagrees with the variable's causality,
type or unit; a connection end that names an unknown component, connector or variable; a
connection that does not go output -> input (system connectors allowed at either end); an input
driven twice; a type or unit that differs along a connection; a parameter name that is not
``instance.variable`` of a known component and variable. Every problem is one line,
``<file>: <element>: <what>``, for instance
``quadcopter.ssd: Connection motor1.omega -> plant.omega_1: unit 'rad/s' != 'rpm'``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

from quadsim.orchestrator.base.errors import SspError
from quadsim.orchestrator.ssp.descriptions import model_description_of, variables_of
from quadsim.orchestrator.ssp.model import (KIND_TO_CAUSALITY, SOURCE_KINDS,
                                            SYSTEM_SOURCE_KINDS, Component, Connection,
                                            Connector, System, Variable)

__all__ = ["check", "ssp_type"]

#: FMI 3.0 variable type -> the SSP 1.0 connector type it is exchanged as
SSP_TYPES = {"Float64": "Real", "Float32": "Real", "Int8": "Integer", "UInt8": "Integer",
             "Int16": "Integer", "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer",
             "Int64": "Integer", "UInt64": "Integer"}


def ssp_type(fmi_type: str | None) -> str | None:
    """The SSP 1.0 connector type of an FMI 2.0 or 3.0 variable type (:data:`SSP_TYPES`;
    FMI 2.0's types and Boolean, String, Enumeration map onto themselves)."""
    return SSP_TYPES.get(fmi_type, fmi_type) if fmi_type is not None else None


#: connector kinds that may end a connection: of an element, of the system itself
SINK_KINDS = ("input", "inout")
SYSTEM_SINK_KINDS = ("output", "inout")

Variables = Mapping[str, "dict[str, Variable] | None"]


def check(system: System, model_descriptions: Mapping[str, Any] | None = None, *,
          check_files: bool = True, raise_on_error: bool = True,
          foreign: Iterable[str] = ()) -> list[str]:
    """Check a system against its FMUs.

    Parameters
    ----------
    system : System
        from :func:`~.read.read_ssd`
    model_descriptions : mapping, optional
        component name -> model description (see :func:`~.descriptions.variables_of`).
        Components missing from it are read from their FMU file when it exists.
    check_files : bool
        report FMU files that do not exist
    raise_on_error : bool
        raise :class:`SspError` with the first problem (and the count of the others)
    foreign : iterable of str
        components whose FMU replaces the one the bound parameter sets were written for: a
        bound value for a variable such an FMU does not have is not a problem (the caller
        skips it; see ``quadsim.orchestrator.application.api``)

    Returns
    -------
    list[str]
        one line per problem, ``"<file>: <element>: <what>"``; empty if the system is sound
    """
    problems: list[str] = []
    given = dict(model_descriptions or {})
    variables: dict[str, dict[str, Variable] | None] = {}
    for comp in system.components.values():
        variables[comp.name] = fmu_variables(system.filename, comp, given.get(comp.name),
                                             check_files, problems)
        if variables[comp.name] is not None:
            problems += connector_problems(system.filename, comp, variables[comp.name])
    problems += connection_problems(system, variables)
    problems += parameter_problems(system, variables, set(foreign))
    if problems and raise_on_error:
        more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
        raise SspError(problems[0] + more)
    return problems


def fmu_variables(fname: str, comp: Component, md: Any, check_files: bool,
                  problems: list[str]) -> dict[str, Variable] | None:
    """The variables of a component's FMU: of its given description ``md``, else of its FMU
    file (None when neither is there); a missing or unreadable FMU file is appended to
    ``problems``."""
    if check_files and not comp.source.is_file():
        problems.append(f"{fname}: Component {comp.name}: FMU file '{comp.source_uri}' "
                        f"not found ({comp.source})")
    if md is None and comp.source.is_file():
        try:
            md = model_description_of(comp.source)
        except Exception as exc:  # fmpy raises plain Exception for a broken FMU
            problems.append(f"{fname}: Component {comp.name}: cannot read "
                            f"'{comp.source_uri}': {exc}")
    if md is None:
        return None
    try:
        return variables_of(md)
    except ValueError as exc:  # an FMI 3.0 array variable (quadsim.fmus.variables)
        problems.append(f"{fname}: Component {comp.name}: {exc}")
        return None


def connector_problems(fname: str, comp: Component, variables: Mapping[str, Variable]
                       ) -> list[str]:
    """A component's connectors against its FMU's variables: the variable exists, its
    causality fits the connector's kind, type and unit agree."""
    problems: list[str] = []
    fmu = Path(comp.source_uri).name
    for con in comp.connectors.values():
        var = variables.get(con.name)
        where = f"{fname}: Component {comp.name}: connector '{con.name}'"
        if var is None:
            problems.append(f"{where}: unknown variable '{con.name}' of {fmu}")
            continue
        if var.causality not in KIND_TO_CAUSALITY.get(con.kind, ()):
            problems.append(f"{where}: kind '{con.kind}' but {fmu} declares causality "
                            f"'{var.causality}'")
        if con.type is not None and con.type != ssp_type(var.type):
            problems.append(f"{where}: type {con.type} but {fmu} declares {var.type}")
        if con.unit is not None and var.unit is not None and con.unit != var.unit:
            problems.append(f"{where}: unit '{con.unit}' but {fmu} declares '{var.unit}'")
    return problems


@dataclass(frozen=True)
class Endpoint:
    """One end of a connection: its connector (None when unknown), the FMU variable behind
    it (None when unknown or a system connector) and whether it is the system's own."""

    connector: Connector | None
    variable: Variable | None
    is_system: bool

    @property
    def type(self) -> str | None:
        """The connector's type, else its variable's."""
        if self.connector is not None and self.connector.type:
            return self.connector.type
        return ssp_type(self.variable.type) if self.variable else None

    @property
    def unit(self) -> str | None:
        """The connector's unit, else its variable's."""
        if self.connector is not None and self.connector.unit is not None:
            return self.connector.unit
        return self.variable.unit if self.variable else None


def endpoint(system: System, variables: Variables, element: str | None, connector: str,
             conn: Connection, problems: list[str]) -> Endpoint:
    """The :class:`Endpoint` ``element.connector`` of ``conn``; an unknown component,
    connector or variable is appended to ``problems``."""
    fname = system.filename
    if element is None:
        con = system.connectors.get(connector)
        if con is None:
            problems.append(f"{fname}: {conn}: unknown system connector '{connector}'")
        return Endpoint(con, None, True)
    comp = system.components.get(element)
    if comp is None:
        problems.append(f"{fname}: {conn}: unknown component '{element}'")
        return Endpoint(None, None, False)
    con = comp.connectors.get(connector)
    vars_ = variables.get(element)
    var = vars_.get(connector) if vars_ else None
    if con is None:
        if vars_ is not None and var is None:
            problems.append(f"{fname}: {conn}: unknown variable '{connector}' of component "
                            f"'{element}' ({Path(comp.source_uri).name})")
        else:
            problems.append(f"{fname}: {conn}: component '{element}' has no connector "
                            f"'{connector}'")
    return Endpoint(con, var, False)


def connection_problems(system: System, variables: Variables) -> list[str]:
    """Every connection: both ends known, output -> input, no input driven twice, the same
    type and unit at both ends."""
    fname = system.filename
    problems: list[str] = []
    driven: dict[str, Connection] = {}
    for conn in system.connections:
        start = endpoint(system, variables, conn.start_element, conn.start_connector, conn,
                         problems)
        end = endpoint(system, variables, conn.end_element, conn.end_connector, conn, problems)
        problems += direction_problems(fname, conn, start, end, driven)
        if start.connector is None or end.connector is None:
            continue
        if start.type and end.type and start.type != end.type:
            problems.append(f"{fname}: {conn}: type {start.type} != {end.type}")
        if start.unit is not None and end.unit is not None and start.unit != end.unit:
            problems.append(f"{fname}: {conn}: unit '{start.unit}' != '{end.unit}'")
    return problems


def direction_problems(fname: str, conn: Connection, start: Endpoint, end: Endpoint,
                       driven: dict[str, Connection]) -> list[str]:
    """The start drives, the end is driven, and by this connection only (``driven``: input ->
    the connection that drives it, updated)."""
    problems: list[str] = []
    if start.connector is not None:
        kinds = SYSTEM_SOURCE_KINDS if start.is_system else SOURCE_KINDS
        if start.connector.kind not in kinds:
            problems.append(f"{fname}: {conn}: start '{conn.start}' is "
                            f"{_article(start.connector.kind)} (must be an output)")
    if end.connector is not None:
        kinds = SYSTEM_SINK_KINDS if end.is_system else SINK_KINDS
        if end.connector.kind not in kinds:
            problems.append(f"{fname}: {conn}: end '{conn.end}' is "
                            f"{_article(end.connector.kind)} (must be an input)")
        previous = driven.get(conn.end)
        if previous is not None:
            problems.append(f"{fname}: {conn}: input '{conn.end}' is already driven by "
                            f"'{previous.start}'")
        else:
            driven[conn.end] = conn
    return problems


def parameter_problems(system: System, variables: Variables, foreign: set[str]) -> list[str]:
    """Every parameter name is ``instance.variable`` of a known component and (unless the
    component is ``foreign``) of one of its FMU's variables."""
    fname = system.filename
    problems: list[str] = []
    for key in system.parameters:
        inst, _, var_name = key.partition(".")
        if not var_name or inst not in system.components:
            problems.append(f"{fname}: Parameter '{key}': no component '{inst}' "
                            "(names are instance.variable)")
            continue
        vars_ = variables.get(inst)
        if vars_ is not None and var_name not in vars_ and inst not in foreign:
            source = Path(system.components[inst].source_uri).name
            problems.append(f"{fname}: Parameter '{key}': unknown variable '{var_name}' of "
                            f"component '{inst}' ({source})")
    return problems


def _article(kind: str) -> str:
    return ("an " if kind[0] in "aeiou" else "a ") + kind
