"""Fleet and run_batch: many vehicles of one system on the compiled twins.

Every comparison is bit for bit (tolerance 0): a fleet's vehicle makes the same C calls on the
same values in the same order as a run of its own (``simulate(..., compiled=True)``), so any
difference is a bug, not rounding."""

from __future__ import annotations

import numpy as np
import pytest

from quadsim.orchestrator.application.api import simulate
from quadsim.orchestrator.application.systems import learning_system, write_system
from quadsim.orchestrator.base.errors import ScenarioError, SimulationError, SlaveError
from quadsim.orchestrator.batch import Fleet, run_batch

pytestmark = pytest.mark.native  # compiles the C twins and the kernel

VARIANTS = [{"imu.seed": 3}, {"controller.Kp_z": 3.0}, {"plant.m": 0.03}]


def _row(results: np.ndarray, t: float) -> np.ndarray:
    (i,) = np.flatnonzero(np.isclose(results["time"], t, rtol=0, atol=1e-12))
    return results[i]


def _same(fleet: Fleet, vehicle: int, row: np.ndarray) -> list[str]:
    """The columns of ``row`` whose value differs from the fleet's vehicle's."""
    return [c for c in row.dtype.names if c != "time"
            and fleet.get(c)[vehicle].tobytes() != row[c].tobytes()]


def test_three_vehicles_stepped_1000_times_equal_run_batch_at_1_s() -> None:
    batch = run_batch("closed_loop", VARIANTS, stop_time=1.0)
    fleet = Fleet("closed_loop", 3, VARIANTS)
    fleet.step(1000)
    assert fleet.time.tolist() == [1.0, 1.0, 1.0]
    for i, results in enumerate(batch):
        assert results["time"].tolist() == [0.0, 1.0]
        assert _same(fleet, i, results[-1]) == []
    assert len(set(fleet.get("plant.z").tolist())) == 3  # the three values made three flights


def test_a_vehicle_equals_its_own_compiled_run() -> None:
    """Stepped one step a call, a vehicle with its own mass equals simulate with that mass
    at every step checked; the other vehicle (the scenario's mass) equals the plain run."""
    fleet = Fleet("closed_loop", 2, [{"plant.m": 0.03}, {}])
    own = simulate("closed_loop", compiled=True, stop_time=0.3, overrides={"plant.m": 0.03})
    plain = simulate("closed_loop", compiled=True, stop_time=0.3)
    for k in range(1, 301):
        fleet.step()
        if k % 100 == 0:
            assert _same(fleet, 0, _row(own, k * 1e-3)) == []
            assert _same(fleet, 1, _row(plain, k * 1e-3)) == []


@pytest.mark.parametrize("scenario,algorithm", [
    ("closed_loop", "jacobi"), ("circle", "gauss-seidel"), ("discrete", "gauss-seidel"),
    ("optimal_pid", "gauss-seidel"), ("propulsion_open_loop", "gauss-seidel"),
    ("wind_turbulence_light", "gauss-seidel"), ("closed_loop_cf", "jacobi")])
def test_a_vehicle_of_each_system_equals_its_run(scenario: str, algorithm: str) -> None:
    """Other systems (no motors, no controller, the wind), noise on, either algorithm."""
    fleet = Fleet(scenario, 2, seeds=None, algorithm=algorithm)
    fleet.step(200)
    run = simulate(scenario, compiled=True, stop_time=0.2, algorithm=algorithm)
    assert _same(fleet, 1, run[-1]) == []


def test_a_vehicle_equals_quadsim_run_compiled(tmp_path, monkeypatch) -> None:
    """``quadsim run --compiled`` writes full-precision numbers: its last row is the fleet's."""
    from quadsim.orchestrator.cli import main
    from quadsim.orchestrator.cosim.recorders import read_array

    monkeypatch.chdir(tmp_path)
    out = tmp_path / "run.csv"
    assert main(["run", "closed_loop", "--compiled", "--stop-time", "0.2", "--set",
                 "plant.m=0.03", "--output", str(out), "--no-plots", "--quiet"]) == 0
    fleet = Fleet("closed_loop", 2, [{}, {"plant.m": 0.03}])
    fleet.step(200)
    assert _same(fleet, 1, read_array(out)[-1]) == []


def test_reset_restarts_chosen_vehicles_with_new_values_and_leaves_the_others() -> None:
    fleet = Fleet("closed_loop", 3)
    m0 = fleet.get("plant.m")[0]  # the scenario's mass
    fleet.step(300)
    fleet.reset([1], values={"plant.m": [0.03]})
    fleet.step(200)
    assert fleet.time.tolist() == [0.5, 0.2, 0.5]
    plain = simulate("closed_loop", compiled=True, stop_time=0.5)
    heavy = simulate("closed_loop", compiled=True, stop_time=0.2, overrides={"plant.m": 0.03})
    assert _same(fleet, 0, plain[-1]) == [] and _same(fleet, 2, plain[-1]) == []
    assert _same(fleet, 1, heavy[-1]) == []
    fleet.reset(np.array([False, False, True]), seeds=[5])  # a mask; the seed: imu.seed
    assert fleet.time.tolist() == [0.5, 0.2, 0.0]
    assert fleet.get("imu.seed").tolist() == [0.0, 0.0, 5.0]
    assert fleet.get("plant.m").tolist() == [m0, 0.03, m0]  # vehicle 1 keeps its mass


