"""Session fixtures: the FMUs are built once per test run into a temporary folder."""

from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
TOY_SCRIPT = HERE / "fmu_toy_model.py"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Folder holding the six project FMUs and the toy FMU (``ToySlave.fmu``), built once."""
    from quadsim.fmus.build import FMUS, build_one, build_script

    out = tmp_path_factory.mktemp("fmus")
    build_script(TOY_SCRIPT, out)
    errors = {}
    for name in FMUS:
        try:
            build_one(name, out)
        except Exception as exc:  # recorded and reported by the tests that need this FMU
            errors[name] = exc
    (out / "build_errors.txt").write_text("\n".join(f"{k}: {v}" for k, v in errors.items()))
    return out


def fmu_path(fmu_dir: Path, name: str) -> Path:
    path = fmu_dir / f"{name}.fmu"
    if not path.is_file():
        errors = (fmu_dir / "build_errors.txt").read_text()
        raise AssertionError(f"{name}.fmu was not built: {errors}")
    return path
