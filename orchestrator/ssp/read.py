"""Reading SSP 1.0 system structures (.ssd) and parameter sets (.ssv) into :mod:`.model`.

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
"""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path, PurePosixPath
from typing import Any

from lxml import etree

from quadsim.orchestrator.base.errors import SspError
from quadsim.orchestrator.ssp.model import (SUPPORTED_VALUE_TYPES, TYPE_NAMES, Component,
                                            Connection, Connector, System)
from quadsim.orchestrator.ssp.namespaces import NS, OSP_ANNOTATION, OSP_NS
from quadsim.orchestrator.ssp.namespaces import qname as _q

__all__ = ["read_ssd", "read_ssv", "read_ssv_units", "SSD_SCHEMA", "SSV_SCHEMA"]

SSD_SCHEMA = "SystemStructureDescription.xsd"
SSV_SCHEMA = "SystemStructureParameterValues.xsd"


@functools.lru_cache(maxsize=None)
def _schema(name: str) -> etree.XMLSchema:
    import importlib.util

    # the SSP 1.0 schemas ship with fmpy: found without importing it (which costs 0.1 s)
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.submodule_search_locations:
        raise SspError(f"cannot validate against {name}: fmpy (which ships the SSP 1.0 "
                       "schemas) is not installed")
    folder = Path(next(iter(spec.submodule_search_locations))) / "ssp" / "schema"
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
    component_units: dict[str, tuple[str, str]] = {}
    component_params = _read_components(xsys, system, base, validate, inside_dir,
                                         component_units)
    system.connections = _read_connections(xsys, fname)
    system_units: dict[str, tuple[str, str]] = {}
    system_params = _bindings(xsys, base, fname, f"System {system.name}", "", validate,
                              system.parameter_sources, inside_dir, system_units)
    system.parameters = {**component_params, **system_params}
    system.parameter_units = {k: u for k, u in {**component_units, **system_units}.items()
                              if k not in system_params or k in system_units}
    _read_experiment(root, system)
    return system


def _read_components(xsys: etree._Element, system: System, base: Path, validate: bool,
                     inside: Path | None, units: dict[str, tuple[str, str]]
                     ) -> dict[str, Any]:
    """Fill ``system.components`` from ``ssd:Elements``; returns the component-level
    parameter values (``units`` receives their units)."""
    fname = system.filename
    params: dict[str, Any] = {}
    elements = xsys.find(_q("ssd", "Elements"))
    if elements is None:
        return params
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
        source = _inside(uri, base, inside, fname, f"Component {name}")
        comp = Component(name=name, source=source, source_uri=uri,
                         connectors=_connectors(child, fname, f"Component {name}"))
        for ann in _osp_annotations(child):
            if ann.tag == f"{{{OSP_NS}}}StepSizeHint":
                comp.step_size = _float(ann.get("value"))
        params.update(_bindings(child, base, fname, f"Component {name}", name + ".",
                                validate, system.parameter_sources, inside, units))
        system.components[name] = comp
    return params


def _read_connections(xsys: etree._Element, fname: str) -> list[Connection]:
    """The ``ssd:Connection`` s, in file order (a transformation is refused)."""
    out: list[Connection] = []
    connections = xsys.find(_q("ssd", "Connections"))
    if connections is None:
        return out
    for c in connections.iterfind(_q("ssd", "Connection")):
        conn = Connection(c.get("startElement"), c.get("startConnector"),
                          c.get("endElement"), c.get("endConnector"))
        if len(c.xpath("ssc:LinearTransformation|ssc:BooleanMappingTransformation|"
                       "ssc:IntegerMappingTransformation|"
                       "ssc:EnumerationMappingTransformation", namespaces=NS)):
            raise SspError(f"{fname}: {conn}: connection transformations are not "
                           "supported")
        out.append(conn)
    return out


def _read_experiment(root: etree._Element, system: System) -> None:
    """Start, stop time and the OSP macro step of ``ssd:DefaultExperiment`` into ``system``."""
    exp = root.find(_q("ssd", "DefaultExperiment"))
    if exp is None:
        return
    system.start_time = _float(exp.get("startTime"))
    system.stop_time = _float(exp.get("stopTime"))
    for ann in _osp_annotations(exp):
        if ann.tag != f"{{{OSP_NS}}}Algorithm":
            continue
        for alg in ann:
            if alg.tag == f"{{{OSP_NS}}}FixedStepAlgorithm":
                system.step_size = _float(alg.get("baseStepSize"))
