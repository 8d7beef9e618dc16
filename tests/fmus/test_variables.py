"""The one variable model: the reader of a model description, fmpy's reading converted to it,
and the value-reference table the C twins index."""

from __future__ import annotations

import math
import zipfile
from dataclasses import replace
from xml.etree.ElementTree import fromstring

import pytest
from fmpy import read_model_description
from quadsim.components.catalogue import CATALOGUE
from quadsim.fmus import adapters, native
from quadsim.fmus.variables import (
    EnumerationItem,
    Variable,
    by_value_reference,
    from_fmpy,
    read_fmu_variables,
    read_variables,
    start_number,
)

XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{0}">
  <CoSimulation modelIdentifier="M"/>
  <UnitDefinitions><Unit name="m"/><Unit name="rad"/></UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Angle"><Real unit="rad" displayUnit="deg" min="-4" max="4"/></SimpleType>
    <SimpleType name="Mode"><Enumeration><Item name="a" value="1" description="first"/>
      <Item name="b" value="2"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="z" valueReference="0" causality="output" variability="continuous"
        initial="exact" description="height"><Real unit="m" start="1.5"/></ScalarVariable>
    <ScalarVariable name="phi" valueReference="1" causality="parameter" variability="tunable">
      <Real declaredType="Angle" start="0.1" max="3"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="2" causality="parameter"
        variability="fixed"><Enumeration declaredType="Mode" start="2"/></ScalarVariable>
    <ScalarVariable name="on" valueReference="3" causality="input"><Boolean start="true"/>
      </ScalarVariable>
    <ScalarVariable name="tag" valueReference="4"><String start="x"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs></ModelStructure>
</fmiModelDescription>
"""


def test_reader_applies_the_declared_type():
    z, phi, mode, on, tag = read_variables(fromstring(XML))
    assert z == Variable("z", "output", "Real", "m", "continuous", vr=0, start="1.5",
                         description="height", initial="exact")
    assert (phi.unit, phi.display_unit, phi.min, phi.max, phi.declared_type) == (
        "rad", "deg", -4.0, 3.0, "Angle")
    assert mode.items == (EnumerationItem("a", 1, "first"), EnumerationItem("b", 2))
    assert (on.causality, on.variability, on.type, on.initial) == (
        "input", None, "Boolean", "exact")  # FMI 2.0's default initial of an input
    assert (tag.causality, tag.value_reference) == ("local", 4)


def test_fmpy_reading_converts_to_the_same_variables(tmp_path):
    path = tmp_path / "modelDescription.xml"
    path.write_text(XML)
    md = read_model_description(str(path), validate=False)
    ours = [replace(v, variability=v.variability or "continuous")  # fmpy fills the default
            for v in read_variables(fromstring(XML))]
    assert [from_fmpy(v) for v in md.modelVariables] == ours


def test_fmu_file_reads_as_its_description(tmp_path):
    fmu = tmp_path / "M.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", XML)
    assert read_fmu_variables(fmu) == read_variables(fromstring(XML))


def test_value_reference_table():
    rows = by_value_reference(read_variables(fromstring(XML)))
    assert [r.vr for r in rows] == list(range(len(rows)))
    assert [start_number(r) for r in rows[:4]] == [1.5, 0.1, 2.0, 1.0]
    assert math.isnan(start_number(rows[4])) and rows[4].variability is None
    with pytest.raises(ValueError, match="not 0..0"):
        by_value_reference([Variable("x", "input", "Real", vr=3)], "X")


@pytest.mark.parametrize("fmu", sorted(CATALOGUE))
def test_adapters_and_native_tables_agree(fmu):
    assert adapters.ScalarVariable is Variable
    # one variable model: the native build's table is the adapter's variables, in vr order
    table = native.variables(fmu)
    assert all(isinstance(v, Variable) for v in table)
    assert sorted(table, key=lambda v: v.name) == sorted(adapters.scalar_variables(fmu),
                                                         key=lambda v: v.name)
    assert [v.vr for v in table] == list(range(len(table)))
