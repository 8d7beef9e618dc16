"""The exit-time heap corruption of pythonfmu 0.7 FMUs is defused
(orchestrator.cosim.pythonfmu_exit).

The bug: the FMU binary's static ``std::shared_ptr`` interpreter guard ``pyState`` is freed by
the C++ static destructors at ``exit()`` and then assigned to by the ELF destructor
``finalizePythonInterpreter`` (a use after free that valgrind reports and that made CI abort
with "corrupted double-linked list", exit status 134, at random). What makes the exit safe is
that the guard pointer is empty before ``exit()``. These tests read that pointer straight from
the loaded library (its address from the binary's ELF symbol table), so they check the
mechanism deterministically instead of waiting for a random abort: it is set while an
instance is alive and empty after :meth:`FmuSlave.free`, and a later instance still works.
"""

from __future__ import annotations

import ctypes
import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from quadsim.fmus.build import PYTHONFMU_LIBRARY
from quadsim.orchestrator.cosim import pythonfmu_exit
from quadsim.fmus.adapters import Battery
from quadsim.orchestrator.cosim.slaves import FmuSlave, LocalSlave

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
GUARD = "_ZN12_GLOBAL__N_17pyStateE"  # (anonymous namespace)::pyState


def elf_symbols(path: Path, names: set[str]) -> dict[str, int]:
    """Values (load-relative addresses) of ``names`` in the ``.symtab`` of an ELF64 LE file."""
    data = path.read_bytes()
    assert data[:4] == b"\x7fELF" and data[4] == 2 and data[5] == 1, path
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize)
                for i in range(shnum)]
    found: dict[str, int] = {}
    for sh in sections:
        if sh[1] != 2:  # SHT_SYMTAB
            continue
        strtab = sections[sh[6]]
        str_off = strtab[4]
        for k in range(sh[5] // sh[9]):
            st_name, _info, _other, _shndx, st_value, _size = struct.unpack_from(
                "<IBBHQQ", data, sh[4] + k * sh[9])
            end = data.index(b"\0", str_off + st_name)
            name = data[str_off + st_name:end].decode()
            if name in names:
                found[name] = st_value
    return found


def pythonfmu_binary(unzipped: Path) -> Path:
    """pythonfmu's own linux64 binary in an unpacked FMU (beside the FMU's binary layer,
    fmus/pythonfmu_shim.c): the library that holds the guard."""
    return unzipped / "binaries" / "linux64" / PYTHONFMU_LIBRARY


class Guard:
    """The two pointers of a loaded FMU library's ``pyState`` shared_ptr (object, control
    block). The library is pinned (one more dlopen reference), so reading stays valid after
    fmpy's ``freeLibrary`` would otherwise unload it."""

    def __init__(self, slave: FmuSlave) -> None:
        so = pythonfmu_binary(Path(slave._fmu.unzipDirectory))
        self.pin = ctypes.CDLL(str(so), mode=os.RTLD_NOLOAD | os.RTLD_NOW)
        symbols = elf_symbols(so, {GUARD, pythonfmu_exit.SYMBOL})
        assert set(symbols) == {GUARD, pythonfmu_exit.SYMBOL}, "pythonfmu binary changed"
        base = ctypes.cast(getattr(self.pin, pythonfmu_exit.SYMBOL), ctypes.c_void_p).value
        self.words = (ctypes.c_uint64 * 2).from_address(base - symbols[pythonfmu_exit.SYMBOL]
                                                       + symbols[GUARD])

    def read(self) -> tuple[int, int]:
        return int(self.words[0]), int(self.words[1])


def test_maps_parsing_finds_fmu_binaries_only() -> None:
    maps = "\n".join([
        "7f00-7f10 r--p 00000000 fe:00 1  /tmp/q/Pilot_ab/binaries/linux64/Pilot.so (deleted)",
        "7f10-7f20 r-xp 00013000 fe:00 1  /tmp/q/Pilot_ab/binaries/linux64/Pilot.so (deleted)",
        "7f20-7f30 r--p 00000000 fe:00 2  /home/u/.cache/x/Motor/binaries/linux64/Motor.so",
        "7f30-7f40 r--p 00000000 fe:00 3  /usr/lib/x86_64-linux-gnu/libc.so.6",
        "7f40-7f50 r--p 00000000 fe:00 4  /venv/site-packages/fmpy/logging/linux64/logging.so",
        "7f50-7f60 rw-p 00000000 00:00 0 ",
    ])
    assert pythonfmu_exit.loaded_fmu_binaries(maps) == [
        "/tmp/q/Pilot_ab/binaries/linux64/Pilot.so",
        "/home/u/.cache/x/Motor/binaries/linux64/Motor.so"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="linux64 FMU binaries")
def test_free_leaves_the_guard_empty_and_later_instances_work(fmu_dir: Path) -> None:
    first = FmuSlave(fmu_dir / "Battery.fmu", "battery_exit_a")
    guard = Guard(first)
    alive = guard.read()
    assert alive[0] != 0 and alive[1] != 0  # the guard exists while an instance is alive
    first.free()
    assert guard.read() == (0, 0)  # released by free
    second = FmuSlave(fmu_dir / "Battery.fmu", "battery_exit_b")
    assert guard.read() != (0, 0)  # a new instance creates a new guard
    # and it computes what the adapter computes in-process: the battery at rest for 5 steps
    local = LocalSlave(Battery, "battery_exit_local")
    values = []
    for slave in (second, local):
        slave.setup_experiment(0.0)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        for k in range(5):
            slave.set_inputs(["current_1"], [2.0])
            slave.do_step(k * 1e-3, 1e-3)
        values.append(slave.get_outputs(["v_batt", "soc"]))
    assert values[0] == values[1]
    assert 10.0 < values[0][0] < 12.6 and 0.99 < values[0][1] <= 1.0
    for slave in (second, local):
        slave.terminate()
        slave.free()
    assert guard.read() == (0, 0)  # empty: the exit-time destructors touch no heap


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="linux64 FMU binaries")
def test_release_loaded_reaches_every_mapped_pythonfmu_binary(fmu_dir: Path) -> None:
    """What runs at interpreter exit, for FMUs freed by other importers (libcosim) or not at
    all: one FMU kept alive is found in the maps and released."""
    slave = FmuSlave(fmu_dir / "Pilot.fmu", "pilot_exit")
    guard = Guard(slave)
    assert guard.read() != (0, 0)
    assert pythonfmu_exit.release_loaded() >= 1
    assert guard.read() == (0, 0)
    slave.free()


