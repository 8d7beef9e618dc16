"""The native FMUs under AddressSanitizer and UndefinedBehaviorSanitizer: random FMI 2.0 and 3.0
call sequences (tests/native/fuzz_driver.c, its calls in fuzz_fmi2.h and fuzz_fmi3.h) against
each twin, its wrapper and its generated glue, compiled into one program with
``-fsanitize=address,undefined -fno-sanitize-recover=all``.

The sequences are seeded (xorshift64 from the seed), so a failure is reproduced by running the
driver with the seed and iteration count the test names. Calls come in and out of order, with
NaN, infinite, huge and negative values, unknown value references and NULL arrays, steps at the
wrong time or too long for the inner-step bound, FMU states freed twice, serialised and then
truncated, bit-flipped or replaced by random bytes, and calls on a freed instance or a made-up
pointer. The statuses are the FMU's business (other tests check the words); here any
sanitizer report (an out-of-bounds or freed-memory access, undefined behaviour, a leak at exit)
fails the run: the program aborts with a non-zero status and writes its report to stderr.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from native_helpers import twin_names
from quadsim.components.catalogue import CATALOGUE

pytestmark = pytest.mark.native

HERE = Path(__file__).resolve().parent
DRIVER = HERE / "fuzz_driver.c"
SEEDS = (1, 2)
VERSIONS = ("2", "3")
ITERATIONS = 30_000  # about 0.5 s a run at -O0 under the sanitizers
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer")


def _cc(cc: str, sources: list[Path], out: Path, includes: list[Path], *, link: bool = False,
        defines: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    """Compile (``-c``) or link with the sanitizers; -O0 keeps the compiles short."""
    inc = [arg for d in includes for arg in ("-I", str(d))]
    cmd = [cc, "-std=c99", "-O0", "-g", *SANITIZE, "-Wall", "-Wextra", *defines, *inc,
           *([] if link else ["-c"]), *map(str, sources), "-o", str(out),
           *(["-lm"] if link else [])]
    return subprocess.run(cmd, capture_output=True, text=True, check=False)


def _ok(proc: subprocess.CompletedProcess) -> None:
    assert proc.returncode == 0, f"{' '.join(proc.args)}:\n{proc.stderr}"


def _twin_programs(cc: str, name: str, root: Path, common: dict[str, list[Path]]
                   ) -> dict[tuple[str, str], Path]:
    """``name``'s twin and glue (the FMU's own sources) compiled once, linked with each FMI
    version's wrapper and driver: (name, version) -> program."""
    from quadsim.fmus import native

    out = root / name
    out.mkdir()
    native.write_headers(out, [name])
    (out / native.GLUE).write_text(native.glue_text(name, "{fuzz}"))
    twin = native.NATIVE_SRC / f"{CATALOGUE[name].native}.c"
    objects = [out / "twin.o", out / "glue.o"]
    for src, obj in zip((twin, out / native.GLUE), objects):
        _ok(_cc(cc, [src], obj, [out, native.NATIVE_SRC]))
    programs = {}
    for version, objs in common.items():
        exe = out / f"fuzz{version}"
        _ok(_cc(cc, [*objects, *objs], exe, [], link=True))
        programs[name, version] = exe
    return programs


@pytest.fixture(scope="module")
def fuzzers(tmp_path_factory) -> dict[tuple[str, str], Path]:
    """One sanitized fuzz program per twin and FMI version: each wrapper and driver compiled
    once, each twin and glue once, two compiles at a time (two cores)."""
    from quadsim.fmus import native, native3

    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "the native tests need a C compiler (Debian: apt-get install gcc)"
    root = tmp_path_factory.mktemp("fuzz")
    inc2 = [native.NATIVE_SRC, native.fmi_headers()]
    inc3 = [native.NATIVE_SRC, native3.fmi3_headers()]
    jobs = [(native.NATIVE_SRC / native.WRAPPER, root / "wrapper2.o", inc2, ()),
            (DRIVER, root / "driver2.o", [*inc2, HERE], ()),
            (native3.WRAPPER3_PATH, root / "wrapper3.o", inc3, ()),
            (DRIVER, root / "driver3.o", [*inc3, HERE], ("-DFUZZ_FMI3",))]
    common = {"2": [root / "wrapper2.o", root / "driver2.o"],
              "3": [root / "wrapper3.o", root / "driver3.o"]}
    programs: dict[tuple[str, str], Path] = {}
    with ThreadPoolExecutor(max_workers=2) as pool:
        for proc in pool.map(lambda j: _cc(cc, [j[0]], j[1], j[2], defines=j[3]), jobs):
            _ok(proc)
        for built in pool.map(lambda n: _twin_programs(cc, n, root, common), twin_names()):
            programs.update(built)
    return programs


def test_every_twin_has_a_fuzzer(fuzzers):
    assert sorted(fuzzers) == sorted((n, v) for n in twin_names() for v in VERSIONS)
    assert len(twin_names()) == 7  # Plant, Motor, Battery, Sensor, Controller, Pilot, Wind


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", twin_names())
def test_no_sanitizer_report(fuzzers, name, version, seed):
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:halt_on_error=1",
               UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    proc = subprocess.run([str(fuzzers[name, version]), str(seed), str(ITERATIONS)], env=env,
                          capture_output=True, text=True, timeout=60, check=False)
    where = f"{name} (FMI {version}.0): fuzz_driver {seed} {ITERATIONS}"
    assert proc.returncode == 0, f"{where} exited {proc.returncode}:\n{proc.stderr[-6000:]}"
    assert proc.stderr == "", f"{where} wrote to stderr:\n{proc.stderr[-6000:]}"
    counts = dict(re.findall(r"(\w+)=(\d+)", proc.stdout))
    # the sequences reach the step state and restore states (the fuzzing is not all refusals)
    assert int(counts["steps_ok"]) > 1000, f"{where}: {proc.stdout}"
    assert int(counts["restores_ok"]) > 0, f"{where}: {proc.stdout}"
    assert int(counts["step_refusals"]) > 1000, f"{where}: {proc.stdout}"
