"""Swapping a component for a user's own FMU: a compiled C battery in place of the project's.

``examples/ideal_battery`` is built with the C compiler (no Python inside, nothing of
pythonfmu), put into a copy of ``ssp/quadcopter.ssd`` in place of ``Battery.fmu``, and flown
through the closed loop, as docs/own-system.md, "Swapping a component", tells a user to do. Checked:
the battery's closed-form relations hold on every row of the co-simulation, the loop still
flies, the thesis parameter set's battery values are skipped with a warning (they name
variables the new FMU does not have) while an explicit ``--set`` of one stays an error, and
the FMU's own fmi2Error (a real one, which pythonfmu FMUs cannot return) reaches the user with
component, time and message.
"""

from __future__ import annotations

import importlib.util
import logging
import math
from pathlib import Path

import numpy as np
import pytest

from fmpy.validation import validate_fmu
from quadsim.orchestrator.application.api import ScenarioError, simulate
from quadsim.orchestrator.cli import EXIT_FAILURE, main
from quadsim.orchestrator.base.errors import SimulationError
from quadsim.orchestrator.cosim.recorders import read_results
from quadsim.orchestrator.application.systems import SSP_DIR

pytestmark = [pytest.mark.integration, pytest.mark.native]

ROOT = Path(__file__).resolve().parents[2]
H = 1e-3
E, R, CAPACITY_AH = 11.1, 0.01, 1.3  # the FMU's start values (modelDescription.xml)


