"""The generic adapter (fmus._interface.ComponentSlave) against a small test model, in-process
(the adapter class instantiated directly, as pythonfmu's own tests do)."""

from __future__ import annotations

import dataclasses
import math

import pytest
from fmu_toy_model import Toy, ToyParams, ToySlave
from pythonfmu.enums import Fmi2Status

from quadsim.components.units import ParameterError
from quadsim.fmus._interface import FmuInputError

H = 1e-3  # s, communication step


def make(**params) -> ToySlave:
    s = ToySlave(instance_name="toy")
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    for name, value in params.items():
        s.vars[vr(s, name)].setter(value)
    s.exit_initialization_mode()
    return s


def vr(slave, name):
    return next(k for k, v in slave.vars.items() if v.name == name)


def get(slave, name):
    return slave.get_real([vr(slave, name)])[0]


def set_(slave, name, value):
    slave.set_real([vr(slave, name)], [value])


def test_xml_variables():
    root = ToySlave(instance_name="toy").to_xml()
    rows = {sv.get("name"): sv for sv in root.find("ModelVariables")}
    expected = {  # name: (causality, variability, type, unit)
        "mass": ("parameter", "fixed", "Real", "kg"),
        "b": ("parameter", "fixed", "Real", "N.s/m"),
        "Kp_v": ("parameter", "tunable", "Real", "N.s/m"),
        "sigma": ("parameter", "fixed", "Real", "N"),
        "seed": ("parameter", "fixed", "Integer", None),
        "invert": ("parameter", "fixed", "Boolean", None),
        "F_cmd": ("input", "continuous", "Real", "N"),
        "v_ref": ("input", "continuous", "Real", "m/s"),
        "pos": ("output", "continuous", "Real", "m"),
        "vel": ("output", "continuous", "Real", "m/s"),
        "force": ("output", "continuous", "Real", "N"),
        "x": ("local", "continuous", "Real", "m"),
        "v": ("local", "continuous", "Real", "m/s"),
        "noise": ("local", "discrete", "Real", "N"),
    }
    assert list(rows) == list(expected)
    for name, (causality, variability, typ, unit) in expected.items():
        sv = rows[name]
        assert (sv.get("causality"), sv.get("variability")) == (causality, variability), name
        (child,) = list(sv)
        assert child.tag == typ and child.get("unit") == unit, name
    # start values: defaults and Port.start, written with repr (exact round trip)
    assert float(rows["mass"][0].get("start")) == 2.0
    assert float(rows["F_cmd"][0].get("start")) == 1.5
    assert rows["pos"][0].get("start") is None  # initial="calculated" has no start
    units = {u.get("name"): u for u in root.find("UnitDefinitions")}
    assert set(units) == {"kg", "N.s/m", "N", "m/s", "m"}
    assert units["N.s/m"][0].attrib == {"kg": "1", "s": "-1"}
    # ModelStructure: output indices (1-based) and their input dependencies
    index = {name: str(i + 1) for i, name in enumerate(rows)}
    outs = [(u.get("index"), u.get("dependencies"))
            for u in root.find("ModelStructure/Outputs")]
    assert outs == [(index["pos"], ""), (index["vel"], ""),
                    (index["force"], f"{index['F_cmd']} {index['v_ref']}")]
    inits = [u.get("index") for u in root.find("ModelStructure/InitialUnknowns")]
    assert inits == [index["pos"], index["vel"], index["force"]]
    names = [el.tag for el in root]
    assert names.index("UnitDefinitions") == names.index("CoSimulation") + 1


def test_adapter_equals_model_bit_for_bit():
    p = dataclasses.replace(ToyParams(), sigma=0.3, seed=11)
    s = make(sigma=0.3, seed=11)
    m = Toy(p, name="toy")
    for k in range(300):
        u = (1.5 + 0.01 * k, 0.25 - 0.002 * k)
        set_(s, "F_cmd", u[0])
        set_(s, "v_ref", u[1])
        m.set_inputs(u)
        # exact equality: the adapter calls the same Model.output / Model.step
        assert s.outputs == m.current_output()
        s.do_step(k * H, H)
        m.step(k * H, H)
    assert s.outputs == m.current_output()
    assert get(s, "noise") == m.d[0] != 0.0


