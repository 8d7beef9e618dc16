"""Start-up cost of the command line: CPU time (user + sys) and peak RSS of a fresh process.

Cases, each a child process of its own (``python -m quadsim ...``, the console script's code):

- ``import``: ``python -c "import quadsim"``
- ``version``: ``quadsim --version`` (target: <= 0.2 s of CPU)
- ``help``: ``quadsim --help``
- ``run``: ``quadsim run basic_thrust --compiled --stop-time 0.01 --no-plots --quiet``
  (target: <= 0.6 s of CPU)
- ``run+plots``: the same run with its plots (matplotlib), for comparison

The child's CPU time and ``ru_maxrss`` come from ``os.wait4`` (that child alone). Every case
runs once first (the compiled library is built, the bytecode caches are written: the state of
an installed package), then ``--repeat`` times (>= 5), the cases interleaved so that the load
of a shared machine spreads over all of them. Printed: a Markdown table of the medians (and
min-max), and each target with the ratio measured/target (<= 1 is met).

The children run with ``PYTHONDONTWRITEBYTECODE`` removed from their environment: Python then
keeps the ``.pyc`` files of the project's modules, as it does for a wheel install; with it set
and no cache every start compiles the modules again (about 0.15 s more for ``--version``, 0.35 s
more for the run, on the 2-core machine of the project).

Before/after in one run: ``--python LABEL=INTERPRETER`` (repeatable), e.g. the virtual
environment of another checkout: ``--python before=/tmp/before/bin/python --python
after=.venv/bin/python``. Default: this interpreter, labelled ``this``.

Run: ``python benchmarks/bench_startup.py [--repeat 7] [--only version,run]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

#: case -> the arguments after the interpreter (``{out}``: a results file in a temporary folder)
CASES = {
    "import": ["-c", "import quadsim"],
    "version": ["-m", "quadsim", "--version"],
    "help": ["-m", "quadsim", "--help"],
    "run": ["-m", "quadsim", "run", "basic_thrust", "--compiled", "--stop-time", "0.01",
            "--no-plots", "--quiet", "--output", "{out}"],
    "run+plots": ["-m", "quadsim", "run", "basic_thrust", "--compiled", "--stop-time", "0.01",
                  "--quiet", "--output", "{out}"],
}
#: case -> CPU seconds (user + sys) the issue asks for at most
TARGETS = {"version": 0.2, "run": 0.6}


def measure(python: str, args: list[str], folder: Path) -> tuple[float, float]:
    """(CPU s, peak RSS MiB) of one child ``python args`` in ``folder``."""
    out = str(folder / "run" / "basic_thrust.csv")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    proc = subprocess.Popen([python, *(a.replace("{out}", out) for a in args)], cwd=folder,
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert proc.stderr is not None
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed ({proc.returncode}): "
                         f"{err.decode(errors='replace')[-2000:]}")
    return usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--repeat", type=int, default=7, help="timed runs of each case (>= 5)")
    ap.add_argument("--only", default=",".join(CASES), help="comma-separated cases")
    ap.add_argument("--python", action="append", default=[], metavar="LABEL=INTERPRETER")
    args = ap.parse_args(argv)
    if args.repeat < 5:
        ap.error("--repeat: at least 5")
    cases = [c for c in args.only.split(",") if c]
    unknown = sorted(set(cases) - set(CASES))
    if unknown:
        ap.error(f"--only: unknown case(s) {', '.join(unknown)} (known: {', '.join(CASES)})")
    pythons = dict(p.split("=", 1) for p in args.python) or {"this": sys.executable}
    runs: dict[tuple[str, str], list[tuple[float, float]]] = {}
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp:
        folder = Path(tmp)
        for label, python in pythons.items():  # warm-up: library built, bytecode cached
            for case in cases:
                measure(python, CASES[case], folder)
        for _ in range(args.repeat):
            for label, python in pythons.items():
                for case in cases:
                    runs.setdefault((label, case), []).append(
                        measure(python, CASES[case], folder))
    print(f"CPU time (user + sys) and peak RSS of the child, median of {args.repeat} "
          f"interleaved runs ({os.cpu_count()} CPUs, Python {sys.version.split()[0]})\n")
    print("| interpreter | case | CPU s (median) | min - max | peak RSS MiB | target | ratio |")
    print("|---|---|---|---|---|---|---|")
    for (label, case), values in runs.items():
        cpu = [v[0] for v in values]
        med = statistics.median(cpu)
        target = TARGETS.get(case)
        print(f"| {label} | {case} | {med:.3f} | {min(cpu):.3f} - {max(cpu):.3f} | "
              f"{statistics.median(v[1] for v in values):.0f} | "
              f"{'' if target is None else f'<= {target:g}'} | "
              f"{'' if target is None else f'{med / target:.2f}'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
