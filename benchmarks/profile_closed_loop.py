"""Where the time of a closed-loop co-simulation goes, per component and per call.

For the default closed loop (``quadsim.orchestrator.application.api.simulate("closed_loop", ...)``, Jacobi by
default, 1 ms macro step), in-process (``LocalSlave``) and through the FMUs (fmpy
``FmuSlave``), this script reports:

1. the real-time factor ``stop_time / wall`` of a plain, un-instrumented ``simulate`` call
   (best of ``--repeat`` runs; the set-up, a few tens of ms, is included);
2. the top ``--top`` entries of a cProfile run sorted by cumulative time;
3. the time per macro step split by component: the time spent in each slave's input
   transfer (``set``: fmi2SetReal or ``set_real``), ``do_step`` and output transfer (``get``),
   measured with ``time.perf_counter`` around each call of the master's exchange plan. The
   "master" line is the rest of ``Master.run`` (buffer copies, recording, loop). The timers
   add about ``overhead`` microseconds per wrapped call (measured and reported); the shares
   are what bounds the speed.

Usage::

    python benchmarks/profile_closed_loop.py [--stop-time 2] [--algorithm jacobi]
                                             [--mode both|in-process|fmi] [--top 20]

Output goes to stdout through :mod:`logging` (no print).
"""

from __future__ import annotations

import argparse
import cProfile
import contextlib
import io
import logging
import pstats
import sys
import time
from collections import defaultdict
from typing import Any, Callable, Iterator

from quadsim.orchestrator.cosim import master as master_module
from quadsim.orchestrator.application.api import simulate

logger = logging.getLogger("profile_closed_loop")

DEFAULT_STOP_TIME = 2.0  # s, the measurement of issue 4
DEFAULT_TOP = 20         # cProfile entries shown
DEFAULT_REPEAT = 3       # plain runs; the best is reported
MACRO_STEP = 1e-3        # s, the default macro step of simulate()
US = 1e6                 # microseconds per second
OVERHEAD_CALLS = 200_000  # calls used to measure the timer wrapper's own cost


def _timed(fn: Callable[..., Any], acc: list[float]) -> Callable[..., Any]:
    """``fn`` wrapped so that its wall time accumulates in ``acc[0]``."""
    clock = time.perf_counter

    def call(*args: Any) -> Any:
        t0 = clock()
        try:
            return fn(*args)
        finally:
            acc[0] += clock() - t0
    return call


def wrapper_overhead() -> float:
    """Seconds a :func:`_timed` wrapper adds to one call (measured on a no-op)."""
    def noop(*args: Any) -> None:
        return None
    acc = [0.0]
    wrapped = _timed(noop, acc)
    clock = time.perf_counter
    t0 = clock()
    for _ in range(OVERHEAD_CALLS):
        noop()
    bare = clock() - t0
    t0 = clock()
    for _ in range(OVERHEAD_CALLS):
        wrapped()
    return max(0.0, (clock() - t0 - bare) / OVERHEAD_CALLS)


@contextlib.contextmanager
def instrumented(times: dict[str, dict[str, list[float]]]) -> Iterator[None]:
    """Patch :meth:`quadsim.orchestrator.cosim.execution.Execution.layout` so that each slave's
    ``set_in``, ``do_step`` and ``get_out`` accumulate their wall time in ``times[name][kind]``."""
    from quadsim.orchestrator.cosim.execution import Execution

    original = Execution.layout
    seen: dict[int, Any] = {}  # id -> layout, kept alive so that no id is reused

    def layout(self: Any) -> Any:
        result = original(self)
        if id(result) not in seen:  # made once per run: instrument it once
            seen[id(result)] = result
            for p in result.plans:
                slot = times[p.name]
                if p.set_in is not None:
                    p.set_in = _timed(p.set_in, slot["set"])
                if p.get_out is not None:
                    p.get_out = _timed(p.get_out, slot["get"])
                p.do_step = _timed(p.do_step, slot["do_step"])
        return result

    Execution.layout = layout  # type: ignore[method-assign]
    try:
        yield
    finally:
        Execution.layout = original  # type: ignore[method-assign]


