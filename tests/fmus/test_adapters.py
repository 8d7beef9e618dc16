"""The six adapters in-process: generated variables (causality, variability, units) and
bit-for-bit equality with the component Model stepped directly."""

from __future__ import annotations

import dataclasses

import pytest
from test_built_fmus import BASE_INPUTS, inputs_at

from quadsim.fmus._interface import GAIN_PREFIXES
from quadsim.fmus.build import FMUS
from quadsim.fmus.docs import markdown

H = 1e-3
N_STEPS = 200


def classes(name):
    from quadsim.fmus.adapters import adapter_class

    slave_cls = adapter_class(name)
    return slave_cls, slave_cls.model_class


@pytest.mark.parametrize("name", list(FMUS))
def test_xml_causality_variability_units(name):
    slave_cls, model_cls = classes(name)
    root = slave_cls(instance_name="x").to_xml()
    rows = {sv.get("name"): sv for sv in root.find("ModelVariables")}
    defined = {u.get("name") for u in root.find("UnitDefinitions")}
    for sv in rows.values():
        (typed,) = list(sv)
        if typed.tag == "Real":  # every Real has a declared unit
            assert typed.get("unit") in defined, sv.get("name")
    for f in dataclasses.fields(model_cls.Params):
        sv = rows[f.name]
        tunable = f.name.startswith(GAIN_PREFIXES) or f.metadata.get("tunable", False)
        variability = "tunable" if tunable else "fixed"
        assert (sv.get("causality"), sv.get("variability")) == ("parameter", variability)
        kind = f.metadata.get("kind", "real")
        expected = {"real": "Real", "int": "Integer", "bool": "Boolean"}[kind]
        if kind == "int" and f.metadata.get("options"):
            expected = "Enumeration"  # a choice with named options (set as an Integer)
        assert sv[0].tag == expected
        if kind == "real":
            assert sv[0].get("unit") == (f.metadata["unit"] or "1")
            assert float(sv[0].get("start")) == f.default  # 16 significant digits: exact
    for port in model_cls.inputs:
        sv = rows[port.name]
        assert (sv.get("causality"), sv[0].get("unit")) == ("input", port.unit)
        assert float(sv[0].get("start")) == port.start
    for port in model_cls.outputs:
        sv = rows[port.name]
        assert (sv.get("causality"), sv.get("initial"), sv[0].get("unit")) == (
            "output", "calculated", port.unit)
    n_local = sum(sv.get("causality") == "local" for sv in rows.values())
    assert n_local == len(model_cls.state_names) + len(model_cls.discrete_names)
    text = markdown(name, root)  # the component pages' tables list every port and parameter
    for n in [p.name for p in model_cls.inputs + model_cls.outputs] + [
            f.name for f in dataclasses.fields(model_cls.Params)]:
        assert f"| `{n}` |" in text


@pytest.mark.parametrize("name", list(FMUS))
def test_adapter_equals_model_bit_for_bit(name):
    slave_cls, model_cls = classes(name)
    s = slave_cls(instance_name="inst")
    vr = {v.name: k for k, v in s.vars.items()}
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    m = model_cls(name="inst")
    names = [p.name for p in model_cls.inputs]
    for k in range(N_STEPS):
        u = inputs_at(name, k)
        for var in names:
            s.set_real([vr[var]], [u.get(var, s.inputs[names.index(var)])])
        m.set_inputs(s.inputs)
        assert s.outputs == m.current_output()  # same code path: exact
        s.do_step(k * H, H)
        m.step(k * H, H)
    assert s.outputs == m.current_output()
    assert list(BASE_INPUTS[name]) == names  # the test drives every input
