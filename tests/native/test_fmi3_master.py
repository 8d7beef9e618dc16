"""The master runs FMI 3.0 FMUs (fmpy's FMI 3.0 slave, chosen by the model description's
``fmiVersion``): the project's flight through the FMI 3.0 native FMUs is the FMI 2.0 native
flight bit for bit on every column (every scenario of ssp/quadcopter.ssd and
ssp/quadcopter_wind.ssd); a system that mixes
an FMI 3.0 plant with FMI 2.0 components is the all-FMI 2.0 flight; SSP ``Real`` connectors
fit ``Float64`` (and ``Float32``) variables, and a mismatch of types is refused when the system is planned, before
any FMU loads; ``quadsim validate`` checks the FMI 3.0 FMUs and the SSDs against them; the
results' metadata name each FMU's FMI version."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from quadsim.orchestrator.application.api import simulate
from quadsim.orchestrator.application.assemble import assemble
from quadsim.orchestrator.application.scenarios import SCENARIOS
from quadsim.orchestrator.base.errors import SspError
from quadsim.ssp import SSP_DIR

pytestmark = [pytest.mark.integration, pytest.mark.native]


def _folder(fmus: dict, into: Path) -> Path:
    into.mkdir(parents=True, exist_ok=True)
    for name, (fmu, _) in fmus.items():
        shutil.copy(fmu, into / f"{name}.fmu")
    return into


def _equal(a: np.ndarray, b: np.ndarray) -> list[str]:
    assert a.dtype.names == b.dtype.names and len(a) == len(b)
    return [n for n in a.dtype.names if not np.array_equal(a[n], b[n])]


#: every scenario of ssp/quadcopter.ssd and ssp/quadcopter_wind.ssd, 2 s, or just past the
#: scenario's own event where it is later (a motor fails at 5 s, a gyro bias steps at 10 s, the
#: first gust starts at 13 s)
FLIGHTS = {name: {"motor_failure": 5.5, "gyro_bias_step": 10.5, "wind_gust": 14.0}.get(name, 2.0)
           for name, s in SCENARIOS.items() if s.system in ("quadcopter", "quadcopter_wind")}


@pytest.mark.parametrize("scenario", sorted(FLIGHTS))
def test_fmi3_flight_equals_the_fmi2_flight(native_fmus, native3_fmus, tmp_path, scenario):
    stop = FLIGHTS[scenario]
    dir2 = _folder(native_fmus, tmp_path / "native")
    dir3 = _folder(native3_fmus, tmp_path / "native3")
    a = simulate(scenario, stop_time=stop, flavour="native", fmu_dir=dir2)
    b = simulate(scenario, stop_time=stop, flavour="native", fmi_version=3, fmu_dir=dir3)
    assert len(a) == round(stop * 1000) + 1
    assert _equal(a, b) == []
    assert a["plant.z"].min() < -0.1  # it flew


def test_fmi3_plant_among_fmi2_components(native_fmus, native3_fmus, tmp_path):
    dir2 = _folder(native_fmus, tmp_path / "native")
    mixed = _folder(native_fmus, tmp_path / "mixed")
    shutil.copy(native3_fmus["Plant"][0], mixed / "Plant.fmu")
    packed = (mixed / "Plant.fmu").read_bytes()
    # --native keeps an FMI 3.0 FMU among the FMI 2.0 ones (up to date: not rebuilt)
    plan = assemble("closed_loop", stop_time=2.0, flavour="native", fmu_dir=mixed)
    assert (mixed / "Plant.fmu").read_bytes() == packed
    assert plan.models["plant"]["fmi_version"] == "3.0"
    assert plan.models["motor1"]["fmi_version"] == "2.0"
    a = simulate("closed_loop", stop_time=2.0, flavour="native", fmu_dir=dir2)
    b = simulate("closed_loop", stop_time=2.0, flavour="native", fmu_dir=mixed)
    c = simulate("closed_loop", stop_time=2.0, fmu_dir=mixed)  # the files as they are
    assert _equal(a, b) == [] and _equal(a, c) == []


def _motor_battery(tmp_path: Path, fmus: dict, edit=None) -> Path:
    """ssp/motor_battery.ssd beside a folder of ``fmus`` (its ``../fmus/`` paths)."""
    _folder({n: fmus[n] for n in ("Motor", "Battery")}, tmp_path / "fmus")
    (tmp_path / "ssp").mkdir()
    text = (SSP_DIR / "motor_battery.ssd").read_text(encoding="utf-8")
    ssd = tmp_path / "ssp" / "motor_battery.ssd"
    ssd.write_text(edit(text) if edit else text, encoding="utf-8")
    return ssd


def test_foreign_fmi3_system_runs_as_its_fmi2_twin(native_fmus, native3_fmus, tmp_path):
    ssd3 = _motor_battery(tmp_path / "3", native3_fmus)
    ssd2 = _motor_battery(tmp_path / "2", native_fmus)
    values = {"motor.omega_cmd": 300.0}
    a = simulate(None, ssd=ssd2, stop_time=0.2, overrides=values)
    b = simulate(None, ssd=ssd3, stop_time=0.2, overrides=values)
    assert _equal(a, b) == []
    assert a["motor.omega"][-1] > 100.0


def test_a_float64_output_to_a_boolean_input_is_refused_before_loading(native3_fmus,
                                                                        tmp_path):
    def boolean_input(text: str) -> str:
        old = '<ssd:Connector name="v_batt" kind="input"><ssc:Real unit="V"/></ssd:Connector>'
        assert old in text
        return text.replace(old, '<ssd:Connector name="v_batt" kind="input"><ssc:Boolean/>'
                                 '</ssd:Connector>')

    ssd = _motor_battery(tmp_path, native3_fmus, boolean_input)
    with pytest.raises(SspError, match="connector 'v_batt': type Boolean but Motor.fmu "
                                       "declares Float64"):
        assemble(None, ssd=ssd, stop_time=0.01)  # the plan: no FMU is loaded yet
    from quadsim.orchestrator.ssp import check, read_ssd

    problems = check(read_ssd(ssd), raise_on_error=False)  # the FMI 3.0 files' descriptions
    assert any("battery.v_batt -> motor.v_batt: type Real != Boolean" in p
               for p in problems), problems
    assert not any("type Real but" in p for p in problems), problems


def test_metadata_names_the_fmi_version(native3_fmus, tmp_path):
    out = tmp_path / "r.parquet"
    simulate("closed_loop", stop_time=0.01, flavour="native", fmi_version=3,
             fmu_dir=_folder(native3_fmus, tmp_path / "native3"), output=out)
    import pyarrow.parquet as pq

    meta = json.loads(pq.read_schema(out).metadata[b"quadsim"])
    assert {m["fmi_version"] for m in meta["fmus"].values()} == {"3.0"}
    assert meta["flavour"] == "native"


def test_fmi3_is_for_the_native_flavour_only():
    from quadsim.orchestrator.base.errors import ScenarioError

    with pytest.raises(ScenarioError, match="FMI version 3 is for the native FMUs"):
        assemble("closed_loop", stop_time=0.01, flavour="compiled", fmi_version=3)
    with pytest.raises(ScenarioError, match="unknown FMI version 4"):
        assemble("closed_loop", stop_time=0.01, flavour="native", fmi_version=4)


def test_validate_checks_the_fmi3_fmus(native3_fmus, tmp_path, capsys):
    from quadsim.orchestrator.cli import main

    _folder(native3_fmus, tmp_path / "fmus" / "native3")
    assert main(["validate", str(tmp_path / "fmus")]) == 0
    assert "declares Float64" not in capsys.readouterr().out


def test_the_fmus_messages_are_in_the_error(native3_fmus):
    from quadsim.orchestrator.base.errors import SlaveError
    from quadsim.orchestrator.cosim.slaves import Fmu3Slave, fmu_slave

    slave = fmu_slave(native3_fmus["Motor"][0], "motor1")
    assert isinstance(slave, Fmu3Slave)
    try:
        slave.setup_experiment(0.0)
        slave.enter_initialization_mode()
        slave.set_values({"Jr": 1.0, "loop": 1, "current_clamp": False})
        assert slave.get_values(["loop", "current_clamp"]) == {"loop": 1,
                                                               "current_clamp": False}
        with pytest.raises(SlaveError, match=r"fmi3ExitInitializationMode returned error.*"
                                             r"parameter Jr = 1.0 kg.m2 is out of range"):
            slave.exit_initialization_mode()
    finally:
        slave.free()


def test_an_array_variable_is_refused_by_name(native3_fmus, tmp_path):
    import zipfile

    def with_array(fmu: Path, into: Path) -> None:
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(into, "w") as dst:
            for item in src.infolist():
                data = src.read(item)
                if item.filename == "modelDescription.xml":
                    data = data.replace(b"</ModelVariables>",
                                        b'<Float64 name="gains" valueReference="99" '
                                        b'causality="parameter" variability="fixed" '
                                        b'start="1 2"><Dimension start="2"/></Float64>'
                                        b"</ModelVariables>")
                dst.writestr(item, data)

    ssd = _motor_battery(tmp_path, native3_fmus)
    with_array(native3_fmus["Motor"][0], tmp_path / "fmus" / "Motor.fmu")
    with pytest.raises(SspError, match=r"Component motor: array variable\(s\) 'gains'"):
        assemble(None, ssd=ssd, stop_time=0.01)


def test_one_reading_of_the_fmi3_variables(native3_fmus):
    from fmpy import read_model_description
    from quadsim.fmus.variables import from_fmpy, read_fmu_variables

    for name, (fmu, _) in native3_fmus.items():
        ours = read_fmu_variables(fmu)
        theirs = tuple(from_fmpy(v, "3.0") for v in read_model_description(str(fmu))
                       .modelVariables)
        assert ours == theirs, name
        assert {v.fmi_version for v in ours} == {"3.0"}
        assert {v.type for v in ours} <= {"Float64", "Int32", "Boolean", "String",
                                          "Enumeration"}


def test_a_stale_fmi3_fmu_is_rebuilt_as_fmi3(native3_fmus, tmp_path):
    import zipfile

    from quadsim.fmus.native3 import source_files3

    dir3 = _folder(native3_fmus, tmp_path / "native3")
    plant = dir3 / "Plant.fmu"
    edited = tmp_path / "edited.fmu"
    with zipfile.ZipFile(plant) as src, zipfile.ZipFile(edited, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "sources/plant.c":
                data += b"\n/* edited */\n"
            dst.writestr(item, data)
    shutil.move(edited, plant)
    plan = assemble("closed_loop", stop_time=0.01, flavour="native", fmi_version=3,
                    fmu_dir=dir3)
    assert plan.models["plant"]["fmi_version"] == "3.0"
    with zipfile.ZipFile(plant) as z:
        packed = {f.name: z.read(f"sources/{f.name}") for f in source_files3("Plant")}
    assert packed == {f.name: f.read_bytes() for f in source_files3("Plant")}


def test_an_ssp_archive_of_the_fmi3_fmus_flies_as_the_fmi2_one(native_fmus, native3_fmus,
                                                               tmp_path):
    """``quadsim export-ssp`` packs the FMI 3.0 FMUs as it packs the FMI 2.0 ones; the two
    archives fly the closed loop to the same bits."""
    import zipfile

    from quadsim.orchestrator.cli import main

    archives = {}
    for version, fmus in (("2.0", native_fmus), ("3.0", native3_fmus)):
        folder = _folder(fmus, tmp_path / version)
        out = tmp_path / f"quadcopter-{version}.ssp"
        assert main(["export-ssp", "--fmu-dir", str(folder), "--out", str(out),
                     "--quiet"]) == 0
        with zipfile.ZipFile(out) as z, zipfile.ZipFile(z.open("resources/Plant.fmu")) as fmu:
            assert f'fmiVersion="{version}"' in fmu.read("modelDescription.xml").decode()
        archives[version] = out
    a = simulate("closed_loop", stop_time=0.5, ssd=archives["2.0"])
    b = simulate("closed_loop", stop_time=0.5, ssd=archives["3.0"])
    assert len(a) == 501 and _equal(a, b) == []
    assert float(a["motor1.omega"][-1]) > 1000.0  # the loop spun up
