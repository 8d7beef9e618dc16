"""Speed of every path and peer, measured the same way, on the default flight (closed_loop,
1 ms macro step, Gauss-Seidel).

Every row is a fresh process running the flight to a short and to a long stop time; the cost
of a simulated second is the difference of the two divided by the difference of the stop
times, so the start-up (imports, building or loading the FMUs, assembly, the first-run costs)
cancels. CPU time is user + sys of that process and its children (``os.wait4``), wall time
the clock around it. The runs are interleaved (repetition 1 of every row, then 2, ...), and
the table gives the median over the repetitions and the spread (lowest - highest). The real-
time factor is simulated seconds per CPU (or wall) second.

Rows:

- ``cli-csv``, ``cli-parquet``, ``cli-mat``: ``quadsim run closed_loop --compiled --output
  F --no-plots``: the CLI with its results file (every 1 ms row written)
- ``compiled``, ``native``, ``in-process``, ``pythonfmu``: ``quadsim.simulate`` of each path
  (rows kept in memory, no file)
- ``libcosim-native``, ``libcosim-pythonfmu``: DNV's libcosim (libcosimpy) on the same SSD
  and the same FMUs (as tests/integration/test_libcosim_ssd.py runs it), no observer
- ``floor``: ``benchmarks/floor_loop.c``, the same loop over the C twins' model code with no
  FMI, no checks and no recording, compiled with ``gcc -O2`` at run time from the state a
  compiled run has after its initial exchange (its final ``plant.z`` is checked against the
  compiled run's)

Targets: the CLI with its CSV >= 100x real time in CPU time (issue 19), with Parquet or MAT
>= 200x; the compiled loop within 2x of the floor.

Run ``nice -n 5 python benchmarks/bench_speed.py`` (three repetitions, about 15 min on 2
cores) or ``--quick`` (shorter flights, about 3 min); ``--only compiled,floor`` for some rows.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FLOOR_SRC = Path(__file__).resolve().with_name("floor_loop.c")
STEP = 1e-3
#: row -> (label, short and long stop times [s], quick ones)
ROWS = {
    "cli-csv": ("CLI --compiled, CSV results file", (10, 310), (10, 60)),
    "cli-parquet": ("CLI --compiled, Parquet results file", (10, 310), (10, 60)),
    "cli-mat": ("CLI --compiled, MAT results file", (10, 310), (10, 60)),
    "compiled": ("compiled C twins, in memory", (10, 310), (10, 60)),
    "floor": ("floor: plain C loop, no FMI/checks/recording", (10, 310), (10, 60)),
    "native": ("native FMUs, C kernel (--native)", (10, 110), (5, 25)),
    "libcosim-native": ("libcosim, native FMUs", (2, 22), (1, 6)),
    "in-process": ("in-process adapters (--in-process)", (1, 6), (0.5, 2)),
    "pythonfmu": ("pythonfmu FMUs, fmpy master (default)", (1, 6), (0.5, 2)),
    "libcosim-pythonfmu": ("libcosim, pythonfmu FMUs", (1, 6), (0.5, 2)),
}
TARGETS = {"cli-csv": 100.0, "cli-parquet": 200.0, "cli-mat": 200.0}
FLOOR_RATIO = 2.0


# --------------------------------------------------------------------------------------------
# what a row's process runs
# --------------------------------------------------------------------------------------------
def child(kind: str, stop: float, dirs: dict) -> None:
    """One flight of ``kind`` to ``stop`` s in this process (a child of the benchmark)."""
    if kind.startswith("libcosim"):
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

        import quadsim.orchestrator.cosim.pythonfmu_exit  # noqa: F401

        log_output_level(CosimLogLevel.ERROR)
        ssd = Path(dirs["libcosim-" + kind.split("-")[1]]) / "ssp" / "quadcopter.ssd"
        ex = CosimExecution.from_ssp_file(ssp_path=str(ssd))
        assert ex.simulate_until(target_time=int(round(stop / STEP)) * 1_000_000)
        return
    from quadsim.orchestrator.application.api import simulate

    if kind == "compiled":
        r = simulate("closed_loop", stop_time=stop, compiled=True)
    elif kind == "native":
        r = simulate("closed_loop", stop_time=stop, native=True, fmu_dir=dirs["native"])
    elif kind == "in-process":
        r = simulate("closed_loop", stop_time=stop, in_process=True)
    elif kind == "pythonfmu":
        r = simulate("closed_loop", stop_time=stop, fmu_dir=dirs["pythonfmu"])
    else:
        raise ValueError(kind)
    print(json.dumps({"z": float(r["plant.z"][-1])}))


def command(kind: str, stop: float, dirs: dict) -> list[str]:
    if kind.startswith("cli-"):
        ext = kind.split("-")[1]
        return [str(Path(sys.executable).with_name("quadsim")), "run", "closed_loop",
                "--compiled", "--stop-time", f"{stop:g}", "--no-plots", "--quiet",
                "--output", str(Path(dirs["work"]) / f"out.{ext}")]
    if kind == "floor":
        return [dirs["floor"], f"{stop:g}"]
    return [sys.executable, __file__, "--child", kind, "--stop", f"{stop:g}",
            "--dirs", json.dumps(dirs)]


def timed(cmd: list[str], cwd: str) -> tuple[float, float, str]:
    """(CPU s: user + sys of the process and its children, wall s, its stdout)."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    out, err = proc.stdout.read(), proc.stderr.read()
    _, status, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {proc.returncode}: "
                           f"{err.decode(errors='replace')[-1500:]}")
    return ru.ru_utime + ru.ru_stime, wall, out.decode()


