"""The master on a system of other FMUs: Integer, Boolean, String and Real ports, parameters
from a parameter binding, the system's own DefaultExperiment, through ``quadsim run --ssd``.

Two small C FMUs written for this test (``cfmus/``): ``Counter`` (count += increment each
step; odd; y = gain*count; label = prefix + count) and ``Sink`` (after each step its outputs
hold the inputs of that step). The expected values are exact integers, booleans, strings and
small multiples of 0.5, so every comparison is exact (tolerance 0).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import uuid
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadsim.orchestrator.application.api import simulate
from quadsim.orchestrator.cli import main

pytestmark = [pytest.mark.native, pytest.mark.integration]

HERE = Path(__file__).resolve().parent / "cfmus"

# name, causality, variability, type, start (None: no start attribute)
COUNTER = [("increment", "parameter", "fixed", "Integer", "1"),
           ("gain", "parameter", "fixed", "Real", "2.0"),
           ("prefix", "parameter", "fixed", "String", "n"),
           ("count", "output", "discrete", "Integer", None),
           ("odd", "output", "discrete", "Boolean", None),
           ("y", "output", "discrete", "Real", None),
           ("label", "output", "discrete", "String", None)]
SINK = [("k_in", "input", "discrete", "Integer", "0"),
        ("b_in", "input", "discrete", "Boolean", "false"),
        ("r_in", "input", "discrete", "Real", "0.0"),
        ("s_in", "input", "discrete", "String", ""),
        ("k_out", "output", "discrete", "Integer", None),
        ("b_out", "output", "discrete", "Boolean", None),
        ("r_out", "output", "discrete", "Real", None),
        ("s_out", "output", "discrete", "String", None),
        ("s_len", "output", "discrete", "Integer", None)]
INCREMENT, GAIN, PREFIX = 3, 0.5, "c"   # the parameter binding's values
STOP, STEP = 0.02, 0.001                # the system's DefaultExperiment and OSP step


def _model_description(name: str, variables: list) -> str:
    rows, outputs = [], []
    for vr, (var, causality, variability, typ, start) in enumerate(variables):
        initial = ' initial="exact"' if causality == "output" else ""
        start_attr = f' start="{start}"' if start is not None else ""
        if causality == "output":
            start_attr = {"Integer": ' start="0"', "Boolean": ' start="false"',
                          "Real": ' start="0"', "String": ' start=""'}[typ]
            outputs.append(vr + 1)
        rows.append(f'    <ScalarVariable name="{var}" valueReference="{vr}" '
                    f'causality="{causality}" variability="{variability}"{initial}>'
                    f'<{typ}{start_attr}/></ScalarVariable>')
    outs = "\n".join(f'      <Unknown index="{i}" dependencies=""/>' for i in outputs)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{{{uuid.uuid4()}}}"
    generationTool="quadsim tests" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="{STOP}" stepSize="{STEP}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{outs}
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


def _build(name: str, source: str, variables: list, out: Path) -> Path:
    import fmpy

    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    assert cc, "the typed-exchange tests need a C compiler (cc)"
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    so = out / f"{name}.so"
    subprocess.run([cc, "-std=c99", "-O1", "-Wall", "-Werror", "-fPIC", "-shared", "-I",
                    str(headers), "-I", str(HERE), str(HERE / source), "-o", str(so)],
                   check=True, capture_output=True, text=True)
    fmu = out / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", _model_description(name, variables))
        z.write(so, f"binaries/linux64/{name}.so")
    so.unlink()
    return fmu


SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" version="1.0" name="typed">
  <ssd:System name="typed">
    <ssd:ParameterBindings><ssd:ParameterBinding source="typed.ssv"/></ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="counter" source="Counter.fmu">
        <ssd:Connectors>
          <ssd:Connector name="count" kind="output"><ssc:Integer/></ssd:Connector>
          <ssd:Connector name="odd" kind="output"><ssc:Boolean/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="label" kind="output"><ssc:String/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="sink" source="Sink.fmu">
        <ssd:Connectors>
          <ssd:Connector name="k_in" kind="input"><ssc:Integer/></ssd:Connector>
          <ssd:Connector name="b_in" kind="input"><ssc:Boolean/></ssd:Connector>
          <ssd:Connector name="r_in" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="s_in" kind="input"><ssc:String/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="counter" startConnector="count" endElement="sink" endConnector="k_in"/>
      <ssd:Connection startElement="counter" startConnector="odd" endElement="sink" endConnector="b_in"/>
      <ssd:Connection startElement="counter" startConnector="y" endElement="sink" endConnector="r_in"/>
      <ssd:Connection startElement="counter" startConnector="label" endElement="sink" endConnector="s_in"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="%(stop)s">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="%(step)s"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""

SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="typed">
  <ssv:Parameters>
    <ssv:Parameter name="counter.increment"><ssv:Integer value="%(inc)d"/></ssv:Parameter>
    <ssv:Parameter name="counter.gain"><ssv:Real value="%(gain)r"/></ssv:Parameter>
    <ssv:Parameter name="counter.prefix"><ssv:String value="%(prefix)s"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


@pytest.fixture(scope="module")
def system(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("typed")
    _build("Counter", "counter.c", COUNTER, folder)
    _build("Sink", "sink.c", SINK, folder)
    (folder / "typed.ssv").write_text(SSV % {"inc": INCREMENT, "gain": GAIN, "prefix": PREFIX})
    ssd = folder / "typed.ssd"
    ssd.write_text(SSD % {"stop": STOP, "step": STEP})
    return ssd


def _expected_counter(n_rows: int) -> dict[str, list]:
    k = np.arange(n_rows)
    count = INCREMENT * k
    return {"count": count.tolist(), "odd": [bool(c % 2) for c in count],
            "y": (GAIN * count).tolist(), "label": [f"{PREFIX}{c}" for c in count]}


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_typed_values_cross_with_the_scheme_s_delay(system: Path, algorithm: str) -> None:
    """Jacobi: the sink sees the counter's previous output (one step late); Gauss-Seidel in
    causal order (counter, then sink): the same step. Every output of both is recorded."""
    res = simulate(None, ssd=system, algorithm=algorithm)
    t = res["time"]
    n = len(t)
    assert n == round(STOP / STEP) + 1 and t[-1] == pytest.approx(STOP, abs=1e-12)
    exp = _expected_counter(n)
    assert res["counter.count"].tolist() == exp["count"]
    assert [bool(v) for v in res["counter.odd"]] == exp["odd"]
    assert res["counter.y"].tolist() == exp["y"]
    assert list(res["counter.label"][1:]) == exp["label"][1:]
    lag = 1 if algorithm == "jacobi" else 0
    # from the second row on, row k of the sink holds the counter's row k - lag
    for j in range(1 + lag, n):
        i = j - lag
        assert res["sink.k_out"][j] == exp["count"][i]
        assert bool(res["sink.b_out"][j]) == exp["odd"][i]
        assert res["sink.r_out"][j] == exp["y"][i]
        assert res["sink.s_out"][j] == exp["label"][i]
        assert res["sink.s_len"][j] == len(exp["label"][i])


def test_each_fmu_alone_under_fmpy_gives_the_same_outputs(system: Path) -> None:
    """The counter's columns equal fmpy.simulate_fmu of Counter.fmu alone with the same
    parameter values (fmpy records its numeric outputs)."""
    from fmpy import simulate_fmu

    ours = simulate(None, ssd=system, algorithm="jacobi")
    alone = simulate_fmu(str(system.parent / "Counter.fmu"), stop_time=STOP,
                         step_size=STEP, output_interval=STEP,
                         start_values={"increment": INCREMENT, "gain": GAIN,
                                       "prefix": PREFIX},
                         output=["count", "odd", "y"])
    m = min(len(alone), len(ours))
    assert m >= round(STOP / STEP)
    np.testing.assert_array_equal(alone["time"][:m], ours["time"][:m])
    for name in ("count", "odd", "y"):
        np.testing.assert_array_equal(alone[name][:m].astype(float),
                                      ours[f"counter.{name}"][:m].astype(float))


def test_quadsim_run_ssd_without_a_scenario(system: Path, tmp_path: Path) -> None:
    """The command line runs the system as it stands: its DefaultExperiment's stop time, its
    step, its parameter binding; the CSV holds every output (strings included)."""
    out = tmp_path / "typed.csv"
    assert main(["run", "--ssd", str(system), "--output", str(out), "--quiet"]) == 0
    text = out.read_text().splitlines()
    header = text[0].split(",")
    assert header[0] == "time" and "counter.label" in header and "sink.s_len" in header
    assert len(text) == 1 + round(STOP / STEP) + 1
    last = dict(zip(header, text[-1].split(",")))
    n = round(STOP / STEP)
    assert float(last["counter.count"]) == INCREMENT * n
    assert last["counter.label"] == f"{PREFIX}{INCREMENT * n}"


def test_a_connection_between_different_types_is_refused_before_loading(
        system: Path, tmp_path: Path, capsys) -> None:
    text = system.read_text().replace('startConnector="count" endElement="sink" '
                                      'endConnector="k_in"',
                                      'startConnector="count" endElement="sink" '
                                      'endConnector="r_in"')
    text = text.replace('startConnector="y" endElement="sink" endConnector="r_in"',
                        'startConnector="y" endElement="sink" endConnector="k_in"')
    bad = system.parent / "mixed.ssd"
    bad.write_text(text)
    status = main(["run", "--ssd", str(bad), "--output", str(tmp_path / "x.csv"), "--quiet"])
    err = capsys.readouterr().err
    assert status == 1 and "mixed.ssd" in err and "Integer" in err and "Real" in err
    assert not (tmp_path / "x.csv").exists()
