"""The pythonfmu FMUs run their own code, in a host that has only fmpy, numpy and scipy.

Each FMU packs its models under module names unique to the FMU and the build, so: any
sequence of loading, freeing and reloading the six FMUs in one process works (before, the
first FMU's ``components`` package stayed in ``sys.modules`` after its folder was removed and
every later FMU failed to instantiate); and two builds of different sources, alive in one
process, each compute with their own code. The second build here differs in one constant: the
plant's default gravity (1.62 m/s2, the Moon's, instead of the thesis's 9.81), which the FMU's
model description and its code both carry, so a plant climbing on four rotors at 3000 rad/s
tells the two apart: each FMU's altitude equals, to the bit, what this project's own model
computes in this process with that gravity and the as-wired mass weight/g that follows
from it (the same code on the same doubles).

The host is a fresh virtual environment without this project; the script ends with
``os._exit`` after flushing its output, which skips pythonfmu 0.7's faulty exit-time
destructors (see docs/contributing.md, "Known upstream bugs": a non-Python or plain Python
host is exposed to that upstream bug).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import venv
from pathlib import Path

import pytest

from quadsim.fmus.build import PROJECT_DIRS, build_one

pytestmark = pytest.mark.integration

NAMES = ("Plant", "Motor", "Battery", "Sensor", "Controller", "Pilot")
MOON = 1.62      # m/s2
THESIS_G = 9.81  # m/s2
T = 0.5          # s

SCRIPT = r'''
import json, os, sys
from fmpy import simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy import read_model_description, extract

out = []
W = {"omega_1": 3000.0, "omega_2": 3000.0, "omega_3": 3000.0, "omega_4": 3000.0}
def run(path, stop=%(T)r):
    start = W if path.endswith("Plant.fmu") else {}
    r = simulate_fmu(path, stop_time=stop, step_size=1e-3, output_interval=stop,
                     start_values=start)
    return {n: float(r[n][-1]) for n in r.dtype.names}

folder, other = sys.argv[1], sys.argv[2]
names = %(names)r
# every FMU, then again in reverse order, then the first twice in a row
for order in (names, names[::-1], names[:1] * 2):
    for n in order:
        try:
            last = run(f"{folder}/{n}.fmu")
            out.append([n, "ok", last.get("z")])
        except Exception as exc:
            out.append([n, "failed", str(exc)])
# two builds of Plant alive at once, each stepped: their own gravity
slaves = []
for path in (f"{folder}/Plant.fmu", f"{other}/Plant.fmu", f"{folder}/Plant.fmu"):
    md = read_model_description(path)
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                  modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=f"p{len(slaves)}")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([v.valueReference for v in md.modelVariables if v.name in W], [3000.0] * 4)
    s.exitInitializationMode()
    slaves.append((s, {v.name: v.valueReference for v in md.modelVariables}))
for k in range(%(n)d):
    for s, vr in slaves:
        s.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
out.append(["alive", [s.getReal([vr["z"]])[0] for s, vr in slaves]])
for s, _ in slaves:
    s.terminate()
    s.freeInstance()
print(json.dumps(out), flush=True)
os._exit(0)
'''


@pytest.fixture(scope="module")
def bare_python(tmp_path_factory) -> Path:
    """A fresh environment with fmpy, numpy and scipy only (no quadsim, no pythonfmu)."""
    env = tmp_path_factory.mktemp("bare") / "env"
    venv.EnvBuilder(with_pip=True, clear=True).create(env)
    py = env / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "fmpy", "numpy", "scipy"],
                   check=True, capture_output=True, text=True, timeout=900)
    probe = subprocess.run([str(py), "-c", "import quadsim"], capture_output=True, text=True,
                           cwd=env.parent)
    assert probe.returncode != 0, "the bare environment must not have quadsim"
    return py


@pytest.fixture(scope="module")
def moon_build(tmp_path_factory) -> Path:
    """Plant.fmu built from a copy of the sources whose default gravity is the Moon's."""
    src = tmp_path_factory.mktemp("moon_src")
    dirs = []
    for d in PROJECT_DIRS:
        shutil.copytree(d, src / d.name, ignore=shutil.ignore_patterns("__pycache__", "*.fmu",
                                                                       "native"))
        dirs.append(src / d.name)
    params = src / "components" / "parameters.py"
    text = params.read_text()
    assert f"G = {THESIS_G}" in text
    params.write_text(text.replace(f"G = {THESIS_G}", f"G = {MOON}", 1))
    out = tmp_path_factory.mktemp("moon")
    build_one("Plant", out, project_dirs=dirs)
    return out


