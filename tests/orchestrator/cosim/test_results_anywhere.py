"""Results files read by plain tools (issue 21, item 4; issue 20, item 9): pandas, pyarrow,
scipy.io and duckdb with no quadsim code, an interrupted run's CSV and a torn one included.

Every number is compared bit for bit (the files hold float64 exactly: 17 significant digits in
a CSV, IEEE doubles in Parquet and MAT), so every tolerance here is zero.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import quadsim
from quadsim.orchestrator.base.errors import SimulationError
from quadsim.orchestrator.cosim import recorders as R
from quadsim.orchestrator.cosim.recorders.csv import format_rows, text_rows
from quadsim.orchestrator.cosim.results import Results

STEP = 1e-3
META = {"project_version": "test",
        "parameters": {"controller.Kp_z": 5.8, "plant.m": 1.2},
        "options": {"params": None, "overrides": {"imu.cf_specific_force": True}},
        "columns": {"plant.z": {"unit": "m", "description": "altitude, NED"},
                    "motor1.omega": {"unit": "rad/s", "description": "rotor speed"},
                    "battery.zero": {"unit": "A", "description": "always zero"}}}


def _sample(n: int = 40) -> Results:
    """Random columns and an all-zero one (it must come back as float64)."""
    rng = np.random.default_rng(21)
    t = np.arange(n) * STEP
    return Results.from_columns(["plant.z", "motor1.omega", "battery.zero"],
                                np.column_stack([t, rng.normal(size=n),
                                                 1e3 * rng.normal(size=n), np.zeros(n)]))


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def test_plain_pandas_reads_a_csv_into_float_columns(tmp_path):
    import pandas as pd
    r = _sample()
    path = R.write_results(r, tmp_path / "run.csv", META)
    df = pd.read_csv(path)  # no options, no quadsim
    assert list(df.columns) == list(r.names)
    assert {str(t) for t in df.dtypes} == {"float64"}  # the all-zero column too (0.0, not 0)
    for n in r.names:
        assert _same_bits(df[n], r[n]), n
    assert "0.0" in path.read_text().splitlines()[1].split(",")


def test_an_interrupted_csv_is_plain_and_its_status_is_in_the_name_and_sidecar(tmp_path):
    import pandas as pd
    r = _sample()
    path = R.write_results(r, tmp_path / "run.csv", META,
                           error=SimulationError("plant", 0.039, "z is NaN"))
    assert path.name == "run.incomplete.csv"
    df = pd.read_csv(path)
    assert list(df.columns) == list(r.names) and len(df) == len(r)
    side = json.loads((tmp_path / "run.incomplete.json").read_text())
    assert side["status"]["complete"] is False and side["status"]["end_time"] == 0.039
    back = quadsim.read_results(path)
    assert back.attrs["complete"] is False
    assert back.attrs["stopped"].startswith(f"{R.INCOMPLETE_MARK} stopped at t=0.039 : ")
    assert back.attrs["stopped"].endswith("z is NaN")
    assert R.is_incomplete(path)


def test_an_old_csv_with_the_incomplete_comment_line_still_reads(tmp_path):
    r = _sample(5)
    path = R.write_results(r, tmp_path / "old.csv", META)
    mark = f"{R.INCOMPLETE_MARK} stopped at t=0.004 : interrupted by SIGINT"
    path.write_text(mark + "\n" + path.read_text())  # as files were written before
    back = quadsim.read_results(path)
    assert back.attrs["complete"] is False and back.attrs["stopped"] == mark
    assert _same_bits(back["plant.z"], r["plant.z"]) and R.is_incomplete(path)


def test_a_csv_torn_mid_row_reads_as_incomplete_with_its_reason(tmp_path):
    r = _sample(30)
    path = R.write_results(r, tmp_path / "run.csv", META)
    text = path.read_bytes()
    cut = text.rfind(b"\n", 0, len(text) - 1) + 12  # 11 bytes into the last row
    path.write_bytes(text[:cut])
    assert quadsim.read_results(tmp_path / "run.csv").attrs["complete"] is False
    back = quadsim.read_results(path)
    assert "cut mid-row" in back.attrs["stopped"] and "run.csv" in back.attrs["stopped"]
    assert len(back) == len(r) - 1  # the cut row is dropped, never half-read
    for n in r.names:
        assert _same_bits(back[n], r[n][:-1]), n
    assert R.is_incomplete(path)
    # a whole number of rows, but fewer than the sidecar counts: incomplete too
    path.write_bytes(text[:text.rfind(b"\n", 0, len(text) - 1) + 1])
    back = quadsim.read_results(path)
    assert back.attrs["complete"] is False and f"says {len(r)}" in back.attrs["stopped"]


def test_plain_pandas_finds_the_units_of_a_parquet_file(tmp_path):
    import pandas as pd
    import pyarrow.parquet as pq
    r = _sample()
    path = R.write_results(r, tmp_path / "run.parquet", META)
    df = pd.read_parquet(path)
    assert df.attrs["units"] == {"time": "s", "plant.z": "m", "motor1.omega": "rad/s",
                                 "battery.zero": "A"}
    assert df.attrs["descriptions"]["plant.z"] == "altitude, NED"
    schema = pq.read_schema(path)  # still in the field metadata too
    assert schema.field("motor1.omega").metadata[b"unit"] == b"rad/s"
    for n in r.names:
        assert _same_bits(df[n], r[n]), n


def test_a_mat_file_keeps_its_metadata_keys_for_jsondecode(tmp_path):
    import scipy.io as sio
    r = _sample()
    path = R.write_results(r, tmp_path / "run.mat", META)
    mat = sio.loadmat(path, simplify_cells=True)
    meta = json.loads(mat["metadata"])
    assert meta["mat_names"]["plant"]["z"] == "plant.z"
    dotted = [k for part in ("parameters", "columns", "mat_names")
              for k in _keys(meta[part]) if "." in k]
    assert dotted == []  # every key a MATLAB/Octave field name: jsondecode keeps it
    assert meta["parameters"]["controller"]["Kp_z"] == 5.8
    assert meta["options"]["overrides"]["imu"]["cf_specific_force"] is True
    assert meta["columns"]["plant"]["z"]["unit"] == "m"
    assert _same_bits(mat["plant"]["z"], r["plant.z"]) and _same_bits(mat["time"], r["time"])
    back = quadsim.read_results(path)  # quadsim flattens them back
    assert back.attrs["metadata"]["parameters"] == {"controller.Kp_z": 5.8, "plant.m": 1.2}
    assert back.attrs["units"]["motor1.omega"] == "rad/s"
    assert _same_bits(back["battery.zero"], r["battery.zero"])


def _keys(d):
    for k, v in d.items():
        yield k
        if isinstance(v, dict):
            yield from _keys(v)


def test_duckdb_selects_the_csv_and_the_parquet_by_column_name(tmp_path):
    import duckdb
    r = _sample()
    csv = R.write_results(r, tmp_path / "run.csv", META)
    parquet = R.write_results(r, tmp_path / "run.parquet", META)
    for source in (f"read_csv('{csv}')", f"'{parquet}'"):
        rows = duckdb.sql(f'SELECT time, "plant.z", "battery.zero" FROM {source} '
                          "ORDER BY time").fetchall()
        got = np.array(rows, dtype=np.float64)
        assert _same_bits(got[:, 0], r["time"]) and _same_bits(got[:, 1], r["plant.z"])
        assert _same_bits(got[:, 2], r["battery.zero"])


def _awkward_values() -> np.ndarray:
    rng = np.random.default_rng(7)
    bits = rng.integers(0, 2**64, size=60_000, dtype=np.uint64).view(np.float64)
    powers = np.concatenate([np.ldexp(1.0, np.arange(-1074, 1024)),
                             10.0 ** np.arange(-300, 300)])
    edges = np.concatenate([np.nextafter(powers, np.inf), np.nextafter(powers, -np.inf)])
    special = np.array([0.0, -0.0, 1.0, -3.0, 0.1, 1e-5, 1e16, 1e17, 123456789.0, 5e-324,
                        1.7976931348623157e308, math.nan, math.inf, -math.inf, 1 / 3])
    return np.concatenate([bits, powers, edges, special, rng.normal(0, 1e3, 20_000),
                           np.round(rng.normal(0, 1e6, 5_000))])


@pytest.mark.native
def test_the_c_rows_text_is_pythons_and_reads_back_to_the_same_bits():
    """``qs_format_rows`` (rows.c) against Python's ``%.17g`` (with ``.0`` on whole numbers)
    on random bit patterns, powers of two and ten and their neighbours, subnormals and the
    extremes: the same text, and each value parses back to its own bits."""
    from quadsim.orchestrator.cosim.compiled import library

    lib = library(False)
    x = _awkward_values()
    x = x[: len(x) - len(x) % 7].reshape(7, -1)  # 7 columns, column-major as the block is
    c_text = bytes(format_rows(x, lib))
    assert c_text == text_rows(x)
    back = np.array([[float(v) for v in line.split(",")] for line in c_text.decode().split()])
    finite = np.isfinite(x.T)
    assert np.array_equal(back[finite].view(np.uint64), x.T[finite].view(np.uint64))
    assert np.array_equal(np.isnan(back), np.isnan(x.T))
    words = c_text.decode().replace("\n", ",").split(",")[:-1]
    assert all(("." in w or "e" in w or w in ("nan", "inf", "-inf")) for w in words)
