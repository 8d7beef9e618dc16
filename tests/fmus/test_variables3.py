"""The one variable model reads FMI 3.0 model descriptions: the typed elements of
``<ModelVariables>`` (Float64, the integer types, Boolean, String, Enumeration) with their type
definitions' units and ranges; an array variable (a ``<Dimension>``) is refused by name; the SSP
checks compare an FMI 3.0 type as the SSP 1.0 type it maps onto."""

from __future__ import annotations

from xml.etree.ElementTree import fromstring

import pytest
from quadsim.fmus.variables import EnumerationItem, read_variables
from quadsim.orchestrator.ssp.check import ssp_type

XML3 = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="M" instantiationToken="{0}">
  <CoSimulation modelIdentifier="M"/>
  <UnitDefinitions><Unit name="m"/><Unit name="rad"/></UnitDefinitions>
  <TypeDefinitions>
    <Float64Type name="Angle" unit="rad" displayUnit="deg" min="-4" max="4"/>
    <EnumerationType name="Mode"><Item name="a" value="1" description="first"/>
      <Item name="b" value="2"/></EnumerationType>
  </TypeDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="z" valueReference="1" causality="output" variability="continuous"
        initial="exact" description="height" unit="m" start="1.5"/>
    <Float64 name="phi" valueReference="2" causality="parameter" variability="tunable"
        declaredType="Angle" start="0.1" max="3"/>
    <Enumeration name="mode" valueReference="3" causality="parameter" variability="fixed"
        declaredType="Mode" start="2"/>
    <Boolean name="on" valueReference="4" causality="input" start="true"/>
    <String name="tag" valueReference="5"><Start value="x"/></String>
    <UInt16 name="count" valueReference="6" causality="output" min="0" max="9"/>
    <Float32 name="f" valueReference="7" causality="input" start="0.5"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="1"/></ModelStructure>
</fmiModelDescription>
"""


def test_reads_the_typed_elements_of_fmi3():
    time, z, phi, mode, on, tag, count, f = read_variables(fromstring(XML3))
    assert (time.type, time.causality, time.vr, time.fmi_version) == ("Float64", "independent",
                                                                      0, "3.0")
    assert (z.type, z.unit, z.start, z.initial, z.description) == ("Float64", "m", "1.5",
                                                                   "exact", "height")
    assert (phi.unit, phi.display_unit, phi.min, phi.max) == ("rad", "deg", -4.0, 3.0)
    assert phi.variability == "tunable" and phi.initial == "exact"
    assert mode.type == "Enumeration" and mode.start == "2"
    assert mode.items == (EnumerationItem("a", 1, "first"), EnumerationItem("b", 2))
    assert (on.type, on.causality, on.start, on.initial) == ("Boolean", "input", "true",
                                                             "exact")
    assert (tag.type, tag.causality, tag.start) == ("String", "local", "x")
    assert (count.type, count.min, count.max, count.initial) == ("UInt16", 0.0, 9.0,
                                                                 "calculated")
    assert f.type == "Float32"


def test_fmi2_variables_say_fmi2():
    from test_variables import XML

    assert {v.fmi_version for v in read_variables(fromstring(XML))} == {"2.0"}


def test_array_variables_are_refused_by_name():
    xml = XML3.replace('<Float32 name="f" valueReference="7" causality="input" start="0.5"/>',
                       '<Float64 name="u" valueReference="7" causality="input" start="0 0">'
                       '<Dimension start="2"/></Float64>'
                       '<Int32 name="k" valueReference="8" causality="output">'
                       '<Dimension valueReference="6"/></Int32>')
    with pytest.raises(ValueError, match=r"M: array variable\(s\) 'u', 'k' \(a <Dimension>\)"):
        read_variables(fromstring(xml))


def test_binary_and_clock_variables_are_refused_by_name():
    xml = XML3.replace('<Float32 name="f" valueReference="7" causality="input" start="0.5"/>',
                       '<Binary name="blob" valueReference="7" causality="input"/>')
    with pytest.raises(ValueError, match=r"not supported: 'blob' \(Binary\)"):
        read_variables(fromstring(xml))


@pytest.mark.parametrize("fmi, ssp", [("Float64", "Real"), ("Float32", "Real"),
                                      ("Int8", "Integer"), ("UInt64", "Integer"),
                                      ("Int32", "Integer"), ("Boolean", "Boolean"),
                                      ("String", "String"), ("Enumeration", "Enumeration"),
                                      ("Real", "Real"), ("Integer", "Integer")])
def test_fmi3_types_map_onto_ssp_types(fmi, ssp):
    assert ssp_type(fmi) == ssp
