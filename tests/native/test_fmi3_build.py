"""The FMI 3.0 native build: ``quadsim build --native --fmi-version 3`` goes to
quadsim.fmus.native3, writes under the working directory (default fmus/native3), leaves the
package alone, and refuses --fmi-version 3 without --native."""

from __future__ import annotations

import pytest
import zipfile

from quadsim.fmus import native, native3

pytestmark = pytest.mark.native


def test_default_folder_and_layout(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    paths = native3.build_native3(names=["Pilot"])
    assert paths == [native3.NATIVE3_DIR / "Pilot.fmu"]
    with zipfile.ZipFile(tmp_path / "fmus" / "native3" / "Pilot.fmu") as zf:
        names = set(zf.namelist())
    assert "binaries/x86_64-linux/Pilot.so" in names
    assert {"sources/buildDescription.xml", "sources/fmi3_wrapper.c", "sources/pilot.c",
            "sources/qs_fmu_glue.c", "sources/pilot_vr.h", "sources/fmi3Functions.h"} <= names
    assert "sources/fmi2_wrapper.c" not in names and "sources/fmi2Functions.h" not in names
    assert not list(native.NATIVE_SRC.rglob("*.fmu"))


def test_the_token_is_not_the_fmi2_guid():
    files = {"a.c": b"int x;"}
    token = native3.instantiation_token("Pilot", files)
    assert token.startswith("{") and token.endswith("}") and len(token) == 38
    assert token == native3.instantiation_token("Pilot", files)  # one sources, one token
    assert token != native3.instantiation_token("Pilot", {"a.c": b"int y;"})


def test_cli_wiring_and_usage(tmp_path, monkeypatch, capsys):
    from quadsim.orchestrator.cli import main

    assert main(["build", "--fmi-version", "3", "--out", str(tmp_path / "x")]) == 2
    assert "--native" in capsys.readouterr().err
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))  # no compiler: the FMI 3.0 build says so
    assert main(["build", "--native", "--fmi-version", "3", "--out", str(tmp_path / "o")]) == 1
    assert "no C compiler found" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    assert main(["build", "--native", "--fmi-version", "4"]) == 2
    assert "invalid choice: 4" in capsys.readouterr().err
