"""Results files (issue 13 item 1, issue 11 "Broken 3" and SIGTERM during the final write).

CSV + JSON sidecar, Parquet and MAT written by the recorders the master feeds: read back with
their units (pyarrow and scipy.io.loadmat directly, and quadsim.read_results), metadata from
the run, unknown extensions refused, peak memory independent of the number of rows, and a
failed or interrupted run that never touches the earlier complete result.

The runs are in-process (no FMU build) and short; the values compared are exact (``==``): the
formats store float64 as float64 (CSV with 17 significant digits, which round-trip).
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import quadsim
from quadsim.orchestrator.cli import main
from quadsim.orchestrator.cosim import recorders as R
from quadsim.orchestrator.cosim.observers import RunInfo
from quadsim.orchestrator.cosim.results import Results

FORMATS = ("csv", "parquet", "mat")
#: closed-loop horizon of the in-process runs, s (2 s: the roll reference starts at 2 s)
GOOD_STOP = 2.5
#: a failure at 2 s: the IMU's roll gyro is stuck (at 0) from the start and its stuck value
#: jumps to 1e308 rad/s at 2 s; its complementary filter then turns NaN and the controller
#: refuses the input (an absurd parameter such as plant.Ixx = 5e-324 is refused before the run)
FAIL_OVERRIDES = {"imu.stuck_gyro_phi_dot": True}
FAIL_ACTIONS = [(2.0, "imu.stuck_value_gyro_phi_dot", 1e308)]
FAIL_AT = 2.0
STEP = 1e-3


def _sample(n: int = 6) -> Results:
    t = np.arange(n) * STEP
    rng = np.random.default_rng(13)
    return Results.from_columns(["plant.z", "motor1.omega"],
                                np.column_stack([t, rng.normal(size=n), rng.normal(size=n)]))


META = {"project_version": "test", "columns": {
    "plant.z": {"unit": "m", "description": "altitude, NED"},
    "motor1.omega": {"unit": "rad/s", "description": "rotor speed"}}}


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# --------------------------------------------------------------------------------------------
# each format read back with its units
# --------------------------------------------------------------------------------------------
def test_parquet_carries_units_in_the_file(tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    r = _sample()
    path = R.write_results(r, tmp_path / "run.parquet", META)
    table = pq.read_table(path)
    schema = table.schema
    assert schema.field("plant.z").metadata[b"unit"] == b"m"
    assert schema.field("motor1.omega").metadata[b"unit"] == b"rad/s"
    assert schema.field("time").metadata[b"unit"] == b"s"
    assert schema.field("plant.z").metadata[b"description"] == b"altitude, NED"
    meta = json.loads(pq.read_metadata(path).metadata[R.PARQUET_KEY])
    assert meta["project_version"] == "test"
    for name in r.names:
        assert np.array_equal(table.column(name).to_numpy(), r[name])
    df = quadsim.read_results(path)
    assert df.attrs["units"] == {"time": "s", "plant.z": "m", "motor1.omega": "rad/s"}
    assert df.attrs["complete"] is True
    assert list(df.columns) == list(r.names)
    assert _leftovers(tmp_path) == []


def test_mat_file_reads_in_scipy_with_one_struct_per_instance(tmp_path: Path) -> None:
    from scipy.io import loadmat

    r = _sample()
    path = R.write_results(r, tmp_path / "run.mat", META)
    mat = loadmat(str(path))  # MATLAB 5.0 format: what MATLAB's load reads
    assert mat["time"].shape == (len(r), 1)
    assert np.array_equal(mat["time"][:, 0], r["time"])
    assert np.array_equal(mat["plant"]["z"][0, 0][:, 0], r["plant.z"])
    assert np.array_equal(mat["motor1"]["omega"][0, 0][:, 0], r["motor1.omega"])
    units = mat["units"]
    assert str(units["plant"][0, 0]["z"][0, 0][0]) == "m"
    assert str(units["motor1"][0, 0]["omega"][0, 0][0]) == "rad/s"
    assert str(units["time"][0, 0][0]) == "s"
    assert str(mat["status"][0]) == "complete"
    meta = json.loads(str(mat["metadata"][0]))
    assert meta["mat_names"]["plant"]["z"] == "plant.z"  # struct -> field -> column
    df = quadsim.read_results(path)
    assert df.attrs["units"]["motor1.omega"] == "rad/s"
    assert np.array_equal(df["motor1.omega"].to_numpy(), r["motor1.omega"])


def test_mat_names_that_are_not_identifiers_are_mapped(tmp_path: Path) -> None:
    from scipy.io import loadmat

    t = np.arange(3) * STEP
    data = Results.from_columns(["fmu-1.der(x)", "time2.v", "units.a"],
                                np.column_stack([t, t + 1, t + 2, t + 3])).data
    path = R.write_results(data, tmp_path / "odd.mat")
    mat = loadmat(str(path))
    meta = json.loads(str(mat["metadata"][0]))
    assert meta["mat_names"]["fmu_1"]["der_x_"] == "fmu-1.der(x)"  # struct, field -> column
    assert meta["mat_names"]["units_2"]["a"] == "units.a"  # 'units' is the units struct
    back = quadsim.read_results(path)
    for name in data.dtype.names:
        assert np.array_equal(back[name].to_numpy(), data[name])


def test_string_columns_in_every_format(tmp_path: Path) -> None:
    t = np.arange(4) * STEP
    r = Results.from_columns(["c.n"], np.column_stack([t, t * 2])).with_strings(
        ["c.s"], [("a",), ("b,c",), ("",), ("\u00e9t\u00e9",)])
    for fmt in FORMATS:
        df = quadsim.read_results(R.write_results(r, tmp_path / f"s.{fmt}"))
        assert list(df["c.s"].fillna("")) == ["a", "b,c", "", "\u00e9t\u00e9"], fmt
        assert np.array_equal(df["c.n"].to_numpy(), t * 2), fmt


def _text(v: float) -> str:
    s = f"{float(v):.17g}"
    return s if any(c in s for c in ".en") else s + ".0"  # 0 -> 0.0 (nan, inf as they are)


def _csv_lines(r: Results) -> list[str]:
    """The CSV layout written out independently: the header of names, then each row's
    values with 17 significant digits (``%.17g``: float64 exactly; a whole number with
    ``.0``), comma separated."""
    return [",".join(r.names)] + [",".join(_text(v) for v in row) for row in r.data.tolist()]


def test_csv_is_the_documented_text_and_has_a_sidecar(tmp_path: Path) -> None:
    r = _sample(50)
    new = R.write_results(r, tmp_path / "new.csv", META)
    assert new.read_text() == "\n".join(_csv_lines(r)) + "\n"
    assert new.read_bytes().count(b"\r") == 0  # LF line ends on every platform
    side = json.loads((tmp_path / "new.json").read_text())
    assert side["columns"]["time"] == {"unit": "s", "description": "time"}
    assert side["columns"]["plant.z"] == {"unit": "m", "description": "altitude, NED"}
    assert side["columns"]["motor1.omega"]["unit"] == "rad/s"
    assert side["status"] == {"complete": True, "rows": 50, "end_time": 49 * STEP, "reason": ""}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["new.csv", "new.json"]


def test_incomplete_csv_is_marked_with_the_time_reached_and_keeps_the_good_one(
        tmp_path: Path) -> None:
    """Rows recorded every 10 steps; the run stops at 0.047 s, past its last row (0.04 s):
    the mark says where the run got to, the rows are those recorded, the earlier complete
    file and its sidecar are untouched; a later complete run removes the marked pair."""
    good = R.write_results(_sample(4), tmp_path / "run.csv", META)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    r = _sample(50)
    rows = r.data[::10]  # t = 0, 0.01, ..., 0.04 s
    rec = R.recorder_for(tmp_path / "run.csv", META)
    rec.start(RunInfo(("plant.z", "motor1.omega"), (), 0.0, STEP, 60, 10))
    for row in rows.tolist():
        rec.sample(row[0], np.array(row[1:]), ())
    rec.stopped(0.047)
    rec.finish(RuntimeError("plant: z is NaN\nat step 47"))
    partial = tmp_path / "run.incomplete.csv"
    assert rec.written == partial
    mark = f"{R.INCOMPLETE_MARK} stopped at t=0.047 : RuntimeError: plant: z is NaN at step 47"
    kept = Results(rows)
    assert partial.read_text() == "\n".join(_csv_lines(kept)) + "\n"  # no comment line
    side = json.loads((tmp_path / "run.incomplete.json").read_text())
    assert side["status"] == {"complete": False, "rows": 5, "end_time": 0.047,
                              "reason": "RuntimeError: plant: z is NaN at step 47",
                              "mark": mark}
    for name, data in before.items():  # the earlier complete result, byte for byte
        assert (tmp_path / name).read_bytes() == data, name
    assert R.is_incomplete(partial) and not R.is_incomplete(good)
    back = R.read_array(partial)
    for n in r.names:
        assert np.array_equal(back[n], rows[n]), n
    R.write_results(r, tmp_path / "run.csv", META)  # a later complete run
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.json"]


def test_run_stopped_before_its_first_row_leaves_nothing(tmp_path: Path) -> None:
    good = R.write_results(_sample(3), tmp_path / "run.csv", META)
    before = good.read_bytes()
    rec = R.recorder_for(good, META)
    rec.start(RunInfo(("plant.z", "motor1.omega"), (), 0.0, STEP, 10, 1))
    rec.stopped(0.0)
    rec.finish(KeyboardInterrupt())
    assert rec.written is None and good.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.json"]


# --------------------------------------------------------------------------------------------
# metadata of a real run
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray]:
    out = tmp_path_factory.mktemp("short") / "run.csv"
    data = quadsim.simulate("closed_loop", stop_time=0.05, in_process=True, output=out,
                            overrides={"controller.Kp_z": 4.0})
    return out, data


def test_csv_sidecar_holds_what_made_the_run(short_run) -> None:
    out, data = short_run
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["project_version"] == quadsim.__version__
    assert side["scenario"] == "closed_loop"
    assert side["system"] == "quadcopter.ssd"
    assert side["step_size"] == STEP and side["algorithm"] == "gauss-seidel"
    assert side["start_time"] == 0.0 and side["stop_time"] == 0.05
    assert side["parameters"]["controller.Kp_z"] == 4.0  # the override, as applied
    assert side["options"]["overrides"] == {"controller.Kp_z": 4.0}
    assert side["events"] == []  # closed_loop schedules no input
    cols = side["columns"]
    assert cols["time"]["unit"] == "s"
    assert cols["plant.z"]["unit"] == "m" and cols["motor1.omega"]["unit"] == "rad/s"
    assert cols["battery.v_batt"]["unit"] == "V"
    assert cols["plant.z"]["description"]  # from the model description
    assert set(cols) == set(data.dtype.names)
    fmus = side["fmus"]
    assert fmus["plant"]["model"] == "Plant" and fmus["motor3"]["model"] == "Motor"
    assert all(len(f["guid"]) >= 32 for f in fmus.values())
    assert side["status"]["complete"] is True
    assert side["status"]["rows"] == len(data) == 51
    df = quadsim.read_results(out)
    assert df.attrs["units"]["plant.z"] == "m"
    assert np.array_equal(df["plant.z"].to_numpy(), data["plant.z"])


def test_events_are_in_the_metadata(tmp_path: Path) -> None:
    out = tmp_path / "m.parquet"
    quadsim.simulate("motor_pi_loop", stop_time=0.01, in_process=True, output=out)
    meta = quadsim.read_results(out).attrs["metadata"]
    assert meta["events"], "motor_pi_loop schedules inputs"
    t, target, _value = meta["events"][0]
    assert isinstance(t, float) and target.startswith("motor.")


# --------------------------------------------------------------------------------------------
# unknown extensions
# --------------------------------------------------------------------------------------------
def test_unknown_extension_is_refused_before_running(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(R.ResultsFormatError, match=r"\.xlsx"):
        quadsim.simulate("closed_loop", stop_time=0.01, in_process=True,
                         output=tmp_path / "run.xlsx")
    status = main(["run", "--in-process", "--stop-time", "0.01", "--output",
                   str(tmp_path / "run.parquett"), "--no-plots", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2  # a usage error
    assert len(err) == 1 and ".parquett" in err[0] and ".mat" in err[0]
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------------
# streaming: memory does not grow with the rows
# --------------------------------------------------------------------------------------------
MEMORY_SCRIPT = textwrap.dedent("""
    import resource, sys, tracemalloc
    import numpy as np
    from quadsim.orchestrator.cosim import recorders as R
    from quadsim.orchestrator.cosim.observers import RunInfo

    fmt, n_rows, out, block = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
    cols = tuple(f"c.v{i}" for i in range(20))
    rec = R.recorder_for(out, {}, block_bytes=block)
    row = np.random.default_rng(1).normal(size=len(cols))
    warm = R.recorder_for(out + ".warm." + fmt, {})  # lazy imports before the baseline
    warm.start(RunInfo(cols, (), 0.0, 1e-3, 2, 1))
    for k in range(3):
        warm.sample(k * 1e-3, row, ())
    warm.finish(None)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    rec.start(RunInfo(cols, (), 0.0, 1e-3, n_rows - 1, 1))
    for k in range(n_rows):  # values that differ row to row (Parquet would compress repeats)
        rec.sample(k * 1e-3, row * (1.0 + k * 1e-9), ())
    rec.finish(None)
    peak = tracemalloc.get_traced_memory()[1]
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(peak, (after - before) * 1024)
""")
#: block of the memory test, bytes (the default is 1 MiB; smaller keeps the test short)
TEST_BLOCK = 64 << 10


def _memory(fmt: str, n_rows: int, folder: Path) -> tuple[int, int]:
    out = folder / f"m{n_rows}.{fmt}"
    done = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT, fmt, str(n_rows), str(out),
                           str(TEST_BLOCK)], capture_output=True, text=True, check=True)
    peak, rss = (int(x) for x in done.stdout.split())
    back = R.read_results(out)
    assert len(back) == n_rows and back["c.v19"].iloc[-1] != back["c.v19"].iloc[0]
    return peak, rss


@pytest.mark.integration
@pytest.mark.parametrize("fmt", FORMATS)
def test_peak_memory_does_not_grow_with_the_rows(fmt: str, tmp_path: Path) -> None:
    """21 float64 columns in blocks of 64 KiB: 3 000 rows are 0.5 MB of numbers, 24 000
    rows 4.0 MB. Streamed, the traced peak (Python and numpy allocations: the block, one slice
    of CSV text, one copy chunk of the MAT-file) does not depend on the run's length: the long
    run's may exceed the short one's by at most 10 % + 64 KiB, and stays below a quarter of
    the data; the resident set of the long run grows by less than a third of the extra
    3.5 MB (what holding the rows would add)."""
    small, large = 3_000, 24_000
    peak_s, rss_s = _memory(fmt, small, tmp_path)
    peak_l, rss_l = _memory(fmt, large, tmp_path)
    data, extra = 8 * 21 * large, 8 * 21 * (large - small)
    assert peak_l <= 1.1 * peak_s + (64 << 10), (peak_s, peak_l)
    assert peak_l < data / 4, (peak_l, data)
    assert rss_l - rss_s < extra / 3, (rss_s, rss_l, extra)


# --------------------------------------------------------------------------------------------
# a failed or interrupted run never touches the earlier result
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", FORMATS)
def test_failed_run_keeps_the_good_file_and_marks_its_own(fmt: str, tmp_path: Path) -> None:
    from quadsim.orchestrator.base.errors import SimulationError

    out = tmp_path / f"closed_loop.{fmt}"
    quadsim.simulate("closed_loop", stop_time=GOOD_STOP, in_process=True, output=out)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    with pytest.raises(SimulationError, match="imu"):
        quadsim.simulate("closed_loop", stop_time=GOOD_STOP, in_process=True, output=out,
                         overrides=FAIL_OVERRIDES, actions=FAIL_ACTIONS)
    for name, data in before.items():  # the good run's file (and sidecar) byte for byte
        assert (tmp_path / name).read_bytes() == data, name
    partial = tmp_path / f"closed_loop.incomplete.{fmt}"
    df = quadsim.read_results(partial)
    assert df.attrs["complete"] is False
    assert df.attrs["stopped"].startswith(f"{R.INCOMPLETE_MARK} stopped at t={FAIL_AT:g} :")
    assert "controller" in df.attrs["stopped"]
    # every step up to the failure, integer ticks: 0, 1 ms, ..., 2 s
    assert len(df) == round(FAIL_AT / STEP) + 1
    assert df["time"].iloc[-1] == pytest.approx(FAIL_AT, abs=1e-12)
    assert df.attrs["units"]["plant.z"] == "m"
    assert R.is_incomplete(partial) and not R.is_incomplete(out)
    assert _leftovers(tmp_path) == []
    # a later good run replaces the good file and removes the stale marked one
    quadsim.simulate("closed_loop", stop_time=0.01, in_process=True, output=out)
    assert not partial.exists()


class _StopAt:
    """An observer raising ``exc`` at the first row at or after ``t`` s."""

    def __init__(self, t: float, exc: BaseException) -> None:
        self.t, self.exc = t, exc

    def start(self, info: RunInfo) -> None:
        pass

    def sample(self, t: float, row: np.ndarray, strings: tuple[str, ...]) -> None:
        if t >= self.t:
            raise self.exc

    def finish(self, error: BaseException | None) -> None:
        pass


def test_interrupt_keeps_the_rows_so_far(tmp_path: Path) -> None:
    out = tmp_path / "run.mat"
    with pytest.raises(KeyboardInterrupt):
        quadsim.simulate("closed_loop", stop_time=1.0, in_process=True, output=out,
                         observers=[_StopAt(0.1, KeyboardInterrupt())])
    assert not out.exists()
    df = quadsim.read_results(tmp_path / "run.incomplete.mat")
    # the interrupt came in the observer before the recorder got the 0.1 s row
    assert df["time"].iloc[-1] == pytest.approx(0.099, abs=1e-12) and len(df) == 100
    assert "interrupted by SIGINT" in df.attrs["stopped"]
    assert _leftovers(tmp_path) == []


def test_a_run_that_fails_before_its_first_row_writes_nothing(tmp_path: Path) -> None:
    from quadsim.orchestrator.base.errors import SimulationError

    out = tmp_path / "run.csv"
    out.write_text("time\n0\n")
    with pytest.raises(SimulationError):
        quadsim.simulate("closed_loop", stop_time=0.1, in_process=True, output=out,
                         overrides={"plant.m": -1.0})
    assert out.read_text() == "time\n0\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]


SIGTERM_SCRIPT = textwrap.dedent("""
    import os, signal, sys
    import quadsim
    from quadsim.orchestrator.cosim import recorders as R

    class Terminated(BaseException):
        pass

    def on_term(signum, frame):  # what the command line's SIGTERM handler does
        raise Terminated("SIGTERM")

    signal.signal(signal.SIGTERM, on_term)
    where, out = sys.argv[1], sys.argv[2]
    if where == "final-write":  # the signal arrives while the finished file is being renamed
        real = R.base.publish
        sent = []
        def publish(tmp, target):
            if not sent:  # one signal (a second one would stop the process at once)
                sent.append(1)
                os.kill(os.getpid(), signal.SIGTERM)
            real(tmp, target)
        R.base.publish = publish
    elif where == "mat-copy":  # ... or while the MAT-file is being assembled
        real_write = R.MatRecorder._write_mat
        def write_mat(self, *a):
            self.COPY_CHUNK = 7
            real = self._fh.read
            calls = []
            def read(n):
                calls.append(n)
                if len(calls) == 30:
                    os.kill(os.getpid(), signal.SIGTERM)
                return real(n)
            self._fh.read = read
            return real_write(self, *a)
        R.MatRecorder._write_mat = write_mat
    try:
        quadsim.simulate("closed_loop", stop_time=0.2, in_process=True, output=out)
    except (Terminated, KeyboardInterrupt):  # simulate defers signals during the run and
        sys.exit(143)                        # raises RunInterrupted (a KeyboardInterrupt)
    sys.exit(0)