def test_set_between_steps_equals_an_action_of_a_run() -> None:
    """Fleet.set of a tunable parameter before step k is what the run's action at t_k does
    (``set_values`` before the macro step)."""
    fleet = Fleet("closed_loop", 2)
    fleet.step(250)
    fleet.set("controller.Kp_z", [3.0, fleet.get("controller.Kp_z")[1]])
    fleet.step(250)
    acted = simulate("closed_loop", compiled=True, stop_time=0.5,
                     actions=[(0.25, "controller.Kp_z", 3.0)])
    plain = simulate("closed_loop", compiled=True, stop_time=0.5)
    assert _same(fleet, 0, acted[-1]) == [] and _same(fleet, 1, plain[-1]) == []
    assert acted[-1]["plant.z"] != plain[-1]["plant.z"]


def test_seeds_are_the_components_seed_parameters() -> None:
    by_seed = Fleet("closed_loop_cf", 2, seeds=[1, 2])
    by_value = Fleet("closed_loop_cf", 2, {"imu.seed": [1, 2]})
    by_seed.step(200)
    by_value.step(200)
    for c in by_seed.outputs:
        assert by_seed.get(c).tobytes() == by_value.get(c).tobytes(), c
    assert by_seed.get("imu.phi_cf")[0] != by_seed.get("imu.phi_cf")[1]  # noise differs


def test_a_learning_system_with_free_motor_commands(tmp_path) -> None:
    """plant + 4 motors + battery + imu: the motors' omega_cmd are free inputs. Set as start
    values the fleet equals simulate of the written system; set between steps, faster
    commands spin the rotors faster and lift the vehicle."""
    spec = learning_system()
    assert {f"motor{i}.omega_cmd" for i in range(1, 5)} <= set(
        Fleet(system=spec).inputs)
    cmd = {f"motor{i}.omega_cmd": 2700.0 for i in range(1, 5)}
    fleet = Fleet(system=spec, n=2, values=[cmd, {}])
    fleet.step(500)
    ssd = write_system(spec, tmp_path)
    own = simulate(ssd=ssd, compiled=True, stop_time=0.5, overrides=cmd)
    assert _same(fleet, 0, own[-1]) == []
    (batch,) = run_batch(variants=[cmd], ssd=ssd, stop_time=0.5)  # the file, as simulate
    assert _same(fleet, 0, batch[-1]) == []
    stepped = Fleet(system=spec, n=3)
    for i in range(1, 5):
        stepped.set(f"motor{i}.omega_cmd", np.array([2400.0, 2520.0, 2700.0]))
    stepped.step(1000)
    omega = stepped.get("motor1.omega")
    assert omega[0] < omega[1] < omega[2]
    both = stepped.get(["motor1.omega", "plant.z"])  # a list: one column a name
    assert both.shape == (3, 2) and both[:, 0].tobytes() == omega.tobytes()
    # only 2700 rad/s beats the weight within 1 s (z is down; the ground holds the others)
    assert stepped.get("plant.z")[2] < -0.1 and stepped.get("plant.z")[:2].tolist() == [0, 0]


def test_a_learning_system_with_the_controller_and_free_references() -> None:
    fleet = Fleet(system=learning_system(controller=True), n=2)
    assert {"controller.z_ref", "controller.phi_ref", "controller.theta_ref",
            "controller.psi_dot_ref"} <= set(fleet.inputs)
    fleet.set("controller.z_ref", [-1.0, -2.0])
    fleet.step(3000)
    # the altitude loop settles within 3 s to a few cm (closed_loop reaches -0.995 m at 3 s)
    assert fleet.get("plant.z") == pytest.approx([-1.0, -2.0], abs=0.15)


