"""Session fixtures of the integration tests: the six project FMUs, built once per test run
into a temporary folder (``quadsim.fmus.build.build_all``), shared by every integration test."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder holding Pilot.fmu, Controller.fmu, Motor.fmu, Battery.fmu, Plant.fmu, Sensor.fmu."""
    from quadsim.fmus.build import build_all

    out = tmp_path_factory.mktemp("integration_fmus")
    build_all(out)
    return out


@pytest.fixture(scope="session")
def native_fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder holding the native FMUs (the C twins), built once."""
    from quadsim.fmus.native import build_native

    out = tmp_path_factory.mktemp("integration_native")
    build_native(out)
    return out