""")


@pytest.mark.integration
@pytest.mark.parametrize("where,fmt", [("final-write", "csv"), ("final-write", "parquet"),
                                       ("mat-copy", "mat")])
def test_sigterm_during_the_final_write_leaves_no_temporary(where: str, fmt: str,
                                                            tmp_path: Path) -> None:
    out = tmp_path / f"run.{fmt}"
    R.write_results(_sample(), out, META)  # an earlier complete result
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    done = subprocess.run([sys.executable, "-c", SIGTERM_SCRIPT, where, str(out)],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 143, done.stderr
    assert _leftovers(tmp_path) == [], "a hidden temporary file was left behind"
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    if after != before:
        # simulate defers a signal that lands in the final write until the write is done:
        # then the new result is there whole (its rows and its metadata agree), never half
        assert sorted(after) == sorted(before)
        df = R.read_results(out)
        assert df.attrs["complete"] and len(df) == 201 and df["time"].iloc[-1] == 0.2


def test_a_run_stopped_before_its_first_row_leaves_no_file(tmp_path: Path) -> None:
    for fmt in FORMATS:
        rec = R.recorder_for(tmp_path / f"x.{fmt}", META)
        rec.start(RunInfo(("plant.z",), (), 0.0, STEP, 10, 1))
        rec.finish(RuntimeError("initial exchange failed"))
        assert rec.written is None
    assert list(tmp_path.iterdir()) == []


def test_recorder_removes_its_temporaries_on_any_exception(tmp_path: Path) -> None:
    for fmt in FORMATS:
        rec = R.recorder_for(tmp_path / f"x.{fmt}", META)
        rec.start(RunInfo(("plant.z", "motor1.omega"), (), 0.0, STEP, 10, 1))
        rec.sample(0.0, np.zeros(2), ())
        assert _leftovers(tmp_path)  # writing into a temporary beside the target
        rec.abort()
        assert _leftovers(tmp_path) == [], fmt
    assert list(tmp_path.iterdir()) == []
