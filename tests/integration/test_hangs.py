"""Runs and calls that used to hang until SIGKILL: a step of 1e9 inner samples (the battery's
and the controller's 1 ms samples inside a step of 1e6 s), ``fmi2DoStep(c, 0, 1e300)``, and a
long compiled run that ignored SIGTERM inside its C call. Each case runs in a subprocess with
a time limit of its own, so a regression fails here instead of hanging the test run.

The bound is ``components.base.MAX_INNER_STEPS`` (1e6 inner sub-steps or samples a step);
the words are ``components.base.STEP_REFUSAL``, which the C twins get from their generated
data headers.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from quadsim.components.base import MAX_INNER_STEPS
from quadsim.orchestrator.cosim.results import INCOMPLETE_MARK

from pty_runs import run_on_a_terminal

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
#: what a refused step of the project's 1 ms components says after its size
AT_1MS = ("inner sub-steps or samples of 0.001 s, more than the 1000000 one step may take: "
          "the largest step that fits is 1000 s")


def _quadsim(args: list[str], cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadsim", *args], cwd=cwd, env=ENV,
                          stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=timeout, check=False)


def _native_dir(native_fmus) -> Path:
    return next(iter(native_fmus.values()))[0].parent


# --------------------------------------------------------------------------------------------
# refused before the run
# --------------------------------------------------------------------------------------------
@pytest.mark.native
@pytest.mark.parametrize(("flavour", "step", "stop", "size"), [
    ("--compiled", "1e6", "1e7", "a step of 1e+06 s needs 1e+09"),
    ("--native", "1e8", "1e8", "a step of 1e+08 s needs 1e+11"),
])
def test_a_step_of_too_many_inner_samples_is_refused_before_the_run(
        flavour: str, step: str, stop: str, size: str, native_fmus, tmp_path: Path) -> None:
    """Both passed the horizon checks (10 and 1 macro steps) and then ran forever. The first
    component in the system's order whose step does not fit is named (the controller: 1 ms
    samples and sub-steps), with the bound and the largest step that fits."""
    fmus = ["--fmu-dir", str(_native_dir(native_fmus))] if flavour == "--native" else []
    out = tmp_path / "x.csv"
    t = time.monotonic()
    proc = _quadsim(["run", "closed_loop", flavour, *fmus, "--step-size", step, "--stop-time",
                     stop, "--output", str(out), "--no-plots", "--quiet"], tmp_path, 120)
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == (
        f"quadsim: error: quadcopter.ssd (scenario closed_loop): component controller "
        f"(Controller): {size} {AT_1MS}; shorten the step (--step-size)")
    assert time.monotonic() - t < 60  # refused up front (the run itself would never end)
    assert not out.exists() and not list(tmp_path.glob(".*partial*"))


@pytest.mark.native
def test_the_largest_step_that_fits_is_accepted(tmp_path: Path) -> None:
    """The bound refuses no step it says fits: at 50 s (the motor's 5e-5 s sub-steps times
    1e6) the compiled flight runs; at 50.05 s the motor is named."""
    ok = _quadsim(["run", "closed_loop", "--compiled", "--step-size", "50", "--stop-time",
                   "100", "--output", str(tmp_path / "ok.csv"), "--no-plots", "--quiet"],
                  tmp_path, 300)
    assert ok.returncode == 0, ok.stderr
    no = _quadsim(["run", "closed_loop", "--compiled", "--step-size", "50.05", "--stop-time",
                   "100.1", "--output", str(tmp_path / "no.csv"), "--no-plots", "--quiet"],
                  tmp_path, 120)
    assert no.returncode == 1
    assert "component motor1 (Motor): a step of 50.05 s needs 1.001e+06 inner sub-steps or " \
           "samples of 5e-05 s" in no.stderr, no.stderr
    assert MAX_INNER_STEPS == 1_000_000


# --------------------------------------------------------------------------------------------
# refused by the FMUs
# --------------------------------------------------------------------------------------------
HUGE_STEP = textwrap.dedent("""
    import sys, time
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    path = sys.argv[1]
    md = read_model_description(path)
    d = extract(path)
    v3 = md.fmiVersion.startswith("3")
    if v3:
        from fmpy.fmi3 import FMU3Slave as Slave
    else:
        from fmpy.fmi2 import FMU2Slave as Slave
    fmu = Slave(guid=md.guid, unzipDirectory=d, instanceName="big",
                modelIdentifier=md.coSimulation.modelIdentifier)
    fmu.instantiate(loggingOn=True)
    if v3:
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    t = time.monotonic()
    try:
        fmu.doStep(0.0, 1e300)
        print("STATUS ok")
    except FMICallException as exc:
        print("STATUS", exc.status)
    print("SECONDS", time.monotonic() - t, flush=True)
    fmu.doStep(0.0, 1e-3)  # still usable: a step that fits goes on from t = 0
    print("AFTER ok", flush=True)
    fmu.terminate()
    fmu.freeInstance()
