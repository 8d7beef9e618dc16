"""The native FMUs under AddressSanitizer and UndefinedBehaviorSanitizer: random FMI 2.0 call
sequences (tests/native/fuzz_driver.c) against each twin, its wrapper and its generated glue,
compiled into one program with ``-fsanitize=address,undefined -fno-sanitize-recover=all``.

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

pytestmark = pytest.mark.native

HERE = Path(__file__).resolve().parent
DRIVER = HERE / "fuzz_driver.c"
SEEDS = (1, 2)
ITERATIONS = 60_000  # about 1 s a run at -O0 under the sanitizers
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer")


def _cc(cc: str, sources: list[Path], out: Path, includes: list[Path], *, link: bool = False
        ) -> subprocess.CompletedProcess:
    """Compile (``-c``) or link with the sanitizers; -O0 keeps the seven compiles short."""
    inc = [arg for d in includes for arg in ("-I", str(d))]
    cmd = [cc, "-std=c99", "-O0", "-g", *SANITIZE, "-Wall", "-Wextra", *inc,
           *([] if link else ["-c"]), *map(str, sources), "-o", str(out),
           *(["-lm"] if link else [])]
    return subprocess.run(cmd, capture_output=True, text=True, check=False)


def _twin_program(cc: str, name: str, root: Path, common: list[Path]
                  ) -> tuple[str, Path, subprocess.CompletedProcess]:
    """The driver linked with ``name``'s twin and glue (the FMU's own sources) and the
    wrapper."""
    from quadsim.fmus import native

    out = root / name
    out.mkdir()
    native.write_headers(out, [name])
    (out / native.GLUE).write_text(native.glue_text(name, "{fuzz}"))
    twin = [p for p in native.source_files(name) if p.suffix == ".c" and p.name != native.WRAPPER]
    exe = out / "fuzz"
    proc = _cc(cc, [*twin, out / native.GLUE, *common], exe,
               [out, native.NATIVE_SRC, native.fmi_headers()], link=True)
    return name, exe, proc


@pytest.fixture(scope="module")
def fuzzers(tmp_path_factory) -> dict[str, Path]:
    """One sanitized fuzz program per twin: the wrapper and the driver compiled once, each
    twin with its glue, two compiles at a time (two cores)."""
    from quadsim.fmus import native

    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "the native tests need a C compiler (Debian: apt-get install gcc)"
    root = tmp_path_factory.mktemp("fuzz")
    includes = [native.NATIVE_SRC, native.fmi_headers()]
    common = [root / "wrapper.o", root / "driver.o"]
    with ThreadPoolExecutor(max_workers=2) as pool:
        jobs = [pool.submit(_cc, cc, [src], obj, includes)
                for src, obj in zip((native.NATIVE_SRC / native.WRAPPER, DRIVER), common)]
        for job in jobs:
            proc = job.result()
            assert proc.returncode == 0, f"compiling {proc.args}:\n{proc.stderr}"
        built = list(pool.map(lambda n: _twin_program(cc, n, root, common), twin_names()))
    for name, _, proc in built:
        assert proc.returncode == 0, f"{name}: compiling the fuzz driver failed:\n{proc.stderr}"
    return {name: exe for name, exe, _ in built}


def test_every_twin_has_a_fuzzer(fuzzers):
    assert sorted(fuzzers) == sorted(twin_names())
    assert len(fuzzers) == 7  # Plant, Motor, Battery, Sensor, Controller, Pilot, Wind


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", twin_names())
def test_no_sanitizer_report(fuzzers, name, seed):
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:halt_on_error=1",
               UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    proc = subprocess.run([str(fuzzers[name]), str(seed), str(ITERATIONS)], env=env,
                          capture_output=True, text=True, timeout=60, check=False)
    where = f"{name}: fuzz_driver {seed} {ITERATIONS}"
    assert proc.returncode == 0, f"{where} exited {proc.returncode}:\n{proc.stderr[-6000:]}"
    assert proc.stderr == "", f"{where} wrote to stderr:\n{proc.stderr[-6000:]}"
    counts = dict(re.findall(r"(\w+)=(\d+)", proc.stdout))
    # the sequences reach the step state and restore states (the fuzzing is not all refusals)
    assert int(counts["steps_ok"]) > 1000, f"{where}: {proc.stdout}"
    assert int(counts["restores_ok"]) > 0, f"{where}: {proc.stdout}"
    assert int(counts["step_refusals"]) > 1000, f"{where}: {proc.stdout}"
