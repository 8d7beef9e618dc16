"""The built FMUs: fmpy validation, fmpy FMU2Slave against the in-process adapter, FMU state,
error reporting, several instances in one process, and libcosim as a second importer."""

from __future__ import annotations


from quadsim.fmus.adapters import adapter_class
import math

import pytest
from conftest import fmu_path
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmu_helpers import FmpyRunner
from fmu_toy_model import ToySlave

from quadsim.fmus.build import FMUS

pytestmark = pytest.mark.integration

H = 1e-3        # s, communication step
N_STEPS = 200   # 0.2 s of simulated time
FMI2_FATAL = 4  # fmi2Status
FMI2_ERROR = 3
SENSOR_NOISE_ON = {"noise": True, "seed": 12345, "lag": True}  # the RNG state matters

# Base input values per FMU (a hovering-like operating point), perturbed over time below
BASE_INPUTS = {
    "Plant": {"omega_1": 2500.0, "omega_2": 2480.0, "omega_3": 2510.0, "omega_4": 2490.0,
              "wind_x": 1.5, "wind_y": -0.8, "wind_z": 0.3},
    "Motor": {"omega_cmd": 2400.0, "v_batt": 11.777, "i_avail": 84.0, "v_cmd": 0.0,
              "health": 0.95},
    "Battery": {f"current_{i}": 2.0 + 0.3 * i for i in range(1, 5)},
    "Sensor": {"x_ddot": 0.1, "y_ddot": -0.2, "z_ddot": -0.3, "phi_dot": 0.05,
               "theta_dot": -0.04, "psi_dot": 0.02, "phi": 0.01, "theta": -0.02, "psi": 0.3},
    "Controller": {"z_ddot_meas": 0.1, "phi_dot_meas": 0.01, "theta_dot_meas": -0.01,
                   "psi_dot_meas": 0.0, "phi_meas": 0.0, "theta_meas": 0.0, "z_ref": -1.0,
                   "phi_ref": 0.05, "theta_ref": -0.05, "psi_dot_ref": 0.1, "throttle": 0.25,
                   "stick_roll": 0.1, "stick_pitch": -0.1, "stick_yaw": 0.05},
    "Pilot": {},
    "Wind": {},
}


def slave_class(name):
    return adapter_class(name)


