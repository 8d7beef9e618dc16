"""The committed SSP files are the generator's output, valid SSP 1.0, and consistent with the
components' ports (directions, units) - the single source of wiring."""

from __future__ import annotations

from pathlib import Path

import pytest

from quadsim.orchestrator.application import systems as sspgen
from quadsim.orchestrator.ssp.read import read_ssd, read_ssv

SSP = Path(sspgen.SSP_DIR)


@pytest.mark.parametrize("name", sorted(sspgen.files()))
def test_committed_file_is_up_to_date(name: str) -> None:
    # regenerate with `python -m quadsim.orchestrator.application.systems` after changing a component's ports
    assert (SSP / name).read_text(encoding="utf-8") == sspgen.files()[name], name


@pytest.mark.parametrize("system", sorted(sspgen.SYSTEMS))
def test_ssd_is_valid_and_wired_output_to_input(system: str) -> None:
    s = read_ssd(SSP / f"{system}.ssd", validate=True)  # XSD validation of SSP 1.0
    spec = sspgen.SYSTEMS[system]
    assert list(s.components) == list(spec.instances)
    assert s.step_size == pytest.approx(1e-3, rel=0, abs=0)  # OSP FixedStepAlgorithm
    ports = {}
    for inst, fmu in spec.instances.items():
        cls = sspgen.model_class(fmu)
        ports.update({f"{inst}.{p.name}": ("input", p.unit) for p in cls.inputs})
        ports.update({f"{inst}.{p.name}": ("output", p.unit) for p in cls.outputs})
    ends = set()
    for c in s.connections:
        start, end = f"{c.start_element}.{c.start_connector}", f"{c.end_element}.{c.end_connector}"
        assert ports[start][0] == "output" and ports[end][0] == "input", (start, end)
        assert ports[start][1] == ports[end][1], f"unit {start} -> {end}"
        assert end not in ends, f"{end} driven twice"
        ends.add(end)


def test_closed_loop_drives_every_controller_motor_and_plant_input() -> None:
    s = read_ssd(SSP / "quadcopter.ssd")
    driven = {f"{c.end_element}.{c.end_connector}" for c in s.connections}
    for i in range(1, 5):
        assert {f"plant.omega_{i}", f"motor{i}.omega_cmd", f"motor{i}.v_batt",
                f"motor{i}.i_avail", f"battery.current_{i}"} <= driven
    assert "controller.z_ddot_meas" in driven and "controller.z_ref" in driven


def test_si_set_applies_the_q1_fix() -> None:
    thesis = read_ssv(SSP / "quadcopter_thesis.ssv")
    si = read_ssv(SSP / "quadcopter_si.ssv")
    # b_SI = 9.81 * b (kgf -> N), m = 0.284 kg, drag 0.1 kg/s (Table 2.3)
    assert si["plant.b"] == pytest.approx(9.81 * thesis["plant.b"], rel=1e-15)
    assert si["controller.b"] == si["plant.b"]
    assert si["plant.m"] == 0.284 and thesis["plant.m"] == pytest.approx(0.284 / 9.81, rel=1e-15)
    assert si["plant.Ax"] == si["plant.Ay"] == si["plant.Az"] == 0.1
    assert {k for k in si if si[k] != thesis[k]} == {
        "plant.b", "controller.b", "plant.m", "plant.Ax", "plant.Ay", "plant.Az"}
