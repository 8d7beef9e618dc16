"""The built wheel, installed (not editable) into a fresh virtual environment, runs scenarios
from an empty folder: one top-level package ``quadsim``, the SSP files inside it, FMUs built
under the working directory and never into site-packages.

This is the test of a user's ``pip install quadsim``: it builds the wheel from this checkout,
makes a new environment (its dependencies come from the package index, through pip's cache),
and runs the console script there.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.integration


def _run(cmd: list[str], cwd: Path, env: dict | None = None, timeout: float = 900
         ) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env=env)
    assert proc.returncode == 0, f"{' '.join(cmd)} failed ({proc.returncode}):\n" \
                                 f"{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path]:
    """(bin folder of a fresh environment with the wheel installed, its site-packages)."""
    tmp = tmp_path_factory.mktemp("wheel")
    dist = tmp / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), str(ROOT)],
         cwd=tmp)
    wheels = sorted(dist.glob("quadsim-*.whl"))
    assert len(wheels) == 1, wheels
    env_dir = tmp / "env"
    venv.EnvBuilder(with_pip=True, clear=True).create(env_dir)
    bindir = env_dir / "bin"
    _run([str(bindir / "python"), "-m", "pip", "install", "-q", str(wheels[0])], cwd=tmp)
    site = Path(_run([str(bindir / "python"), "-c",
                      "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     cwd=tmp).stdout.strip())
    return bindir, site


def _clean_env(bindir: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{bindir}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    return env


def test_one_top_level_package_with_its_system_files(installed) -> None:
    bindir, site = installed
    top = {p.name for p in site.iterdir()} - {"__pycache__"}
    ours = {n for n in top if n.startswith("quadsim")}
    assert "quadsim" in ours
    for generic in ("components", "fmus", "orchestrator", "analysis", "ssp"):
        assert generic not in top, f"the wheel installed a top-level '{generic}'"
    assert (site / "quadsim" / "ssp" / "quadcopter.ssd").is_file()
    assert (site / "quadsim" / "ssp" / "quadcopter_thesis.ssv").is_file()


def test_scenarios_run_from_an_empty_folder(installed, tmp_path: Path) -> None:
    bindir, site = installed
    env = _clean_env(bindir)
    work = tmp_path / "empty"
    work.mkdir()
    before = sorted(p.relative_to(site) for p in (site / "quadsim").rglob("*")
                    if "__pycache__" not in p.parts)
    version = _run([str(bindir / "quadsim"), "--version"], cwd=work, env=env).stdout
    assert version.startswith("quadsim ")
    _run([str(bindir / "python"), "-m", "quadsim", "--help"], cwd=work, env=env)
    _run([str(bindir / "quadsim"), "run", "basic_thrust", "--stop-time", "1", "--quiet"],
         cwd=work, env=env)
    _run([str(bindir / "quadsim"), "run", "closed_loop", "--stop-time", "2", "--quiet"],
         cwd=work, env=env)
    for name in ("Plant", "Motor", "Battery", "Sensor", "Controller", "Pilot"):
        assert (work / "fmus" / f"{name}.fmu").is_file()
    with open(work / "results" / "closed_loop__stop=2" / "closed_loop.csv") as fh:
        rows = list(csv.reader(fh))
    header, last = rows[0], rows[-1]
    assert header[0] == "time" and float(last[0]) == pytest.approx(2.0, abs=1e-12)
    # the installed copy computes what this checkout's models compute (same code, same
    # doubles: exact); tests/components checks those numbers against the thesis's values
    from quadsim.orchestrator.application.api import simulate

    with open(work / "results" / "basic_thrust__stop=1" / "basic_thrust.csv") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == 1 + 1001
    ours = simulate("basic_thrust", stop_time=1.0, in_process=True)
    got = dict(zip(rows[0], rows[-1]))
    for col in ("plant.z", "plant.z_dot", "plant.phi"):
        assert float(got[col]) == float(ours[col][-1]), col
    assert float(got["plant.z"]) != 0.0  # it moved: not an idle comparison
    # and the closed loop is at its 1 m reference at 2 s (NED: z < 0 is up; the thesis model
    # gives -0.995 m there, this project -0.9954 m: 0.01 m separates a working loop from none)
    assert float(last[header.index("plant.z")]) == pytest.approx(-1.0, abs=0.01)
    after = sorted(p.relative_to(site) for p in (site / "quadsim").rglob("*")
                   if "__pycache__" not in p.parts)
    assert after == before, "a run wrote into site-packages"


def test_validate_with_nothing_to_check_is_an_error(installed, tmp_path: Path) -> None:
    bindir, _ = installed
    proc = subprocess.run([str(bindir / "quadsim"), "validate", str(tmp_path)], cwd=tmp_path,
                          capture_output=True, text=True, env=_clean_env(bindir), timeout=120)
    assert proc.returncode == 2 and "nothing to check" in proc.stderr


@pytest.mark.native
def test_native_fmus_build_from_the_wheel(installed, tmp_path: Path) -> None:
    """The wheel carries the C twins: ``quadsim build --native`` works from an empty folder and
    writes under it, not into the installed package."""
    bindir, site = installed
    env = _clean_env(bindir)
    work = tmp_path / "native"
    work.mkdir()
    _run([str(bindir / "quadsim"), "build", "--native"], cwd=work, env=env)
    built = sorted(p.name for p in (work / "fmus" / "native").glob("*.fmu"))
    assert {"Plant.fmu", "Battery.fmu", "Pilot.fmu"} <= set(built), built
    assert not list((site / "quadsim").rglob("*.fmu"))
