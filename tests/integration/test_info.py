"""``quadsim info FILE``: what an FMU, a system or an SSP archive holds, as the files say it.

Every expected value is read from the file itself by a second route (the FMU's
``modelDescription.xml`` parsed here with ElementTree, the ``.ssd`` counted with lxml, the
parameter set read with ``read_ssv``), so a test fails if ``info`` misreads a field; the
console command runs as a real subprocess.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest
from quadsim.orchestrator.application.systems import SSP_DIR
from quadsim.orchestrator.ssp import read_ssd, read_ssv
from quadsim.orchestrator.ssp.archive import write_ssp

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
SSD = SSP_DIR / "quadcopter.ssd"
#: the closed loop's parameter set (the Plant FMU's start values are the same numbers)
DEFAULT_SET = SSP_DIR / "quadcopter_thesis.ssv"
SSD_NS = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"


def _quadsim(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "quadsim", *args], capture_output=True,
                          text=True, env=env, timeout=120)


def _description(fmu: Path) -> ElementTree.Element:
    with zipfile.ZipFile(fmu) as zf:
        return ElementTree.fromstring(zf.read("modelDescription.xml"))


def test_the_plant_fmu_is_described(fmu_dir: Path) -> None:
    fmu = fmu_dir / "Plant.fmu"
    proc = _quadsim("info", str(fmu), "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    root = _description(fmu)
    assert (info["kind"], info["name"], info["fmi_version"]) == ("fmu", "Plant", "2.0")
    assert info["guid"] == root.get("guid")
    assert "linux64" in info["platforms"]
    de = root.find("DefaultExperiment")
    assert info["default_experiment"]["stop_time"] == float(de.get("stopTime"))
    names = [sv.get("name") for sv in root.iter("ScalarVariable")]
    assert [v["name"] for v in info["variables"]] == names
    m = next(v for v in info["variables"] if v["name"] == "m")
    # the FMU's start is the parameter set's number written with repr: equal to the bit
    assert (m["causality"], m["type"], m["unit"]) == ("parameter", "Real", "kg")
    assert float(m["start"]) == read_ssv(DEFAULT_SET)["plant.m"]


def test_the_text_report_has_one_row_per_variable(fmu_dir: Path) -> None:
    fmu = fmu_dir / "Plant.fmu"
    proc = _quadsim("info", str(fmu))
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    n = sum(1 for _ in _description(fmu).iter("ScalarVariable"))
    assert f"{n} variables:" in lines
    row = next(line.split() for line in lines if line.startswith("m "))
    assert row[:6] == ["m", "parameter", "fixed", "Real", "kg",
                       repr(read_ssv(DEFAULT_SET)["plant.m"])]
    assert any(line.split()[:2] == ["GUID:", _description(fmu).get("guid")] for line in lines)


def _components_in(ssd: Path) -> list[str]:
    from lxml import etree

    return [c.get("name") for c in etree.parse(str(ssd)).iter(f"{SSD_NS}Component")]


def test_the_closed_loop_system_is_described(fmu_dir: Path) -> None:
    proc = _quadsim("info", str(SSD), "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert [c["name"] for c in info["components"]] == _components_in(SSD)
    assert len(info["components"]) == 9  # pilot, controller, four motors, battery, plant, imu
    plant = next(c for c in info["components"] if c["name"] == "plant")
    assert plant["fmu"].endswith("Plant.fmu")
    assert {"start": "pilot.z_ref", "end": "controller.z_ref"} in info["connections"]
    assert len(info["connections"]) == len(read_ssd(SSD).connections)
    assert info["parameter_sets"] == [DEFAULT_SET.name]
    bound = {p["name"]: p for p in info["parameters"]}
    assert bound["plant.m"]["value"] == read_ssv(DEFAULT_SET)["plant.m"]
    assert bound["plant.m"]["unit"] == "kg"
    text = _quadsim("info", str(SSD)).stdout.splitlines()
    assert f"{len(info['components'])} components:" in text
    assert "  pilot.z_ref -> controller.z_ref" in text


def test_an_ssp_archive_is_described_as_its_ssd(fmu_dir: Path, tmp_path: Path) -> None:
    fmus = {n: fmu_dir / c.source.name for n, c in read_ssd(SSD).components.items()}
    archive = write_ssp(tmp_path / "quadcopter.ssp", SSD, fmus)
    proc = _quadsim("info", str(archive), "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert [c["name"] for c in info["components"]] == _components_in(SSD)
    assert all(c["model"] and c["fmi_version"] == "2.0" for c in info["components"])
    assert {"start": "motor1.omega", "end": "plant.omega_1"} in info["connections"]


@pytest.mark.parametrize("name", ["notes.txt", "missing.fmu"])
def test_a_file_that_is_not_a_model_is_one_line(name: str, tmp_path: Path) -> None:
    path = tmp_path / name
    if name.endswith(".txt"):
        path.write_text("hello\n")
    proc = _quadsim("info", str(path))
    assert proc.returncode == 1
    errors = [line for line in proc.stderr.splitlines() if line.startswith("quadsim: error: ")]
    assert len(errors) == 1 and name in errors[0], proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.native
def test_an_fmi3_fmu_gives_its_instantiation_token(native3_fmus) -> None:
    fmu, _ = native3_fmus["Plant"]
    proc = _quadsim("info", str(fmu), "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    root = _description(fmu)
    assert info["fmi_version"] == "3.0" == root.get("fmiVersion")
    assert info["instantiation_token"] == root.get("instantiationToken")
    assert "guid" not in info
    with zipfile.ZipFile(fmu) as zf:  # FMI 3.0 names a platform <arch>-<os>: x86_64-linux
        assert info["platforms"] and all("-" in p and any(n.startswith(f"binaries/{p}/")
                                                          for n in zf.namelist())
                                         for p in info["platforms"])
    m = next(v for v in info["variables"] if v["name"] == "m")
    assert (m["type"], m["unit"]) == ("Float64", "kg")
    assert float(m["start"]) == read_ssv(DEFAULT_SET)["plant.m"]
