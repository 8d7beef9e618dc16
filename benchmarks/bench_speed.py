"""Speed of every path side by side, in one run on this machine.

The FMI path (Jacobi, Gauss-Seidel), the in-process path, the ground truth and libcosim running
ssp/quadcopter.ssd with the same FMUs; FMU build time; peak memory.

Each measurement runs in its own subprocess (``--measure KIND``), so the peak resident set
(``resource.getrusage(RUSAGE_SELF).ru_maxrss`` of that child) belongs to one path only. The
real-time factor is simulated time / wall time of the run itself (FMU loading and the model
description parsing excluded for neither path: both include instantiation). The ground truth is
timed over a shorter horizon (``--truth-horizon``, its cost per simulated second is constant).
Targets (issue 4): FMI >= 20x real time, >= 3x faster than libcosim, in-process >= 100x. Where
one is missed, the in-process path is profiled with cProfile and the top entries are printed.

Run: ``python benchmarks/bench_speed.py [--horizon 5] [--truth-horizon 0.5]``.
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
sys.path.insert(0, str(ROOT))

TARGET_FMI_RTF = 20.0
TARGET_FMI_OVER_LIBCOSIM = 3.0
TARGET_IN_PROCESS_RTF = 100.0
STEP = 1e-3            # s, the macro step of every co-simulation path
TRUTH_STEP = 1e-5      # s, the ground truth's default RK4 step
PROFILE_ROWS = 18


def _peak_rss_mib() -> float:
    kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    return kib / 1024.0


def measure(kind: str, horizon: float, fmu_dir: str) -> dict:
    """One measurement in this process; returns wall time, simulated time and peak RSS."""
    from quadsim.orchestrator.api import simulate

    result: dict = {"kind": kind}
    if kind == "build":
        from quadsim.fmus.build import build_all
        out = tempfile.mkdtemp(prefix="bench_build_")
        t = time.perf_counter()
        build_all(out)
        result["wall"] = time.perf_counter() - t
        shutil.rmtree(out, ignore_errors=True)
    elif kind in ("fmi-jacobi", "fmi-gauss-seidel", "inproc-jacobi", "inproc-gauss-seidel"):
        transport, alg = kind.split("-", 1)
        t = time.perf_counter()
        r = simulate("closed_loop", stop_time=horizon, step_size=STEP, algorithm=alg,
                     in_process=transport == "inproc", fmu_dir=fmu_dir)
        result["wall"] = time.perf_counter() - t
        result["final_z"] = float(r["plant.z"][-1])
    elif kind == "truth":
        from quadsim.orchestrator.studies.truth import ground_truth
        t = time.perf_counter()
        r = ground_truth("closed_loop", stop_time=horizon, step=TRUTH_STEP)
        result["wall"] = time.perf_counter() - t
    elif kind == "libcosim":
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        from quadsim.orchestrator.ssp.generate import SSP_DIR

        log_output_level(CosimLogLevel.ERROR)
        work = Path(tempfile.mkdtemp(prefix="bench_osp_"))
        (work / "ssp").mkdir()
        for f in SSP_DIR.glob("quadcopter*.ss?"):
            shutil.copy(f, work / "ssp" / f.name)
        (work / "fmus").symlink_to(Path(fmu_dir).resolve(), target_is_directory=True)
        t = time.perf_counter()
        ex = CosimExecution.from_ssp_file(ssp_path=str(work / "ssp" / "quadcopter.ssd"))
        # timed without an observer: libcosim's last-value observer reads every variable of
        # every slave after each step, which halves its speed (measured: 1.4x -> 1.0x real
        # time); it is added for the last step only, to read the final values
        n_steps = int(round(horizon / STEP))
        ok = ex.simulate_until(target_time=(n_steps - 1) * 1_000_000)
        obs = CosimObserver.create_last_value()
        ex.add_observer(obs)
        ok = ex.simulate_until(target_time=n_steps * 1_000_000) and ok
        result["wall"] = time.perf_counter() - t
        index = {s.name.decode(): s.index for s in ex.slave_infos()}
        refs = {v.name.decode(): v.reference for v in ex.slave_variables(index["plant"])}
        result["final_z"] = obs.last_real_values(index["plant"], [refs["z"]])[0]
        result["ok"] = bool(ok)
        shutil.rmtree(work, ignore_errors=True)
    else:
        raise ValueError(f"unknown measurement {kind!r}")
    result["sim"] = horizon
    result["peak_rss_mib"] = _peak_rss_mib()
    return result


def run_child(kind: str, horizon: float, fmu_dir: str) -> dict:
    """Run one measurement in a fresh interpreter and read the JSON line it prints."""
    out = subprocess.run([sys.executable, __file__, "--measure", kind, "--horizon",
                          str(horizon), "--fmu-dir", fmu_dir], capture_output=True,
                         text=True, cwd=ROOT)
    lines = [ln for ln in out.stdout.strip().splitlines() if ln.startswith("{")]
    if out.returncode != 0 or not lines:
        raise RuntimeError(f"measurement {kind}: child exited {out.returncode}: "
                           f"{out.stderr.strip()[-800:]}")
    return json.loads(lines[-1])


def profile_in_process(horizon: float) -> str:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from profile_closed_loop import profile_top

    return profile_top(horizon, True, "gauss-seidel", PROFILE_ROWS, sort="tottime",
                       step_size=STEP)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=5.0, help="simulated s (default 5)")
    parser.add_argument("--truth-horizon", type=float, default=0.5,
                        help="simulated s of the ground-truth timing (default 0.5)")
    parser.add_argument("--fmu-dir", default=None, help="FMUs (default: built fresh)")
    parser.add_argument("--measure", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.measure:
        print(json.dumps(measure(args.measure, args.horizon, args.fmu_dir)), flush=True)
        return 0
    fmu_dir = args.fmu_dir
    if fmu_dir is None:
        fmu_dir = tempfile.mkdtemp(prefix="bench_fmus_")
        from quadsim.fmus.build import build_all
        build_all(fmu_dir)
    res = {k: run_child(k, args.horizon, fmu_dir) for k in
           ("fmi-jacobi", "fmi-gauss-seidel", "inproc-jacobi", "inproc-gauss-seidel",
            "libcosim")}
    res["truth"] = run_child("truth", args.truth_horizon, fmu_dir)
    res["build"] = run_child("build", 0.0, fmu_dir)
    rtf = {k: v["sim"] / v["wall"] for k, v in res.items() if k != "build"}
    out = [f"Machine: {platform.platform()}, {os.cpu_count()} CPUs, Python "
           f"{platform.python_version()}; scenario closed_loop, {args.horizon:g} s at "
           f"h = {STEP * 1e3:g} ms (ground truth: {args.truth_horizon:g} s at "
           f"h = {TRUTH_STEP:g} s)", "",
           "| path | wall [s] | real-time factor | peak RSS [MiB] |", "|---|---|---|---|"]
    labels = {"fmi-jacobi": "FMI (fmpy), Jacobi", "fmi-gauss-seidel": "FMI (fmpy), Gauss-Seidel",
              "inproc-jacobi": "in-process, Jacobi", "inproc-gauss-seidel":
              "in-process, Gauss-Seidel", "libcosim": "libcosim (same SSD and FMUs)",
              "truth": "ground truth (monolithic RK4)"}
    for k, label in labels.items():
        out.append(f"| {label} | {res[k]['wall']:.2f} | {rtf[k]:.2f}x | "
                   f"{res[k]['peak_rss_mib']:.0f} |")
    out.append(f"| FMU build (build_all, 6 FMUs) | {res['build']['wall']:.2f} | - | "
               f"{res['build']['peak_rss_mib']:.0f} |")
    fmi = rtf["fmi-jacobi"]
    ratio = fmi / rtf["libcosim"]
    inproc = max(rtf["inproc-jacobi"], rtf["inproc-gauss-seidel"])
    dz = abs(res["fmi-jacobi"]["final_z"] - res["libcosim"]["final_z"])
    out += ["", "| target | measured | met |", "|---|---|---|",
            f"| FMI >= {TARGET_FMI_RTF:g}x real time | {fmi:.2f}x | "
            f"{'yes' if fmi >= TARGET_FMI_RTF else 'no'} |",
            f"| FMI >= {TARGET_FMI_OVER_LIBCOSIM:g}x libcosim | {ratio:.2f}x | "
            f"{'yes' if ratio >= TARGET_FMI_OVER_LIBCOSIM else 'no'} |",
            f"| in-process >= {TARGET_IN_PROCESS_RTF:g}x real time | {inproc:.2f}x | "
            f"{'yes' if inproc >= TARGET_IN_PROCESS_RTF else 'no'} |",
            "", f"libcosim vs our Jacobi run, final plant.z: |difference| = {dz:.3g} m"]
    sys.stdout.write("\n".join(out) + "\n")
    if fmi < TARGET_FMI_RTF or inproc < TARGET_IN_PROCESS_RTF or ratio < TARGET_FMI_OVER_LIBCOSIM:
        sys.stdout.write("\nTarget missed: cProfile of the in-process path "
                         f"({min(1.0, args.horizon):g} s, sorted by own time):\n\n")
        sys.stdout.write(profile_in_process(min(1.0, args.horizon)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
