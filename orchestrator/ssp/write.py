"""Writing a :class:`~.model.System` as an SSP 1.0 system structure description (.ssd).

The file uses the prefixes ``ssd``/``ssc``/``ssv``/``osp`` (libcosim's parser matches them
literally), binds the parameters inline as one ``ssv:ParameterSet``, and gives the macro step
and the components' own steps as Open Simulation Platform annotations. It validates against
the SSP 1.0 schema and reads back (:func:`~.read.read_ssd`) to an equal system, apart from the
path.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable, Mapping

from lxml import etree

from quadsim.orchestrator.ssp.model import Component, Connection, Connector, System
from quadsim.orchestrator.ssp.namespaces import NS, OSP_ANNOTATION, OSP_NS
from quadsim.orchestrator.ssp.namespaces import qname as _q

__all__ = ["write_ssd"]


def write_ssd(system: System, path: str | os.PathLike) -> None:
    """Write ``system`` as an SSP 1.0 .ssd (components, connectors, connections, default
    experiment, OSP step annotations, parameters inline). The result validates against the
    schema and reads back to an equal :class:`~.model.System` (apart from the path)."""
    path = Path(path)
    nsmap = {"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"], "osp": OSP_NS}
    root = etree.Element(_q("ssd", "SystemStructureDescription"), nsmap=nsmap,
                         name=system.name, version="1.0")
    xsys = etree.SubElement(root, _q("ssd", "System"), name=system.name)
    _connectors(xsys, system.connectors.values())
    if system.parameters:
        _parameters(xsys, f"{system.name}_parameters", system.parameters)
    if system.components:
        xel = etree.SubElement(xsys, _q("ssd", "Elements"))
        for comp in system.components.values():
            _component(xel, comp, path.resolve().parent)
    if system.connections:
        _connections(xsys, system.connections)
    _experiment(root, system)
    tmp = path.with_name(path.name + ".tmp")
    etree.ElementTree(root).write(str(tmp), xml_declaration=True, encoding="UTF-8",
                                  pretty_print=True)
    os.replace(tmp, path)


def _connectors(parent: etree._Element, cons: Iterable[Connector]) -> None:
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


def _osp(parent: etree._Element) -> etree._Element:
    """A new OSP ``ssc:Annotation`` under ``parent/ssd:Annotations``."""
    anns = etree.SubElement(parent, _q("ssd", "Annotations"))
    return etree.SubElement(anns, _q("ssc", "Annotation"), type=OSP_ANNOTATION)


def _parameters(xsys: etree._Element, name: str, values: Mapping[str, Any]) -> None:
    """One inline ``ssv:ParameterSet`` of ``values`` (bool, int, float, else String)."""
    pbs = etree.SubElement(xsys, _q("ssd", "ParameterBindings"))
    pb = etree.SubElement(pbs, _q("ssd", "ParameterBinding"))
    pv = etree.SubElement(pb, _q("ssd", "ParameterValues"))
    ps = etree.SubElement(pv, _q("ssv", "ParameterSet"), version="1.0", name=name)
    params = etree.SubElement(ps, _q("ssv", "Parameters"))
    for key, value in values.items():
        p = etree.SubElement(params, _q("ssv", "Parameter"), name=key)
        if isinstance(value, bool):
            etree.SubElement(p, _q("ssv", "Boolean"), value="true" if value else "false")
        elif isinstance(value, int):
            etree.SubElement(p, _q("ssv", "Integer"), value=str(value))
        elif isinstance(value, float):
            etree.SubElement(p, _q("ssv", "Real"), value=repr(value))
        else:
            etree.SubElement(p, _q("ssv", "String"), value=str(value))


def _component(xel: etree._Element, comp: Component, folder: Path) -> None:
    """One ``ssd:Component`` (its source relative to ``folder`` unless written as read)."""
    uri = comp.source_uri or os.path.relpath(comp.source, folder)
    xc = etree.SubElement(xel, _q("ssd", "Component"), name=comp.name,
                          source=Path(uri).as_posix(), type="application/x-fmu-sharedlibrary")
    _connectors(xc, comp.connectors.values())
    if comp.step_size is not None:
        etree.SubElement(_osp(xc), f"{{{OSP_NS}}}StepSizeHint", value=repr(comp.step_size))


def _connections(xsys: etree._Element, connections: Iterable[Connection]) -> None:
    xcs = etree.SubElement(xsys, _q("ssd", "Connections"))
    for c in connections:
        attrs = {"startConnector": c.start_connector, "endConnector": c.end_connector}
        if c.start_element is not None:
            attrs["startElement"] = c.start_element
        if c.end_element is not None:
            attrs["endElement"] = c.end_element
        etree.SubElement(xcs, _q("ssd", "Connection"), **attrs)


def _experiment(root: etree._Element, system: System) -> None:
    """``ssd:DefaultExperiment`` with the OSP ``FixedStepAlgorithm`` (when any is set)."""
    if system.start_time is None and system.stop_time is None and system.step_size is None:
        return
    exp = etree.SubElement(root, _q("ssd", "DefaultExperiment"))
    if system.start_time is not None:
        exp.set("startTime", repr(float(system.start_time)))
    if system.stop_time is not None:
        exp.set("stopTime", repr(float(system.stop_time)))
    if system.step_size is not None:
        alg = etree.SubElement(_osp(exp), f"{{{OSP_NS}}}Algorithm")
        etree.SubElement(alg, f"{{{OSP_NS}}}FixedStepAlgorithm",
                         baseStepSize=repr(float(system.step_size)))
