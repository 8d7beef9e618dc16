"""SSP reading and checking on small hand-written, FMU-free systems (tests/orchestrator/ssp/data/).

The systems are a two-component loop (integ, gain); the FMUs are replaced by fake model
descriptions (dicts of variables), so every check runs without building anything.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from quadsim.orchestrator.base.errors import SspError
from quadsim.orchestrator.ssp import check, read_ssd, read_ssv
from quadsim.orchestrator.ssp.write import write_ssd

DATA = Path(__file__).parent / "data"

FAKE = {
    "integ": {"u": {"causality": "input", "type": "Real", "unit": "m/s"},
              "y": {"causality": "output", "type": "Real", "unit": "m"},
              "k": {"causality": "parameter", "type": "Real"},
              "y0": {"causality": "parameter", "type": "Real", "unit": "m"}},
    "gain": {"u": {"causality": "input", "type": "Real", "unit": "m"},
             "y": {"causality": "output", "type": "Real", "unit": "m/s"},
             "K": {"causality": "parameter", "type": "Real", "unit": "1"},
             "mode": {"causality": "parameter", "type": "Integer"},
             "enabled": {"causality": "parameter", "type": "Boolean"}},
}


def problems(name: str, descriptions=FAKE) -> list[str]:
    return check(read_ssd(DATA / name), descriptions, check_files=False, raise_on_error=False)


def test_reads_components_connections_parameters_and_experiment():
    s = read_ssd(DATA / "loop.ssd")
    assert list(s.components) == ["integ", "gain"]
    assert s.components["integ"].source == (DATA / "fmus" / "Integrator.fmu").resolve()
    con = s.components["gain"].connectors
    assert (con["u"].kind, con["u"].type, con["u"].unit) == ("input", "Real", "m")
    assert con["mode"].type == "Integer"
    assert [(c.start, c.end) for c in s.connections] == [("integ.y", "gain.u"),
                                                         ("gain.y", "integ.u")]
    # component-level inline set (names get "integ."), overridden by the system-level .ssv
    assert s.parameters == {"integ.k": 0.25, "integ.y0": 1.0, "gain.K": -2.0,
                            "gain.mode": 3, "gain.enabled": True}
    assert isinstance(s.parameters["gain.mode"], int)
    assert (s.start_time, s.stop_time, s.step_size) == (0.0, 2.5, 0.001)
    # osp:StepSizeHint 0.004 s over a 1 ms macro step: decimation 4 (exact ratio)
    assert s.components["integ"].step_size == 0.004
    assert s.decimation(0.001) == {"integ": 4, "gain": 1}
    with pytest.raises(SspError, match="integer multiple"):
        s.decimation(0.003)


def test_sound_system_has_no_problem():
    assert problems("loop.ssd") == []


def test_missing_fmu_file_is_reported(tmp_path):
    shutil.copy(DATA / "loop.ssd", tmp_path)
    shutil.copy(DATA / "loop.ssv", tmp_path)
    (tmp_path / "fmus").mkdir()
    (tmp_path / "fmus" / "Gain.fmu").write_bytes(b"")  # present (content not read: FAKE)
    s = read_ssd(tmp_path / "loop.ssd")
    found = check(s, FAKE, raise_on_error=False)
    assert found == [f"loop.ssd: Component integ: FMU file 'fmus/Integrator.fmu' not found "
                     f"({tmp_path.resolve() / 'fmus' / 'Integrator.fmu'})"]
    with pytest.raises(SspError, match=r"^loop.ssd: Component integ: FMU file"):
        check(s, FAKE)


def test_not_xml():
    with pytest.raises(SspError, match=r"^not_xml.ssd: not well-formed XML"):
        read_ssd(DATA / "not_xml.ssd")


def test_xsd_invalid_names_line_and_value():
    with pytest.raises(SspError, match=r"^xsd_invalid.ssd: line 12: .*'outlet'"):
        read_ssd(DATA / "xsd_invalid.ssd")


def test_unknown_component():
    assert problems("unknown_component.ssd") == [
        "unknown_component.ssd: Connection integ.y -> gian.u: unknown component 'gian'"]


def test_unknown_connector():
    # with the FMU's variables known, the message says the FMU has no such variable
    assert problems("unknown_connector.ssd") == [
        "unknown_connector.ssd: Connection integ.y -> gain.v: unknown variable 'v' of "
        "component 'gain' (Gain.fmu)"]
    # without them (FMU not built), that the component declares no such connector
    assert problems("unknown_connector.ssd", {}) == [
        "unknown_connector.ssd: Connection integ.y -> gain.v: component 'gain' has no "
        "connector 'v'"]


def test_unknown_variable_of_the_fmu():
    fake = {"integ": FAKE["integ"], "gain": {k: v for k, v in FAKE["gain"].items()
                                             if k != "mode"}}
    found = problems("loop.ssd", fake)
    assert "loop.ssd: Component gain: connector 'mode': unknown variable 'mode' of Gain.fmu" \
        in found
    assert "loop.ssd: Parameter 'gain.mode': unknown variable 'mode' of component 'gain' " \
        "(Gain.fmu)" in found
    assert len(found) == 2


def test_output_to_output():
    found = problems("output_to_output.ssd")
    assert found[0] == ("output_to_output.ssd: Connection integ.y -> gain.y: end 'gain.y' is "
                        "an output (must be an input)")


def test_input_to_input():
    found = problems("input_to_input.ssd")
    assert found[0] == ("input_to_input.ssd: Connection integ.u -> gain.u: start 'integ.u' is "
                        "an input (must be an output)")


def test_two_connections_into_one_input():
    found = problems("two_drivers.ssd")
    assert found[0] == ("two_drivers.ssd: Connection gain.y -> gain.u: input 'gain.u' is "
                        "already driven by 'integ.y'")


def test_unit_mismatch_along_a_connection_and_against_the_fmu():
    found = problems("unit_mismatch.ssd")
    assert "unit_mismatch.ssd: Connection integ.y -> gain.u: unit 'm' != 'rad'" in found
    assert "unit_mismatch.ssd: Component gain: connector 'u': unit 'rad' but Gain.fmu " \
        "declares 'm'" in found
    assert len(found) == 2


def test_type_mismatch_against_the_fmu():
    fake = {**FAKE, "gain": {**FAKE["gain"], "mode": {"causality": "parameter",
                                                      "type": "Real"}}}
    assert problems("loop.ssd", fake) == [
        "loop.ssd: Component gain: connector 'mode': type Integer but Gain.fmu declares Real"]


def test_read_ssv_by_namespace_not_prefix():
    values = read_ssv(DATA / "odd_prefix.ssv")  # uses prefix "pv" for the ssv namespace
    assert values == {"plant.Ixx": 0.0075, "pilot.profile": 2, "imu.noise": False}
    assert type(values["pilot.profile"]) is int and type(values["imu.noise"]) is bool


def test_read_ssv_rejects_other_namespace():
    with pytest.raises(SspError, match=r"^wrong_namespace.ssv: line 2"):
        read_ssv(DATA / "wrong_namespace.ssv")
    with pytest.raises(SspError, match="expected ssv:ParameterSet"):
        read_ssv(DATA / "wrong_namespace.ssv", validate=False)


def test_write_ssd_round_trip(tmp_path):
    s = read_ssd(DATA / "loop.ssd")
    out = tmp_path / "copy.ssd"
    write_ssd(s, out)
    r = read_ssd(out)  # validates against the XSD
    assert r.parameters == s.parameters and r.connections == s.connections
    assert r.components["integ"].connectors == s.components["integ"].connectors
    assert (r.step_size, r.stop_time, r.components["integ"].step_size) == (0.001, 2.5, 0.004)
