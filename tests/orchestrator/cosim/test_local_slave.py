"""LocalSlave runs a pythonfmu adapter in-process with the FMU's value references.

The motor adapter stepped by the master through LocalSlave must equal the component model
stepped directly (same floats, same operations: bit for bit), and name errors must name the
instance, the adapter and the variable.
"""

from __future__ import annotations

import numpy as np
import pytest

from quadsim.components.motor import Motor as MotorModel
from quadsim.fmus.adapters import Motor
from quadsim.orchestrator.base.errors import SimulationError, SlaveError
from quadsim.orchestrator.cosim.master import Master
from quadsim.orchestrator.cosim.slaves import LocalSlave

INPUTS = {"omega_cmd": 1000.0, "v_batt": 11.1, "i_avail": 50.0}  # rad/s, V, A
H = 1e-3   # s, macro step
N = 200    # steps


def test_local_slave_equals_the_component_model_bit_for_bit():
    slave = LocalSlave(Motor, "motor1")
    res = Master([slave], [], H, start_values={f"motor1.{k}": v for k, v in INPUTS.items()},
                 record=["motor1.omega", "motor1.current"]).run(N * H)
    model = MotorModel(name="motor1")
    names = [p.name for p in MotorModel.inputs]
    model.set_inputs(tuple(INPUTS.get(n, p.start) for n, p in zip(names, MotorModel.inputs)))
    out_names = [p.name for p in MotorModel.outputs]
    omega = [model.current_output()[out_names.index("omega")]]
    for k in range(N):
        model.step(k * H, H)
        omega.append(model.current_output()[out_names.index("omega")])
    assert np.array_equal(res["motor1.omega"], np.array(omega))  # same code path: exact
    assert res["motor1.omega"][-1] > 100.0  # the motor did spin up (not a trivial zero run)


def test_unknown_variable_names_instance_adapter_and_variable():
    slave = LocalSlave(Motor, "motor3")
    with pytest.raises(SlaveError, match=r"^motor3: Motor has no variable 'omega_typo'$"):
        slave.set_values({"omega_typo": 1.0})
    with pytest.raises(SimulationError, match=r"^component motor3 failed at t=0 s: Motor has no "
                                              r"variable 'nope'$"):
        Master([LocalSlave(Motor, "motor3")], [], H, record=["motor3.nope"]).run(H)
