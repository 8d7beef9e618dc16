"""Parameter-set values written in a unit (issue 11): converted to the FMU variable's unit
through the FMI base units (``quadsim.fmus._units.base_unit``), refused when the unit is
unknown or of another dimension, the message naming file, parameter, unit and the variable's
unit.

Expected values are the definitions of the units (1 deg = pi/180 rad, 1 g = 1e-3 kg, 1 kgf =
9.80665 N, 1 mA = 1e-3 A): one multiplication and one division in float64, so each is equal to
its exact value within 2 ulp (rel=1e-15).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from quadsim.orchestrator.application.assemble import assemble
from quadsim.orchestrator.base.errors import SspError
from quadsim.orchestrator.ssp.model import Variable
from quadsim.orchestrator.ssp.read import read_ssv_units
from quadsim.orchestrator.ssp.units import convert_units

VARS = {"pilot": {"z_const": Variable("z_const", "parameter", "Real", "m"),
                  "phi_const": Variable("phi_const", "parameter", "Real", "rad")},
        "plant": {"m": Variable("m", "parameter", "Real", "kg"),
                  "b": Variable("b", "parameter", "Real", "kgf/(rad/s)2")},
        "motor1": {"i": Variable("i", "parameter", "Real", "A")},
        "foreign": {"k": Variable("k", "parameter", "Real", None)}}


def _ssv(path: Path, rows: list[tuple[str, float, str | None]]) -> Path:
    params = "\n".join(
        f'    <ssv:Parameter name="{n}"><ssv:Real value="{v!r}"'
        + (f' unit="{u}"' if u is not None else "") + "/></ssv:Parameter>" for n, v, u in rows)
    path.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="units">
  <ssv:Parameters>
{params}
  </ssv:Parameters>
</ssv:ParameterSet>
""")
    return path


def test_compatible_units_are_converted() -> None:
    values = {"pilot.phi_const": 10.0, "plant.m": 284.0, "plant.b": 2.0,
              "motor1.i": 1500.0, "pilot.z_const": -1.0, "foreign.k": 3.0}
    units = {"pilot.phi_const": ("deg", "a.ssv"), "plant.m": ("g", "a.ssv"),
             "plant.b": ("N/(rad/s)2", "a.ssv"), "motor1.i": ("mA", "a.ssv"),
             "pilot.z_const": ("m", "a.ssv"), "foreign.k": ("m", "a.ssv")}
    out = convert_units(values, units, VARS)
    assert out["pilot.phi_const"] == pytest.approx(10 * math.pi / 180, rel=1e-15)
    assert out["plant.m"] == pytest.approx(0.284, rel=1e-15)
    assert out["plant.b"] == pytest.approx(2.0 / 9.80665, rel=1e-15)
    assert out["motor1.i"] == pytest.approx(1.5, rel=1e-15)
    assert out["pilot.z_const"] == -1.0      # the variable's own unit: untouched
    assert out["foreign.k"] == 3.0           # a variable without a unit takes it as written


@pytest.mark.parametrize("unit, what", [
    ("rad", "is not convertible to the variable's unit 'm'"),
    ("furlong", "is unknown (the variable's unit is 'm'"),
    ("m/", "is unknown (the variable's unit is 'm'"),
])
def test_incompatible_or_unknown_units_are_refused(unit: str, what: str) -> None:
    with pytest.raises(SspError) as info:
        convert_units({"pilot.z_const": -1.0}, {"pilot.z_const": (unit, "mine.ssv")}, VARS)
    assert str(info.value).startswith(f"mine.ssv: Parameter 'pilot.z_const': unit '{unit}' "
                                      f"{what}")


def test_ssv_reader_keeps_the_units(tmp_path: Path) -> None:
    ssv = _ssv(tmp_path / "a.ssv", [("pilot.z_const", -2.0, "rad"), ("plant.m", 0.3, None)])
    assert read_ssv_units(ssv) == {"pilot.z_const": (-2.0, "rad"), "plant.m": (0.3, None)}


@pytest.mark.parametrize("value", ["INF", "NaN", "-INF"])
def test_a_non_finite_value_in_a_parameter_set_is_refused(tmp_path: Path, value: str) -> None:
    ssv = tmp_path / "nf.ssv"
    _ssv(ssv, [("plant.m", 1.0, "kg")])
    ssv.write_text(ssv.read_text().replace('value="1.0"', f'value="{value}"'))
    with pytest.raises(SspError, match=rf"^nf\.ssv: Parameter 'plant\.m': value '{value}' is "
                                       r"not a finite number"):
        read_ssv_units(ssv)


def test_a_run_refuses_radians_for_metres_and_converts_degrees(tmp_path: Path) -> None:
    """Through the run's assembly (in-process: the adapters' model descriptions), with
    ``--params`` files: the closed loop's pilot altitude in rad is refused before anything
    runs; its roll reference in degrees arrives in radians; a later ``--set`` (no unit) wins."""
    bad = _ssv(tmp_path / "bad.ssv", [("pilot.z_const", -1.0, "rad")])
    with pytest.raises(SspError, match=r"^bad\.ssv: Parameter 'pilot\.z_const': unit 'rad' is "
                                       r"not convertible to the variable's unit 'm'$"):
        assemble("closed_loop", params=bad, in_process=True, stop_time=0.01)
    furlong = _ssv(tmp_path / "f.ssv", [("pilot.z_const", -1.0, "furlong")])
    with pytest.raises(SspError, match=r"^f\.ssv: Parameter 'pilot\.z_const': unit 'furlong' "
                                       r"is unknown \(the variable's unit is 'm'"):
        assemble("closed_loop", params=furlong, in_process=True, stop_time=0.01)
    deg = _ssv(tmp_path / "deg.ssv", [("pilot.phi_const", 5.0, "deg"),
                                      ("pilot.theta_const", 2.0, "deg")])
    plan = assemble("closed_loop", params=deg, in_process=True, stop_time=0.01,
                    overrides={"pilot.theta_const": 0.25})
    assert plan.values["pilot.phi_const"] == pytest.approx(5 * math.pi / 180, rel=1e-15)
    assert plan.values["pilot.theta_const"] == 0.25
