"""An FMU built from other sources than the checkout is detected (the importer rebuilds it)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from quadsim.fmus.build import FMU_DIR, PROJECT_DIRS, stale_sources



@pytest.mark.integration
def test_fresh_build_is_current_and_an_edit_makes_it_stale(pythonfmu_fmus: Path,
                                                           tmp_path: Path) -> None:
    motor = pythonfmu_fmus / "Motor.fmu"
    assert stale_sources(motor) == []
    # a checkout whose motor model differs by one byte: exactly that file is reported
    dirs = []
    for d in PROJECT_DIRS:
        shutil.copytree(d, tmp_path / d.name, ignore=shutil.ignore_patterns("__pycache__", "*.fmu"))
        dirs.append(tmp_path / d.name)
    edited = tmp_path / "components" / "motor.py"
    edited.write_bytes(edited.read_bytes() + b"\n")
    assert stale_sources(motor, dirs) == ["components/motor.py"]
    # a new source file is reported as missing from the FMU
    (tmp_path / FMU_DIR.name / "extra.py").write_text("X = 1\n")
    assert stale_sources(motor, dirs) == ["components/motor.py", "fmus/extra.py"]
