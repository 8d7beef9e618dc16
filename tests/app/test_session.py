"""The browser app's logic without the browser (quadsim/app/session.py): the parameter forms
from the model descriptions, the refusals (the command line's own), the runs of a session,
their metrics, the downloads and the command line that reproduces a run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from quadsim.orchestrator.base.flavour import Flavour
from quadsim.orchestrator.cli.options import UsageError, parse_at, parse_set

from quadsim.app import session as S


def _param(name: str) -> S.Param:
    inst = name.split(".")[0]
    group = next(g for g in S.parameter_groups("closed_loop") if g.instance == inst)
    return next(p for p in group.params if p.name == name)


def test_every_parameter_of_the_system_is_in_the_form_with_its_metadata() -> None:
    from quadsim.fmus.adapters import scalar_variables

    groups = S.parameter_groups("closed_loop")
    assert [g.instance for g in groups] == ["pilot", "controller", "motor1", "motor2",
                                            "motor3", "motor4", "battery", "plant", "imu"]
    for g in groups:  # every parameter of the component's model description, none else
        names = [v.name for v in scalar_variables(g.component) if v.causality == "parameter"]
        assert [p.name for p in g.params] == [f"{g.instance}.{n}" for n in names]
    kp = _param("controller.Kp_z")
    # the model description's values: unit, range, description, tunable; the thesis gain
    assert (kp.unit, kp.low, kp.high, kp.tunable, kp.kind) == ("1", 0.0, 1e6, True, "Real")
    assert kp.description == "altitude proportional gain"
    assert float(kp.value) == 5.8 and kp.range_text == "[0, 1e+06]"
    assert _param("plant.Ixx").unit == "kg.m2" and not _param("plant.Ixx").tunable


def test_the_form_shows_the_values_the_scenario_runs_with() -> None:
    # closed_loop_si applies the SI parameter set: m = 0.284 kg (the as-wired set differs)
    si = next(p for g in S.parameter_groups("closed_loop_si") for p in g.params
              if p.name == "plant.m")
    assert float(si.value) == 0.284
    assert float(_param("plant.m").value) != 0.284


def _cli_message(kind: str, item: str) -> str:
    with pytest.raises(UsageError) as exc:
        (parse_set if kind == "set" else parse_at)([item])
    return str(exc.value)


def test_a_bad_field_gets_the_command_lines_refusal() -> None:
    req = S.RunRequest("closed_loop", sets={"controller.Kp_z": "abc"}, at=["x:motor1.health=0"])
    with pytest.raises(S.FieldErrors) as exc:
        S.check_request(req)
    assert exc.value.fields == {"controller.Kp_z": _cli_message("set", "controller.Kp_z=abc"),
                                "at": _cli_message("at", "x:motor1.health=0")}


def test_the_assemblys_refusal_goes_to_the_field_it_names() -> None:
    from quadsim.orchestrator.application.assemble import ScenarioError, assemble

    req = S.RunRequest("closed_loop", at=["1:plant.Ixx=0.01"])
    with pytest.raises(S.FieldErrors) as exc:
        S.check_request(req)
    with pytest.raises(ScenarioError) as cli:
        assemble("closed_loop", actions=[(1.0, "plant.Ixx", 0.01)], flavour="in-process")
    assert exc.value.fields == {"at": str(cli.value)}


def test_the_command_line_reproduces_the_request() -> None:
    req = S.RunRequest("closed_loop", sets={"controller.Kp_z": "8"}, at=["60:motor1.health=0"],
                       seed="7", stop_time="10")
    line = S.command_line(req, Flavour.COMPILED)
    assert line == ("quadsim run closed_loop --compiled --stop-time 10 --set "
                    "controller.Kp_z=8 --set imu.seed=7 --at 60:motor1.health=0")
    from quadsim.orchestrator.cli import build_parser

    args = build_parser().parse_args(line.split()[1:])  # the command line accepts it
    assert args.set_values == ["controller.Kp_z=8", "imu.seed=7"]
    assert args.at_values == ["60:motor1.health=0"] and args.stop_time == 10.0


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> S.Session:
    """Two 3 s runs in-process (no compiler needed): the baseline and Kp_z = 9."""
    s = S.Session(tmp_path_factory.mktemp("app"))
    import quadsim.app.session as mod

    mod.flavour_for.cache_clear()
    original = mod.flavour_for
    mod.flavour_for = lambda name: Flavour.IN_PROCESS  # type: ignore[assignment]
    try:
        s.run(S.RunRequest("closed_loop", stop_time="3"))
        s.run(S.RunRequest("closed_loop", sets={"controller.Kp_z": "9"}, stop_time="3"))
        s.run(S.RunRequest("closed_loop", sets={"controller.Kp_z": "-1"}, stop_time="3"))
    finally:
        mod.flavour_for = original  # type: ignore[assignment]
    return s


def test_a_run_equals_simulate_with_the_same_values(session: S.Session) -> None:
    import quadsim

    direct = quadsim.simulate("closed_loop", stop_time=3.0, flavour="in-process",
                              overrides={"controller.Kp_z": 9})
    run = session.runs[2]
    assert run.error is None and run.flavour is Flavour.IN_PROCESS
    # the same run in the same process: bit for bit
    assert np.array_equal(run.data["plant.z"], direct["plant.z"])
    assert not np.array_equal(run.data["plant.z"], session.runs[1].data["plant.z"])


def test_a_failed_run_keeps_its_message_and_the_runs_before(session: S.Session) -> None:
    bad = session.runs[3]
    assert bad.error is not None and "Kp_z" in bad.error
    assert session.runs[1].error is None and session.runs[2].error is None


def test_the_metrics_are_those_of_quadsim_compare(session: S.Session) -> None:
    from quadsim.orchestrator.studies.compare import metrics_table

    a, b = session.runs[1].data, session.runs[2].data
    rows = S.metrics_rows(a, b)
    table = metrics_table(a, b)
    assert [r["metric"] for r in rows] == [name for name, _, _ in table]
    assert [(r["a"], r["b"]) for r in rows] == [(str(x), str(y)) for _, x, y in table]
    iae = next(r for r in rows if r["metric"] == "altitude_iae")
    assert iae["unit"] == "m.s" and iae["a"] != iae["b"]  # Kp_z changes the altitude loop


@pytest.mark.parametrize("fmt", S.DOWNLOAD_FORMATS)
def test_a_download_reads_back_with_its_metadata(session: S.Session, fmt: str) -> None:
    from quadsim.orchestrator.cosim.recorders import read_results

    path = session.download(2, fmt)
    assert path.is_relative_to(session.app_dir) and path.suffix == f".{fmt}"
    df = read_results(path)
    run = session.runs[2].data
    # CSV keeps 17 significant digits, Parquet and MAT the float64 itself: exact
    np.testing.assert_array_equal(df["plant.z"].to_numpy(), run["plant.z"])
    assert df.attrs["units"]["plant.z"] == "m"
    meta = df.attrs["metadata"]
    assert meta["scenario"] == "closed_loop"
    assert meta["command"] == session.runs[2].command
    assert "controller.Kp_z" in str(meta)


def test_the_compiled_twins_are_cached_under_the_apps_folder(tmp_path: Path,
                                                             monkeypatch) -> None:
    monkeypatch.delenv("QUADSIM_CACHE", raising=False)
    S.Session(tmp_path)
    import os

    assert Path(os.environ["QUADSIM_CACHE"]) == (tmp_path / "cache").resolve()


def test_the_flavour_is_the_fastest_here() -> None:
    from quadsim.fmus.native import NativeBuildError, find_compiler

    try:
        find_compiler()
        expected = Flavour.COMPILED
    except NativeBuildError:
        expected = Flavour.IN_PROCESS
    assert S.flavour_for("closed_loop") is expected


def test_the_scenario_list_has_each_scenario_with_its_thesis_figure() -> None:
    from quadsim.orchestrator.application.scenarios import SCENARIOS

    listed = {s["name"]: s for s in S.scenario_list()}
    assert list(listed) == list(SCENARIOS)
    assert listed["closed_loop"]["figures"] == "Figs 4.11-4.19"
    assert listed["closed_loop"]["stop_time"] == 150.0
