"""A small FMI 3.0 C FMU written for the tests (``data/typed3.c``: a Float64 parameter, and a
Float64, Float32, Int32, Boolean, Enumeration and String input and output) wired as two instances in an
SSD: the master exchanges every type through the FMI 3.0 typed calls, Gauss-Seidel delivers a
connection in the same step, Jacobi one step late."""

from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from quadsim.orchestrator.application.api import simulate

pytestmark = [pytest.mark.integration, pytest.mark.native]

DATA = Path(__file__).parent / "data"
PORTS = [("y", "x", "Real"), ("k_out", "k", "Integer"), ("b_out", "b", "Boolean"),
         ("e_out", "e", "Enumeration"), ("s_out", "s", "String"), ("f_out", "f", "Real")]


def _build(tmp: Path) -> Path:
    """Typed.fmu: the C file, and a stub returning fmi3Error for every other FMI 3.0 call
    (fmpy looks every function up when it loads the binary)."""
    from fmpy.fmi3 import FMU3Slave
    from quadsim.fmus.native import find_compiler
    from quadsim.fmus.native3 import fmi3_headers

    source = (DATA / "typed3.c").read_text(encoding="utf-8")
    stubs = [n for n in dir(FMU3Slave) if n.startswith("fmi3") and f"{n}(" not in source]
    (tmp / "stubs.c").write_text("".join(f"int {n}(void) {{ return 3; }}\n" for n in stubs))
    binary = tmp / "Typed.so"
    subprocess.run([find_compiler(), "-shared", "-fPIC", "-O1", f"-I{fmi3_headers()}",
                    str(DATA / "typed3.c"), str(tmp / "stubs.c"), "-o", str(binary)],
                   check=True)
    fmu = tmp / "Typed.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.write(DATA / "typed3.xml", "modelDescription.xml")
        z.write(binary, "binaries/x86_64-linux/Typed.so")
    return fmu


def _ssd(tmp: Path) -> Path:
    def connectors(kind: str, index: int) -> str:
        def ctype(t: str) -> str:
            return '<ssc:Enumeration name="Level"/>' if t == "Enumeration" else f"<ssc:{t}/>"
        return "".join(f'<ssd:Connector name="{p[index]}" kind="{kind}">{ctype(p[2])}'
                       f"</ssd:Connector>" for p in PORTS)

    links = "".join(f'<ssd:Connection startElement="a" startConnector="{o}" endElement="b" '
                    f'endConnector="{i}"/>' for o, i, _ in PORTS)
    text = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="typed">
  <ssd:System name="typed"><ssd:Elements>
    <ssd:Component name="a" type="application/x-fmu-sharedlibrary" source="Typed.fmu">
      <ssd:Connectors>{connectors("output", 0)}</ssd:Connectors></ssd:Component>
    <ssd:Component name="b" type="application/x-fmu-sharedlibrary" source="Typed.fmu">
      <ssd:Connectors>{connectors("input", 1)}{connectors("output", 0)}</ssd:Connectors>
    </ssd:Component>
  </ssd:Elements><ssd:Connections>{links}</ssd:Connections></ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.5"/>
</ssd:SystemStructureDescription>
"""
    ssd = tmp / "typed.ssd"
    ssd.write_text(text, encoding="utf-8")
    return ssd


@pytest.fixture(scope="module")
def typed_system(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("typed3")
    _build(tmp)
    return _ssd(tmp)


@pytest.mark.parametrize("algorithm, late", [("gauss-seidel", 0), ("jacobi", 1)])
def test_every_type_crosses_a_connection(typed_system, algorithm, late):
    r = simulate(None, ssd=typed_system, step_size=0.1, algorithm=algorithm,
                 overrides={"a.gain": 3.0, "a.x": 2.0, "a.f": 0.1}, record=[f"{i}.{p}" for i in "ab"
                                                    for p, _, _ in PORTS])
    assert len(r) == 6
    last = r[-1]
    n = 5  # steps done
    # a: gain 3, x 2, its other inputs at their start values (k 0, b false, e low, s "a")
    assert (last["a.y"], last["a.k_out"], bool(last["a.b_out"]), last["a.e_out"],
            last["a.s_out"]) == (7.0, n, True, 2, "a+")
    # b: a's outputs of the same step (Gauss-Seidel) or of the step before (Jacobi)
    assert last["b.y"] == 2.0 * 7.0 + 1.0  # b's gain stays 2
    assert last["b.k_out"] == (n - late) + n
    assert (bool(last["b.b_out"]), last["b.e_out"], last["b.s_out"]) == (False, 1, "a++")
    # Float32: a.f is 0.1 rounded to float32; f_out = f + n in float arithmetic; the value
    # crosses the float64 exchange exactly
    f32 = np.float32
    a_f_out = f32(f32(0.1) + f32(n))
    assert last["a.f_out"] == float(a_f_out)
    b_f = a_f_out if not late else f32(f32(0.1) + f32(n - 1))
    assert last["b.f_out"] == float(f32(b_f + f32(n)))
