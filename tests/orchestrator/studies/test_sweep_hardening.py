"""The sweep package's guarantees: a lazy expansion, the spec and one run's set-up checked before
any worker starts, the step left to the system, usage errors for impossible counts, and Ctrl-C
that keeps the table and exits 130.

The engine is driven by a first-order analytic run function (altitude z = -(1 - exp(-t/tau)) to
z_ref = -1 m, rise time tau*ln 9) where a number is asserted; the CLI cases run the real
in-process closed loop.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from quadsim.orchestrator.base import defaults
from quadsim.orchestrator.cli import main
from quadsim.orchestrator.studies import sweep
from quadsim.orchestrator.studies.sweep import execute as sweep_execute

DT = 1e-3            # s, sample period of the analytic records
STOP = 2.0           # s
HUGE = 100_000_000   # the grid: linspace = [2, 10, 100000000]
MEMORY_BOUND = 1 << 20  # bytes: what parsing, counting and computing a few runs may allocate
                        # (10^8 floats alone would be 800 MB; a SeedSequence per run, GBs)


def first_order_run(scenario: str, overrides: dict, stop_time: float,
                    in_process: bool) -> np.ndarray:
    """Altitude step response with time constant ``plant.tau`` (s); records every column
    :func:`quadsim.orchestrator.studies.metrics.flight_metrics` reads for the altitude loop."""
    tau = float(overrides["plant.tau"])
    t = np.arange(0.0, stop_time + DT / 2, DT)
    arr = np.zeros(t.size, dtype=[(c, "f8") for c in ("time", "plant.z", "pilot.z_ref",
                                                       "plant.phi", "plant.theta")])
    arr["time"] = t
    arr["plant.z"] = -(1 - np.exp(-t / tau))
    arr["pilot.z_ref"] = -1.0
    return arr


def interrupting_run(scenario: str, overrides: dict, stop_time: float,
                     in_process: bool) -> np.ndarray:
    """:func:`first_order_run`, except that the run with ``plant.tau == 0.3`` sends SIGINT (or
    ``test.signal``) to the client process (``test.client_pid``) the first time it runs (marker
    file ``test.marker``), as a Ctrl-C in the middle of a sweep would."""
    marker = Path(overrides["test.marker"])
    if overrides["plant.tau"] == 0.3 and not marker.exists():
        marker.write_text("sent")
        os.kill(int(overrides["test.client_pid"]),
                int(overrides.get("test.signal", signal.SIGINT)))
    return first_order_run(scenario, overrides, stop_time, in_process)


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _huge_spec(start: float = 2, stop: float = 10) -> dict:
    return {"name": "huge", "scenario": "analytic", "stop_time": STOP,
            "parameters": {"plant.tau": {"linspace": [start, stop, HUGE]},
                           "plant.k": [1.0, 2.0]},
            "windows": {"altitude": [0.0, STOP]}, "metrics": ["altitude_rise_time"]}


# ---- lazy expansion ------------------------------------------------------------------------
def test_huge_grid_is_counted_not_allocated():
    tracemalloc.start()
    try:
        spec = sweep.parse_spec(_huge_spec())
        runs = sweep.expand(spec)
        n = len(runs)
        last = runs[n - 1]
        head = [r for _, r in zip(range(3), runs)]
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert spec.n_runs == n == 2 * HUGE
    assert peak < MEMORY_BOUND, peak
    # last axis fastest: run 2k+j is tau_k with plant.k = [1, 2][j]; linspace ends exactly at
    # its bounds, and its values are numpy.linspace's bit for bit (checked below on 10^4 points)
    assert [(r.index, r.values["plant.tau"], r.values["plant.k"]) for r in head] == [
        (0, 2.0, 1.0), (1, 2.0, 2.0), (2, 2.0 + 8.0 / (HUGE - 1), 1.0)]
    assert (last.index, last.values["plant.tau"], last.values["plant.k"]) == (n - 1, 10.0, 2.0)
    # run i's seed is SeedSequence(seed).spawn(N)[i] without the other N - 1
    child = np.random.SeedSequence(0).spawn(3)[2]
    assert head[2].seed == int(child.generate_state(1, np.uint32)[0]) % 2**sweep.SEED_BITS


@pytest.mark.parametrize("start, stop, num", [(2.0, 10.0, 10_001), (0.0, 1.0, 5), (-3.5, 7.25, 7),
                                              (1.0, 1.0, 4), (3.0, 5.0, 1), (5.0, -5.0, 1_000)])
def test_linspace_axis_equals_numpy(start, stop, num):
    axis = sweep.Linspace(start, stop, num)
    assert len(axis) == num
    assert list(axis) == np.linspace(start, stop, num).tolist()  # exact: the same IEEE operations


@pytest.mark.cluster
def test_max_runs_applies_before_the_expansion(client, tmp_path):
    spec = sweep.parse_spec(_huge_spec(0.1, 0.5))  # tau <= 0.5 s: the rise ends before STOP
    first = sweep.run_sweep(spec, tmp_path, client=client, run_fn=first_order_run, max_runs=3,
                            plot=False)
    assert (first.n_total, first.n_executed, first.n_skipped) == (2 * HUGE, 3, 0)
    assert list(first.table["run_index"]) == [0, 1, 2]
    # rise time of the first-order response: tau ln 9 (1 ms interpolation error < 1e-5 s)
    np.testing.assert_allclose(first.table["altitude_rise_time"],
                               first.table["plant.tau"] * math.log(9), atol=1e-5)
    again = sweep.run_sweep(spec, tmp_path, client=client, run_fn=first_order_run, max_runs=2,
                            plot=False)
    assert (again.n_executed, again.n_skipped) == (2, 3)
    assert list(again.table["run_index"]) == [0, 1, 2, 3, 4]
    assert sweep.run_sweep(spec, tmp_path, client=client, run_fn=first_order_run, max_runs=0,
                           plot=False).n_executed == 0


@pytest.mark.cluster
def test_repeated_values_run_once(client, tmp_path):
    spec = sweep.parse_spec({"scenario": "analytic", "stop_time": STOP, "n_samples": 3,
                             "parameters": {"plant.tau": [0.5, 0.5, 1.0]}})
    res = sweep.run_sweep(spec, tmp_path, client=client, run_fn=first_order_run, plot=False)
    # 9 runs expanded, 2 distinct: the 7 repeats of tau = 0.5 and tau = 1.0 are skipped
    assert (res.n_total, res.n_executed) == (9, 2)
    assert sorted(res.table["plant.tau"]) == [0.5, 1.0]


# ---- the spec, checked when parsed -----------------------------------------------------------
@pytest.mark.parametrize("key, value, needle", [
    ("stop_time", -1.0, "stop_time"), ("stop_time", 0.0, "stop_time"),
    ("stop_time", math.inf, "stop_time"), ("stop_time", math.nan, "stop_time"),
    ("stop_time", "10", "stop_time"), ("step_size", 0.0, "step_size"),
    ("step_size", -1e-3, "step_size"), ("step_size", math.inf, "step_size"),
    ("step_size", math.nan, "step_size"), ("step_size", True, "step_size"),
    ("step_size", 20.0, "longer than stop_time"), ("algorithm", "rk4", "algorithm"),
    ("in_process", "false", "in_process"), ("n_samples", 0, "n_samples"),
    ("windows", {"altitude": ["a", 1.0]}, "windows.altitude"),
])
def test_bad_numbers_are_spec_errors(key, value, needle):
    data = {"stop_time": 10.0, "parameters": {"plant.m": [0.03]}, key: value}
    with pytest.raises(sweep.SpecError, match=needle):
        sweep.parse_spec(data, source="study.toml")


@pytest.mark.parametrize("table, needle", [
    ({"linspace": [0.0, 1.0, 0]}, "n must be >= 1"),
    ({"linspace": [0.0, math.inf, 3]}, "not a finite number"),
    ([1.0, math.nan], "not a finite number"),
    ({"dist": "normal", "std": math.inf}, "not a finite number"),
])
def test_bad_parameter_tables_are_spec_errors(table, needle):
    with pytest.raises(sweep.SpecError, match=needle):
        sweep.parse_spec({"parameters": {"plant.m": table}}, source="study.toml")


def test_step_and_algorithm_defaults_come_from_defaults(monkeypatch):
    spec = sweep.parse_spec({"parameters": {"plant.m": [0.03]}})
    assert spec.step_size is None and spec.algorithm == defaults.ALGORITHM
    seen = {}

    def fake_simulate(scenario, **kwargs):
        seen.update(kwargs)
        return np.zeros(0)

    import quadsim.orchestrator.application.api as api
    monkeypatch.setattr(api, "simulate", fake_simulate)
    sweep.SimulateRun()("closed_loop", {"plant.m": 0.03}, 1.0, True)
    # None: the system's own step (the SSD's baseStepSize), else defaults.STEP_SIZE
    assert seen["step_size"] is None and seen["algorithm"] == defaults.ALGORITHM
    assert sweep.SimulateRun(2e-3, "jacobi").step_size == 2e-3


@pytest.mark.native
def test_sweep_step_is_the_systems(tmp_path):
    """With no step in the spec, a run steps at the system's baseStepSize (1 ms in the
    project's SSDs): the recorded time axis is k * 1 ms exactly up to rounding of t0 + k h."""
    from quadsim.orchestrator.application.assemble import scenario
    from quadsim.orchestrator.ssp import read_ssd
    from quadsim.ssp import SSP_DIR

    h = read_ssd(SSP_DIR / f"{scenario('closed_loop').system}.ssd").step_size
    assert h is not None
    out = sweep.SimulateRun()("closed_loop", {}, 0.01, True)
    np.testing.assert_allclose(np.diff(out["time"]), h, rtol=1e-9)


