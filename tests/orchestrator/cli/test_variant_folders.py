"""Runs never overwrite each other silently (issue 13 item 2): where ``quadsim run`` writes.

The plain run of a scenario writes ``results/<scenario>/<scenario>.csv``; a run with an option
that changes its results writes ``results/<scenario>__<what differs>/`` (or ``__<label>``)
unless ``--output`` says where. The folder rule is checked on the command line with the run
itself replaced (no simulation); an in-process variant run then leaves a baseline byte for
byte (the FMI baseline itself is in tests/integration/test_variant_runs.py).
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

import pytest

from quadsim.orchestrator.application import api
from quadsim.orchestrator.cli import main

CASES = {
    (): "results/closed_loop/closed_loop.csv",
    ("--set", "controller.Kp_z=4"): "results/closed_loop__set_controller.Kp_z=4/closed_loop.csv",
    ("--set", "controller.Kp_z=4", "--set", "battery.soc0=0.5"):
        "results/closed_loop__set_battery.soc0=0.5__set_controller.Kp_z=4/closed_loop.csv",
    ("--params", "ssp/quadcopter_si.ssv"):
        "results/closed_loop__params_quadcopter_si/closed_loop.csv",
    ("--step-size", "5e-4"): "results/closed_loop__step=0.0005/closed_loop.csv",
    ("--algorithm", "jacobi"): "results/closed_loop__algorithm=jacobi/closed_loop.csv",
    ("--in-process",): "results/closed_loop__in-process/closed_loop.csv",
    ("--stop-time", "10"): "results/closed_loop__stop=10/closed_loop.csv",
    ("--record-every", "10"): "results/closed_loop__every=10/closed_loop.csv",
    ("--ssd", "my_system.ssd"): "results/closed_loop_my_system/closed_loop.csv",
    ("--ssd", "my_system.ssd", "--in-process"):
        "results/closed_loop_my_system__in-process/closed_loop.csv",
    ("--set", "controller.Kp_z=4", "--label", "stiff"): "results/closed_loop__stiff/closed_loop.csv",
    ("--label", "stiff"): "results/closed_loop__stiff/closed_loop.csv",
    ("--set", "controller.Kp_z=4", "--output", "x/run.mat"): "x/run.mat",
    ("--quiet", "--no-plots"): "results/closed_loop/closed_loop.csv",
}


@pytest.fixture
def captured(monkeypatch: pytest.MonkeyPatch) -> list[dict[str, Any]]:
    calls: list[dict[str, Any]] = []

    def fake_run_scenario(name: str | None, **kwargs: Any) -> dict:
        calls.append({"name": name, **kwargs})
        return {}

    monkeypatch.setattr(api, "run_scenario", fake_run_scenario)
    return calls


@pytest.mark.parametrize("options", list(CASES), ids=[" ".join(c) or "plain" for c in CASES])
def test_where_a_run_writes(options: tuple[str, ...], captured: list[dict[str, Any]]) -> None:
    assert main(["run", "closed_loop", *options, "--quiet"]) == 0
    assert Path(captured[0]["output"]).as_posix() == CASES[options]


def test_a_long_variant_name_is_shortened_with_a_hash(captured: list[dict[str, Any]]) -> None:
    gains = [f"controller.K{k}_{axis}" for k in "pid" for axis in ("z", "phi", "theta", "psi")]
    sets = [x for g in gains for x in ("--set", f"{g}=1.5")]
    assert main(["run", "closed_loop", *sets, "--quiet"]) == 0
    folder = Path(captured[0]["output"]).parent.name
    assert len(folder) == api.VARIANT_NAME_MAX and folder.startswith("closed_loop__set_")
    other = [x for g in gains for x in ("--set", f"{g}=1.5" if g != gains[-1] else f"{g}=2")]
    assert main(["run", "closed_loop", *other, "--quiet"]) == 0
    assert Path(captured[1]["output"]).parent.name != folder  # the hash tells them apart


@pytest.mark.parametrize("label", ["a/b", "..", "", "-x", "a b"])
def test_a_label_must_be_a_plain_folder_name(label: str, captured: list[dict[str, Any]],
                                             capsys: pytest.CaptureFixture) -> None:
    assert main(["run", "--label", label, "--quiet"]) == 2
    assert "--label" in capsys.readouterr().err
    assert captured == []


def test_a_variant_run_leaves_the_baseline_byte_identical(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    baseline = tmp_path / "results" / "closed_loop__in-process__stop=0.05"
    # the in-process 50 ms run is the baseline here; the variant changes one gain
    assert main(["run", "--in-process", "--stop-time", "0.05", "--no-plots", "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in baseline.iterdir()}
    assert set(before) == {"closed_loop.csv", "closed_loop.json"}
    assert main(["run", "--in-process", "--stop-time", "0.05", "--set", "controller.Kp_z=4",
                 "--no-plots", "--quiet"]) == 0
    assert {p.name: p.read_bytes() for p in baseline.iterdir()} == before
    variant = tmp_path / "results" / "closed_loop__set_controller.Kp_z=4__in-process__stop=0.05"
    assert (variant / "closed_loop.csv").read_bytes() != before["closed_loop.csv"]


@pytest.mark.parametrize("options,expected", [
    ((), "results/closed_loop/closed_loop_truth.csv"),
    (("--stop-time", "2"), "results/closed_loop__stop=2/closed_loop_truth.csv"),
    (("--set", "plant.m=0.3", "--step", "1e-4"),
     "results/closed_loop__set_plant.m=0.3__truth-step=0.0001/closed_loop_truth.csv"),
])
def test_where_the_ground_truth_writes(options: tuple[str, ...], expected: str,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    from quadsim.orchestrator.cli import truth

    calls: list[dict[str, Any]] = []
    monkeypatch.setattr(truth, "ground_truth", lambda name, **kw: calls.append(kw))
    assert main(["truth", "closed_loop", *options, "--quiet"]) == 0
    assert Path(calls[0]["output"]).as_posix() == expected


#: a value of every option that changes the numbers, differing from the plain run's
NUMBERS_OPTIONS = {
    "params": ("--params", "ssp/quadcopter_si.ssv"), "set_values": ("--set", "plant.m=0.3"),
    "step_size": ("--step-size", "5e-4"), "algorithm": ("--algorithm", "jacobi"),
    "coupling": ("--coupling", "ramp"), "at_values": ("--at", "10:motor1.health=0.5"),
    "flavour": ("--compiled",), "fmu_dir": ("--fmu-dir", "elsewhere"),
    "stop_time": ("--stop-time", "10"), "record_every": ("--record-every", "10"),
    "ssd": ("--ssd", "my_system.ssd"), "fmi_version": ("--native", "--fmi-version", "3"),
}
#: the options that change only where or how the results are written
OUTPUT_ONLY = {"quiet": ("--quiet",), "no_plots": ("--no-plots",),
               "plots": ("--plots", "elsewhere"), "output": ("--output", "x/closed_loop.csv"),
               "realtime": ("--realtime", "1000"), "live": ("--live",)}


def _run_parser() -> Any:
    import argparse

    run = importlib.import_module("quadsim.orchestrator.cli.run")

    parser = argparse.ArgumentParser()
    run.add_run_arguments(parser)
    return parser


def test_every_run_option_is_either_in_the_folder_name_or_output_only() -> None:
    run = importlib.import_module("quadsim.orchestrator.cli.run")

    dests = {a.dest for a in _run_parser()._actions}
    variant = {dest for dest, _, _ in run.VARIANT_OPTIONS}
    assert dests == variant | set(run.BASE_OPTIONS) | set(run.OUTPUT_OPTIONS)
    assert set(NUMBERS_OPTIONS) == (variant | set(run.BASE_OPTIONS)) - {"scenario"}
    assert set(OUTPUT_ONLY) | {"label", "help"} == set(run.OUTPUT_OPTIONS)


@pytest.mark.parametrize("dest", list(NUMBERS_OPTIONS))
def test_each_option_that_changes_the_numbers_has_its_own_folder(
        dest: str, captured: list[dict[str, Any]]) -> None:
    assert main(["run", "closed_loop", "--quiet"]) == 0
    folders = {}
    for other, options in NUMBERS_OPTIONS.items():
        assert main(["run", "closed_loop", *options, "--quiet"]) == 0
        folders[other] = Path(captured[-1]["output"]).parent
    plain = Path(captured[0]["output"]).parent
    assert folders[dest] != plain
    assert [d for d, f in folders.items() if f == folders[dest]] == [dest]


@pytest.mark.parametrize("dest", list(OUTPUT_ONLY))
def test_an_output_only_option_keeps_the_plain_folder(dest: str,
                                                      captured: list[dict[str, Any]]) -> None:
    assert main(["run", "closed_loop", *OUTPUT_ONLY[dest], "--quiet"]) == 0
    out = Path(captured[0]["output"]).as_posix()
    expected = "x/closed_loop.csv" if dest == "output" else "results/closed_loop/closed_loop.csv"
    assert out == expected


def test_the_ramp_coupling_does_not_write_over_the_plain_run(
        captured: list[dict[str, Any]]) -> None:
    assert main(["run", "closed_loop", "--coupling", "ramp", "--quiet"]) == 0
    assert Path(captured[0]["output"]).as_posix() == \
        "results/closed_loop__coupling=ramp/closed_loop.csv"
    assert captured[0]["coupling"] == "ramp"
