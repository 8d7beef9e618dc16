"""``quadsim compare`` of wide results files: CPU and wall time against the number of columns.

Each file has ``time`` and N - 1 columns of 100 rows. For each width the script runs
``quadsim compare A A --tolerance 0`` in a fresh subprocess (the import cost included, as a
user sees it), the widths interleaved, ``--repeat`` times, and prints the medians of the
child's CPU time (user + system, from ``os.wait4``) and wall time, with the CPU ratio to the
narrowest width. A width above :data:`quadsim.orchestrator.studies.compare.MAX_COLUMNS` is
refused from the header: its line shows how long the refusal takes.

Run: ``python benchmarks/bench_compare_wide.py [--widths 1000,2000,10000,1000001]
[--repeat 3]`` (measured 2026-12-22 on the shared 2-core machine: 2000 columns took 22.6 s of
CPU before the fix, 1.3 s after; 10 000 columns 2.9 s).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROWS = 100


def write_wide(path: Path, n: int, rows: int = ROWS) -> Path:
    """A CSV of ``n`` columns (``time`` and ``c0`` ...), ``rows`` rows."""
    with open(path, "w") as fh:
        fh.write("time," + ",".join(f"c{i}" for i in range(n - 1)) + "\n")
        for r in range(rows if n <= 20_000 else 1):
            fh.write(f"{r * 1e-3!r}," + ",".join(repr(r * 0.5) for _ in range(n - 1)) + "\n")
    return path


def one(path: Path) -> tuple[float, float, int]:
    """(CPU s, wall s, exit status) of one ``quadsim compare path path --tolerance 0``."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "quadsim", "compare", str(path), str(path),
                             "--tolerance", "0"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    return usage.ru_utime + usage.ru_stime, wall, os.waitstatus_to_exitcode(status)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--widths", default="1000,2000,10000,1000001")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    widths = [int(w) for w in args.widths.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        files = {n: write_wide(Path(tmp) / f"w{n}.csv", n) for n in widths}
        cpu: dict[int, list[float]] = {n: [] for n in widths}
        wall: dict[int, list[float]] = {n: [] for n in widths}
        status: dict[int, int] = {}
        for _ in range(args.repeat):
            for n in widths:  # interleaved: a slow moment of the machine hits every width
                c, w, s = one(files[n])
                cpu[n].append(c)
                wall[n].append(w)
                status[n] = s
    base = statistics.median(cpu[widths[0]])
    print(f"{'columns':>9}  {'CPU s':>7}  {'wall s':>7}  {'CPU / first':>11}  exit")
    for n in widths:
        c, w = statistics.median(cpu[n]), statistics.median(wall[n])
        print(f"{n:>9}  {c:7.2f}  {w:7.2f}  {c / base:11.2f}  {status[n]}")


if __name__ == "__main__":
    main()