# ---- one run's set-up, checked before any worker ----------------------------------------------
@pytest.mark.parametrize("changes, needle", [
    ({"scenario": "no_such_scenario"}, "unknown scenario"),
    ({"parameters": {"plnt.m": [0.03]}}, "names no instance"),
    ({"parameters": {"plant.mass": [0.03]}}, "has no variable 'mass'"),
    ({"parameters": {"plant.z": [1.0]}}, "cannot be set"),
])
def test_setup_errors_before_any_worker(monkeypatch, tmp_path, changes, needle):
    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started for a spec that cannot run")

    monkeypatch.setattr(sweep_execute, "make_client", no_cluster)
    data = {"scenario": "closed_loop", "stop_time": 1.0,
            "parameters": {"controller.Kp_z": [4.0, 5.0]}, **changes}
    spec = sweep.parse_spec(data, source="study.toml")
    with pytest.raises(sweep.SpecError, match=needle) as err:
        sweep.run_sweep(spec, tmp_path / "out", plot=False)
    assert str(err.value).startswith("study.toml: ")
    assert not (tmp_path / "out").exists()


def _spec_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "study.toml"
    path.write_text(body)
    return path


def test_cli_bad_spec_exits_2_with_one_line(tmp_path, capfd):
    path = _spec_file(tmp_path, 'scenario = "closed_loop"\nstop_time = 1.0\n'
                                '[parameters]\n"plant.mass" = [0.03, 0.04]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    problems = [line for line in err if not line.startswith("INFO ")]
    assert len(problems) == 1 and "plant.mass" in problems[0] and str(path) in problems[0]
    assert "Traceback" not in "\n".join(err)
    assert not (tmp_path / "out").exists()  # checked before the folder, the cluster, any run


@pytest.mark.parametrize("option, value", [("--workers", "0"), ("--workers", "-2"),
                                           ("--max-runs", "-1"), ("--progress-every", "0")])
def test_cli_impossible_counts_are_usage_errors(tmp_path, capfd, option, value):
    path = _spec_file(tmp_path, 'scenario = "closed_loop"\nstop_time = 0.01\n'
                                '[parameters]\n"controller.Kp_z" = [4.0]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), option, value]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and option in err[0] and value in err[0], err
    assert not out.exists()


def test_api_impossible_counts(tmp_path):
    spec = sweep.parse_spec({"parameters": {"plant.tau": [1.0]}})
    for kwargs in ({"n_workers": 0}, {"max_runs": -1}, {"progress_every": 0}):
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            sweep.run_sweep(spec, tmp_path, run_fn=first_order_run, **kwargs)


# ---- Ctrl-C ------------------------------------------------------------------------------
INTERRUPT_TAUS = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]


def _interrupt_spec(marker: Path, signum: int = signal.SIGINT) -> sweep.SweepSpec:
    return sweep.parse_spec({
        "name": "interrupted", "scenario": "analytic", "stop_time": STOP,
        "parameters": {"plant.tau": INTERRUPT_TAUS, "test.client_pid": os.getpid(),
                       "test.marker": str(marker), "test.signal": int(signum)},
        "windows": {"altitude": [0.0, STOP]}, "metrics": ["altitude_rise_time", "altitude_iae"]})


@pytest.mark.cluster
@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupt_keeps_the_table_and_resumes(client, tmp_path, signum, status):
    """From Python (no ``quadsim`` handlers installed: SIGTERM would otherwise kill the
    process), both signals stop the sweep with SweepInterrupted naming the signal."""
    marker = tmp_path / "sent"
    spec = _interrupt_spec(marker, signum)
    out = tmp_path / "out"
    with pytest.raises(sweep.SweepInterrupted) as stop:
        sweep.run_sweep(spec, out, client=client, run_fn=interrupting_run, plot=False)
    assert marker.exists()
    assert (stop.value.signal_name, stop.value.exit_status) == (signal.Signals(signum).name,
                                                                status)
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # the handlers put back
    kept = sweep.read_table(out)
    assert stop.value.n_rows == len(kept) < len(INTERRUPT_TAUS) and stop.value.n_total == 6
    assert (kept["error"] == "").all()
    # a rerun runs exactly the missing runs, and the table equals an uninterrupted sweep's
    rest = sweep.run_sweep(spec, out, client=client, run_fn=interrupting_run, plot=False)
    assert (rest.n_skipped, rest.n_executed) == (len(kept), len(INTERRUPT_TAUS) - len(kept))
    whole = sweep.run_sweep(spec, tmp_path / "whole", client=client, run_fn=interrupting_run,
                            plot=False)
    assert list(rest.table["run_id"]) == list(whole.table["run_id"])
    np.testing.assert_array_equal(rest.table["altitude_iae"], whole.table["altitude_iae"])
    assert not list(out.glob(".*.partial"))  # no temporary file left behind (atomic_write's)


def test_a_signal_outside_the_wait_is_held_to_the_next_safe_point():
    """While the client is not waiting for a result (submitting, writing the table), a signal
    is only recorded; the loop's next check raises it. While waiting, it is raised at once."""
    from quadsim.orchestrator.base.interrupts import Terminated

    with sweep_execute._SafePoints() as stop:
        signal.raise_signal(signal.SIGTERM)  # its handler has run when this returns
        assert stop.pending == signal.SIGTERM  # not raised here
        with pytest.raises(Terminated):
            stop.check()

    class Waiting:
        def __next__(self):
            signal.raise_signal(signal.SIGINT)
            raise AssertionError("the signal was not raised while waiting")

    with sweep_execute._SafePoints() as stop:
        with pytest.raises(KeyboardInterrupt):
            stop.next(Waiting())
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


def _live_processes(pgid: int) -> list[int]:
    """Processes of group ``pgid`` that are not zombies (Linux /proc)."""
    alive = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat.rpartition(")")[2].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(entry.name))
    return alive


