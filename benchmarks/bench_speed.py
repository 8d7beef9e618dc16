"""Speed of every path side by side, in one run on this machine, on the default flight.

Paths (each in its own subprocess, so its peak memory is its own):

- ``pythonfmu``: the pythonfmu FMUs through the fmpy master (Gauss-Seidel, the default)
- ``in-process``: the same adapter classes in this process
- ``native-python``: the native FMUs (C twins, FMI 2.0) under the master's Python loop
- ``native``: the native FMUs under the master's C kernel (what ``quadsim run --native`` does)
- ``compiled``: the C twins linked in (``quadsim run --compiled``)
- ``floor``: the compiled loop without recording (one row at the end)
- ``batch``: ``run_batch`` of many vehicles in one call, vehicle-steps per second, one core
- ``libcosim-native`` / ``libcosim-pythonfmu``: DNV's libcosim on the same SSD and FMUs
- ``truth``: the monolithic ground truth (shorter horizon: its cost per second is constant)

The real-time factor is simulated time / wall time of the run (assembly and instantiation
included; the FMUs and the C libraries are built before any timing). The fast paths are timed
after one 0.1 s warm-up run in the same process: their one-time cost per process (imports, the
C library's load, reading the model descriptions once), printed as "first-run overhead", is
not a cost per simulated second. Wall times on a shared machine are
noisy: compare the rows of one run, not numbers across runs. The CPU time of the process is
printed too. Targets (issue 10): native >= 40x real time, compiled >= 500x, the batch >= 1e6
vehicle-steps per second on one core.

Run: ``python benchmarks/bench_speed.py [--horizon 150] [--slow-horizon 10]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

TARGETS = {"native": 40.0, "compiled": 500.0}
TARGET_BATCH = 1e6        # vehicle-steps per second
STEP = 1e-3               # s
TRUTH_STEP = 1e-5         # s
BATCH_VEHICLES = 32
BATCH_HORIZON = 30.0      # s per vehicle
#: paths timed after one short warm-up run in the same process (their imports and the C
#: library's load are a one-time cost, printed separately)
WARM = ("in-process", "native", "compiled", "floor", "batch")
WARMUP_HORIZON = 0.1      # s


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure(kind: str, horizon: float, dirs: dict) -> dict:
    """One measurement in this process."""

    res: dict = {"kind": kind, "sim": horizon}
    if kind in WARM:  # the path's one-time set-up (imports, C library load) before timing
        t = time.perf_counter()
        _run(kind, WARMUP_HORIZON, dirs)
        res["first_run_overhead"] = time.perf_counter() - t
    t = time.perf_counter()
    c = time.process_time()
    r = _run(kind, horizon, dirs, res)
    res["wall"] = time.perf_counter() - t
    res["cpu"] = time.process_time() - c
    if r is not None and "plant.z" in r.dtype.names:
        res["final_z"] = float(r["plant.z"][-1])
    res["peak_rss_mib"] = _peak_rss_mib()
    return res


def _run(kind: str, horizon: float, dirs: dict, res: dict | None = None):
    """One run of ``kind``; returns its results (None for libcosim)."""
    from quadsim.orchestrator.application.api import simulate

    res = res if res is not None else {}
    if kind == "pythonfmu":
        r = simulate("closed_loop", stop_time=horizon, fmu_dir=dirs["pythonfmu"])
    elif kind == "in-process":
        r = simulate("closed_loop", stop_time=horizon, in_process=True)
    elif kind in ("native", "native-python"):
        from quadsim.orchestrator.cosim import master as M

        init = M.Master.__init__

        def patched(self, *a, **kw):
            kw["kernel"] = kind == "native"
            init(self, *a, **kw)
        M.Master.__init__ = patched
        r = simulate("closed_loop", stop_time=horizon, native=True, fmu_dir=dirs["native"])
    elif kind == "compiled":
        r = simulate("closed_loop", stop_time=horizon, compiled=True)
    elif kind == "floor":
        n = int(round(horizon / STEP))
        r = simulate("closed_loop", stop_time=horizon, compiled=True, record_every=n)
    elif kind == "batch":
        from quadsim.orchestrator.application.batch import run_batch

        variants = [{"imu.seed": 1 + i} for i in range(BATCH_VEHICLES)]
        out = run_batch("closed_loop", variants, stop_time=horizon)
        res["vehicle_steps"] = len(out) * int(round(horizon / STEP))
        r = out[0]
    elif kind == "truth":
        from quadsim.orchestrator.studies.truth import ground_truth

        r = ground_truth("closed_loop", stop_time=horizon, step=TRUTH_STEP)
    elif kind.startswith("libcosim"):
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

        import quadsim.orchestrator.cosim.pythonfmu_exit  # noqa: F401
        from quadsim.ssp import SSP_DIR

        log_output_level(CosimLogLevel.ERROR)
        work = Path(tempfile.mkdtemp(prefix="bench_osp_"))
        (work / "ssp").mkdir()
        for f in SSP_DIR.glob("quadcopter*.ss?"):
            shutil.copy(f, work / "ssp" / f.name)
        source = dirs["native" if kind == "libcosim-native" else "pythonfmu"]
        (work / "fmus").symlink_to(Path(source).resolve(), target_is_directory=True)
        ex = CosimExecution.from_ssp_file(ssp_path=str(work / "ssp" / "quadcopter.ssd"))
        ok = ex.simulate_until(target_time=int(round(horizon / STEP)) * 1_000_000)
        res["ok"] = bool(ok)
        r = None
    else:
        raise ValueError(f"unknown measurement {kind!r}")
    return r


def run_child(kind: str, horizon: float, dirs: dict) -> dict:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, __file__, "--measure", kind, "--horizon", str(horizon),
           "--dirs", json.dumps(dirs)]
    if kind == "batch" and shutil.which("taskset"):
        cmd = ["taskset", "-c", "0", *cmd]  # one core
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=dirs["work"], env=env)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if out.returncode != 0 or not lines:
        raise RuntimeError(f"{kind}: exit {out.returncode}: {out.stderr.strip()[-1500:]}")
    return json.loads(lines[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=150.0,
                        help="simulated s of the fast paths (default 150: the whole flight)")
    parser.add_argument("--slow-horizon", type=float, default=10.0,
                        help="simulated s of the Python and libcosim paths (default 10)")
    parser.add_argument("--truth-horizon", type=float, default=0.5,
                        help="simulated s of the ground truth (default 0.5)")
    parser.add_argument("--measure", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--dirs", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.measure:
        print(json.dumps(measure(args.measure, args.horizon, json.loads(args.dirs))),
              flush=True)
        return 0
    from quadsim.fmus.build import build_all
    from quadsim.fmus.native import build_native
    from quadsim.orchestrator.cosim.compiled import library

    work = tempfile.mkdtemp(prefix="bench_speed_")
    dirs = {"work": work, "pythonfmu": str(Path(work) / "fmus"),
            "native": str(Path(work) / "fmus" / "native")}
    build_all(dirs["pythonfmu"])
    build_native(dirs["native"], ["Plant", "Motor", "Battery", "Sensor", "Controller",
                                  "Pilot"])
    library(True)
    library(False)
    plan = [("pythonfmu", args.slow_horizon), ("in-process", args.slow_horizon),
            ("native-python", args.slow_horizon), ("native", args.horizon),
            ("compiled", args.horizon), ("floor", args.horizon),
            ("batch", BATCH_HORIZON), ("libcosim-native", args.slow_horizon),
            ("libcosim-pythonfmu", args.slow_horizon), ("truth", args.truth_horizon)]
    res = {}
    for kind, horizon in plan:
        try:
            res[kind] = run_child(kind, horizon, dirs)
        except RuntimeError as exc:
            sys.stderr.write(f"{exc}\n")
    labels = {"pythonfmu": "pythonfmu FMUs, fmpy master", "in-process": "in-process adapters",
              "native-python": "native FMUs, fmpy master, Python loop",
              "native": "native FMUs, fmpy master, C kernel (--native)",
              "compiled": "compiled C twins (--compiled)",
              "floor": "compiled, no recording (floor)",
              "batch": f"batch, {BATCH_VEHICLES} vehicles in one call (1 core)",
              "libcosim-native": "libcosim, native FMUs",
              "libcosim-pythonfmu": "libcosim, pythonfmu FMUs",
              "truth": "ground truth (monolithic RK4, 10 us)"}
    lines = [f"Machine: {platform.platform()}, {os.cpu_count()} CPUs, Python "
             f"{platform.python_version()}; load average {os.getloadavg()[0]:.1f}; scenario "
             "closed_loop, macro step 1 ms, Gauss-Seidel", "",
             "| path | simulated [s] | wall [s] | real-time factor | CPU [s] | peak RSS [MiB] | "
             "first-run overhead [s] |", "|---|---|---|---|---|---|---|"]
    for kind, label in labels.items():
        if kind not in res:
            lines.append(f"| {label} | - | failed | - | - | - | - |")
            continue
        r = res[kind]
        rtf = r["sim"] / r["wall"]
        over = r.get("first_run_overhead")
        lines.append(f"| {label} | {r['sim']:g} | {r['wall']:.3f} | {rtf:,.1f}x | "
                     f"{r['cpu']:.3f} | {r['peak_rss_mib']:.0f} | "
                     f"{'-' if over is None else f'{over:.2f}'} |")
    lines += ["", "| target | measured | met |", "|---|---|---|"]
    for kind, target in TARGETS.items():
        if kind in res:
            rtf = res[kind]["sim"] / res[kind]["wall"]
            lines.append(f"| {kind} >= {target:g}x real time | {rtf:,.1f}x | "
                         f"{'yes' if rtf >= target else 'no'} |")
    if "batch" in res:
        rate = res["batch"]["vehicle_steps"] / res["batch"]["wall"]
        lines.append(f"| batch >= {TARGET_BATCH:,.0f} vehicle-steps/s (1 core) | "
                     f"{rate:,.0f} | {'yes' if rate >= TARGET_BATCH else 'no'} |")
    if "native" in res and "compiled" in res:
        lines += ["", "final plant.z: native {:.9f} m, compiled {:.9f} m".format(
            res["native"]["final_z"], res["compiled"]["final_z"])]
    sys.stdout.write("\n".join(lines) + "\n")
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
