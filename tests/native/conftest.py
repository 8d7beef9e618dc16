"""Session fixtures of the native-FMU tests: the C host, compiled once (the native FMUs
themselves are ``native_fmus`` of tests/conftest.py, built and unpacked once per test run)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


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
