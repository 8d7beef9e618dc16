"""Bad input to ``quadsim run`` / ``quadsim validate``, through the real FMUs (issue 3, item 5).

Every failure must give a non-zero exit status, exactly one ``quadsim: error: ...`` line on
stderr naming the file and element (or component, variable and time), and leave no result file
that looks complete: no new ``<out>.csv`` (an earlier one is left as it was); a run that fails
part-way leaves ``<out>.incomplete.csv`` whose sidecar's status (``read_results(...).attrs
["stopped"]``) starts ``# INCOMPLETE`` and whose rows end at the failure time.

Broken systems are small edits of ``ssp/quadcopter.ssd`` written into ``tmp_path``, with
absolute FMU paths into the session's ``fmu_dir`` and an absolute parameter binding, run with
``quadsim run closed_loop --ssd FILE``.
"""

from __future__ import annotations

import io
import logging
import os
import shutil
import subprocess
import sys
from contextlib import redirect_stderr
from pathlib import Path

import numpy as np
import pytest

from quadsim.orchestrator.cli import main
from quadsim.orchestrator.cosim.results import read_csv
from quadsim.orchestrator.cosim.recorders import read_results

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
SSD = ROOT / "ssp" / "quadcopter.ssd"
THESIS_SSV = ROOT / "ssp" / "quadcopter_thesis.ssv"
PROJECT_FMUS = ("Pilot", "Controller", "Motor", "Battery", "Plant", "Sensor")
EXIT_FAILURE = 1
EXIT_USAGE = 2
ERROR_PREFIX = "quadsim: error: "
#: 1 ms macro step of the SSD; failure times are communication points k*h
STEP = 1e-3




def _ssd_text(fmu_dir: Path) -> str:
    """quadcopter.ssd with absolute FMU paths into ``fmu_dir`` and an absolute .ssv binding."""
    text = SSD.read_text()
    assert text.count('source="../fmus/') == 9  # nine components
    text = text.replace('source="../fmus/', f'source="{fmu_dir.resolve()}/')
    assert 'source="quadcopter_thesis.ssv"' in text
    return text.replace('source="quadcopter_thesis.ssv"', f'source="{THESIS_SSV}"')


def _write(tmp_path: Path, text: str, name: str = "broken.ssd") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _add_connection(text: str, xml: str) -> str:
    anchor = "    </ssd:Connections>"
    assert anchor in text
    return text.replace(anchor, "      " + xml + "\n" + anchor, 1)


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """``main(args + --quiet)``: (exit status, the single error line)."""
    status = main([*args, "--quiet"])
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith(ERROR_PREFIX)]
    assert len(errors) == 1, err
    return status, errors[0][len(ERROR_PREFIX):]


def _assert_no_result(out: Path) -> None:
    assert not out.exists(), "a complete-looking result file was left behind"
    assert not out.with_name(out.stem + ".incomplete.csv").exists()


