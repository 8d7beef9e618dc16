"""Fixtures of the integration tests: ``fmu_dir`` is the folder of the project's pythonfmu FMUs
(``pythonfmu_fmus`` of tests/conftest.py, built once per test run for every test folder), under
the name the many integration tests use; every FMU must have been built."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def fmu_dir(pythonfmu_fmus: Path) -> Path:
    """Folder holding Pilot.fmu, Controller.fmu, Motor.fmu, Battery.fmu, Plant.fmu, Sensor.fmu
    (and the other FMUs of the catalogue)."""
    errors = (pythonfmu_fmus.parent / "build_errors.txt").read_text(encoding="utf-8")
    assert not errors, f"the pythonfmu FMUs were not all built: {errors}"
    return pythonfmu_fmus
