"""``quadsim compare`` (orchestrator.studies.compare) on results with closed-form differences."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from quadsim.orchestrator.studies import compare
from quadsim.orchestrator.cli import main

BUMP = 0.25       # height of the Gaussian bump added to B
BUMP_AT = 1.0     # s
BUMP_WIDTH = 0.1  # s


def _array(t: np.ndarray, **cols: np.ndarray) -> np.ndarray:
    out = np.zeros(t.size, dtype=[("time", "f8")] + [(k, "f8") for k in cols])
    out["time"] = t
    for k, v in cols.items():
        out[k] = v
    return out


def _write(path: Path, data: np.ndarray) -> Path:
    names = ",".join(data.dtype.names)
    rows = np.column_stack([data[n] for n in data.dtype.names])
    np.savetxt(path, rows, delimiter=",", header=names, comments="", fmt="%.17g")
    return path


def _pair():
    t = np.round(np.arange(0, 2001) * 1e-3, 12)  # 0..2 s on the 1 ms grid (1.0 is on it)
    x = np.sin(t)
    bump = BUMP * np.exp(-((t - BUMP_AT) / BUMP_WIDTH) ** 2)
    return (_array(t, **{"plant.y": x, "battery.soc": t}),
            _array(t, **{"plant.y": x + bump, "battery.soc": t}))


def test_same_grid_differences_are_the_closed_form():
    a, b = _pair()
    diffs, how = compare.differences(a, b)
    assert how == "same grid"
    d = {x.column: x for x in diffs}
    assert d["battery.soc"].identical and d["battery.soc"].rms == 0.0
    # the bump's peak is on the grid: exact up to the rounding of sin(t) + bump - sin(t)
    bumped = d["plant.y"]
    assert bumped.max_abs == pytest.approx(BUMP, abs=1e-15) and bumped.at_time == BUMP_AT
    # mean square over the 2001 samples = integral of BUMP^2 exp(-2 ((t - 1)/w)^2), which is
    # BUMP^2 w sqrt(pi/2), over 2001 * 1 ms (the tails beyond [0, 2] are exp(-200); the
    # rectangle rule on this smooth bump is exact to far below the 1e-9 asked)
    rms = math.sqrt(BUMP ** 2 * BUMP_WIDTH * math.sqrt(math.pi / 2) / (2001 * 1e-3))
    assert bumped.rms == pytest.approx(rms, rel=1e-9)


def test_other_grid_is_interpolated_inside_the_common_span():
    ta = np.round(np.arange(0, 2001) * 1e-3, 12)
    tb = np.round(np.arange(0, 3001) * 0.5e-3, 12)  # 0..1.5 s at 0.5 ms
    a = _array(ta, y=2 * ta + 1)
    b = _array(tb, y=2 * tb + 1)  # linear: interpolation is exact
    t, on_a, how = compare.align(a, b)
    assert how == "B interpolated" and t[0] == 0.0 and t[-1] == 1.5 and t.size == 1501
    np.testing.assert_allclose(on_a["y"], 2 * t + 1, rtol=0, atol=1e-14)
    (d,), _ = compare.differences(a, b)
    assert d.max_abs <= 1e-14


def test_runs_without_a_common_span_are_an_error():
    a = _array(np.array([0.0, 1.0]), y=np.zeros(2))
    b = _array(np.array([2.0, 3.0]), y=np.zeros(2))
    with pytest.raises(ValueError, match="share no time span"):
        compare.align(a, b)


def test_flight_metrics_of_both_runs():
    """First-order climbs z = -(1 - exp(-t/tau)) to z_ref = -1 m: 10-90 % rise time
    tau*ln 9 (1 ms interpolation error < 1e-5 s, as in test_sweep)."""
    t = np.round(np.arange(0, 10001) * 1e-3, 12)
    runs = [_array(t, **{"plant.z": -(1 - np.exp(-t / tau)), "pilot.z_ref": -np.ones_like(t)})
            for tau in (0.2, 0.4)]
    rows = {k: (va, vb) for k, va, vb in compare.metrics_table(*runs)}
    assert rows["altitude_rise_time"][0].value == pytest.approx(0.2 * math.log(9), abs=1e-5)
    assert rows["altitude_rise_time"][1].value == pytest.approx(0.4 * math.log(9), abs=1e-5)


def test_each_metric_that_cannot_be_computed_says_why():
    """10 s records: the yaw-rate window (65-70 s) lies after their end, the roll columns are
    missing, the second run climbs to half the reference only (never 90 %, never settled)."""
    t = np.round(np.arange(0, 10001) * 1e-3, 12)
    cols = {"pilot.z_ref": -np.ones_like(t), "plant.psi_dot": np.zeros_like(t),
            "pilot.psi_dot_ref": np.ones_like(t)}
    a = _array(t, **{"plant.z": -(1 - np.exp(-t / 0.2)), **cols})
    b = _array(t, **{"plant.z": -0.5 * (1 - np.exp(-t / 0.2)), **cols})
    rows = {k: (va, vb) for k, va, vb in compare.metrics_table(a, b)}
    assert str(rows["yaw_rate_rise_time"][0]) == \
        "n/a: window 65-70 s starts after the run ends at 10 s"
    assert str(rows["roll_overshoot"][1]) == "n/a: no column plant.phi or pilot.phi_ref"
    assert str(rows["altitude_rise_time"][1]) == "n/a: never reached 90 % of the step in 0-10 s"
    assert str(rows["altitude_settling_time"][1]) == \
        "n/a: still outside the 2 % band at the window's end (10 s)"
    assert str(rows["final_soc"][0]) == "n/a: no column battery.soc"
    assert str(rows["contact_time"][0]) == "n/a: no ground contact after lift-off"
    assert str(rows["altitude_rise_time"][0]) == f"{0.2 * math.log(9):.6g}"
    lines = compare.report_lines([], "same grid", list(zip(rows, *zip(*rows.values()))),
                                 ("A", "B"))
    assert not any(" - |" in line or "| - " in line for line in lines)


def test_cli_report_plots_and_tolerance(tmp_path: Path, capsys: pytest.CaptureFixture,
                                        caplog: pytest.LogCaptureFixture) -> None:
    a, b = _pair()
    pa, pb = _write(tmp_path / "ref.csv", a), _write(tmp_path / "new.csv", b)
    assert main(["compare", str(pa), str(pb), "--plots", str(tmp_path / "p"),
                 "--tolerance", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "2 common columns (same grid); 1 identical" in out
    assert "| plant.y | 0.25 | 1 |" in out
    assert sorted(p.name for p in (tmp_path / "p").iterdir()) == [
        "compare_difference.png", "compare_overlay.png"]
    # the bump exceeds a tighter tolerance: exit status 1, the column and time named
    assert main(["compare", str(pa), str(pb), "--tolerance", "0.1"]) == 1
    assert "plant.y differs by 0.25 at t = 1 s (tolerance 0.1)" in caplog.text


def test_files_without_common_columns_are_an_error(tmp_path: Path,
                                                   caplog: pytest.LogCaptureFixture) -> None:
    t = np.array([0.0, 1.0])
    pa = _write(tmp_path / "a.csv", _array(t, **{"plant.z": t}))
    pb = _write(tmp_path / "b.csv", _array(t, **{"motor.omega": t}))
    assert main(["compare", str(pa), str(pb)]) == 1
    assert "a.csv and b.csv have no column in common besides time" in caplog.text


def test_nan_in_one_run_is_an_infinite_difference():
    t = np.round(np.arange(0, 11) * 0.1, 12)
    z = -np.ones_like(t)
    went_nan = z.copy()
    went_nan[5:] = np.nan
    (d,), how = compare.differences(_array(t, **{"plant.z": z}),
                                    _array(t, **{"plant.z": went_nan}))
    assert how == "same grid" and d.max_abs == math.inf and d.at_time == 0.5
    (d,), _ = compare.differences(_array(t, **{"plant.z": went_nan}),
                                  _array(t, **{"plant.z": went_nan}))
    assert d.identical  # NaN at the same instants in both: equal


def test_shorter_or_incomplete_run_fails_a_regression_check(tmp_path: Path,
                                                            caplog: pytest.LogCaptureFixture
                                                            ) -> None:
    a, _b = _pair()
    short = a[:1001]  # the same run, stopped at 1 s: same grid, but half the span
    t, _on, how = compare.align(a, short)
    assert how == "same grid" and t[-1] == 1.0
    pa, ps = _write(tmp_path / "a.csv", a), _write(tmp_path / "s.csv", short)
    assert main(["compare", str(pa), str(ps)]) == 0  # a report is still useful
    assert "only t = 0..1 s of A's 0..2 s is compared" in caplog.text
    assert main(["compare", str(pa), str(ps), "--tolerance", "1"]) == 1
    inc = tmp_path / "run.incomplete.csv"
    inc.write_text("# INCOMPLETE: stopped at t=2 s\n" + pa.read_text())
    caplog.clear()
    assert main(["compare", str(pa), str(inc), "--tolerance", "1"]) == 1
    assert "run.incomplete.csv is marked INCOMPLETE" in caplog.text


def test_unreadable_files_are_named(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    a, _b = _pair()
    pa = _write(tmp_path / "a.csv", a)
    prose = tmp_path / "notes.csv"
    prose.write_text("hello,world\nthis is,not numbers\n")
    assert main(["compare", str(pa), str(prose)]) == 1
    assert "notes.csv" in caplog.text
    header_only = tmp_path / "empty.csv"
    header_only.write_text("time,plant.y\n")
    caplog.clear()
    assert main(["compare", str(pa), str(header_only)]) == 1
    assert "empty.csv" in caplog.text


def test_cli_compares_a_mat_file(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A MAT-file has no header to read first: it is judged once loaded, against a CSV of the
    same run (the same numbers: 0 differences at tolerance 0)."""
    import quadsim

    for name in ("run.mat", "run.csv"):
        quadsim.simulate("basic_thrust", flavour="in-process", stop_time=0.05,
                         output=str(tmp_path / name))
    assert main(["compare", str(tmp_path / "run.mat"), str(tmp_path / "run.csv"),
                 "--tolerance", "0"]) == 0
    assert "identical" in capsys.readouterr().out