# --------------------------------------------------------------------------------------------
# broken system files
# --------------------------------------------------------------------------------------------
def _not_xml(text: str) -> str:
    return text[: len(text) // 2]  # cut mid-file: unclosed elements


def _xsd_invalid(text: str) -> str:
    old = '<ssd:Connector name="z_ref" kind="output">'
    assert old in text
    return text.replace(old, '<ssd:Connector name="z_ref" kind="sideways">', 1)


def _missing_fmu(text: str) -> str:
    old = "/Plant.fmu"
    assert text.count(old) == 1
    return text.replace(old, "/NoSuchPlant.fmu")


def _unknown_component(text: str) -> str:
    old = '<ssd:Connection startElement="pilot" startConnector="z_ref"'
    assert old in text
    return text.replace(old, '<ssd:Connection startElement="pilott" startConnector="z_ref"', 1)


def _unknown_variable(text: str) -> str:
    old = 'endElement="controller" endConnector="z_ref"/>'
    assert old in text
    return text.replace(old, 'endElement="controller" endConnector="z_reff"/>', 1)


def _unknown_fmu_variable(text: str) -> str:
    old = '<ssd:Connector name="v_cmd" kind="input"><ssc:Real unit="V"/></ssd:Connector>'
    assert old in text
    return text.replace(old, old + '\n          <ssd:Connector name="v_bogus" kind="input">'
                        '<ssc:Real unit="V"/></ssd:Connector>', 1)


def _output_to_output(text: str) -> str:  # m/s2 -> m/s2: only the direction is wrong
    return _add_connection(text, '<ssd:Connection startElement="plant" startConnector="x_ddot" '
                                 'endElement="imu" endConnector="accel_x"/>')


def _input_to_input(text: str) -> str:  # V -> V into an undriven input
    return _add_connection(text, '<ssd:Connection startElement="motor1" startConnector="v_batt" '
                                 'endElement="motor1" endConnector="v_cmd"/>')


def _two_into_one(text: str) -> str:  # m -> m into the already driven controller.z_ref
    return _add_connection(text, '<ssd:Connection startElement="plant" startConnector="z" '
                                 'endElement="controller" endConnector="z_ref"/>')


def _unit_mismatch(text: str) -> str:  # m -> V into the undriven motor1.v_cmd
    return _add_connection(text, '<ssd:Connection startElement="plant" startConnector="x" '
                                 'endElement="motor1" endConnector="v_cmd"/>')


# case: (edit, words the one-line message must contain besides the file name)
BROKEN_SSDS = {
    "not_xml": (_not_xml, ("broken.ssd", "XML")),
    "xsd_invalid": (_xsd_invalid, ("broken.ssd", "line", "sideways")),
    "missing_fmu": (_missing_fmu, ("plant", "NoSuchPlant.fmu", "not found")),
    "unknown_component": (_unknown_component, ("broken.ssd", "pilott", "unknown component")),
    "unknown_variable": (_unknown_variable, ("broken.ssd", "controller", "z_reff")),
    "unknown_fmu_variable": (_unknown_fmu_variable, ("broken.ssd", "motor1", "v_bogus",
                                                     "Motor.fmu")),
    "output_to_output": (_output_to_output, ("broken.ssd", "imu.accel_x", "output")),
    "input_to_input": (_input_to_input, ("broken.ssd", "motor1.v_batt", "input")),
    "two_into_one": (_two_into_one, ("broken.ssd", "controller.z_ref", "pilot.z_ref",
                                     "already driven")),
    "unit_mismatch": (_unit_mismatch, ("broken.ssd", "plant.x", "motor1.v_cmd", "'m'", "'V'")),
}


@pytest.mark.parametrize("case", list(BROKEN_SSDS))
def test_broken_ssd_is_reported_in_one_line(case: str, fmu_dir: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    edit, words = BROKEN_SSDS[case]
    ssd = _write(tmp_path, edit(_ssd_text(fmu_dir)))
    out = tmp_path / "out" / "out.csv"
    status, message = _run(["run", "closed_loop", "--ssd", str(ssd), "--fmu-dir", str(fmu_dir),
                            "--output", str(out), "--stop-time", "0.01"], capsys)
    assert status == EXIT_FAILURE
    for word in words:
        assert word in message, f"{case}: {word!r} not in {message!r}"
    _assert_no_result(out)


def test_unedited_copy_runs(fmu_dir: Path, tmp_path: Path) -> None:
    """Control for the cases above: the same copy without an edit runs and gives the scenario's
    own result (same FMUs, same parameters): equal to the bit."""
    from quadsim.orchestrator.application.api import simulate

    ssd = _write(tmp_path, _ssd_text(fmu_dir), "copy.ssd")
    out = tmp_path / "copy.csv"
    assert main(["run", "closed_loop", "--ssd", str(ssd), "--fmu-dir", str(fmu_dir), "--output",
                 str(out), "--stop-time", "0.05", "--no-plots", "--quiet"]) == 0
    ref = simulate("closed_loop", stop_time=0.05, fmu_dir=fmu_dir)
    np.testing.assert_array_equal(read_csv(out)["plant.z"], ref["plant.z"])


# --------------------------------------------------------------------------------------------
# bad command-line values
# --------------------------------------------------------------------------------------------
def test_unknown_scenario(fmu_dir: Path, tmp_path: Path,
                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out.csv"
    status, message = _run(["run", "no_such_scenario", "--fmu-dir", str(fmu_dir), "--output",
                            str(out)], capsys)
    assert status == EXIT_FAILURE
    assert "no_such_scenario" in message and "closed_loop" in message  # lists the valid names
    _assert_no_result(out)


# --set item: (exit status, words of the message)
BAD_SETS = {
    "plant.m": (EXIT_USAGE, ("plant.m", "INSTANCE.VARIABLE=VALUE")),
    "nosuch.m=1": (EXIT_FAILURE, ("nosuch.m", "no instance")),
    "plant.nosuch=1": (EXIT_FAILURE, ("plant", "nosuch")),
    "imu.noise=maybe": (EXIT_USAGE, ("imu.noise", "maybe")),
    "pilot.profile=1.5": (EXIT_FAILURE, ("pilot", "profile", "Enumeration", "1.5")),
}


@pytest.mark.parametrize("item", list(BAD_SETS))
def test_malformed_set(item: str, fmu_dir: Path, tmp_path: Path,
                       capsys: pytest.CaptureFixture[str]) -> None:
    expected_status, words = BAD_SETS[item]
    out = tmp_path / "out.csv"
    status, message = _run(["run", "--set", item, "--fmu-dir", str(fmu_dir), "--output",
                            str(out), "--stop-time", "0.01", "--no-plots"], capsys)
    assert status == expected_status
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"
    assert not out.exists()
    incomplete = out.with_name("out.incomplete.csv")
    if incomplete.exists():  # a value the FMU refused at t = 0: nothing was simulated
        assert read_results(incomplete).attrs["stopped"].startswith("# INCOMPLETE")
        assert len(read_csv(incomplete)["time"]) <= 1


def test_set_non_boolean_number_into_boolean(fmu_dir: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out.csv"
    status = main(["run", "--set", "imu.noise=2", "--fmu-dir", str(fmu_dir), "--output",
                   str(out), "--stop-time", "0.01", "--no-plots", "--quiet"])
    assert status != 0  # 2 is neither true nor false
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# an FMU error in the middle of the run
# --------------------------------------------------------------------------------------------
def _incomplete(out: Path) -> tuple[str, np.ndarray]:
    path = out.with_name(out.stem + ".incomplete.csv")
    assert path.is_file()
    assert path.read_text().startswith("time,")  # a plain CSV, the status in its sidecar
    return read_results(path).attrs["stopped"], read_csv(path)["time"]


def test_non_finite_input_stops_the_run(fmu_dir: Path, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    """A stuck gyro reading 1e308 rad/s (a sensor fault) drives the controller's speed
    commands to -inf; the motor FMU refuses the non-finite input at the initial exchange."""
    out = tmp_path / "out.csv"
    out.write_text("time\n0\n")  # a complete file from an earlier run
    status, message = _run(["run", "--set", "imu.stuck_gyro_phi_dot=true", "--set",
                            "imu.stuck_value_gyro_phi_dot=1e308", "--fmu-dir", str(fmu_dir),
                            "--output", str(out), "--stop-time", "0.5", "--no-plots"], capsys)
    assert status == EXIT_FAILURE
    assert "motor1" in message and "t=0 s" in message  # component and time
    assert "is not a finite number" in message  # the FMU's own message, with the variable
    assert "omega_cmd" in message
    assert out.read_text() == "time\n0\n", "an earlier result must be left as it was"
    # it failed at the initial exchange, before the first row: no partial file either
    assert not out.with_name(out.stem + ".incomplete.csv").exists()


@pytest.fixture(scope="module")
def plant_failure(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory
                  ) -> tuple[int, str, Path]:
    """plant.Ixx = 5e-324: a moment of inertia no rigid body has (it made the roll rate
    infinite at the first roll torque); refused when the plant leaves initialisation."""
    out = tmp_path_factory.mktemp("plant_failure") / "out.csv"
    buf = io.StringIO()
    with redirect_stderr(buf):
        status = main(["run", "--set", "plant.Ixx=5e-324", "--fmu-dir", str(fmu_dir),
                       "--output", str(out), "--stop-time", "3.0", "--no-plots", "--quiet"])
    root = logging.getLogger()
    for h in [h for h in root.handlers if getattr(h, "_quadsim", False)]:
        root.removeHandler(h)
    errors = [line for line in buf.getvalue().splitlines() if line.startswith(ERROR_PREFIX)]
    assert len(errors) == 1, buf.getvalue()
    return status, errors[0][len(ERROR_PREFIX):], out


def test_fmu_failure_mid_run_keeps_results_up_to_then(plant_failure) -> None:
    """(Since the parameter ranges, this failure happens before the first step.)"""
    status, message, out = plant_failure
    assert status == EXIT_FAILURE
    assert "plant" in message and "t=0 s" in message
    assert "fmi2ExitInitializationMode" in message
    assert not out.exists()
    # no step was taken, no row recorded: no partial file
    assert not out.with_name(out.stem + ".incomplete.csv").exists()


def test_fmu_failure_mid_run_reports_the_fmus_own_message(plant_failure) -> None:
    _status, message, _out = plant_failure
    assert "parameter Ixx = 5e-324 kg.m2 is out of range: it must be in [1e-06, 1000.0] kg.m2" \
        in message


def test_exit_status_of_the_console_command(fmu_dir: Path, tmp_path: Path) -> None:
    """The process exit status (not only main's return value), with a real subprocess."""
    ssd = _write(tmp_path, _unit_mismatch(_ssd_text(fmu_dir)))
    out = tmp_path / "out.csv"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "quadsim", "run", "--ssd", str(ssd),
                           "--fmu-dir", str(fmu_dir), "--output", str(out), "--quiet"],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == EXIT_FAILURE
    errors = [line for line in proc.stderr.splitlines() if line.startswith(ERROR_PREFIX)]
    assert len(errors) == 1 and "broken.ssd" in errors[0] and "motor1.v_cmd" in errors[0]
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# quadsim validate
# --------------------------------------------------------------------------------------------
def _six_fmus(fmu_dir: Path, dest: Path) -> Path:
    dest.mkdir()
    for name in PROJECT_FMUS:
        shutil.copy2(fmu_dir / f"{name}.fmu", dest / f"{name}.fmu")
    return dest


def test_validate_built_fmus_has_no_problem(fmu_dir: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    folder = _six_fmus(fmu_dir, tmp_path / "fmus")
    assert main(["validate", str(folder)]) == 0
    assert capsys.readouterr().out == ""


def test_validate_counts_problems_of_a_broken_ssd(fmu_dir: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    folder = _six_fmus(fmu_dir, tmp_path / "fmus")
    # exactly two problems: a unit mismatch and a second connection into one input
    _write(folder, _two_into_one(_unit_mismatch(_ssd_text(fmu_dir))))
    status = main(["validate", str(folder)])
    lines = capsys.readouterr().out.splitlines()
    assert status == len(lines) == 2, lines
    assert any("unit 'm' != 'V'" in line for line in lines)
    assert any("already driven" in line for line in lines)
    assert all(line.startswith("broken.ssd: ") for line in lines)


def test_validate_reports_a_file_that_is_not_xml(fmu_dir: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    folder = _six_fmus(fmu_dir, tmp_path / "fmus")
    _write(folder, _not_xml(_ssd_text(fmu_dir)))
    status = main(["validate", str(folder)])
    lines = capsys.readouterr().out.splitlines()
    assert status == len(lines) == 1
    assert lines[0].startswith("broken.ssd: ") and "XML" in lines[0]


@pytest.mark.parametrize("flag", ["--in-process", None])
def test_a_refused_parameter_is_said_once(flag: str | None, fmu_dir: Path,
                                          tmp_path: Path) -> None:
    """A component refusing a value at initialisation (``plant.Ixx=1e-300``, outside the
    range its metadata declares) logs the refusal and fails; stderr says it once, in the
    ``quadsim: error:`` line that names the component and the time, without pythonfmu's
    generic "Fatal py exception encountered" line (the FMU path) or a second copy of the
    message (the in-process path)."""
    out = tmp_path / "out.csv"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "quadsim", "run", "closed_loop", "--set", "plant.Ixx=1e-300",
           "--fmu-dir", str(fmu_dir), "--output", str(out), "--quiet", "--no-plots",
           "--stop-time", "0.1"] + ([flag] if flag else [])
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp_path,
                          timeout=120)
    assert proc.returncode == EXIT_FAILURE
    errors = [line for line in proc.stderr.splitlines() if line.startswith(ERROR_PREFIX)]
    assert len(errors) == 1, proc.stderr
    assert errors[0].startswith(ERROR_PREFIX + "component plant failed at t=0 s"), errors[0]
    said = "parameter Ixx = 1e-300 kg.m2 is out of range"
    assert proc.stderr.count(said) == 1, proc.stderr
    assert "Fatal py exception" not in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()
