"""One reading of each adapter's model description per process.

The assembly's variables (units, causality:
``orchestrator.application.assemble.adapter_variables``), the results' model identity
(``adapter_model``), the native headers' and compiled twins' value references and starts
(``fmus.native.variables``) and the native model description all come from
:mod:`quadsim.fmus.adapters`, which calls the adapter's ``to_xml()`` once per name. Each is checked
against a reading of a fresh ``to_xml()`` done here by hand.
"""

from __future__ import annotations

import math

import pytest
from quadsim.components.catalogue import CATALOGUE
from quadsim.fmus import adapters, native
from quadsim.fmus._interface import ComponentSlave
from quadsim.fmus.variables import start_number
from quadsim.orchestrator.application import assemble


def _clear() -> None:
    for f in (adapters._description_text, adapters._read, native._variables,
              assemble.adapter_variables, assemble.adapter_model):
        f.cache_clear()


def test_every_reader_shares_one_to_xml_per_name(monkeypatch):
    calls: list[str] = []
    original = ComponentSlave.to_xml

    def counted(self):
        calls.append(type(self).__name__)
        return original(self)

    monkeypatch.setattr(ComponentSlave, "to_xml", counted)
    _clear()
    try:
        for _ in range(2):
            assemble.adapter_variables("Motor")
            assemble.adapter_model("Motor")
            native.variables("Motor")
            native.model_description_xml("Motor")
            native.header_text("Motor")
        assert calls == ["Motor"]
    finally:
        _clear()  # later tests read the unpatched descriptions again


def test_a_fresh_tree_each_time():
    a, b = native.model_description_xml("Plant"), native.model_description_xml("Plant")
    assert a is not b
    a.set("guid", "changed")  # what native_model_description does to its copy
    assert native.model_description_xml("Plant").get("guid") != "changed"


@pytest.mark.parametrize("fmu", sorted(CATALOGUE))
def test_readings_match_the_adapters_own_xml(fmu):
    root = adapters.adapter_class(fmu)(instance_name=fmu.lower()).to_xml()
    svs = list(root.iter("ScalarVariable"))
    got = assemble.adapter_variables(fmu)
    assert list(got) == [sv.get("name") for sv in svs]
    for sv in svs:
        typ = next(iter(sv))
        v = got[sv.get("name")]
        assert (v.causality, v.type, v.unit, v.variability) == (
            sv.get("causality", "local"), typ.tag, typ.get("unit"), sv.get("variability"))
    by_vr = sorted(svs, key=lambda sv: int(sv.get("valueReference")))
    nat = native.variables(fmu)
    assert [v.name for v in nat] == [sv.get("name") for sv in by_vr]
    assert [v.vr for v in nat] == list(range(len(by_vr)))
    for v, sv in zip(nat, by_vr):
        typ = next(iter(sv))
        start = typ.get("start")
        if start is None or typ.tag == "String":
            assert math.isnan(start_number(v))
        elif typ.tag == "Boolean":
            assert start_number(v) == (1.0 if start in ("true", "1") else 0.0)
        else:
            assert start_number(v) == float(start)
    model = assemble.adapter_model(fmu)
    assert model["model"] == root.get("modelName") == fmu
    assert model["descriptions"] == {sv.get("name"): sv.get("description") or "" for sv in svs}
