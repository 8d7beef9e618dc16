"""Fixtures of the FMU tests: the project's pythonfmu FMUs (``pythonfmu_fmus``, built once for
every test folder) beside the toy FMU (``ToySlave.fmu``) of this folder."""

from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
TOY_SCRIPT = HERE / "fmu_toy_model.py"


@pytest.fixture(scope="session")
def fmus_and_toy(pythonfmu_fmus: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder holding the project FMUs of ``pythonfmu_fmus`` (links, not rebuilt) and the toy
    FMU ``ToySlave.fmu``, built once."""
    from quadsim.fmus.build import build_script

    out = tmp_path_factory.mktemp("fmus_and_toy") / "fmus"
    out.mkdir()
    for fmu in pythonfmu_fmus.glob("*.fmu"):
        (out / fmu.name).symlink_to(fmu)
    (out.parent / "build_errors.txt").write_bytes(
        (pythonfmu_fmus.parent / "build_errors.txt").read_bytes())
    build_script(TOY_SCRIPT, out)
    return out


def fmu_path(fmu_dir: Path, name: str) -> Path:
    """``<fmu_dir>/<name>.fmu``; an FMU that was not built fails the test with its build error."""
    path = fmu_dir / f"{name}.fmu"
    if not path.is_file():
        errors = (fmu_dir.parent / "build_errors.txt").read_text(encoding="utf-8")
        raise AssertionError(f"{name}.fmu was not built: {errors}")
    return path
