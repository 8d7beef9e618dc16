"""SSP 1.0 system structure (.ssd) and parameter values (.ssv) as dataclasses, plus checks.

Reading
-------
:func:`read_ssd` parses a SystemStructureDescription with lxml, validates it against the SSP 1.0
XML schemas bundled with fmpy (``fmpy/ssp/schema/SystemStructureDescription.xsd``) and reads every
element by namespace URI (``http://ssp-standard.org/SSP1/...``), never by prefix, so any prefix
(or a default namespace) works. :func:`read_ssv` does the same for parameter sets.

What is read:

* ``ssd:Component`` -> :class:`Component` (name, FMU path resolved relative to the .ssd,
  connectors with kind, type ``Real``/``Integer``/``Boolean``/``String`` and unit);
* ``ssd:Connection`` -> :class:`Connection` (a missing ``startElement``/``endElement`` means a
  connector of the system itself); connection transformations are rejected (the master does not
  transform values);
* ``ssd:ParameterBindings`` of the system and of each component: an external ``.ssv``
  (``source``, resolved relative to the .ssd) or inline ``ssv:ParameterSet``. Names are made
  hierarchical, ``"instance.variable"``: a component-level name ``n`` becomes
  ``component + "." + prefix + n``, a system-level one ``prefix + n``. Later bindings override
  earlier ones at the same level; system-level bindings override component-level ones (the SSP
  1.0 precedence rule);
* ``ssd:DefaultExperiment`` start/stop time, and the step size from the Open Simulation
  Platform annotation that libcosim also reads (type ``com.opensimulationplatform``,
  ``osp:Algorithm/osp:FixedStepAlgorithm@baseStepSize``); per-component
  ``osp:StepSizeHint@value`` gives a component's own communication step (a decimation factor of
  the macro step).

Checking
--------
:func:`check` compares a system with its FMUs' model descriptions: every connection endpoint
exists, directions go output -> input (system connectors allowed at either end), no input is
driven twice, types and units match along a connection and between a connector and its FMU
variable, the FMU file exists, and parameter names exist. Every problem is one line,
``<file>: <element>: <what>``, for instance
``quadcopter.ssd: Connection motor1.omega -> plant.omega_1: unit 'rad/s' != 'rpm'``.
"""

from __future__ import annotations

import functools
import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any, Iterable, Mapping

from lxml import etree

from quadsim.orchestrator.base.errors import SspError

__all__ = [
    "NS", "OSP_NS", "OSP_ANNOTATION", "Connector", "Component", "Connection", "System",
    "Variable", "read_ssd", "read_ssv", "read_ssv_units", "convert_units", "check",
    "variables_of", "write_ssd",
    "model_description_of",
]

logger = logging.getLogger(__name__)

from quadsim.orchestrator.ssp.namespaces import NS, OSP_ANNOTATION, OSP_NS  # noqa: E402

SSD_SCHEMA = "SystemStructureDescription.xsd"
SSV_SCHEMA = "SystemStructureParameterValues.xsd"
TYPE_NAMES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
SUPPORTED_VALUE_TYPES = ("Real", "Integer", "Boolean", "String")
CONNECTOR_KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")
#: connector kinds that may drive a connection (start side)
SOURCE_KINDS = ("output", "calculatedParameter", "inout")
#: connector kinds of the *system* that may drive a connection into its elements
SYSTEM_SOURCE_KINDS = ("input", "parameter", "inout")
#: FMI 2.0 causality that corresponds to each SSP connector kind
KIND_TO_CAUSALITY = {"input": ("input",), "output": ("output",), "parameter": ("parameter",),
                     "calculatedParameter": ("calculatedParameter",),
                     "inout": ("input", "output")}


def _q(prefix: str, tag: str) -> str:
    """Clark notation ``{uri}tag`` of an SSP element."""
    return f"{{{NS[prefix]}}}{tag}"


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
        :func:`convert_units`)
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


#: relative tolerance when a component's step must be an integer multiple of the macro step
DECIMATION_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Variable:
    """The part of an FMU variable the checks need (from a model description or a test dict)."""

    name: str
    causality: str
    type: str
    unit: str | None = None
    variability: str | None = None


