"""Each native FMU passes fmpy's validation, and its model description is its pythonfmu twin's
except for what must differ (GUID, generator, needsExecutionTool, the source files)."""

from __future__ import annotations

import zipfile
from xml.etree.ElementTree import fromstring, tostring

import pytest
from fmpy.validation import validate_fmu
from native_helpers import twin_names
from quadsim.fmus.native import model_description_xml

pytestmark = pytest.mark.native

NAMES = twin_names()


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validation_passes(name, native_fmus):
    fmu, _ = native_fmus[name]
    assert validate_fmu(str(fmu)) == []


def _canonical(element) -> bytes:
    return tostring(element)


@pytest.mark.parametrize("name", NAMES)
def test_model_description_matches_the_pythonfmu_twin(name, native_fmus):
    fmu, _ = native_fmus[name]
    with zipfile.ZipFile(fmu) as zf:
        native = fromstring(zf.read("modelDescription.xml"))
        sources = sorted(n[len("sources/"):] for n in zf.namelist() if n.startswith("sources/"))
        binaries = sorted(n for n in zf.namelist() if n.startswith("binaries/"))
    python = model_description_xml(name)
    # every variable (name, value reference, type, unit, causality, variability, start,
    # description), the units, log categories, default experiment and ModelStructure: equal
    for tag in ("ModelVariables", "ModelStructure", "UnitDefinitions", "LogCategories",
                "DefaultExperiment"):
        a, b = native.find(tag), python.find(tag)
        assert (a is None) == (b is None), tag
        if a is not None:
            assert _canonical(a) == _canonical(b), tag
    changed = {"guid", "generationTool", "generationDateAndTime"}
    assert {k: v for k, v in native.attrib.items() if k not in changed} == \
        {k: v for k, v in python.attrib.items() if k not in changed}
    assert native.get("guid") != python.get("guid")
    assert "PythonFMU" not in native.get("generationTool")
    cs, pcs = native.find("CoSimulation"), python.find("CoSimulation")
    assert cs.get("needsExecutionTool") == "false"
    assert cs.get("canGetAndSetFMUstate") == "true"
    assert cs.get("canSerializeFMUstate") == "true"
    assert cs.get("modelIdentifier") == name
    same = set(pcs.attrib) - {"needsExecutionTool"}
    assert {k: cs.get(k) for k in same} == {k: pcs.get(k) for k in same}
    # <SourceFiles> lists exactly the C files packed under sources/
    listed = sorted(f.get("name") for f in cs.find("SourceFiles"))
    assert listed == [s for s in sources if s.endswith(".c")]
    assert {"fmi2_wrapper.c", "qs_fmu_glue.c", f"{name.lower()}.c"} <= set(listed)
    assert {"fmi2Functions.h", "qs_model.h", f"{name.lower()}_vr.h"} <= set(sources)
    assert f"binaries/linux64/{name}.so" in binaries
    # no pythonfmu part: no resources, no Python
    with zipfile.ZipFile(fmu) as zf:
        assert not [n for n in zf.namelist() if n.startswith("resources/") or n.endswith(".py")]


def test_guid_is_a_function_of_the_sources(native_fmus, tmp_path):
    """Building again from the same sources gives the same GUID (and another glue would not)."""
    from quadsim.fmus.native import build_one

    fmu, _ = native_fmus["Pilot"]
    again = build_one("Pilot", tmp_path)
    with zipfile.ZipFile(fmu) as a, zipfile.ZipFile(again) as b:
        ga = fromstring(a.read("modelDescription.xml")).get("guid")
        gb = fromstring(b.read("modelDescription.xml")).get("guid")
        assert ga == gb
        assert ga.encode() in a.read("sources/qs_fmu_glue.c")


@pytest.mark.parametrize("name", NAMES)
def test_win64_binary_exactly_when_mingw_is_installed(name, native_fmus):
    """With x86_64-w64-mingw32-gcc on the PATH the FMU carries binaries/win64/<Name>.dll,
    exporting the 34 FMI functions and importing only the Windows C runtime; without it there
    is no win64 folder."""
    import shutil
    import subprocess

    from quadsim.fmus.native import MINGW

    _, unzipped = native_fmus[name]
    dll = unzipped / "binaries" / "win64" / f"{name}.dll"
    if shutil.which(MINGW) is None:
        assert not (unzipped / "binaries" / "win64").exists()
        return
    objdump = shutil.which("x86_64-w64-mingw32-objdump") or "objdump"
    text = subprocess.run([objdump, "-p", str(dll)], check=True, capture_output=True,
                          text=True).stdout
    exported = {line.split()[-1] for line in text.splitlines()
                if line.strip().startswith("[") and "fmi2" in line}
    assert len(exported) == 34
    imported = {line.split(":")[1].strip().lower() for line in text.splitlines()
                if "DLL Name:" in line}
    assert imported <= {"kernel32.dll", "msvcrt.dll"}, imported


def test_quadsim_validate_checks_the_native_fmus_it_finds(native_fmus, tmp_path, capsys):
    """``quadsim validate DIR`` validates DIR/native/ too (the native FMUs of ``quadsim build
    --native``), and checks the system files against them."""
    import shutil

    from quadsim.orchestrator.cli import main

    native = tmp_path / "fmus" / "native"
    native.mkdir(parents=True)
    for fmu, _ in native_fmus.values():
        shutil.copy(fmu, native / fmu.name)
    assert main(["validate", str(tmp_path / "fmus")]) == 0
    assert capsys.readouterr().out == ""
    broken = native / f"{NAMES[0]}.fmu"
    broken.write_bytes(broken.read_bytes()[:200])  # truncated: not a ZIP any more
    status = main(["validate", str(tmp_path / "fmus")])
    lines = capsys.readouterr().out.splitlines()
    assert status >= 1 and any(broken.name in line for line in lines), lines