def test_any_load_order_and_two_builds_in_one_plain_python(bare_python: Path, fmu_dir: Path,
                                                           moon_build: Path,
                                                           tmp_path: Path) -> None:
    n = int(round(T / 1e-3))
    script = tmp_path / "host.py"
    script.write_text(SCRIPT % {"T": T, "names": list(NAMES), "n": n})
    proc = subprocess.run([str(bare_python), str(script), str(fmu_dir), str(moon_build)],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("[")]
    assert proc.returncode == 0 and lines, proc.stderr[-3000:]
    out = json.loads(lines[-1])
    runs, alive = out[:-1], out[-1]
    assert [r[1] for r in runs] == ["ok"] * len(runs), runs
    assert len(runs) == 2 * len(NAMES) + 2
    earth, moon = _climb(THESIS_G, n), _climb(MOON, n)
    assert earth < 0 and moon < 0 and abs(moon - earth) > 0.1  # both climb, differently
    # fmpy's simulate_fmu accumulates its time (t += h), the model sees those t: the last bits
    # may differ from the k*h of _climb, hence 1e-12 relative; the four runs are identical
    plant = [r[2] for r in runs if r[0] == "Plant"]
    assert plant == [plant[0]] * 4 and plant[0] == pytest.approx(earth, rel=1e-12)
    assert alive == ["alive", [earth, moon, earth]]


def _climb(g: float, n: int) -> float:
    """plant.z after n steps of 1 ms at 3000 rad/s on every rotor, this project's model."""
    from quadsim.components import parameters as P
    from quadsim.fmus.adapters import adapter_class
    from quadsim.orchestrator.cosim.slaves import LocalSlave

    s = LocalSlave(adapter_class("Plant"), "plant")
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    # the as-wired mass is weight/g (parameters.M_AS_WIRED): it follows the gravity too
    s.set_values({"g": g, "m": P.WEIGHT / g, **{f"omega_{i}": 3000.0 for i in range(1, 5)}})
    s.exit_initialization_mode()
    for k in range(n):
        s.do_step(k * 1e-3, 1e-3)
    return s.get_outputs(["z"])[0]


EDITED = r'''
import json, os, sys
from fmpy import read_model_description, extract, calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE)

messages = []
def log(env, name, status, category, message):
    messages.append((message or b"").decode())
callbacks = fmi2CallbackFunctions()
callbacks.logger = fmi2CallbackLoggerTYPE(log)
callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
W = ("omega_1", "omega_2", "omega_3", "omega_4")
out = []
for i, path in enumerate(sys.argv[1:]):
    md = read_model_description(path)
    folder = str(extract(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"p{i}")
    try:
        s.instantiate(callbacks=callbacks, loggingOn=True)  # pythonfmu logs it only so
    except Exception as exc:
        out.append([folder, "refused", [m for m in messages if "other code" in m]])
        continue
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr[n] for n in W], [3000.0] * 4)
    s.exitInitializationMode()
    for k in range(%(n)d):
        s.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
    out.append([folder, "ran", s.getReal([vr["z"]])[0]])
    s.terminate()
    s.freeInstance()
print(json.dumps(out), flush=True)
os._exit(0)
'''


def test_a_hand_edited_copy_is_refused_beside_its_original(fmu_dir: Path,
                                                           tmp_path: Path) -> None:
    """A copy of Plant.fmu whose carried parameters.py was edited by hand (the Moon's gravity)
    keeps the original's module names. In one process (through fmpy), whichever of the two is
    loaded first runs its own code (its altitude equals, to the bit, this project's model with
    its gravity: the same code on the same doubles), and the other is refused at
    fmi2Instantiate with a message naming both folders, instead of silently running the first
    one's code. In either order."""
    import sys
    import zipfile

    original = fmu_dir / "Plant.fmu"
    edited = tmp_path / "edited" / "Plant.fmu"
    edited.parent.mkdir()
    with zipfile.ZipFile(original) as z, zipfile.ZipFile(edited, "w") as out:
        changed = 0
        for info in z.infolist():
            data = z.read(info)
            if info.filename.endswith("/components/parameters.py"):
                text = data.decode()
                assert f"G = {THESIS_G}" in text
                data = text.replace(f"G = {THESIS_G}", f"G = {MOON}", 1).encode()
                changed += 1
            out.writestr(info, data)
        assert changed == 1
    n = int(round(T / 1e-3))
    script = tmp_path / "host.py"
    script.write_text(EDITED % {"n": n})
    climbs = {str(original): _climb(THESIS_G, n), str(edited): _climb(MOON, n)}
    for first, second in ((original, edited), (edited, original)):
        proc = subprocess.run([sys.executable, str(script), str(first), str(second)],
                              capture_output=True, text=True, timeout=300, cwd=tmp_path)
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("[")]
        assert proc.returncode == 0 and lines, proc.stderr[-3000:]
        (folder1, what1, z1), (folder2, what2, messages) = json.loads(lines[-1])
        assert (what1, what2) == ("ran", "refused"), lines[-1]
        assert z1 == climbs[str(first)]
        assert len(messages) == 1, messages
        assert f"{folder2}/resources/_quadsim_plant_" in messages[0], messages[0]
        assert f"{folder1}/resources/_quadsim_plant_" in messages[0], messages[0]
