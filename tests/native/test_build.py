"""The native build: ``quadsim build --native`` writes the FMUs where it is told, a missing C
compiler is a clear error saying what to install, and nothing is written into the package."""

from __future__ import annotations

import zipfile

import pytest
from native_helpers import twin_names
from quadsim.fmus import native

pytestmark = pytest.mark.native


def test_cli_builds_the_native_fmus(tmp_path, monkeypatch, capsys):
    from quadsim.orchestrator.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["build", "--native", "--out", "out"]) == 0
    built = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert built == sorted(f"{n}.fmu" for n in twin_names())
    with zipfile.ZipFile(tmp_path / "out" / "Pilot.fmu") as zf:
        assert "binaries/linux64/Pilot.so" in zf.namelist()


def test_default_folder_is_under_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    paths = native.build_native(names=["Pilot"])
    assert paths == [native.NATIVE_DIR / "Pilot.fmu"]
    assert (tmp_path / "fmus" / "native" / "Pilot.fmu").is_file()
    assert not list(native.NATIVE_SRC.glob("*.fmu"))


def test_without_a_compiler_the_error_says_what_to_install(tmp_path, monkeypatch, capsys):
    from quadsim.orchestrator.cli import main

    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))  # no cc, gcc or clang there
    with pytest.raises(native.NativeBuildError, match="apt-get install gcc"):
        native.build_native(tmp_path / "out")
    assert main(["build", "--native", "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "no C compiler found" in err and "Debian/Ubuntu: apt-get install gcc" in err
    assert not (tmp_path / "out").exists()
    monkeypatch.setenv("CC", "no-such-compiler")
    with pytest.raises(native.NativeBuildError, match="CC=no-such-compiler"):
        native.find_compiler()


def test_a_compilation_error_is_reported_with_the_compiler_output(tmp_path):
    (tmp_path / "broken.c").write_text("int f(void) { return }\n")
    with pytest.raises(native.NativeBuildError, match="broken.c"):
        native.compile_sources(tmp_path, tmp_path / "broken.so")


def test_unknown_component_and_missing_twin(tmp_path):
    with pytest.raises(KeyError, match="unknown component 'Rotor'"):
        native.build_one("Rotor", tmp_path)
    with pytest.raises(native.NativeBuildError, match="C twin .*does not exist"):
        native.source_files("Plant", tmp_path)


def test_glue_carries_the_parameter_checks():
    """The glue points the wrapper at the twin's generated check tables (plant_data.h): the
    constraint string has a '+' for every positive Real parameter, a '0' for every nonnegative
    one (units.si metadata), and the options of every choice."""
    glue = native.glue_text("Plant", "guid-for-the-test")
    assert '#include "plant_data.h"' in glue and "PLANT_CONSTRAINT" in glue
    text = glue + native.data_header_text("Plant")
    line = next(x for x in text.splitlines()
                if x.startswith("static const char PLANT_CONSTRAINT"))
    codes = line.split('"')[1]
    names = [v.name for v in native.variables("Plant")]
    assert codes[names.index("m")] == "+" and codes[names.index("Ax")] == "0"
    assert codes[names.index("omega_1")] == "."
    assert '"0 (x), 1 (+)"' in text and '"guid-for-the-test"' in text
