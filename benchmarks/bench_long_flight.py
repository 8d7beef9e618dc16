"""CPU cost per simulated second before and after the battery runs out, side by side, in one run.

A long flight ends on a drained battery: the coulomb counter's available current ``i_avail``
drops to 0 A, the motors' current clamps hold the reported current at 0 while their state
``i`` winds up (as wired in the thesis's models), and the vehicle falls. That regime used to
cost 2.4 times as much per step as the flight before it (every motor sub-step fell back to
RK4). This script measures the CPU time per simulated second in a window before and a
window after the counter empties, for each path, in its own subprocess, on ``hover_drain``
with ``battery.capacity_fade`` set so the counter empties at a third of the horizon.

The process's CPU time (less disturbed by other processes than the wall clock) is read by an
observer at every recorded row (the C kernel hands rows over in blocks: a few hundred per
run), so one run gives both windows. The windows leave out the first 10 % of the run (the
climb) and the 1 s after depletion (the switch itself). A shared machine is still noisy
(frequency, caches): read the ratio of one row, measured in one process, not numbers across
runs; ``--repeat`` takes the median of several runs.

Run: ``python benchmarks/bench_long_flight.py [--horizon 30] [--paths in-process,compiled]``
(in-process 30 s takes about 10 s; ``--horizon 3600 --paths compiled`` is the hour-long
flight).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np

PATHS = ("in-process", "native", "compiled")
HOVER_DRAIN_EMPTY = 267.0  # s, the counter of the default hover runs out (scenario docstring)


class WallClock:
    """An observer that notes (simulated time, wall time) at every row or block."""

    def __init__(self) -> None:
        self.marks: list[tuple[float, float]] = []

    def start(self, info) -> None:
        self.marks.append((info.t0, time.process_time()))

    def sample(self, t, row, strings) -> None:
        self.marks.append((t, time.process_time()))

    def sample_block(self, rows, strings=()) -> None:
        self.marks.append((float(rows[-1, 0]), time.process_time()))

    def finish(self, error) -> None:
        pass


def child(path: str, horizon: float) -> dict:
    """One run in this process: the per-window costs as a dict."""
    from quadsim.orchestrator.application.api import simulate

    fade = 1.0 - (horizon / 3.0) / HOVER_DRAIN_EMPTY
    kwargs = {"in_process": path == "in-process", "native": path == "native",
              "compiled": path == "compiled"}
    simulate("hover_drain", stop_time=0.1, overrides={"battery.capacity_fade": fade},
             record=["battery.i_avail"], **kwargs)  # warm-up: imports, builds, loads
    clock = WallClock()
    res = simulate("hover_drain", stop_time=horizon, overrides={"battery.capacity_fade": fade},
                   record=["battery.i_avail"], observers=[clock], **kwargs)
    t = res["time"]
    empty = t[np.argmax(res["battery.i_avail"] <= 0.0)] if np.any(
        res["battery.i_avail"] <= 0.0) else None
    if empty is None:
        raise SystemExit(f"{path}: the battery did not run out in {horizon} s")
    marks = np.array(clock.marks)

    def cost(a: float, b: float) -> float:
        ia = int(np.searchsorted(marks[:, 0], a))
        ib = int(np.searchsorted(marks[:, 0], b))
        ib = min(ib, len(marks) - 1)
        return (marks[ib, 1] - marks[ia, 1]) / (marks[ib, 0] - marks[ia, 0])

    before = cost(0.1 * horizon, empty)
    after = cost(empty + 1.0, horizon)
    return {"path": path, "empty_at": float(empty), "before": before, "after": after,
            "total": marks[-1, 1] - marks[0, 1]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--horizon", type=float, default=30.0, help="simulated seconds (default 30)")
    ap.add_argument("--paths", default=",".join(PATHS),
                    help=f"comma-separated, of {', '.join(PATHS)}")
    ap.add_argument("--repeat", type=int, default=3, help="runs per path (default 3)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        print(json.dumps(child(a.child, a.horizon)))
        return 0
    paths = a.paths.split(",")
    for path in paths:
        if path not in PATHS:
            ap.error(f"unknown path {path!r}")
    runs: dict[str, list[dict]] = {p: [] for p in paths}
    for _ in range(a.repeat):  # interleaved, so a busy spell of the machine hits every path
        for path in paths:
            out = subprocess.run([sys.executable, __file__, "--child", path, "--horizon",
                                  str(a.horizon)], capture_output=True, text=True)
            if out.returncode:
                sys.stderr.write(out.stderr)
                return out.returncode
            runs[path].append(json.loads(out.stdout.strip().splitlines()[-1]))
    print(f"hover_drain, {a.horizon:g} s, the counter emptied by battery.capacity_fade; "
          f"CPU time per simulated second, median of {a.repeat}")
    print(f"{'path':<12} {'empty at s':>10} {'before ms/s':>12} {'after ms/s':>11} "
          f"{'after/before':>13}")
    for path in paths:
        rs = runs[path]
        before = float(np.median([r["before"] for r in rs]))
        after = float(np.median([r["after"] for r in rs]))
        ratio = float(np.median([r["after"] / r["before"] for r in rs]))
        print(f"{path:<12} {rs[0]['empty_at']:>10.3f} {1e3 * before:>12.2f} "
              f"{1e3 * after:>11.2f} {ratio:>13.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
