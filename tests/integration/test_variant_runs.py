"""A variant run leaves the scenario's plain (FMI) result byte for byte (issue 13 item 2).

``quadsim run motor_speed_loop`` (50 ms, the Motor FMU through fmpy) from a folder whose
``fmus/`` holds the session's FMUs is the baseline ``results/motor_speed_loop/``; runs with
``--set``, ``--step-size``, ``--algorithm``, ``--in-process`` and ``--label`` each write their own
folder and leave the baseline's files (CSV and sidecar) unchanged to the byte.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from quadsim.orchestrator.cli import main

pytestmark = pytest.mark.integration

VARIANTS = {
    ("--set", "motor.Kt=0.003"): "motor_speed_loop__set_motor.Kt=0.003",
    ("--step-size", "5e-4"): "motor_speed_loop__step=0.0005",
    ("--algorithm", "jacobi"): "motor_speed_loop__algorithm=jacobi",
    ("--in-process",): "motor_speed_loop__in-process",
    ("--set", "motor.Kt=0.003", "--label", "strong"): "motor_speed_loop__strong",
}


def test_variants_leave_the_plain_run_byte_identical(fmu_dir: Path, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "fmus").mkdir()
    shutil.copy2(fmu_dir / "Motor.fmu", tmp_path / "fmus" / "Motor.fmu")
    monkeypatch.chdir(tmp_path)
    assert main(["run", "motor_speed_loop", "--no-plots", "--quiet"]) == 0
    baseline = tmp_path / "results" / "motor_speed_loop"
    before = {p.name: p.read_bytes() for p in baseline.iterdir()}
    assert set(before) == {"motor_speed_loop.csv", "motor_speed_loop.json"}
    for options, folder in VARIANTS.items():
        assert main(["run", "motor_speed_loop", *options, "--no-plots", "--quiet"]) == 0
        assert {p.name: p.read_bytes() for p in baseline.iterdir()} == before, options
        assert (tmp_path / "results" / folder / "motor_speed_loop.csv").is_file(), options
    folders = sorted(p.name for p in (tmp_path / "results").iterdir())
    assert folders == sorted(["motor_speed_loop", *VARIANTS.values()])
