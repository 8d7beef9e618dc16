"""libcosim (DNV OSP, via libcosimpy) runs ssp/quadcopter.ssd with the same FMUs and gives our
Jacobi trajectory: several plant, battery and motor outputs at the end of
a 0.5 s run agree to 1e-9 relative.

Why not bit for bit: libcosim passes the communication time as integer nanoseconds converted to
seconds (t = k*1e6 ns * 1e-9), ours is t0 + k*h; the two differ by about one ulp, and the models
use t (the pilot's profile, the sample-instant tests). Measured agreement is ~1e-13.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from quadsim.orchestrator.application.api import simulate
from quadsim.orchestrator.application.systems import SSP_DIR

pytestmark = pytest.mark.integration

STOP_TIME = 0.5       # s
STEP_NS = 1_000_000   # the SSD's 1 ms base step, in libcosim's nanoseconds
CHECKED = ("plant.z", "plant.z_dot", "plant.phi", "plant.psi_dot", "battery.v_batt",
           "battery.soc", "battery.i_total", "motor1.omega", "motor3.current", "imu.phi_cf",
           "controller.omega_cmd_2")


def libcosim_run(ssd: Path, stop_time: float, names: tuple[str, ...]) -> dict[str, float]:
    """Final values of ``names`` after libcosim ran ``ssd`` to ``stop_time`` s."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(ssp_path=str(ssd))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.simulate_until(target_time=int(round(stop_time / 1e-3)) * STEP_NS)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    out = {}
    for key in names:
        inst, _, var = key.partition(".")
        refs = {v.name.decode(): v.reference for v in execution.slave_variables(index[inst])}
        out[key] = observer.last_real_values(index[inst], [refs[var]])[0]
    return out


def test_libcosim_matches_jacobi(fmu_dir: Path, tmp_path: Path) -> None:
    # the SSD names its FMUs ../fmus/<Name>.fmu: lay out a copy next to the tested FMUs
    ssp = tmp_path / "ssp"
    ssp.mkdir()
    for f in SSP_DIR.glob("quadcopter*.ss?"):
        shutil.copy(f, ssp / f.name)
    (tmp_path / "fmus").symlink_to(fmu_dir, target_is_directory=True)
    cosim = libcosim_run(ssp / "quadcopter.ssd", STOP_TIME, CHECKED)
    # the SSD alone (what libcosim runs): undo the closed_loop scenario's one override, which
    # feeds the complementary filter the specific force (orchestrator/application/scenarios.py, _CF)
    from quadsim.orchestrator.application.scenarios import SCENARIOS
    undo = {k: not v for k, v in SCENARIOS["closed_loop"].overrides.items()}
    assert undo == {"imu.cf_specific_force": False}
    ours = simulate("closed_loop", stop_time=STOP_TIME, algorithm="jacobi", fmu_dir=fmu_dir,
                    overrides=undo)
    assert ours["motor1.omega"][-1] > 1000.0  # the loop spun up: not an idle comparison
    for key in CHECKED:
        a, b = cosim[key], float(ours[key][-1])
        # ~1 ulp of time difference per step (docstring); 1e-9 relative leaves a wide margin
        assert abs(a - b) <= 1e-9 * max(1.0, abs(b)), (key, a, b)


@pytest.mark.native
def test_libcosim_runs_the_native_fmus_as_our_master_does(native_fmus: dict,
                                                          tmp_path: Path) -> None:
    """The worked example of docs/flavours.md: libcosim on a copy of ssp/quadcopter.ssd whose
    fmus/ folder holds the native FMUs (no Python in them), against our Jacobi run of the same
    native FMUs (same 1e-9 relative bound and reason as above)."""
    native_fmu_dir = next(iter(native_fmus.values()))[0].parent
    ssp = tmp_path / "ssp"
    ssp.mkdir()
    for f in SSP_DIR.glob("quadcopter*.ss?"):
        shutil.copy(f, ssp / f.name)
    (tmp_path / "fmus").symlink_to(native_fmu_dir, target_is_directory=True)
    cosim = libcosim_run(ssp / "quadcopter.ssd", STOP_TIME, CHECKED)
    ours = simulate("closed_loop", stop_time=STOP_TIME, algorithm="jacobi", native=True,
                    fmu_dir=native_fmu_dir, overrides={"imu.cf_specific_force": False})
    assert ours["motor1.omega"][-1] > 1000.0
    for key in CHECKED:
        a, b = cosim[key], float(ours[key][-1])
        assert abs(a - b) <= 1e-9 * max(1.0, abs(b)), (key, a, b)