def test_refusals_name_the_variable() -> None:
    fleet = Fleet(system=learning_system(), n=2)
    cases = [(lambda: fleet.set("plant.z", 1.0), "'plant.z' is not a free input"),
             (lambda: fleet.set("motor1.omega_cmd", [1.0, 2.0, 3.0]),
              "motor1.omega_cmd: 3 values for 2 vehicles"),
             (lambda: fleet.set("motor1.omega_cmd", np.nan), "motor1.omega_cmd = nan"),
             (lambda: fleet.get("plant.nope"), "instance 'plant' has no variable 'nope'"),
             (lambda: fleet.get("rotor.omega"), "'rotor.omega' names no instance"),
             (lambda: fleet.reset([2]), "reset: vehicle 2 of 2"),
             (lambda: Fleet("closed_loop", 2, {"plant.m": [1.0, np.inf]}), "plant.m = inf"),
             (lambda: Fleet("closed_loop", 2, {"plant.z": 1.0}), "'plant.z' is an output"),
             (lambda: Fleet("closed_loop", 2, [{}]), "1 sets of values for 2 vehicles"),
             (lambda: Fleet("motor_failure"), "without scheduled inputs or actions"),
             (lambda: Fleet("motor_pi_loop"), "without scheduled inputs or actions"),
             (lambda: Fleet("closed_loop", coupling="ramp"), "the ramp coupling runs in")]
    for call, words in cases:
        with pytest.raises(ScenarioError) as info:
            call()
        assert words in str(info.value)
    with pytest.raises(SlaveError) as refused:
        Fleet("closed_loop", 2, {"plant.Ixx": [0.01, -1.0]})
    assert "vehicle 1" in str(refused.value) and "Ixx = -1.0 must be > 0" in str(refused.value)


def test_a_failing_vehicle_stops_alone() -> None:
    fleet = Fleet("closed_loop", 2, {"plant.Ax": 0.1})  # with air drag (thesis set: none)
    fleet.step(500)  # airborne (the ground would hold it)
    fleet.set("plant.wind_x", [0.0, 1e308])  # the drag overflows: a non-finite state
    with pytest.raises(SimulationError) as info:
        fleet.step(10)
    assert info.value.component == "plant" and "vehicle 1" in str(info.value)
    assert fleet.failed.tolist() == [False, True] and fleet.time[0] == pytest.approx(0.51)
    fleet.reset([1])
    fleet.step(5)
    assert fleet.failed.tolist() == [False, False]
    assert fleet.time == pytest.approx([0.515, 0.005], abs=1e-12)
    assert np.isfinite(fleet.get("plant.x")).all()


@pytest.mark.cluster
def test_workers_give_the_same_numbers_bit_for_bit() -> None:
    variants = VARIANTS + [{"plant.m": 0.029}]
    one = run_batch("closed_loop", variants, stop_time=0.3, record_every=50)
    two = run_batch("closed_loop", variants, stop_time=0.3, record_every=50, workers=2)
    assert [r.tobytes() for r in one] == [r.tobytes() for r in two]


@pytest.mark.cluster
def test_a_dask_cluster_gives_the_same_numbers_bit_for_bit(tmp_path) -> None:
    import distributed
    one = run_batch("closed_loop", VARIANTS, stop_time=0.2, record_every=50)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0",
                                  local_directory=str(tmp_path)) as cluster, \
            distributed.Client(cluster) as client:
        spread = run_batch("closed_loop", VARIANTS, stop_time=0.2, record_every=50,
                           client=client)
    assert [r.tobytes() for r in one] == [r.tobytes() for r in spread]


def test_the_docs_examples_print_what_the_page_says(capsys) -> None:
    """docs/fleet.md: each executed Python block followed by "It prints" prints that block."""
    import re
    from pathlib import Path

    page = (Path(__file__).resolve().parents[3] / "docs" / "fleet.md").read_text()
    pairs = re.findall(r"```python\n(.*?)```\s*It prints\s*```text\n(.*?)```", page, re.S)
    assert len(pairs) == 2
    for code, printed in pairs:
        exec(compile(code, "docs/fleet.md", "exec"), {})
        assert capsys.readouterr().out == printed


def test_set_and_get_of_a_list_equal_one_name_at_a_time() -> None:
    """Fleet.set(names, (n, k) array) and Fleet.get(names) do what k one-name calls do, bit for
    bit (the same stores, the same refresh of stale outputs); a wrong shape, a non-finite
    value or a name that is not settable is refused by name."""
    from quadsim.orchestrator.application.systems import learning_system

    names = [f"motor{i}.omega_cmd" for i in range(1, 5)]
    cmds = np.array([[2400.0, 2500.0, 2600.0, 2700.0], [2700.0, 2600.0, 2500.0, 2400.0]])
    a = Fleet(system=learning_system(), n=2, seeds=[1, 2])
    b = Fleet(system=learning_system(), n=2, seeds=[1, 2])
    a.set(names, cmds)
    for c, name in enumerate(names):
        b.set(name, cmds[:, c])
    a.step(300)
    b.step(300)
    out = ["plant.z", "plant.phi", "imu.accel_z", "motor3.omega", "battery.soc"]
    np.testing.assert_array_equal(a.get(out), np.column_stack([b.get(n) for n in out]))
    with pytest.raises(ScenarioError, match="shape"):
        a.set(names, cmds[:, :3])
    with pytest.raises(ScenarioError, match="motor2.omega_cmd = nan"):
        a.set(names, np.where(np.arange(4) == 1, np.nan, cmds))
    with pytest.raises(ScenarioError, match="'plant.z' is not a free input"):
        a.set(["motor1.omega_cmd", "plant.z"], cmds[:, :2])