# --------------------------------------------------------------------------------------------
# XML helpers
# --------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def _schema(name: str) -> etree.XMLSchema:
    import fmpy.ssp  # the SSP 1.0 schemas ship with fmpy

    folder = Path(os.path.dirname(fmpy.ssp.__file__)) / "schema"
    return etree.XMLSchema(etree.parse(str(folder / name)))


def _parse(path: Path, schema: str | None, label: str | None = None) -> etree._Element:
    """Parse ``path``; validate against ``schema`` if given. Errors -> one-line SspError
    naming ``label`` (default: the file name)."""
    label = label or path.name
    try:
        tree = etree.parse(str(path))
    except OSError as exc:
        raise SspError(f"{label}: cannot read file: {exc}") from exc
    except etree.XMLSyntaxError as exc:
        raise SspError(f"{label}: not well-formed XML: {exc.msg}") from exc
    root = tree.getroot()
    if schema is not None:
        xsd = _schema(schema)
        if not xsd.validate(tree):
            err = xsd.error_log.last_error
            n = len(xsd.error_log)
            more = f" (and {n - 1} more)" if n > 1 else ""
            raise SspError(f"{label}: line {err.line}: does not conform to the SSP 1.0 "
                           f"schema {schema}: {err.message}{more}")
    return root


def _float(value: str | None) -> float | None:
    return None if value is None else float(value)


def _osp_annotations(parent: etree._Element) -> list[etree._Element]:
    """Children of every ``ssc:Annotation type="com.opensimulationplatform"`` under
    ``parent/ssd:Annotations``."""
    out: list[etree._Element] = []
    annotations = parent.find(_q("ssd", "Annotations"))
    if annotations is None:
        return out
    for ann in annotations.iterfind(_q("ssc", "Annotation")):
        if ann.get("type") == OSP_ANNOTATION:
            out.extend(ann)
    return out


def _connectors(element: etree._Element, filename: str, owner: str) -> dict[str, Connector]:
    out: dict[str, Connector] = {}
    conns = element.find(_q("ssd", "Connectors"))
    if conns is None:
        return out
    for c in conns.iterfind(_q("ssd", "Connector")):
        name = c.get("name")
        kind = c.get("kind")
        ctype = unit = None
        for tname in TYPE_NAMES:
            t = c.find(_q("ssc", tname))
            if t is not None:
                ctype = tname
                unit = t.get("unit") if tname == "Real" else None
                break
        if name in out:
            raise SspError(f"{filename}: {owner}: duplicate connector '{name}'")
        out[name] = Connector(name=name, kind=kind, type=ctype, unit=unit)
    return out


def _parameter_set(element: etree._Element, filename: str) -> list[tuple[str, Any, str | None]]:
    """(name, value, unit) of every ``ssv:Parameter`` under an ``ssv:ParameterSet``."""
    out: list[tuple[str, Any, str | None]] = []
    params = element.find(_q("ssv", "Parameters"))
    if params is None:
        return out
    for p in params.iterfind(_q("ssv", "Parameter")):
        name = p.get("name")
        value: Any = None
        unit = None
        for tname in TYPE_NAMES:
            v = p.find(_q("ssv", tname))
            if v is None:
                continue
            if tname not in SUPPORTED_VALUE_TYPES:
                raise SspError(f"{filename}: Parameter '{name}': type {tname} is not supported")
            text = v.get("value")
            if tname == "Real":
                value = float(text)
                unit = v.get("unit")
                if not math.isfinite(value):
                    raise SspError(f"{filename}: Parameter '{name}': value '{text}' is not "
                                   "a finite number")
            elif tname == "Integer":
                value = int(text)
            elif tname == "Boolean":
                value = text.strip() in ("true", "1")
            else:
                value = text
            break
        out.append((name, value, unit))
    return out


def read_ssv(path: str | os.PathLike, validate: bool = True) -> dict[str, Any]:
    """Read an SSP parameter set.

    Parameters
    ----------
    path : path-like
        the .ssv file
    validate : bool
        check against ``SystemStructureParameterValues.xsd`` first

    Returns
    -------
    dict[str, float | int | bool | str]
        parameter name (``"instance.variable"`` in this project's files) -> value, in file order

    Raises
    ------
    SspError
        unreadable, not XML, schema-invalid, a duplicate name or an unsupported type
    """
    return {name: value for name, (value, _unit) in read_ssv_units(path, validate).items()}