def real_time_factor(stop_time: float, in_process: bool, algorithm: str,
                     repeat: int) -> float:
    """Best ``stop_time / wall`` of ``repeat`` plain runs (after one short warm-up)."""
    simulate("closed_loop", stop_time=10 * MACRO_STEP, in_process=in_process,
             algorithm=algorithm)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        simulate("closed_loop", stop_time=stop_time, in_process=in_process,
                 algorithm=algorithm)
        best = min(best, time.perf_counter() - t0)
    return stop_time / best


def profile_top(stop_time: float, in_process: bool, algorithm: str, top: int,
                sort: str = "cumulative", **kwargs) -> str:
    """The cProfile table of one closed-loop run, sorted by ``sort`` (pstats key)."""
    prof = cProfile.Profile()
    prof.enable()
    simulate("closed_loop", stop_time=stop_time, in_process=in_process, algorithm=algorithm,
             **kwargs)
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats(sort).print_stats(top)
    return out.getvalue()


def breakdown(stop_time: float, in_process: bool, algorithm: str) -> str:
    """Per-component time per macro step (us), as a text table."""
    times: dict[str, dict[str, list[float]]] = defaultdict(
        lambda: {"set": [0.0], "do_step": [0.0], "get": [0.0]})
    run_time = [0.0]
    original_run = master_module.Master.run

    def run(self: Any, stop: float, *args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return original_run(self, stop, *args, **kwargs)
        finally:
            run_time[0] += time.perf_counter() - t0

    master_module.Master.run = run
    try:
        with instrumented(times):
            simulate("closed_loop", stop_time=stop_time, in_process=in_process,
                     algorithm=algorithm)
    finally:
        master_module.Master.run = original_run
    steps = round(stop_time / MACRO_STEP)
    lines = [f"{'component':<12s} {'set':>8s} {'do_step':>9s} {'get':>8s} {'total':>9s} "
             f"{'share':>6s}   (us per macro step)"]
    total_all = run_time[0] * US / steps
    accounted = 0.0
    for name in sorted(times, key=lambda n: -sum(v[0] for v in times[n].values())):
        t = {k: v[0] * US / steps for k, v in times[name].items()}
        tot = sum(t.values())
        accounted += tot
        lines.append(f"{name:<12s} {t['set']:8.1f} {t['do_step']:9.1f} {t['get']:8.1f} "
                     f"{tot:9.1f} {100 * tot / total_all:5.1f}%")
    rest = total_all - accounted
    lines.append(f"{'master':<12s} {'':8s} {'':9s} {'':8s} {rest:9.1f} "
                 f"{100 * rest / total_all:5.1f}%")
    lines.append(f"{'Master.run':<12s} {'':8s} {'':9s} {'':8s} {total_all:9.1f} "
                 f"(instrumented: {MACRO_STEP * US / total_all:.1f}x real time)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=DEFAULT_STOP_TIME)
    parser.add_argument("--algorithm", default="jacobi", choices=("jacobi", "gauss-seidel"))
    parser.add_argument("--mode", default="both", choices=("both", "in-process", "fmi"))
    parser.add_argument("--top", type=int, default=DEFAULT_TOP)
    parser.add_argument("--repeat", type=int, default=DEFAULT_REPEAT)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stdout)
    logging.getLogger("orchestrator").setLevel(logging.WARNING)
    modes = {"both": (True, False), "in-process": (True,), "fmi": (False,)}[args.mode]
    label = {True: "in-process", False: "FMI"}
    factors = {ip: real_time_factor(args.stop_time, ip, args.algorithm, args.repeat)
               for ip in modes}
    logger.info("closed_loop, %g s, %s, 1 ms macro step: %s", args.stop_time, args.algorithm,
                ", ".join(f"{label[ip]} {f:.2f}x real time "
                          f"({MACRO_STEP * US / f:.0f} us per macro step)"
                          for ip, f in factors.items()))
    overhead = wrapper_overhead()
    for ip in modes:
        logger.info("\n==== %s: time per macro step by component (timer overhead ~%.2f us "
                    "per wrapped call included) ====", label[ip], overhead * US)
        logger.info("%s", breakdown(args.stop_time, ip, args.algorithm))
    for ip in modes:
        logger.info("\n==== %s: top %d cProfile entries (cumulative) ====", label[ip],
                    args.top)
        logger.info("%s", profile_top(args.stop_time, ip, args.algorithm, args.top))
    return 0


if __name__ == "__main__":
    sys.exit(main())