def test_a_process_that_loaded_fmus_exits_cleanly(fmu_dir: Path, tmp_path: Path) -> None:
    """Nine instances loaded and left to the interpreter's exit, in a real subprocess: exit
    status 0 and nothing on stderr (the symptom was SIGABRT and glibc's heap message)."""
    script = tmp_path / "load.py"
    script.write_text(
        "from quadsim.orchestrator.cosim.slaves import FmuSlave\n"
        "names = ['Pilot', 'Plant', 'Sensor', 'Controller', 'Battery'] + ['Motor'] * 4\n"
        f"kept = [FmuSlave({str(fmu_dir)!r} + f'/{{n}}.fmu', f'{{n.lower()}}{{i}}')\n"
        "        for i, n in enumerate(names)]\n")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert (proc.returncode, proc.stderr) == (0, "")


def libpython() -> Path:
    """The shared libpython of this interpreter (what a C host preloads to run pythonfmu FMUs)."""
    import sysconfig

    path = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    assert path.is_file() and path.suffix != ".a", f"no shared libpython here ({path})"
    return path


@pytest.mark.native
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="linux64 FMU binaries")
def test_a_c_host_exits_with_the_guard_empty(fmu_dir: Path, tmp_path: Path) -> None:
    """A host that is not Python (tests/integration/pythonfmu_exit_host.c, libpython
    preloaded) runs Battery.fmu, frees it, unloads it and returns from main. Its last exit
    handler runs after pythonfmu's C++ static destructors and before the ELF destructor that
    writes to the guard; it prints the guard's two words there. Through the FMU's binary
    (pythonfmu's behind the binary layer of fmus/pythonfmu_shim.c) the guard is empty: nothing
    is freed twice, and the host exits 0. Through pythonfmu's binary alone the guard still
    holds the block its static destructor has just freed (the words it had while the instance
    was alive), which the ELF destructor then writes through: the bug this guards against."""
    import site
    import zipfile

    import fmpy

    from quadsim.fmus.native import find_compiler, fmi_headers

    exe = tmp_path / "pythonfmu_exit_host"
    cmd = [find_compiler(), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I",
           str(fmi_headers()), str(ROOT / "tests" / "integration" / "pythonfmu_exit_host.c"),
           "-o", str(exe), "-ldl"]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    unzipped = tmp_path / "Battery"
    with zipfile.ZipFile(fmu_dir / "Battery.fmu") as z:
        z.extractall(unzipped)
    guid = fmpy.read_model_description(str(unzipped / "modelDescription.xml")).guid
    real = pythonfmu_binary(unzipped)
    symbols = elf_symbols(real, {GUARD, pythonfmu_exit.SYMBOL})
    offset = symbols[GUARD] - symbols[pythonfmu_exit.SYMBOL]
    env = dict(os.environ, LD_PRELOAD=str(libpython()), PYTHONHOME=sys.base_prefix,
               PYTHONPATH=os.pathsep.join(site.getsitepackages()))
    words = {}
    for label, library in (("layer", unzipped / "binaries" / "linux64" / "Battery.so"),
                           ("pythonfmu alone", real)):
        proc = subprocess.run([str(exe), str(library), guid, (unzipped / "resources").as_uri(),
                               str(real), str(offset), "20"], env=env, capture_output=True,
                              text=True, timeout=120)
        lines = proc.stdout.splitlines()
        assert len(lines) == 2 and lines[0].startswith("guard while alive "), (label, proc)
        alive = lines[0].split()[-2:]
        assert alive != ["0", "0"], label  # the instance had a guard
        words[label] = (alive, lines[1].split()[1:], proc)
    alive, at_exit, proc = words["layer"]
    assert at_exit == ["0", "0"], proc
    assert (proc.returncode, proc.stderr) == (0, ""), proc
    alive, at_exit, proc = words["pythonfmu alone"]
    assert at_exit == alive, proc  # dangling: freed, still pointed to (exit status at random)