""")


def _huge_step(fmu: Path, tmp_path: Path) -> str:
    proc = subprocess.run([sys.executable, "-c", HUGE_STEP, str(fmu)], cwd=tmp_path, env=ENV,
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


def _check_refused(out: str, name: str, status: int = 3) -> None:
    assert f"STATUS {status}" in out, out
    assert float(re.search(r"SECONDS (\S+)", out)[1]) < 1.0, out
    assert "AFTER ok" in out, out
    assert (f"a step of 1e+300 s needs 1e+303 inner sub-steps or samples of 0.001 s, more than "
            f"the 1000000 one step may take: the largest step that fits is 1000 s") in out, out
    assert "big: fmi" in out and "(t=0" in out, out  # the instance and the call named


@pytest.mark.native
@pytest.mark.parametrize("version", ["2", "3"])
@pytest.mark.parametrize("name", ["Battery", "Controller"])
def test_a_native_fmu_refuses_a_step_of_1e300(name: str, version: str, native_fmus,
                                              native3_fmus, tmp_path: Path) -> None:
    fmus = native_fmus if version == "2" else native3_fmus
    _check_refused(_huge_step(fmus[name][0], tmp_path), name)  # fmi2Error, fmi3Error: 3


@pytest.mark.parametrize("name", ["Battery", "Controller"])
def test_a_pythonfmu_fmu_refuses_a_step_of_1e300(name: str, fmu_dir: Path,
                                                 tmp_path: Path) -> None:
    """pythonfmu 0.7 maps ``do_step`` returning False to fmi2Discard (2) and any exception
    to fmi2Fatal (the instance then unusable): the refusal is the Discard, logged, with the
    instance still stepping after it."""
    _check_refused(_huge_step(fmu_dir / f"{name}.fmu", tmp_path), name, status=2)


# --------------------------------------------------------------------------------------------
# signals inside a long C call
# --------------------------------------------------------------------------------------------
def _signal_long_run(signals: list[int], args: list[str], folder: Path
                     ) -> tuple[int, float, str]:
    """Start a long ``quadsim run`` (stderr on a pseudo-terminal, for the progress line), send
    ``signals`` 1 s after its first progress line (inside the C kernel's call by then) and
    return (exit status, seconds from the last signal to the exit, stderr)."""
    def send(proc: subprocess.Popen) -> None:
        time.sleep(1.0)
        for s in signals:
            proc.send_signal(s)
            time.sleep(0.05)

    status, text, sent = run_on_a_terminal(
        [sys.executable, "-m", "quadsim", "run", "closed_loop", *args], ENV, folder, send)
    assert sent is not None, text
    return status, time.monotonic() - sent, text


LONG_RUNS = [  # (flavour options, signals, exit status)
    (["--compiled"], [signal.SIGTERM], 143),
    (["--compiled"], [signal.SIGINT, signal.SIGINT], 130),
    (["--native"], [signal.SIGTERM], 143),
]


@pytest.mark.native
@pytest.mark.parametrize(("flavour", "signals", "status"), LONG_RUNS)
def test_a_signal_ends_a_long_kernel_run_within_a_second(flavour: list[str], signals: list[int],
                                                         status: int, native_fmus,
                                                         tmp_path: Path) -> None:
    """1e8 macro steps run by the C kernel in chunks of 1e6 (several seconds each): before,
    the signal waited for the chunk's end; now the kernel stops before its next macro step,
    the partial rows are kept in ``flight.incomplete.csv`` and marked, nothing is left
    hidden. The second (SIGINT) case sends two Ctrl-C 50 ms apart."""
    fmus = ["--fmu-dir", str(_native_dir(native_fmus))] if flavour == ["--native"] else []
    out = tmp_path / "out" / "flight.csv"
    code, elapsed, err = _signal_long_run(
        signals, [*flavour, *fmus, "--stop-time", "1e5", "--record-every", "10000", "--output",
                  str(out), "--no-plots"], tmp_path)
    name = signal.Signals(signals[-1]).name
    assert code == status, err[-2000:]
    assert elapsed < 1.0, f"{elapsed:.2f} s from the signal to the exit"
    partial = out.parent / "flight.incomplete.csv"
    assert re.search(rf"quadsim: interrupted by {name} at t=[\d.e+-]+ s .*partial results up "
                     rf"to t=[\d.e+-]+ s in {re.escape(str(partial))}", err), err[-2000:]
    with open(partial) as fh:  # a plain CSV: the mark is in its name and its sidecar
        assert fh.readline().startswith("time,")
        assert len(fh.readlines()) >= 1  # the rows before the signal are kept
    mark = json.loads(partial.with_suffix(".json").read_text())["status"]["mark"]
    assert mark.startswith(INCOMPLETE_MARK) and f"interrupted by {name}" in mark
    assert sorted(p.name for p in out.parent.iterdir()) == ["flight.incomplete.csv",
                                                            "flight.incomplete.json"]
