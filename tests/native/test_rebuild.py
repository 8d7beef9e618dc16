"""An FMU rebuilt from its own sources/ (as a tool on another platform does) gives identical
results.

The sources are taken out of the built FMU, compiled with cc in a temporary folder with no flag
but the include path, C99 and libm (the FMI 2.0 rule for <SourceFiles>: every listed file
compiled, sources/ on the include path), and packed with the FMU's model description into a new
FMU; both run the same seeded input sequence and every output and local must be equal. The
rebuild is compiled without optimisation (-O0 against the build's -O2): the twins' results do not
depend on it (no fused multiply-add, no extended precision on x86-64).
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from xml.etree.ElementTree import fromstring

import numpy as np
import pytest
from native_helpers import NativeInstance, first_difference, run_pair, unzip

pytestmark = pytest.mark.native

INPUT_RANGES = {"Plant": (2000.0, 3000.0), "Battery": (0.0, 20.0), "Pilot": (0.0, 0.0),
                "Wind": (0.0, 0.0)}
PARAMS = {"Wind": {"steady": True, "steady_x": 1.0, "gust": True, "gust_start_y": 0.5,
                   "gust_amplitude_y": 2.0, "turbulence": True, "turbulence_period": 0.002,
                   "turbulence_heading": 0.3, "seed": 2}}
"""parameters of the run (default: the FMU's): the wind's gust, turbulence and heading on"""


def _rebuild(fmu, tmp_path):
    """Compile the FMU's listed source files with cc alone and repack; the new FMU's path."""
    with zipfile.ZipFile(fmu) as zf:
        md = zf.read("modelDescription.xml")
        names = zf.namelist()
        zf.extractall(tmp_path / "original")
    name = fromstring(md).find("CoSimulation").get("modelIdentifier")
    listed = [f.get("name") for f in fromstring(md).find("CoSimulation").find("SourceFiles")]
    src = tmp_path / "original" / "sources"
    cc = shutil.which("cc") or shutil.which("gcc")
    lib = tmp_path / f"{name}.so"
    proc = subprocess.run([cc, "-std=c99", "-fPIC", "-shared", "-I", str(src),
                           *[str(src / f) for f in listed], "-o", str(lib), "-lm"],
                          check=False, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    rebuilt = tmp_path / "rebuilt" / f"{name}.fmu"
    rebuilt.parent.mkdir()
    with zipfile.ZipFile(rebuilt, "w") as zf:
        zf.writestr("modelDescription.xml", md)
        zf.write(lib, f"binaries/linux64/{name}.so")
        for n in names:
            if n.startswith("sources/"):
                zf.write(tmp_path / "original" / n, n)
    return rebuilt


@pytest.mark.parametrize("name", sorted(INPUT_RANGES))
def test_rebuilt_from_sources_gives_identical_results(name, native_fmus, tmp_path):
    fmu, unzipped = native_fmus[name]
    rebuilt = _rebuild(fmu, tmp_path)
    rng = np.random.default_rng([4, sorted(INPUT_RANGES).index(name)])
    n = 3000
    lo, hi = INPUT_RANGES[name]
    n_inputs = {"Plant": 4, "Battery": 4, "Pilot": 0, "Wind": 0}[name]
    inputs = rng.uniform(lo, hi, (n, n_inputs))
    h = rng.uniform(5e-4, 2e-3, n)
    a_inst = NativeInstance(fmu, unzipped, "a")
    b_inst = NativeInstance(rebuilt, unzip(rebuilt, tmp_path / "rebuilt_unzipped"), "b")
    try:
        a, b, names = run_pair(a_inst, b_inst, PARAMS.get(name, {}), inputs, h)
    finally:
        a_inst.close()
        b_inst.close()
    assert np.array_equal(a, b), first_difference(a, b, names)
    assert np.isfinite(a).all()
