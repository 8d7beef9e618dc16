"""A plain C program loads every native FMU, steps it and exits 0; no binary needs Python.

The host (examples/c_host/host.c) is compiled here with cc and ``dlopen``s
``binaries/linux64/<Name>.so`` the way any FMI tool does: instantiate, set up, initialise, 1000
steps of 1 ms, read every output after each step, terminate, free, close the library.
"""

from __future__ import annotations

import math
import re
import subprocess

import pytest
from fmpy import read_model_description
from native_helpers import real_vrs, twin_names

pytestmark = pytest.mark.native

NAMES = twin_names()


@pytest.mark.parametrize("name", NAMES)
def test_c_host_runs_the_fmu(name, native_fmus, host_program):
    fmu, unzipped = native_fmus[name]
    md = read_model_description(str(fmu))
    _, vrs = real_vrs(md, ("output",))
    lib = unzipped / "binaries" / "linux64" / f"{name}.so"
    proc = subprocess.run([str(host_program), str(lib), md.guid, "1000", "0.001",
                           *map(str, vrs)], check=False, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.split("\n")[:len(vrs)]
    values = {int(vr): float(x) for vr, x in (line.split() for line in lines)}
    assert sorted(values) == sorted(vrs)
    assert all(math.isfinite(x) for x in values.values())


def test_c_host_sees_a_wrong_guid(native_fmus, host_program):
    """The binary checks the GUID it is instantiated with (fmi2Instantiate returns NULL)."""
    _, unzipped = native_fmus["Pilot"]
    lib = unzipped / "binaries" / "linux64" / "Pilot.so"
    proc = subprocess.run([str(host_program), str(lib), "not-the-guid", "1", "0.001"],
                          check=False, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "fmi2Instantiate failed" in proc.stderr
    assert "does not match this binary" in proc.stderr


def _dynamic_symbols(lib, *flags):
    proc = subprocess.run(["nm", "-D", *flags, str(lib)], check=False, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    return [line.split()[-1] for line in proc.stdout.splitlines() if line.strip()]


@pytest.mark.parametrize("name", NAMES)
def test_no_python_symbol(name, native_fmus):
    """No symbol of the binary (defined or needed) comes from Python, no library it needs is
    libpython, and it exports exactly the FMI 2.0 co-simulation functions."""
    _, unzipped = native_fmus[name]
    lib = unzipped / "binaries" / "linux64" / f"{name}.so"
    symbols = _dynamic_symbols(lib)
    assert symbols
    # the CPython API is Py*/_Py*; pythonfmu's binary needed _Py_NoneStruct
    assert not [s for s in symbols if re.match(r"_?Py", s) or "python" in s.lower()], symbols
    needed = subprocess.run(["objdump", "-p", str(lib)], check=False, capture_output=True,
                            text=True).stdout
    assert "python" not in needed.lower()
    defined = set(_dynamic_symbols(lib, "--defined-only"))
    fmi = {s for s in defined if s.startswith("fmi2")}
    assert len(fmi) == 34, sorted(fmi)
    assert defined - fmi <= {"_init", "_fini"}, sorted(defined - fmi)