# --------------------------------------------------------------------------------------------
# set-up: FMUs, libcosim folders, the floor program
# --------------------------------------------------------------------------------------------
def _libcosim_folder(work: Path, name: str, fmus: str) -> str:
    from quadsim.ssp import SSP_DIR

    folder = work / f"libcosim-{name}"
    (folder / "ssp").mkdir(parents=True)
    for f in SSP_DIR.glob("quadcopter*.ss?"):
        shutil.copy(f, folder / "ssp" / f.name)
    (folder / "fmus").symlink_to(Path(fmus).resolve(), target_is_directory=True)
    return str(folder)


def _c_array(ctype: str, name: str, values, aligned: bool = False) -> str:
    vals = ", ".join(values) if values else "0"
    align = " __attribute__((aligned(16)))" if aligned else ""  # a private block of doubles
    return f"static {ctype} {name}[]{align} = {{{vals}}};\n"


def floor_data(path: Path) -> float:
    """Write ``floor_data.h`` from the state of a compiled closed_loop run after its initial
    exchange (captured when its kernel starts); returns that run's final plant.z at 1 s, for
    the check."""
    from quadsim.orchestrator.application.api import simulate
    from quadsim.orchestrator.cosim import compiled

    seen: dict = {}
    init = compiled.KernelRun.__init__

    def capture(self, plans, order, jacobi, buffer, *args, **kwargs):
        if not seen:
            seen.update(plans=list(plans), order=list(order), jacobi=jacobi,
                        buffer=buffer.copy(),
                        state=[(p.slave.v.copy(), bytes(p.slave.extra), p.slave.unit.dirty,
                                p.slave.unit.time) for p in plans], t0=args[1], h=args[2])
        init(self, plans, order, jacobi, buffer, *args, **kwargs)

    compiled.KernelRun.__init__ = capture
    try:
        z_ref = float(simulate("closed_loop", stop_time=1.0, compiled=True)["plant.z"][-1])
    finally:
        compiled.KernelRun.__init__ = init
    assert not seen["jacobi"], "the floor loop is Gauss-Seidel, the default"
    text = [f"#define FLOOR_N_UNITS {len(seen['plans'])}\n",
            f"static const double FLOOR_T0 = {seen['t0']!r}, FLOOR_H = {seen['h']!r};\n",
            _c_array("double", "floor_buf", [repr(float(x)) for x in seen["buffer"]]),
            _c_array("const long", "floor_order", [str(int(i)) for i in seen["order"]])]
    units, z_index = [], None
    for j, (p, (v, extra, dirty, t)) in enumerate(zip(seen["plans"], seen["state"])):
        s = p.slave
        text.append(f"extern const qs_model QS_MODEL_{s.fmu.upper()};\n")
        text.append(_c_array("double", f"v{j}", [repr(float(x)) for x in v]))
        text.append(_c_array("unsigned char", f"x{j}", [str(b) for b in extra], True))
        text.append(_c_array("const unsigned", f"in_vr{j}",
                             [str(s._vr(n)) for n in p.in_names]))
        text.append(_c_array("const long", f"in_src{j}", [str(int(i)) for i in p.src]))
        text.append(_c_array("const unsigned", f"out_vr{j}",
                             [str(s._vr(n)) for n in p.out_names]))
        units.append(f"{{&QS_MODEL_{s.fmu.upper()}, v{j}, x{j}, {p.n}, {len(p.in_names)}, "
                     f"in_vr{j}, in_src{j}, {len(p.out_names)}, out_vr{j}, {p.out_off}, "
                     f"{int(dirty)}, {t!r}}}")
        if p.name == "plant":
            z_index = p.out_off + list(p.out_names).index("z")
    text.append("static floor_unit floor_units[] = {\n    " + ",\n    ".join(units) + "};\n")
    text.append(f"#define FLOOR_Z {z_index}\n")
    path.write_text("".join(text))
    return z_ref