def _load_builder():
    spec = importlib.util.spec_from_file_location(
        "ideal_battery_build", ROOT / "examples" / "ideal_battery" / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def swapped_ssd(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("swap")
    user_fmu = _load_builder().build(folder)
    text = (SSP_DIR / "quadcopter.ssd").read_text()
    assert text.count('source="../fmus/Battery.fmu"') == 1
    text = text.replace('source="../fmus/Battery.fmu"', f'source="{user_fmu}"')
    text = text.replace('source="../fmus/', f'source="{fmu_dir}/')
    text = text.replace('source="quadcopter_thesis.ssv"',
                        f'source="{SSP_DIR / "quadcopter_thesis.ssv"}"')
    ssd = folder / "my_system.ssd"
    ssd.write_text(text)
    return ssd


def test_the_user_fmu_is_standards_clean(swapped_ssd: Path) -> None:
    assert validate_fmu(str(swapped_ssd.parent / "IdealBattery.fmu")) == []


def test_flight_with_the_swapped_battery(swapped_ssd: Path,
                                         caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="quadsim.orchestrator.application.api"):
        res = simulate("closed_loop", ssd=swapped_ssd, stop_time=3.0, algorithm="jacobi")
    skipped = [r.getMessage() for r in caplog.records if "were skipped" in r.getMessage()]
    assert len(skipped) == 1 and "battery (IdealBattery.fmu" in skipped[0]
    assert "R_b" in skipped[0] and "Q" in skipped[0]  # the thesis set's battery values
    i = res["battery.i_total"]
    # closed forms of the C model on every row: same IEEE operations, so exact
    np.testing.assert_array_equal(res["battery.v_batt"], E - R * i)
    np.testing.assert_array_equal(res["battery.i_avail"], np.full_like(i, 250.0))
    # Jacobi: the row at t_(k+1) is computed from the inputs held over step k, so the charge
    # drawn is h times the running sum of i_total from the second row on; the FMU adds the
    # same products in the same order (cumsum is sequential), rounding differs at most in
    # the last bits of 3600*C - charge: 1e-9 A.s is ~1e4 ulp of margin
    charge = np.concatenate([[0.0], np.cumsum(i[1:] * H)])
    cap = 3600.0 * CAPACITY_AH
    np.testing.assert_allclose(res["battery.remaining"], cap - charge, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res["battery.soc"], 1.0 - charge / cap, rtol=0, atol=1e-12)
    # the loop flies on it: spin-up well above hover current, then the 1 m hover held
    # (measured z(3 s) = -0.97 m; 5 % of the reference is the tolerance)
    assert i.max() > 100.0 and float(res["motor1.omega"][-1]) > 2000.0
    assert res["plant.z"][-1] == pytest.approx(-1.0, abs=0.05)


def test_explicit_set_of_a_missing_variable_is_still_an_error(swapped_ssd: Path) -> None:
    with pytest.raises(ScenarioError, match=r"'battery\.Q': instance 'battery' has no "
                                            r"variable 'Q'"):
        simulate("closed_loop", ssd=swapped_ssd, stop_time=0.01, overrides={"battery.Q": 1.0})


def test_the_fmus_own_error_reaches_the_user(swapped_ssd: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture) -> None:
    """i_max = 50 A and motor 1's available-current clamp off: its spin-up draws more than
    50 A (the clamp alone would keep the four motors at i_max/4 each), and the C FMU returns
    fmi2Error from fmi2DoStep."""
    out = tmp_path / "run.csv"
    status = main(["run", "closed_loop", "--ssd", str(swapped_ssd), "--set",
                   "battery.i_max=50", "--set", "motor1.current_clamp=false", "--output",
                   str(out), "--no-plots", "--quiet", "--algorithm", "jacobi",
                   "--stop-time", "1"])
    assert status == EXIT_FAILURE
    err = capsys.readouterr().err
    line = next(ln for ln in err.splitlines() if ln.startswith("quadsim: error:"))
    assert "battery" in line and "fmi2DoStep returned error" in line
    assert "exceeds i_max = 50 A" in line
    assert not out.exists()
    incomplete = tmp_path / "run.incomplete.csv"
    assert incomplete.read_text().startswith("time,")  # a plain CSV
    first = read_results(incomplete).attrs["stopped"]
    assert first.startswith("# INCOMPLETE")


def test_a_nan_parameter_is_refused_by_the_fmu(swapped_ssd: Path) -> None:
    with pytest.raises(SimulationError) as info:
        simulate("closed_loop", ssd=swapped_ssd, stop_time=0.01,
                 overrides={"battery.E": math.nan})
    assert info.value.component == "battery" and info.value.time == 0.0
    assert "fmi2SetReal returned error" in str(info.value)
    assert "E = nan refused: not a finite number" in str(info.value)


def test_validate_checks_the_users_system(swapped_ssd: Path, fmu_dir: Path,
                                          caplog: pytest.LogCaptureFixture) -> None:
    """``quadsim validate --ssd``: the user's SSD (outside ssp/) and the FMU it brings, which
    lives outside the FMU folder; the thesis set's battery values are no problem for it."""
    with caplog.at_level(logging.INFO, logger="quadsim"):
        assert main(["validate", str(fmu_dir), "--ssd", str(swapped_ssd)]) == 0
    text = "\n".join(r.getMessage() for r in caplog.records)
    assert f"{swapped_ssd}: 0 problem(s)" in text
    broken = swapped_ssd.with_name("broken.ssd")
    text = swapped_ssd.read_text()
    wire = 'startConnector="v_batt" endElement="motor1" endConnector="v_batt"'
    assert text.count(wire) == 1
    broken.write_text(text.replace(wire, wire.replace('startConnector="v_batt"',
                                                      'startConnector="soc"')))
    caplog.clear()
    assert main(["validate", str(fmu_dir), "--ssd", str(broken)]) == 1
    assert "broken.ssd: 1 problem(s)" in "\n".join(r.getMessage() for r in caplog.records)


def test_a_run_of_the_users_system_keeps_the_thesis_results(swapped_ssd: Path, tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch
                                                            ) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["run", "closed_loop", "--ssd", str(swapped_ssd), "--stop-time", "0.05",
                 "--no-plots", "--quiet"]) == 0
    written = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.csv"))
    # a variant (another system, a shorter horizon) never lands in results/closed_loop/
    assert written == ["results/closed_loop_my_system__stop=0.05/closed_loop.csv"]
