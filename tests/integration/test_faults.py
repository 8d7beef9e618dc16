"""Faults during a run (``--at TIME:INSTANCE.VARIABLE=VALUE``), through the real FMUs.

A motor whose ``health`` drops to 0 gets no voltage: with its current clamped at zero it
coasts, J dw/dt = -b_m w, so w(t) = w(t_f) exp(-(t - t_f) b_m / J) with the rotor's own time
constant J/b_m = 6.5e-7 / 2.415e-6 = 0.269 s. The motor steps exactly (matrix exponential) in
this linear region, so after the first macro step past the fault (where the current decays
through the clamp) the decay is exponential to rounding; 0.5 % covers the sampling of the
fault instant to the 1 ms grid and the first step's transient.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from quadsim.components import parameters as P
from quadsim.orchestrator.application.api import simulate
from quadsim.orchestrator.application.assemble import ScenarioError
from quadsim.orchestrator.cli import main

pytestmark = pytest.mark.integration

T_FAULT = 1.5  # s


def test_a_dead_motor_spins_down_at_its_own_time_constant(fmu_dir: Path) -> None:
    res = simulate("closed_loop", stop_time=2.5, fmu_dir=fmu_dir,
                   actions=[(T_FAULT, "motor1.health", 0.0)])
    t, w = res["time"], res["motor1.omega"]
    tau = P.JR / P.B_M
    i1, i2 = np.searchsorted(t, [T_FAULT + 0.1, T_FAULT + 0.9])
    measured = (t[i2] - t[i1]) / math.log(w[i1] / w[i2])
    assert measured == pytest.approx(tau, rel=5e-3)
    # before the fault the four motors fly the same commands; the others keep flying after it
    k = np.searchsorted(t, T_FAULT) - 1
    assert w[k] == res["motor2.omega"][k]
    assert res["motor2.omega"][-1] > 1000.0


def test_at_refuses_fixed_parameters_driven_inputs_and_times_outside_the_run(
        fmu_dir: Path) -> None:
    with pytest.raises(ScenarioError, match="fixed parameter"):
        simulate("closed_loop", stop_time=0.01, fmu_dir=fmu_dir,
                 actions=[(0.005, "plant.m", 1.0)])
    with pytest.raises(ScenarioError, match="driven by a connection"):
        simulate("closed_loop", stop_time=0.01, fmu_dir=fmu_dir,
                 actions=[(0.005, "motor1.omega_cmd", 1.0)])
    with pytest.raises(ScenarioError, match="outside the run"):
        simulate("closed_loop", stop_time=0.01, fmu_dir=fmu_dir,
                 actions=[(5.0, "motor1.health", 0.0)])


def test_at_on_the_command_line(fmu_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "fault.csv"
    assert main(["run", "closed_loop", "--stop-time", "0.2", "--fmu-dir", str(fmu_dir),
                 "--at", "0.1:motor1.health=0", "--output", str(out), "--no-plots",
                 "--quiet"]) == 0
    assert main(["run", "closed_loop", "--at", "soon:motor1.health=0", "--quiet"]) == 2
    assert "--at 'soon:motor1.health=0'" in capsys.readouterr().err
