"""The native twins drop into the project's system: the default closed-loop flight with every
native FMU that has a C twin (and the pythonfmu FMU of any component without one) is the
all-pythonfmu flight, bit for bit, on every recorded column.

Measured over the thesis's whole 150 s flight (1 ms steps, 150 001 rows), with the six native
twins and the pythonfmu Wind: no column differs in any bit (and with native Plant, Battery and
Pilot only: none either). Here 3 s are flown (the spin-up, lift-off and the first reference
changes), equality asserted on every column and row: the twins' arithmetic is the Python
models' (test_twins_plant_battery_pilot.py, test_twins_motor_sensor_controller.py), and the
exchange is the same master's.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

pytestmark = pytest.mark.native


@pytest.mark.integration
def test_mixed_flight_equals_the_pythonfmu_flight(native_fmus, pythonfmu_fmus, tmp_path):
    from quadsim.orchestrator.application.api import simulate

    python_dir = pythonfmu_fmus
    mixed_dir = tmp_path / "mixed"
    shutil.copytree(python_dir, mixed_dir)
    for name, (fmu, _) in native_fmus.items():
        shutil.copy(fmu, mixed_dir / f"{name}.fmu")
    a = simulate(stop_time=3.0, fmu_dir=python_dir)
    b = simulate(stop_time=3.0, fmu_dir=mixed_dir)
    assert a.dtype.names == b.dtype.names and len(a) == len(b) == 3001
    differing = [n for n in a.dtype.names if not np.array_equal(a[n], b[n])]
    assert differing == []
    assert a["plant.z"].min() < -0.1  # it flew