def test_direct_feedthrough_and_cache(monkeypatch):
    s = make()
    s.do_step(0.0, H)
    calls = []
    original = s.model.output
    monkeypatch.setattr(s.model, "output", lambda *a: calls.append(1) or original(*a))
    f0 = get(s, "force")
    assert get(s, "force") == f0 and get(s, "pos") == s.model.x[0]
    assert len(calls) == 1  # three gets, one evaluation
    set_(s, "F_cmd", 2.5)  # +1 N on the command: force rises by exactly 1 N (linear, no noise)
    assert get(s, "force") == pytest.approx(f0 + 1.0, abs=1e-12)
    assert len(calls) == 2
    set_(s, "F_cmd", 2.5)  # same value: no invalidation
    get(s, "force")
    assert len(calls) == 2


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_rejected(bad):
    s = make()
    before = s.inputs
    with pytest.raises(FmuInputError, match=rf"input v_ref = {bad!r} is not a finite"):
        set_(s, "v_ref", bad)
    assert s.inputs == before
    (msg,) = s.log_queue
    assert msg.status == Fmi2Status.error and "v_ref" in msg.msg and repr(bad) in msg.msg


@pytest.mark.parametrize("name, value, text", [
    ("mass", 0.0, "parameter mass = 0.0 must be > 0"),
    ("mass", -2.0, "parameter mass = -2.0 must be > 0"),
    ("sigma", -1.0, "parameter sigma = -1.0 must be >= 0"),
    ("b", 500.0, "parameter b = 500.0 must be <= 100"),  # Model.validate_params
])
def test_parameter_error_at_exit_initialization(name, value, text):
    s = ToySlave(instance_name="toy")
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.vars[vr(s, name)].setter(value)
    assert get(s, name) == value  # the pending value is what the importer reads back
    with pytest.raises(ParameterError, match=text):
        s.exit_initialization_mode()
    assert any(text in m.msg and m.status == Fmi2Status.error for m in s.log_queue)


def test_parameters_applied_and_tunable_gain():
    s = make(mass=4.0, invert=True, seed=3)
    assert (s.model.p.mass, s.model.p.invert, s.model.p.seed) == (4.0, True, 3)
    f0 = get(s, "force")
    # force = -(F_cmd + Kp_v (v_ref - v)) at v = 0: -(1.5 + 3*0.25) (exact in binary)
    assert f0 == -(1.5 + 3.0 * 0.25)
    s.vars[vr(s, "Kp_v")].setter(5.0)  # tunable: takes effect at once
    assert get(s, "force") == -(1.5 + 5.0 * 0.25)
    with pytest.raises(FmuInputError, match="parameter mass is fixed"):
        s.vars[vr(s, "mass")].setter(1.0)
    assert s.model.p.mass == 4.0


def test_fmu_state_roundtrip_with_rng():
    s = make(sigma=0.5, seed=5)
    for k in range(50):
        s.do_step(k * H, H)
    saved = s._get_fmu_state()
    blob = ToySlave._fmu_state_to_bytes(saved)

    def run(n0, n):
        ys = []
        for k in range(n0, n0 + n):
            set_(s, "F_cmd", 1.0 + 0.1 * k)
            s.do_step(k * H, H)
            ys.append(s.outputs + (get(s, "noise"),))
        return ys

    first = run(50, 40)
    s._set_fmu_state(saved)
    assert s.inputs == (1.5, 0.25)  # the input buffer is part of the state
    second = run(50, 40)
    s._set_fmu_state(ToySlave._fmu_state_from_bytes(blob))
    third = run(50, 40)
    # restored RNG, held sample and integrator state: identical, bit for bit
    assert first == second == third
    assert len({y[-1] for y in first}) > 30  # the noise really changes every 1 ms step
