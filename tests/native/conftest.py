"""Session fixtures of the native-FMU tests: every native FMU whose C twin exists is built once
per test run into a temporary folder (and unpacked once); the C host is compiled once."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="session")
def native_fmus(tmp_path_factory) -> dict[str, tuple[Path, Path]]:
    """FMU name -> (path of the built native FMU, the folder it is unpacked in)."""
    from native_helpers import twin_names, unzip
    from quadsim.fmus.native import build_native

    out = tmp_path_factory.mktemp("native")
    paths = build_native(out / "fmus", twin_names())
    return {p.stem: (p, unzip(p, out / "unzipped" / p.stem)) for p in paths}


@pytest.fixture(scope="session")
def native3_fmus(tmp_path_factory) -> dict[str, tuple[Path, Path]]:
    """FMU name -> (path of the built FMI 3.0 native FMU, the folder it is unpacked in)."""
    from native_helpers import twin_names, unzip
    from quadsim.fmus.native3 import build_native3

    out = tmp_path_factory.mktemp("native3")
    paths = build_native3(out / "fmus", twin_names())
    return {p.stem: (p, unzip(p, out / "unzipped" / p.stem)) for p in paths}


@pytest.fixture(scope="session")
def host_program(tmp_path_factory) -> Path:
    """examples/c_host/host.c compiled with cc against fmpy's FMI 2.0 headers."""
    from quadsim.fmus.native import fmi_headers

    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "the native tests need a C compiler (Debian: apt-get install gcc)"
    exe = tmp_path_factory.mktemp("host") / "host"
    cmd = [cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(fmi_headers()),
           str(HERE.parents[1] / "examples" / "c_host" / "host.c"), "-o", str(exe), "-ldl",
           "-lm"]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe
