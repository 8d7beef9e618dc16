"""Results CSV (atomic, incomplete marking, round trip) and the command line's error paths."""

from __future__ import annotations

import numpy as np
import pytest

from quadsim.orchestrator.cli import main, parse_set
from quadsim.orchestrator.cosim.recorders import read_results, write_results
from quadsim.orchestrator.cosim.results import INCOMPLETE_MARK, Results, read_csv
from quadsim.orchestrator.base.errors import SimulationError


def sample() -> Results:
    t = np.arange(4) * 1e-3
    rng = np.random.default_rng(7)
    return Results.from_columns(["plant.z", "motor1.omega"],
                                np.column_stack([t, rng.normal(size=4), rng.normal(size=4)]))


def test_csv_round_trip_is_exact(tmp_path):
    r = sample()
    path = write_results(r, tmp_path / "run.csv")
    back = read_csv(path)
    assert back.dtype.names == ("time", "plant.z", "motor1.omega")
    for n in back.dtype.names:  # 17 significant digits round-trip float64 exactly
        assert np.array_equal(back[n], r[n])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.json"]  # no temporary


def test_incomplete_file_is_marked_and_keeps_the_complete_one(tmp_path):
    r = sample()
    write_results(r, tmp_path / "run.csv")
    good = (tmp_path / "run.csv").read_bytes()
    path = write_results(r, tmp_path / "run.csv",
                         error=SimulationError("plant", 0.003, "z is NaN\nat step 3"))
    assert path.name == "run.incomplete.csv"
    assert path.read_text().splitlines()[0] == "time,plant.z,motor1.omega"  # no comment line
    first = read_results(path).attrs["stopped"]  # the status, from the sidecar
    assert first.startswith(f"{INCOMPLETE_MARK} stopped at t=0.003 : ")
    assert "\n" not in first and first.endswith("z is NaN at step 3")  # one line
    assert read_results(path).attrs["complete"] is False
    assert (tmp_path / "run.csv").read_bytes() == good  # an earlier result is never touched
    assert np.array_equal(read_csv(path)["plant.z"], r["plant.z"])
    write_results(r, tmp_path / "run.csv")  # a later complete run removes the stale marker file
    assert not path.exists() and not path.with_suffix(".json").exists()


@pytest.mark.parametrize("item", ["plantIxx=1", "plant.Ixx", "plant.Ixx=", ".Ixx=1",
                                  "plant.=1", "plant.Ixx=abc", "plant.Ixx=nan"])
def test_malformed_set_exits_2_with_one_line(item, capsys):
    assert main(["run", "--set", item]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("quadsim: error: --set ")
    assert repr(item) in err[0]


def test_set_values_are_typed():
    assert parse_set(["plant.Ixx=7.5e-3", "pilot.profile=2", "imu.noise=false"]) == \
        {"plant.Ixx": 0.0075, "pilot.profile": 2, "imu.noise": False}
    assert type(parse_set(["pilot.profile=2"])["pilot.profile"]) is int


def test_unknown_command_is_a_usage_error(capsys):
    assert main(["fly"]) == 2
    assert main([]) == 2