def read_ssv_units(path: str | os.PathLike, validate: bool = True
                   ) -> dict[str, tuple[Any, str | None]]:
    """:func:`read_ssv` with the unit each Real value is written in: name -> (value, unit or
    None)."""
    path = Path(path)
    root = _parse(path, SSV_SCHEMA if validate else None)
    if root.tag != _q("ssv", "ParameterSet"):
        raise SspError(f"{path.name}: root element is {root.tag}, expected ssv:ParameterSet "
                       f"in namespace {NS['ssv']}")
    out: dict[str, tuple[Any, str | None]] = {}
    for name, value, unit in _parameter_set(root, path.name):
        if name in out:
            raise SspError(f"{path.name}: Parameter '{name}' is defined twice")
        out[name] = (value, unit)
    return out


def convert_units(values: Mapping[str, Any], units: Mapping[str, tuple[str, str]],
                  variables: Mapping[str, Mapping[str, "Variable"]]) -> dict[str, Any]:
    """``values`` with every value written in a unit converted to its FMU variable's unit.

    The conversion goes through the FMI 2.0 base units (:func:`quadsim.fmus._units.base_unit`,
    the project's one unit table): ``v_var = v * factor(unit) / factor(var unit)`` when both
    have the same base-unit exponents (``deg`` -> ``rad``, ``g`` -> ``kg``, ``mA`` -> ``A``,
    ``kgf`` -> ``N``). A variable that declares no unit takes the value as written.

    Parameters
    ----------
    values : mapping
        ``"instance.variable"`` -> value
    units : mapping
        ``"instance.variable"`` -> (unit, file that wrote it), for the values with a unit
    variables : mapping
        instance -> {variable name: :class:`Variable`}

    Raises
    ------
    SspError
        ``<file>: Parameter '<name>': unit '<u>' ...`` for a unit that is unknown or not
        convertible to the variable's (``pilot.z_const`` in ``rad``: the variable is in ``m``)
    """
    from quadsim.fmus._units import UnitSyntaxError, base_unit

    out = dict(values)
    for key, (unit, source) in units.items():
        if key not in out:
            continue
        inst, _, name = key.partition(".")
        var = variables.get(inst, {}).get(name)
        if var is None or var.unit is None or var.unit == unit:
            continue
        where = f"{source}: Parameter '{key}': unit '{unit}'"
        try:
            given = base_unit(unit)
        except UnitSyntaxError:
            given = None
        if given is None:
            raise SspError(f"{where} is unknown (the variable's unit is '{var.unit}'; known "
                           "symbols: the FMI base units and their multiples in "
                           "quadsim.fmus._units.SYMBOLS)")
        try:
            wanted = base_unit(var.unit)
        except UnitSyntaxError:
            wanted = None
        if wanted is None or wanted.exponents != given.exponents:
            raise SspError(f"{where} is not convertible to the variable's unit "
                           f"'{var.unit}'")
        value = out[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        out[key] = float(value) * given.factor / wanted.factor
        logger.info("%s: %s = %r %s applied as %r %s", source, key, value, unit, out[key],
                    var.unit)
    return out


def _inside(uri: str, base: Path, inside: Path | None, filename: str, what: str) -> Path:
    """``base / uri`` resolved; with ``inside`` (an unpacked archive's folder) a source that
    is absolute or resolves outside it is refused: an SSP archive is self-contained."""
    path = (base / uri).resolve()
    if inside is not None:
        root = inside.resolve()
        if Path(uri).is_absolute() or PurePosixPath(uri).is_absolute() or \
                (path != root and root not in path.parents):
            raise SspError(f"{filename}: {what}: source '{uri}' is outside the archive (an "
                           "SSP archive is self-contained: its files are stored in it)")
    return path


def _bindings(element: etree._Element, base: Path, filename: str, owner: str,
              name_prefix: str, validate: bool, sources: list[Path],
              inside: Path | None = None,
              units: dict[str, tuple[str, str]] | None = None) -> dict[str, Any]:
    """Parameter values of the ``ssd:ParameterBindings`` of ``element``, later overriding
    earlier; names get ``name_prefix + binding prefix``. ``units`` receives (unit, file) of
    the values written with a unit."""
    out: dict[str, Any] = {}
    units = units if units is not None else {}
    pbs = element.find(_q("ssd", "ParameterBindings"))
    if pbs is None:
        return out
    for b in pbs.iterfind(_q("ssd", "ParameterBinding")):
        btype = b.get("type", "application/x-ssp-parameter-set")
        if btype != "application/x-ssp-parameter-set":
            raise SspError(f"{filename}: {owner}: ParameterBinding type '{btype}' "
                           "is not supported")
        if b.get("sourceBase", "SSD") != "SSD":
            raise SspError(f"{filename}: {owner}: ParameterBinding sourceBase="
                           f"'{b.get('sourceBase')}' is not supported")
        if b.find(_q("ssd", "ParameterMapping")) is not None:
            raise SspError(f"{filename}: {owner}: ParameterMapping is not supported")
        prefix = name_prefix + b.get("prefix", "")
        source = b.get("source")
        values: dict[str, tuple[Any, str | None, str]] = {}
        if source is not None:
            ssv = _inside(source, base, inside, filename, f"{owner}: ParameterBinding")
            if not ssv.is_file():
                raise SspError(f"{filename}: {owner}: ParameterBinding source '{source}' "
                               "not found")
            values = {n: (v, u, ssv.name) for n, (v, u) in
                      read_ssv_units(ssv, validate=validate).items()}
            sources.append(ssv)
        inline = b.find(_q("ssd", "ParameterValues"))
        if inline is not None:
            for ps in inline.iterfind(_q("ssv", "ParameterSet")):
                for name, value, unit in _parameter_set(ps, filename):
                    values[name] = (value, unit, filename)
        for name, (value, unit, where) in values.items():
            out[prefix + name] = value
            if unit is not None:
                units[prefix + name] = (unit, where)
            else:
                units.pop(prefix + name, None)
    return out


def read_ssd(path: str | os.PathLike, validate: bool = True, *,
             label: str | None = None, inside: str | os.PathLike | None = None) -> System:
    """Read a flat SSP 1.0 system structure description.

    Parameters
    ----------
    path : path-like
        the .ssd file (an unpacked SSP: FMU and .ssv sources resolve relative to its folder;
        :func:`quadsim.orchestrator.ssp.read_ssd` also reads ``.ssp`` archives)
    validate : bool
        check against ``SystemStructureDescription.xsd`` (and the .ssv schema) first
    label : str, optional
        how messages name the file (default: its name)
    inside : path-like, optional
        the folder of an unpacked archive: every FMU and parameter-set source must lie in it
        (an absolute path or one that climbs out with ``..`` is refused)

    Returns
    -------
    System

    Raises
    ------
    SspError
        unreadable, not XML, schema-invalid, nested systems, duplicate names, transformations,
        unsupported parameter bindings, a missing .ssv
    """
    path = Path(path)
    fname = label or path.name
    root = _parse(path, SSD_SCHEMA if validate else None, fname)
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise SspError(f"{fname}: root element is {root.tag}, expected "
                       f"ssd:SystemStructureDescription in namespace {NS['ssd']}")
    xsys = root.find(_q("ssd", "System"))
    if xsys is None:
        raise SspError(f"{fname}: no ssd:System element")
    base = path.resolve().parent
    inside_dir = Path(inside) if inside is not None else None
    system = System(name=xsys.get("name", root.get("name", path.stem)), path=path, label=fname)
    system.connectors = _connectors(xsys, fname, f"System {system.name}")

    component_params: dict[str, Any] = {}
    component_units: dict[str, tuple[str, str]] = {}
    elements = xsys.find(_q("ssd", "Elements"))
    if elements is not None:
        for child in elements:
            if not isinstance(child.tag, str):
                continue  # comments, processing instructions
            if child.tag == _q("ssd", "System"):
                raise SspError(f"{fname}: System {child.get('name')}: nested systems are not "
                               "supported")
            if child.tag != _q("ssd", "Component"):
                raise SspError(f"{fname}: element {etree.QName(child).localname} "
                               f"'{child.get('name')}' is not supported")
            name = child.get("name")
            if name in system.components:
                raise SspError(f"{fname}: Component {name}: duplicate component name")
            uri = child.get("source")
            if uri is None:
                raise SspError(f"{fname}: Component {name}: no source attribute")
            source = _inside(uri, base, inside_dir, fname, f"Component {name}")
            comp = Component(name=name, source=source, source_uri=uri,
                             connectors=_connectors(child, fname, f"Component {name}"))
            for ann in _osp_annotations(child):
                if ann.tag == f"{{{OSP_NS}}}StepSizeHint":
                    comp.step_size = _float(ann.get("value"))
            component_params.update(_bindings(child, base, fname, f"Component {name}",
                                              name + ".", validate, system.parameter_sources,
                                              inside_dir, component_units))
            system.components[name] = comp

    connections = xsys.find(_q("ssd", "Connections"))
    if connections is not None:
        for c in connections.iterfind(_q("ssd", "Connection")):
            conn = Connection(c.get("startElement"), c.get("startConnector"),
                              c.get("endElement"), c.get("endConnector"))
            if len(c.xpath("ssc:LinearTransformation|ssc:BooleanMappingTransformation|"
                           "ssc:IntegerMappingTransformation|"
                           "ssc:EnumerationMappingTransformation", namespaces=NS)):
                raise SspError(f"{fname}: {conn}: connection transformations are not "
                               "supported")
            system.connections.append(conn)

    system_units: dict[str, tuple[str, str]] = {}
    system_params = _bindings(xsys, base, fname, f"System {system.name}", "", validate,
                              system.parameter_sources, inside_dir, system_units)
    system.parameters = {**component_params, **system_params}
    system.parameter_units = {k: u for k, u in {**component_units, **system_units}.items()
                              if k not in system_params or k in system_units}

    exp = root.find(_q("ssd", "DefaultExperiment"))
    if exp is not None:
        system.start_time = _float(exp.get("startTime"))
        system.stop_time = _float(exp.get("stopTime"))
        for ann in _osp_annotations(exp):
            if ann.tag != f"{{{OSP_NS}}}Algorithm":
                continue
            for alg in ann:
                if alg.tag == f"{{{OSP_NS}}}FixedStepAlgorithm":
                    system.step_size = _float(alg.get("baseStepSize"))
    return system


# --------------------------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------------------------
def variables_of(description: Any) -> dict[str, Variable]:
    """Normalise a model description to ``{name: Variable}``.

    Parameters
    ----------
    description : fmpy ModelDescription, or mapping
        an fmpy model description (``modelVariables``), or a mapping of variable name to a
        :class:`Variable` or to a dict with keys ``causality``, ``type`` and optional ``unit``,
        ``variability`` (the fake descriptions of the tests)
    """
    if hasattr(description, "modelVariables"):
        out: dict[str, Variable] = {}
        for v in description.modelVariables:
            unit = v.unit
            if unit is None and getattr(v, "declaredType", None) is not None:
                unit = getattr(v.declaredType, "unit", None)
            out[v.name] = Variable(v.name, v.causality, v.type, unit, v.variability)
        return out
    out = {}
    for name, v in description.items():
        if isinstance(v, Variable):
            out[name] = v
        else:
            out[name] = Variable(name, v["causality"], v.get("type", "Real"), v.get("unit"),
                                 v.get("variability"))
    return out


@functools.lru_cache(maxsize=64)
def _cached_model_description(path: str, mtime: float) -> Any:
    from fmpy import read_model_description

    return read_model_description(path, validate=False)


def model_description_of(fmu: str | os.PathLike) -> Any:
    """The fmpy model description of an FMU file, cached by path and modification time.

    The FMU is checked as an archive first
    (:func:`quadsim.orchestrator.ssp.extraction.check_archive`: not a ZIP, truncated, a
    member outside it, a ZIP bomb raise :class:`~quadsim.orchestrator.base.errors.ArchiveError`)."""
    from quadsim.orchestrator.ssp.extraction import check_archive

    p = os.path.abspath(fmu)
    check_archive(p, Path(p).name)
    return _cached_model_description(p, os.path.getmtime(p))


def check(system: System, model_descriptions: Mapping[str, Any] | None = None, *,
          check_files: bool = True, raise_on_error: bool = True,
          foreign: Iterable[str] = ()) -> list[str]:
    """Check a system against its FMUs.

    Parameters
    ----------
    system : System
        from :func:`read_ssd`
    model_descriptions : mapping, optional
        component name -> model description (see :func:`variables_of`). Components missing
        from it are read from their FMU file when it exists.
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
    fname = system.filename
    foreign = set(foreign)
    problems: list[str] = []
    given = dict(model_descriptions or {})
    variables: dict[str, dict[str, Variable] | None] = {}

    for comp in system.components.values():
        md = given.get(comp.name)
        if check_files and not comp.source.is_file():
            problems.append(f"{fname}: Component {comp.name}: FMU file '{comp.source_uri}' "
                            f"not found ({comp.source})")
        if md is None and comp.source.is_file():
            try:
                md = model_description_of(comp.source)
            except Exception as exc:  # fmpy raises plain Exception for a broken FMU
                problems.append(f"{fname}: Component {comp.name}: cannot read "
                                f"'{comp.source_uri}': {exc}")
        variables[comp.name] = variables_of(md) if md is not None else None
        vars_ = variables[comp.name]
        if vars_ is None:
            continue
        fmu = Path(comp.source_uri).name
        for con in comp.connectors.values():
            var = vars_.get(con.name)
            where = f"{fname}: Component {comp.name}: connector '{con.name}'"
            if var is None:
                problems.append(f"{where}: unknown variable '{con.name}' of {fmu}")
                continue
            allowed = KIND_TO_CAUSALITY.get(con.kind, ())
            if var.causality not in allowed:
                problems.append(f"{where}: kind '{con.kind}' but {fmu} declares causality "
                                f"'{var.causality}'")
            if con.type is not None and con.type != var.type:
                problems.append(f"{where}: type {con.type} but {fmu} declares {var.type}")
            if con.unit is not None and var.unit is not None and con.unit != var.unit:
                problems.append(f"{where}: unit '{con.unit}' but {fmu} declares '{var.unit}'")

    def endpoint(element: str | None, connector: str, conn: Connection
                 ) -> tuple[Connector | None, Variable | None, bool]:
        """(connector, FMU variable, is-system) of one end; appends problems."""
        if element is None:
            con = system.connectors.get(connector)
            if con is None:
                problems.append(f"{fname}: {conn}: unknown system connector '{connector}'")
            return con, None, True
        comp = system.components.get(element)
        if comp is None:
            problems.append(f"{fname}: {conn}: unknown component '{element}'")
            return None, None, False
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
            return None, var, False
        return con, var, False

    driven: dict[str, Connection] = {}
    for conn in system.connections:
        s_con, s_var, s_sys = endpoint(conn.start_element, conn.start_connector, conn)
        e_con, e_var, e_sys = endpoint(conn.end_element, conn.end_connector, conn)
        if s_con is not None:
            ok = s_con.kind in (SYSTEM_SOURCE_KINDS if s_sys else SOURCE_KINDS)
            if not ok:
                problems.append(f"{fname}: {conn}: start '{conn.start}' is "
                                f"{_article(s_con.kind)} (must be an output)")
        if e_con is not None:
            ok = e_con.kind in (("output", "inout") if e_sys else ("input", "inout"))
            if not ok:
                problems.append(f"{fname}: {conn}: end '{conn.end}' is "
                                f"{_article(e_con.kind)} (must be an input)")
            previous = driven.get(conn.end)
            if previous is not None:
                problems.append(f"{fname}: {conn}: input '{conn.end}' is already driven by "
                                f"'{previous.start}'")
            else:
                driven[conn.end] = conn
        if s_con is None or e_con is None:
            continue
        s_type = s_con.type or (s_var.type if s_var else None)
        e_type = e_con.type or (e_var.type if e_var else None)
        if s_type and e_type and s_type != e_type:
            problems.append(f"{fname}: {conn}: type {s_type} != {e_type}")
        s_unit = s_con.unit if s_con.unit is not None else (s_var.unit if s_var else None)
        e_unit = e_con.unit if e_con.unit is not None else (e_var.unit if e_var else None)
        if s_unit is not None and e_unit is not None and s_unit != e_unit:
            problems.append(f"{fname}: {conn}: unit '{s_unit}' != '{e_unit}'")

    for key in system.parameters:
        inst, _, var_name = key.partition(".")
        if not var_name or inst not in system.components:
            problems.append(f"{fname}: Parameter '{key}': no component '{inst}' "
                            "(names are instance.variable)")
            continue
        vars_ = variables.get(inst)
        if vars_ is not None and var_name not in vars_ and inst not in foreign:
            problems.append(f"{fname}: Parameter '{key}': unknown variable '{var_name}' of "
                            f"component '{inst}' ({Path(system.components[inst].source_uri).name})")

    if problems and raise_on_error:
        more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
        raise SspError(problems[0] + more)
    return problems


def _article(kind: str) -> str:
    return ("an " if kind[0] in "aeiou" else "a ") + kind


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------
def write_ssd(system: System, path: str | os.PathLike) -> None:
    """Write ``system`` as an SSP 1.0 .ssd (components, connectors, connections, default
    experiment, OSP step annotations, parameters inline). The result validates against the
    schema and reads back to an equal :class:`System` (apart from the path)."""
    path = Path(path)
    E = etree.Element
    nsmap = {"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"], "osp": OSP_NS}
    root = E(_q("ssd", "SystemStructureDescription"), nsmap=nsmap, name=system.name,
             version="1.0")
    xsys = etree.SubElement(root, _q("ssd", "System"), name=system.name)

    def connectors(parent: etree._Element, cons: Iterable[Connector]) -> None:
        cons = list(cons)
        if not cons:
            return
        xc = etree.SubElement(parent, _q("ssd", "Connectors"))
        for c in cons:
            e = etree.SubElement(xc, _q("ssd", "Connector"), name=c.name, kind=c.kind)
            if c.type is not None:
                t = etree.SubElement(e, _q("ssc", c.type))
                if c.unit is not None:
                    t.set("unit", c.unit)

    def osp(parent: etree._Element) -> etree._Element:
        anns = etree.SubElement(parent, _q("ssd", "Annotations"))
        return etree.SubElement(anns, _q("ssc", "Annotation"), type=OSP_ANNOTATION)

    connectors(xsys, system.connectors.values())
    if system.parameters:
        pbs = etree.SubElement(xsys, _q("ssd", "ParameterBindings"))
        pb = etree.SubElement(pbs, _q("ssd", "ParameterBinding"))
        pv = etree.SubElement(pb, _q("ssd", "ParameterValues"))
        ps = etree.SubElement(pv, _q("ssv", "ParameterSet"), version="1.0",
                              name=f"{system.name}_parameters")
        params = etree.SubElement(ps, _q("ssv", "Parameters"))
        for name, value in system.parameters.items():
            p = etree.SubElement(params, _q("ssv", "Parameter"), name=name)
            if isinstance(value, bool):
                etree.SubElement(p, _q("ssv", "Boolean"), value="true" if value else "false")
            elif isinstance(value, int):
                etree.SubElement(p, _q("ssv", "Integer"), value=str(value))
            elif isinstance(value, float):
                etree.SubElement(p, _q("ssv", "Real"), value=repr(value))
            else:
                etree.SubElement(p, _q("ssv", "String"), value=str(value))
    if system.components:
        xel = etree.SubElement(xsys, _q("ssd", "Elements"))
        for comp in system.components.values():
            uri = comp.source_uri or os.path.relpath(comp.source, path.resolve().parent)
            xc = etree.SubElement(xel, _q("ssd", "Component"), name=comp.name,
                                  source=Path(uri).as_posix(),
                                  type="application/x-fmu-sharedlibrary")
            connectors(xc, comp.connectors.values())
            if comp.step_size is not None:
                etree.SubElement(osp(xc), f"{{{OSP_NS}}}StepSizeHint",
                                 value=repr(comp.step_size))
    if system.connections:
        xcs = etree.SubElement(xsys, _q("ssd", "Connections"))
        for c in system.connections:
            attrs = {"startConnector": c.start_connector, "endConnector": c.end_connector}
            if c.start_element is not None:
                attrs["startElement"] = c.start_element
            if c.end_element is not None:
                attrs["endElement"] = c.end_element
            etree.SubElement(xcs, _q("ssd", "Connection"), **attrs)
    if system.start_time is not None or system.stop_time is not None \
            or system.step_size is not None:
        exp = etree.SubElement(root, _q("ssd", "DefaultExperiment"))
        if system.start_time is not None:
            exp.set("startTime", repr(float(system.start_time)))
        if system.stop_time is not None:
            exp.set("stopTime", repr(float(system.stop_time)))
        if system.step_size is not None:
            alg = etree.SubElement(osp(exp), f"{{{OSP_NS}}}Algorithm")
            etree.SubElement(alg, f"{{{OSP_NS}}}FixedStepAlgorithm",
                             baseStepSize=repr(float(system.step_size)))
    tmp = path.with_name(path.name + ".tmp")
    etree.ElementTree(root).write(str(tmp), xml_declaration=True, encoding="UTF-8",
                                  pretty_print=True)
    os.replace(tmp, path)

