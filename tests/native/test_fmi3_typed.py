"""A small FMI 3.0 C FMU written for the tests (``data/typed3.c``: a Float64 parameter, and a
Float64, Float32, Int32, Boolean, Enumeration and String input and output) wired as two instances in an
SSD whose parameter binding (``typed.ssv``) sets a's parameter and input start values: the master
exchanges every type through the FMI 3.0 typed calls, Gauss-Seidel delivers a connection in the
same step, Jacobi one step late, and each instance's outputs equal ``fmpy.simulate_fmu`` of the
FMU alone with the same parameter and inputs."""

from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from quadsim.orchestrator.application.api import simulate

pytestmark = [pytest.mark.integration, pytest.mark.native]

DATA = Path(__file__).parent / "data"
#: the system's parameter binding (typed.ssv): a's gain, and start values of its inputs x, f
BOUND = {"gain": 3.0, "x": 2.0, "f": 0.1}
#: the outputs fmpy records (its recorder takes no String)
RECORDED = ["y", "k_out", "b_out", "e_out", "f_out"]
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
  <ssd:System name="typed">
  <ssd:ParameterBindings><ssd:ParameterBinding source="typed.ssv"/></ssd:ParameterBindings>
  <ssd:Elements>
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
    params = "".join(f'<ssv:Parameter name="a.{n}"><ssv:Real value="{v!r}"/></ssv:Parameter>'
                     for n, v in BOUND.items())
    (tmp / "typed.ssv").write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="typed"><ssv:Parameters>{params}</ssv:Parameters></ssv:ParameterSet>
""", encoding="utf-8")
    return ssd


@pytest.fixture(scope="module")
def typed_system(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("typed3")
    return _ssd(tmp), _build(tmp)


@pytest.mark.parametrize("algorithm, late", [("gauss-seidel", 0), ("jacobi", 1)])
def test_every_type_crosses_a_connection(typed_system, algorithm, late):
    r = simulate(None, ssd=typed_system[0], step_size=0.1, algorithm=algorithm,
                 record=[f"{i}.{p}" for i in "ab" for p, _, _ in PORTS])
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


def _alone(fmu: Path, inputs: np.ndarray | None = None) -> np.ndarray:
    from fmpy import simulate_fmu
    return simulate_fmu(str(fmu), start_values=BOUND if inputs is None else {}, input=inputs,
                        step_size=0.1, stop_time=0.5, output=RECORDED)


@pytest.mark.parametrize("algorithm, late", [("gauss-seidel", 0), ("jacobi", 1)])
def test_each_instance_is_the_fmu_alone_under_fmpy(typed_system, algorithm, late):
    """a with the bound parameter and start values equals ``fmpy.simulate_fmu`` with them as
    start values; b equals ``fmpy.simulate_fmu`` fed a's outputs as its inputs: the step from
    t_j takes a's outputs at t_(j+1) (Gauss-Seidel) or t_j (Jacobi). b's row at t = 0 (after
    initialisation, before any step) is left out: fmpy sets one input value there."""
    ssd, fmu = typed_system
    r = simulate(None, ssd=ssd, step_size=0.1, algorithm=algorithm,
                 record=[f"{i}.{p}" for i in "ab" for p in RECORDED])
    a = _alone(fmu)
    for name in RECORDED:
        assert [row[f"a.{name}"] for row in r] == a[name].tolist(), name
    dtypes = [("x", np.float64), ("k", np.int32), ("b", np.bool_), ("e", np.int64),
              ("f", np.float32)]
    fed = np.zeros(len(r), dtype=[("time", np.float64)] + dtypes)
    fed["time"] = a["time"]
    for (out, inp, _), (_, dtype) in zip([p for p in PORTS if p[0] in RECORDED], dtypes):
        src = a[out][1 - late:].tolist() + [a[out][-1]] * (1 - late)
        fed[inp] = np.array(src, dtype=dtype)
    b = _alone(fmu, fed)
    for name in RECORDED:
        assert [row[f"b.{name}"] for row in r][1:] == b[name][1:].tolist(), name
