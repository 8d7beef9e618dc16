"""A plain C FMI 3.0 host (examples/c_host/host3.c) loads every FMI 3.0 native FMU, steps it
(with an FMU-state round trip half-way) and exits 0, printing the same last values as the FMI
2.0 host (examples/c_host/host.c) prints for the FMI 2.0 twin; under valgrind the FMI 3.0
binary reads and writes no memory it does not own and leaks nothing. The binaries export
exactly the FMI 3.0 functions and need no Python."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
from fmpy import read_model_description
from native_helpers import twin_names

pytestmark = pytest.mark.native

HERE = Path(__file__).resolve().parent
NAMES = twin_names()


@pytest.fixture(scope="module")
def host3_program(tmp_path_factory) -> Path:
    from quadsim.fmus.native3 import fmi3_headers

    cc = shutil.which("cc") or shutil.which("gcc")
    exe = tmp_path_factory.mktemp("host3") / "host3"
    cmd = [cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(fmi3_headers()),
           str(HERE.parents[1] / "examples" / "c_host" / "host3.c"), "-o", str(exe), "-ldl",
           "-lm"]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def _outputs(md) -> list[str]:
    return [str(v.valueReference) for v in md.modelVariables
            if v.causality == "output" and v.type in ("Real", "Float64")]


@pytest.mark.parametrize("name", NAMES)
def test_c_host_runs_the_fmu_as_the_fmi2_host_does(name, native_fmus, native3_fmus,
                                                   host_program, host3_program):
    fmu3, unzipped3 = native3_fmus[name]
    fmu2, unzipped2 = native_fmus[name]
    md3, md2 = read_model_description(str(fmu3)), read_model_description(str(fmu2))
    vrs = _outputs(md2)
    assert _outputs(md3) == vrs
    run3 = subprocess.run([str(host3_program), str(unzipped3 / "binaries" / "x86_64-linux" /
                                                   f"{name}.so"), md3.guid, "1000", "0.001",
                           *vrs], check=False, capture_output=True, text=True, timeout=120)
    assert run3.returncode == 0, run3.stderr
    run2 = subprocess.run([str(host_program), str(unzipped2 / "binaries" / "linux64" /
                                                  f"{name}.so"), md2.guid, "1000", "0.001",
                           *vrs], check=False, capture_output=True, text=True, timeout=120)
    assert run2.returncode == 0, run2.stderr
    assert run3.stdout == run2.stdout  # %.17g: the same doubles


def test_c_host_sees_a_wrong_token(native3_fmus, host3_program):
    _, unzipped = native3_fmus["Pilot"]
    lib = unzipped / "binaries" / "x86_64-linux" / "Pilot.so"
    proc = subprocess.run([str(host3_program), str(lib), "{not-the-token}", "1", "0.001"],
                          check=False, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "fmi3InstantiateCoSimulation failed" in proc.stderr
    assert "does not match this binary" in proc.stderr


@pytest.mark.parametrize("name", ["Plant", "Controller"])
def test_no_memory_error_under_valgrind(name, native3_fmus, host3_program):
    assert shutil.which("valgrind"), "this test needs valgrind (Debian: apt-get install valgrind)"
    fmu, unzipped = native3_fmus[name]
    md = read_model_description(str(fmu))
    lib = unzipped / "binaries" / "x86_64-linux" / f"{name}.so"
    proc = subprocess.run(["valgrind", "-q", "--error-exitcode=9", "--leak-check=full",
                           "--errors-for-leak-kinds=definite", str(host3_program), str(lib),
                           md.guid, "200", "0.001", *_outputs(md)],
                          check=False, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr


def _dynamic_symbols(lib, *flags):
    proc = subprocess.run(["nm", "-D", *flags, str(lib)], check=False, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    return [line.split()[-1] for line in proc.stdout.splitlines() if line.strip()]


@pytest.mark.parametrize("name", NAMES)
def test_exports_exactly_the_fmi3_functions(name, native3_fmus):
    _, unzipped = native3_fmus[name]
    lib = unzipped / "binaries" / "x86_64-linux" / f"{name}.so"
    header = (unzipped / "sources" / "fmi3Functions.h").read_text()
    declared = set(re.findall(r"FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+);", header))
    assert len(declared) == 75
    defined = set(_dynamic_symbols(lib, "--defined-only"))
    assert {s for s in defined if s.startswith("fmi3")} == declared
    assert defined - declared <= {"_init", "_fini"}, sorted(defined - declared)
    symbols = _dynamic_symbols(lib)
    assert not [s for s in symbols if re.match(r"_?Py", s) or "python" in s.lower()], symbols