def _signal_a_cli_sweep(tmp_path: Path, signum: int, stop_time: float
                        ) -> tuple[subprocess.CompletedProcess, list[str], Path, Path]:
    """Start ``quadsim sweep`` (four in-process closed-loop runs of ``stop_time``, one worker,
    its own session and TMPDIR), wait until the table holds the first run, send ``signum`` to
    the whole process group (workers included, as a terminal's Ctrl-C or a service manager's
    stop does) and wait for it to end; -> (the finished process, its command, the output
    folder, its TMPDIR). Only the generous timeouts are times: the signal is sent when the file
    is there, whenever that is."""
    path = _spec_file(tmp_path, f'name = "stopped"\nscenario = "closed_loop"\n'
                                f'stop_time = {stop_time}\npath = "in-process"\n'
                                '[parameters]\n"controller.Kp_z" = [4.0, 5.0, 6.0, 7.0]\n')
    out = tmp_path / "out"
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    cmd = [sys.executable, "-m", "quadsim", "sweep", str(path), "--out", str(out),
           "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, cwd=tmp_path, env=env)
    try:
        # the table appears when the first run is gathered; three runs are left
        deadline = time.monotonic() + 300.0
        while (not (out / sweep.TABLE_CSV).exists() and proc.poll() is None
               and time.monotonic() < deadline):
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        os.killpg(proc.pid, signum)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    # the client has exited; a worker of the closed cluster may still be on its way out (the
    # nanny kills it within its own timeout, about 5 s measured): none may outlive 30 s
    deadline = time.monotonic() + 30.0
    while _live_processes(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _live_processes(proc.pid) == []
    done = subprocess.CompletedProcess(cmd, proc.returncode, "", err)
    return done, cmd, out, tmp


def _one_line(err: str) -> str:
    """The one line of stderr that is not progress (INFO), checked to be the only one."""
    assert "Traceback" not in err and "distributed" not in err, err
    others = [line for line in err.strip().splitlines() if not line.startswith("INFO ")]
    assert len(others) == 1, err
    return others[0]


@pytest.mark.integration
@pytest.mark.cluster
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads process groups from /proc")
def test_ctrl_c_on_the_cli(tmp_path):
    """Ctrl-C in a terminal (SIGINT to the whole process group, workers included) while the
    second of four runs is going: one line, exit 130, the finished run kept, no process and no
    temporary folder left, and the same command resumes."""
    # in-process runs (several seconds each: the compiled path would finish before the signal)
    res, cmd, out, tmp = _signal_a_cli_sweep(tmp_path, signal.SIGINT, 20.0)
    assert res.returncode == 130, res.stderr
    line = _one_line(res.stderr)
    assert "interrupted by SIGINT" in line and "resume" in line, line
    kept = sweep.read_table(out)
    assert 1 <= len(kept) < 4 and (kept["error"] == "").all()
    assert list(tmp.iterdir()) == [] and not list(out.glob(".*.partial"))
    # the same command resumes: the kept runs are found (--max-runs 0: checked, none run)
    res = subprocess.run([*cmd, "--max-runs", "0"], capture_output=True, text=True, cwd=tmp_path,
                         check=False)
    assert res.returncode == 0, res.stderr
    assert f"{len(kept)} already done" in res.stderr


@pytest.mark.integration
@pytest.mark.cluster
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads process groups from /proc")
def test_sigterm_on_the_cli(client, tmp_path):
    """SIGTERM to the process group (what a service manager's stop or ``kill -TERM -PGID``
    sends) while the second of four runs is going: handled as Ctrl-C is, with its own status.
    One line naming the signal and the runs finished, exit 143, the finished runs' table kept
    whole (both files complete, no temporary file beside them), every worker gone, the sweep's
    TMPDIR empty (the cluster's scratch folder removed); the same command then runs exactly the
    missing runs, and its table's metrics equal those of an uninterrupted sweep of the same
    spec, bit for bit (an in-process run is deterministic: nothing in it depends on the worker
    or the order of the runs)."""
    res, cmd, out, tmp = _signal_a_cli_sweep(tmp_path, signal.SIGTERM, 10.0)
    assert res.returncode == 143, res.stderr
    line = _one_line(res.stderr)
    m = re.fullmatch(r"quadsim: sweep stopped interrupted by SIGTERM: (\d)/4 runs finished, "
                     rf"table in {re.escape(str(out))}; run it again to resume", line)
    assert m, line
    kept = sweep.read_table(out)  # the Parquet file
    assert len(kept) == int(m[1]) and 1 <= len(kept) < 4 and (kept["error"] == "").all()
    csv = pd.read_csv(out / sweep.TABLE_CSV, dtype={"run_id": str})
    assert list(csv["run_id"]) == list(kept["run_id"])  # both files: the same runs
    assert list(tmp.iterdir()) == [], "temporary folders left behind"
    assert sorted(p.name for p in out.iterdir()) == [sweep.TABLE_CSV, sweep.TABLE_PARQUET]
    # the same command resumes and completes
    env = {**os.environ, "TMPDIR": str(tmp)}
    again = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, env=env,
                           timeout=600, check=False)
    assert again.returncode == 0, again.stderr
    assert f"4 runs, {len(kept)} already done, {4 - len(kept)} to run now" in again.stderr
    assert list(tmp.iterdir()) == []
    resumed = sweep.read_table(out)
    spec = sweep.load_spec(tmp_path / "study.toml")
    whole = sweep.run_sweep(spec, tmp_path / "whole", client=client, plot=False).table
    assert list(resumed["run_id"]) == list(whole["run_id"]) and len(whole) == 4
    assert (resumed["error"] == "").all() and (whole["error"] == "").all()
    metrics = spec.metric_columns()
    pd.testing.assert_frame_equal(resumed[metrics], whole[metrics], check_exact=True)
    # the kept rows were not rerun: their wall times and workers are the first command's
    first = resumed.set_index("run_id").loc[list(kept["run_id"])]
    np.testing.assert_array_equal(first["wall_time"], kept["wall_time"])