def inputs_at(name, k):
    """Inputs at step k: the base values times a slow ramp plus a 40 ms square wave."""
    out = {}
    for j, (var, base) in enumerate(BASE_INPUTS[name].items()):
        scale = abs(base) if base else 1.0
        square = 0.02 * scale * (1.0 if (k // (40 + 3 * j)) % 2 else -1.0)
        out[var] = base + square + 1e-4 * scale * k
    return out


class InProcess:
    """The adapter class instantiated directly (the orchestrator's LocalSlave path)."""

    def __init__(self, cls, params=None):
        self.s = cls(instance_name="inproc")
        self.vr = {v.name: vr for vr, v in self.s.vars.items()}
        self.s.setup_experiment(0.0)
        self.s.enter_initialization_mode()
        for n, v in (params or {}).items():
            self.s.vars[self.vr[n]].setter(v)
        self.s.exit_initialization_mode()

    def set(self, name, value):
        self.s.set_real([self.vr[name]], [value])

    def get(self, names):
        return self.s.get_real([self.vr[n] for n in names])


def output_names(cls):
    return [p.name for p in cls.model_class.outputs]


@pytest.mark.parametrize("name", list(FMUS) + ["ToySlave"])
def test_validate_fmu_no_problems(fmus_and_toy, name):
    assert validate_fmu(str(fmu_path(fmus_and_toy, name))) == []


@pytest.mark.parametrize("name", list(FMUS))
def test_fmpy_equals_in_process(fmus_and_toy, name):
    cls = slave_class(name)
    outs = output_names(cls)
    fmu = FmpyRunner(fmu_path(fmus_and_toy, name), "a")
    fmu.exit_init()
    local = InProcess(cls)
    worst = 0.0
    try:
        assert fmu.get(outs) == local.get(outs)  # initial outputs (before any step)
        for k in range(N_STEPS):
            for var, value in inputs_at(name, k).items():
                fmu.set(var, value)
                local.set(var, value)
            fmu.step(k * H, H)
            local.s.do_step(k * H, H)
            a, b = fmu.get(outs), local.get(outs)
            worst = max([worst] + [abs(x - y) / max(1.0, abs(y)) for x, y in zip(a, b)])
    finally:
        fmu.close()
    # same Python code on both sides; only the C double round trip differs (it is exact)
    assert worst <= 1e-12


def test_toy_through_fmpy_equals_in_process(fmus_and_toy):
    params = {"sigma": 0.2, "seed": 4, "mass": 1.5}
    fmu = FmpyRunner(fmu_path(fmus_and_toy, "ToySlave"), "toy", params=params)
    fmu.exit_init()
    local = InProcess(ToySlave, params)
    outs = ["pos", "vel", "force", "noise"]
    try:
        for k in range(N_STEPS):
            for p in (fmu, local):
                p.set("F_cmd", 1.0 + 0.01 * k)
            fmu.step(k * H, H)
            local.s.do_step(k * H, H)
            # exact: doubles cross the C boundary unchanged
            assert fmu.get(outs) == local.get(outs)
    finally:
        fmu.close()


@pytest.mark.parametrize("name, params", [("ToySlave", {"sigma": 0.4, "seed": 9}),
                                          ("Motor", {}), ("Plant", {}), ("Controller", {}),
                                          ("Battery", {}), ("Sensor", "noise")])
def test_fmu_state_save_restore(fmus_and_toy, name, params):
    if params == "noise":
        params = SENSOR_NOISE_ON
    cls = ToySlave if name == "ToySlave" else slave_class(name)
    outs = output_names(cls)
    fmu = FmpyRunner(fmu_path(fmus_and_toy, name), "s", params=params)
    fmu.exit_init()
    base = {"ToySlave": {"F_cmd": 1.0}}.get(name, BASE_INPUTS.get(name, {}))
    for k in range(30):
        for var, value in base.items():
            fmu.set(var, value)
        fmu.step(k * H, H)

    def run():
        ys = []
        for k in range(30, 90):
            for var, value in base.items():
                fmu.set(var, value * (1.0 + 1e-3 * k))
            fmu.step(k * H, H)
            ys.append(fmu.get(outs))
        return ys

    try:
        state = fmu.slave.getFMUstate()
        first = run()
        fmu.slave.setFMUstate(state)
        second = run()
        blob = fmu.slave.serializeFMUstate(state)
        fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(blob))
        third = run()
        fmu.slave.freeFMUstate(state)
    finally:
        fmu.close()
    assert first == second == third  # restored completely: identical to the last bit
    assert first[0] != first[-1]  # and the outputs did move
    if name == "Sensor":  # the noise is on: a noise-free run from the same state differs
        quiet = InProcess(cls, {k: v for k, v in params.items() if k != "noise"})
        for k in range(90):
            for var, value in base.items():
                quiet.set(var, value * (1.0 + 1e-3 * k) if k >= 30 else value)
            quiet.s.do_step(k * H, H)
        assert quiet.get(outs) != first[-1]


def test_nan_input_reported(fmus_and_toy):
    fmu = FmpyRunner(fmu_path(fmus_and_toy, "Motor"), "motor1")
    fmu.exit_init()
    with pytest.raises(FMICallException) as info:
        fmu.set("omega_cmd", math.nan)
    # pythonfmu 0.7 returns fmi2Fatal for any Python exception (see fmus/_interface.py)
    assert info.value.status == FMI2_FATAL
    errors = [m for s, c, m in fmu.messages if s == FMI2_ERROR]
    assert errors == ["motor1: input omega_cmd = nan is not a finite number"]
    fmu.slave.freeInstance()  # no terminate after fmi2Fatal


@pytest.mark.parametrize("name, param, value", [
    ("Plant", "m", -0.1), ("Plant", "Ixx", 0.0), ("Motor", "Jr", 0.0), ("Motor", "R", -1.0),
    ("Battery", "Amps", 0.0), ("Battery", "R_b", -0.1),
])
def test_bad_parameter_at_exit_initialization(fmus_and_toy, name, param, value):
    fmu = FmpyRunner(fmu_path(fmus_and_toy, name), "bad", params={param: value})
    with pytest.raises(FMICallException) as info:
        fmu.exit_init()
    assert info.value.status == FMI2_FATAL
    errors = [m for s, c, m in fmu.messages if s == FMI2_ERROR]
    assert len(errors) == 1 and f"parameter {param} = {value!r}" in errors[0], fmu.messages
    fmu.slave.freeInstance()


def test_four_motor_instances_independent(fmus_and_toy):
    path = fmu_path(fmus_and_toy, "Motor")
    motors = [FmpyRunner(path, f"motor{i}") for i in range(1, 5)]
    commands = [1000.0, 1500.0, 2000.0, 2500.0]
    try:
        for m in motors:
            m.exit_init()
        for k in range(100):
            for m, w in zip(motors, commands):
                m.set("omega_cmd", w)
                m.step(k * H, H)
        omegas = [m.get(["omega"])[0] for m in motors]
        # each alone, through the in-process adapter: the same numbers
        for w, got in zip(commands, omegas):
            local = InProcess(slave_class("Motor"))
            for k in range(100):
                local.set("omega_cmd", w)
                local.s.do_step(k * H, H)
            assert got == local.get(["omega"])[0]
    finally:
        for m in motors:
            m.close()
    assert len(set(omegas)) == 4 and omegas == sorted(omegas)


def test_two_different_fmus_in_one_process(fmus_and_toy):
    motor = FmpyRunner(fmu_path(fmus_and_toy, "Motor"), "motor1")
    plant = FmpyRunner(fmu_path(fmus_and_toy, "Plant"), "plant")
    try:
        motor.exit_init()
        plant.exit_init()
        for k in range(50):
            motor.set("omega_cmd", 2400.0)
            motor.step(k * H, H)
            w = motor.get(["omega"])[0]
            for i in range(1, 5):
                plant.set(f"omega_{i}", w)
            plant.step(k * H, H)
        assert motor.get(["omega"])[0] > 0.0
        assert plant.get(["z_dot"])[0] != 0.0
    finally:
        motor.close()
        plant.close()


@pytest.mark.parametrize("name", list(FMUS))
def test_libcosim_equals_fmpy(fmus_and_toy, name):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    path = fmu_path(fmus_and_toy, name)
    cls = slave_class(name)
    outs = output_names(cls)
    inputs = BASE_INPUTS[name]
    n = 100
    execution = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name="c"))
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    for var, value in inputs.items():
        assert execution.real_initial_value(index, refs[var], value)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.simulate_until(target_time=int(round(n * H * 1e9)))
    cosim = observer.last_real_values(index, [refs[o] for o in outs])

    fmu = FmpyRunner(path, "f")
    for var, value in inputs.items():
        fmu.set(var, value)
    fmu.exit_init()
    try:
        for k in range(n):
            fmu.step(k * H, H)
        ref = fmu.get(outs)
    finally:
        fmu.close()
    # libcosim passes t = k*1e6 ns converted to seconds; fmpy passes k*1e-3: equal to ~1 ulp
    for o, a, b in zip(outs, cosim, ref):
        assert abs(a - b) <= 1e-12 * max(1.0, abs(b)), o
