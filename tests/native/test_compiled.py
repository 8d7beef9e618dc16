"""The compiled path and the C kernel of the master: the same numbers as the native FMUs.

``--native`` runs the C twins as FMI 2.0 FMUs through fmpy; ``--compiled`` links the same C
files into this process with no FMI layer; the master's C kernel (``cosim/loop.c``) runs the
exchange loop of either. Every pair below makes the same operations on the same doubles in
the same order, so the comparisons are exact (tolerance 0): any difference is a defect.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quadsim.orchestrator.application.api import simulate
from quadsim.orchestrator.cosim import master as master_module
from quadsim.orchestrator.application.batch import run_batch
from quadsim.orchestrator.base.errors import SimulationError

pytestmark = [pytest.mark.integration, pytest.mark.native]


def _equal(a: np.ndarray, b: np.ndarray) -> list[str]:
    assert a.dtype.names == b.dtype.names and len(a) == len(b)
    return [n for n in a.dtype.names if not np.array_equal(a[n], b[n])]


@pytest.fixture(scope="module")
def native_dir(native_fmus) -> Path:
    return next(iter(native_fmus.values()))[0].parent


@pytest.mark.parametrize("scenario,algorithm", [("closed_loop", "gauss-seidel"),
                                                ("closed_loop", "jacobi"),
                                                ("circle", "gauss-seidel"),
                                                ("discrete", "gauss-seidel"),
                                                ("closed_loop_cf", "gauss-seidel")])
def test_compiled_equals_native_on_every_column(native_dir: Path, scenario: str,
                                                algorithm: str) -> None:
    native = simulate(scenario, stop_time=2.0, native=True, fmu_dir=native_dir,
                      algorithm=algorithm)
    compiled = simulate(scenario, stop_time=2.0, compiled=True, algorithm=algorithm)
    assert _equal(native, compiled) == []
    assert len(native) == 2001 and abs(native["plant.z"][-1]) > 0.1  # it flew


#: the gust scenario with its gusts moved into the first seconds (they start at 13 s and later)
EARLY_GUSTS = {"wind.gust_start_x": 0.4, "wind.gust_start_y": 0.9, "wind.gust_start_z": 1.5,
               "wind.gust_length_x": 1.2, "wind.gust_length_y": 1.0, "wind.gust_length_z": 0.9}


@pytest.mark.parametrize("scenario,overrides,algorithm", [
    ("wind_gust", EARLY_GUSTS, "gauss-seidel"),
    ("wind_gust", {**EARLY_GUSTS, "wind.gust_shape": 1}, "jacobi"),
    ("wind_turbulence_moderate", {}, "gauss-seidel"),
    ("wind_turbulence_moderate", {"wind.turbulence_period": 0.0025, "wind.seed": 4,
                                  "wind.turbulence_heading": 1.1}, "jacobi")])
def test_compiled_wind_equals_native_on_every_column(native_dir: Path, scenario: str,
                                                     overrides: dict, algorithm: str) -> None:
    """The quadcopter_wind system (ten components, the Wind twin among them): compiled and
    native give the same doubles in every column, with the steady wind switched on and
    changed mid-run (a tunable parameter set by the master between steps)."""
    from quadsim.orchestrator.application.api import fast_path

    assert fast_path(scenario) == {"flavour": "compiled"}  # every component has its C twin
    actions = [(1.1, "wind.steady", True), (1.1, "wind.steady_x", 1.5),
               (2.2, "wind.steady_x", -2.5)]
    runs = [simulate(scenario, stop_time=3.0, algorithm=algorithm, overrides=overrides,
                     actions=actions, **flavour)
            for flavour in ({"native": True, "fmu_dir": native_dir}, {"compiled": True})]
    assert _equal(*runs) == []
    native = runs[0]
    assert len(native) == 3001 and abs(native["plant.z"][-1]) > 0.1  # it flew
    wx, t = native["wind.wind_x"], native["time"]
    assert np.ptp(native["wind.wind_z"]) > 0.1  # the air moved
    if scenario == "wind_gust":  # gust x over at 1.6 s (the ramp then holds its 5 m/s)
        from quadsim.orchestrator.application.scenarios import GUSTS

        held = GUSTS["x"][1] if overrides.get("wind.gust_shape") == 1 else 0.0
        assert (wx[t > 2.2] == -2.5 + held).all()
        assert (wx[(t > 1.65) & (t < 2.2)] == 1.5 + held).all()


def test_the_c_kernel_equals_the_python_loop(native_dir: Path, monkeypatch) -> None:
    """The native FMUs under the master's Python loop and under its C kernel."""
    runs = {}
    for kernel in (False, True):
        init = master_module.Master.__init__

        def patched(self, *a, _init=init, _k=kernel, **kw):
            kw["kernel"] = _k
            _init(self, *a, **kw)
        monkeypatch.setattr(master_module.Master, "__init__", patched)
        runs[kernel] = simulate("closed_loop", stop_time=1.5, native=True, fmu_dir=native_dir,
                                actions=[(0.7, "motor2.health", 0.5)])
        monkeypatch.setattr(master_module.Master, "__init__", init)
    assert _equal(runs[False], runs[True]) == []


def test_the_batch_equals_one_run_per_vehicle() -> None:
    variants = [{"imu.seed": 3}, {"controller.Kp_z": 3.0}, {"plant.m": 0.03}]
    batch = run_batch("closed_loop", variants, stop_time=1.0, record_every=10)
    assert len(batch) == 3
    for values, got in zip(variants, batch):
        one = simulate("closed_loop", compiled=True, stop_time=1.0, overrides=values,
                       record_every=10)
        assert _equal(one, got) == []
    assert not np.array_equal(batch[1]["plant.z"], batch[2]["plant.z"])  # they differ


def test_the_batch_without_recording_keeps_the_first_and_last_rows() -> None:
    (only,) = run_batch("closed_loop", [{}], stop_time=0.5)
    full = simulate("closed_loop", compiled=True, stop_time=0.5)
    assert only["time"].tolist() == [0.0, 0.5]
    assert only[-1].tolist() == full[-1].tolist()


def test_a_refused_parameter_names_the_instance_and_the_value() -> None:
    """The compiled slave makes the FMI wrapper's parameter checks (the Python model's
    messages) before the twin's own initialisation."""
    with pytest.raises(SimulationError) as info:
        simulate("closed_loop", compiled=True, stop_time=0.01, overrides={"plant.Ixx": -1.0})
    assert info.value.component == "plant"
    assert "parameter Ixx = -1.0 must be > 0" in str(info.value)