def build_floor(work: Path) -> tuple[str, float, float]:
    """The floor program, compiled with gcc -O2 (the C twins' code, their generated headers,
    floor_data.h); returns (its path, its plant.z after 1 s, the compiled run's)."""
    from quadsim.components.catalogue import CATALOGUE
    from quadsim.fmus import native

    gen = work / "floor_gen"
    gen.mkdir()
    z_ref = floor_data(gen / "floor_data.h")
    names = [n for n, e in CATALOGUE.items() if (native.NATIVE_SRC / f"{e.native}.c").is_file()]
    native.write_headers(gen, names)
    srcs = [str(native.NATIVE_SRC / f"{CATALOGUE[n].native}.c") for n in names]
    exe = work / "floor_loop"
    cmd = ["gcc", "-O2", "-std=c99", "-I", str(gen), "-I", str(native.NATIVE_SRC),
           str(FLOOR_SRC), *srcs, "-o", str(exe), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    z = float(subprocess.run([str(exe), "1"], check=True, capture_output=True,
                             text=True).stdout)
    return str(exe), z, z_ref


def setup(kinds: list[str]) -> dict:
    from quadsim.fmus.build import build_all
    from quadsim.fmus.native import build_native
    from quadsim.orchestrator.cosim.compiled import library

    work = Path(tempfile.mkdtemp(prefix="bench_speed_"))
    dirs = {"work": str(work), "pythonfmu": str(work / "fmus"),
            "native": str(work / "fmus" / "native")}
    if {"pythonfmu", "libcosim-pythonfmu"} & set(kinds):
        build_all(dirs["pythonfmu"])
    if {"native", "libcosim-native"} & set(kinds):
        build_native(dirs["native"], ["Plant", "Motor", "Battery", "Sensor", "Controller",
                                      "Pilot"])
    library(True)
    library(False)
    for name in ("native", "pythonfmu"):
        if f"libcosim-{name}" in kinds:
            dirs[f"libcosim-{name}"] = _libcosim_folder(work, name, dirs[name])
    if "floor" in kinds:
        dirs["floor"], dirs["floor_z"], dirs["compiled_z"] = build_floor(work)
    return dirs


# --------------------------------------------------------------------------------------------
# the table
# --------------------------------------------------------------------------------------------
def measure(kinds: list[str], reps: int, quick: bool, dirs: dict) -> dict:
    """kind -> list of (CPU s, wall s) per simulated second, one per repetition."""
    out: dict = {k: [] for k in kinds}
    for rep in range(reps):
        for kind in kinds:
            short, long_ = ROWS[kind][2 if quick else 1]
            c0, w0, _ = timed(command(kind, short, dirs), dirs["work"])
            c1, w1, _ = timed(command(kind, long_, dirs), dirs["work"])
            span = long_ - short
            out[kind].append(((c1 - c0) / span, (w1 - w0) / span))
            sys.stderr.write(f"rep {rep + 1}/{reps} {kind}: {span / max(c1 - c0, 1e-9):,.0f}x "
                             f"CPU, {span / max(w1 - w0, 1e-9):,.0f}x wall\n")
    return out


def _rtf(costs: list[float]) -> tuple[float, float, float]:
    """Median, lowest and highest real-time factor of per-simulated-second costs."""
    f = [1.0 / c if c > 0 else float("inf") for c in costs]
    return statistics.median(f), min(f), max(f)


def table(res: dict, dirs: dict, reps: int, quick: bool) -> str:
    lines = [f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; {platform.platform()}, "
             f"{os.cpu_count()} cores, Python {platform.python_version()}; load average "
             f"{os.getloadavg()[0]:.1f}; {reps} interleaved repetitions"
             f"{' (--quick)' if quick else ''}", "",
             "| row | stop times [s] | CPU real-time factor, median (spread) | "
             "wall real-time factor, median (spread) | CPU per simulated s [ms] |",
             "|---|---|---|---|---|"]
    for kind, costs in res.items():
        if not costs:
            continue
        short, long_ = ROWS[kind][2 if quick else 1]
        cm, clo, chi = _rtf([c for c, _ in costs])
        wm, wlo, whi = _rtf([w for _, w in costs])
        lines.append(f"| {ROWS[kind][0]} | {short:g} / {long_:g} | {cm:,.1f}x ({clo:,.1f}-"
                     f"{chi:,.1f}) | {wm:,.1f}x ({wlo:,.1f}-{whi:,.1f}) | "
                     f"{1e3 * statistics.median(c for c, _ in costs):.3f} |")
    lines += ["", "| target | measured (CPU, median) | ratio to target | met |",
              "|---|---|---|---|"]
    for kind, target in TARGETS.items():
        if res.get(kind):
            m = _rtf([c for c, _ in res[kind]])[0]
            lines.append(f"| {ROWS[kind][0]} >= {target:g}x real time | {m:,.1f}x | "
                         f"{m / target:.2f} | {'yes' if m >= target else 'no'} |")
    if res.get("compiled") and res.get("floor"):
        ratio = (statistics.median(c for c, _ in res["compiled"])
                 / statistics.median(c for c, _ in res["floor"]))
        lines.append(f"| compiled loop within {FLOOR_RATIO:g}x of the floor | {ratio:.2f}x the "
                     f"floor's CPU time | {FLOOR_RATIO / ratio:.2f} | "
                     f"{'yes' if ratio <= FLOOR_RATIO else 'no'} |")
    if "floor_z" in dirs:
        lines += ["", f"plant.z after 1 s: floor {dirs['floor_z']!r} m, compiled run "
                      f"{dirs['compiled_z']!r} m"
                      f" ({'identical' if dirs['floor_z'] == dirs['compiled_z'] else 'DIFFER'})"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=3, help="repetitions (default 3)")
    parser.add_argument("--quick", action="store_true", help="shorter flights (a few minutes)")
    parser.add_argument("--only", default="", help="comma-separated rows (default: all): "
                        + ", ".join(ROWS))
    parser.add_argument("--json", default=None, help="also write the measurements here")
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--stop", type=float, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--dirs", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        child(args.child, args.stop, json.loads(args.dirs))
        return 0
    kinds = [k for k in (args.only.split(",") if args.only else ROWS) if k]
    unknown = set(kinds) - set(ROWS)
    if unknown:
        parser.error(f"unknown rows {sorted(unknown)}; known: {', '.join(ROWS)}")
    dirs = setup(kinds)
    try:
        res = measure(kinds, args.reps, args.quick, dirs)
        if args.json:
            Path(args.json).write_text(json.dumps(res, indent=1))
        sys.stdout.write(table(res, dirs, args.reps, args.quick))
    finally:
        shutil.rmtree(dirs["work"], ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
