"""Memory of long flights: RSS across the run and the peak, per path and ``--record-every``.

Each case is one ``quadsim run`` (the command line's own code, ``--no-plots``) in a subprocess
of its own. In the child, the progress display is replaced by a probe that reads the process's
``VmRSS`` and ``VmHWM`` (``/proc/self/status``) at the first progress call at or past 10 %,
50 % and 100 % of the macro steps; the 100 % reading is taken after the last step, before the
results file is finished. The child's ``VmHWM`` after the command returns is the peak of the
whole run, writing included. The parent also samples the child's RSS (psutil, every 50 ms) as
a cross-check of the peak. Printed: a Markdown table of RSS at 10/50/100 %, the growth
100 % - 10 %, the peak during the steps, the peak of the whole run, the peak minus the RSS at
100 % (what finishing the file costs), the results file's size and the wall time.

Paths: ``in-process`` (the adapter classes in the process), ``compiled`` (the C twins linked
in), ``fmi`` (the pythonfmu FMUs through fmpy, built into a temporary folder by the
interpreter under test). Each runs ``closed_loop`` past its profile (the battery runs out and
the vehicle drops; the runs go on to the horizon).

Before/after in one run: ``--python LABEL=INTERPRETER`` (repeatable) runs every case under each
interpreter, e.g. a virtual environment of another checkout (``git worktree add``, ``pip
install -e``): ``--python before=/tmp/before/.venv/bin/python --python after=.venv/bin/python``.
Default: this interpreter, labelled ``this``.

Run: ``python benchmarks/bench_memory.py [--horizon 600] [--fmi-horizon 60] [--only in-process]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MARKS = (0.1, 0.5, 1.0)
SAMPLE_PERIOD = 0.05  # s, parent's RSS sampling
RESULT_TAG = "BENCH_MEMORY_RESULT "


def _status() -> dict[str, float]:
    """VmRSS and VmHWM of this process, MiB."""
    out = {}
    with open("/proc/self/status") as fh:
        for line in fh:
            key, _, value = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                out[key] = int(value.split()[0]) / 1024.0
    return out


def child(spec: dict) -> None:
    """One run of the command line in this process; prints the readings as one JSON line."""
    from quadsim.orchestrator.cosim import observers

    readings: dict[str, dict[str, float]] = {}

    def probe(self, fraction: float) -> None:
        for m in MARKS:
            if fraction >= m - 1e-12 and str(m) not in readings:
                readings[str(m)] = _status()

    observers.ProgressDisplay.__call__ = probe  # the CLI's progress display, called per 1 %
    from quadsim.orchestrator.cli import main

    out = Path(spec["output"])
    argv = ["run", spec["scenario"], "--stop-time", str(spec["horizon"]),
            "--record-every", str(spec["every"]), "--output", str(out), "--no-plots"]
    if spec["path"] == "in-process":
        argv.append("--in-process")
    elif spec["path"] == "compiled":
        argv.append("--compiled")
    else:
        argv += ["--fmu-dir", spec["fmu_dir"]]
    started = time.perf_counter()
    rc = main(argv)
    wall = time.perf_counter() - started
    end = _status()
    size = out.stat().st_size if out.exists() else 0
    print(RESULT_TAG + json.dumps({"rc": rc, "readings": readings, "end": end, "wall": wall,
                                   "size": size}), flush=True)


def _rss_of(pid: int) -> float | None:
    try:
        import psutil

        return psutil.Process(pid).memory_info().rss / 2**20
    except Exception:  # noqa: BLE001 (psutil missing or the child gone: /proc, or nothing)
        try:
            with open(f"/proc/{pid}/status") as fh:
                for line in fh:
                    if line.startswith("VmRSS:"):
                        return int(line.split()[1]) / 1024.0
        except OSError:
            return None
    return None


def run_case(python: str, spec: dict) -> dict:
    """A child process for ``spec``, sampled while it runs."""
    proc = subprocess.Popen([python, __file__, "--child", json.dumps(spec)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=spec["cwd"])
    samples: list[float] = []
    while proc.poll() is None:
        r = _rss_of(proc.pid)
        if r is not None:
            samples.append(r)
        time.sleep(SAMPLE_PERIOD)
    out, err = proc.communicate()
    for line in out.splitlines():
        if line.startswith(RESULT_TAG):
            res = json.loads(line[len(RESULT_TAG):])
            res["sampled_peak"] = max(samples, default=float("nan"))
            res["samples"] = len(samples)
            return res
    raise RuntimeError(f"case {spec} failed (exit {proc.returncode}):\n{err[-3000:]}")


def build_fmus(python: str, folder: Path) -> None:
    subprocess.run([python, "-m", "quadsim.fmus.build", str(folder)], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--python", action="append", default=[], metavar="LABEL=INTERPRETER")
    ap.add_argument("--scenario", default="closed_loop")
    ap.add_argument("--horizon", type=float, default=600.0,
                    help="s, in-process and compiled runs (default 600)")
    ap.add_argument("--every1-horizon", type=float, default=60.0,
                    help="s, the --record-every 1 runs (every row in memory and on disk)")
    ap.add_argument("--fmi-horizon", type=float, default=60.0, help="s, the FMI path")
    ap.add_argument("--every", type=int, default=100, help="the decimated runs' --record-every")
    ap.add_argument("--only", action="append", default=[],
                    choices=("in-process", "compiled", "fmi"), help="paths to run (default all)")
    args = ap.parse_args()
    if args.child:
        child(json.loads(args.child))
        return 0
    pythons = [(label, str(Path(py).absolute())) for label, py in
               (p.split("=", 1) for p in args.python)] or [("this", sys.executable)]
    paths = args.only or ["compiled", "in-process", "fmi"]
    cases = []
    for path in paths:
        long = args.fmi_horizon if path == "fmi" else args.horizon
        short = min(args.every1_horizon, long)
        cases += [(path, long, args.every), (path, short, 1)]
        if path != "fmi":  # the same decimation over a tenth of the horizon: independent?
            cases.append((path, long / 10, args.every))
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_memory_") as tmp:
        for label, python in pythons:
            fmu_dir = Path(tmp) / f"fmus_{label}"
            if "fmi" in paths:
                build_fmus(python, fmu_dir)
            for path, horizon, every in cases:
                spec = {"scenario": args.scenario, "path": path, "horizon": horizon,
                        "every": every, "fmu_dir": str(fmu_dir), "cwd": tmp,
                        "output": str(Path(tmp) / f"{label}_{path}_{every}.csv")}
                res = run_case(python, spec)
                Path(spec["output"]).unlink(missing_ok=True)
                rows.append((label, path, horizon, every, res))
                print(f"done: {label} {path} {horizon:g} s every {every}: "
                      f"{res['wall']:.1f} s", file=sys.stderr, flush=True)
    print(f"\nscenario {args.scenario}, 1 ms macro step, MiB (2^20 bytes); "
          f"growth = RSS(100 %) - RSS(10 %); finish = peak - RSS(100 %)\n")
    print("| code | path | horizon s | every | RSS 10 % | RSS 50 % | RSS 100 % | growth | "
          "peak steps | peak run | finish | sampled peak | file MiB | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for label, path, horizon, every, res in rows:
        r = res["readings"]
        rss = [r.get(str(m), {}).get("VmRSS", float("nan")) for m in MARKS]
        hwm_steps = r.get("1.0", {}).get("VmHWM", float("nan"))
        peak = res["end"]["VmHWM"]
        print(f"| {label} | {path} | {horizon:g} | {every} | {rss[0]:.1f} | {rss[1]:.1f} | "
              f"{rss[2]:.1f} | {rss[2] - rss[0]:+.1f} | {hwm_steps:.1f} | {peak:.1f} | "
              f"{peak - rss[2]:+.1f} | {res['sampled_peak']:.1f} | {res['size'] / 2**20:.1f} | "
              f"{res['wall']:.1f} |")
    print(f"\n{os.cpu_count()} CPUs, Python {sys.version.split()[0]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
