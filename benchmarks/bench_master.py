"""The master's cost per macro step on each path, CPU and wall time, for one checkout.

``python benchmarks/bench_master.py [--short 1] [--long 6] [--repeat 3] [--paths ...]``

Each path flies ``closed_loop`` for ``--short`` and ``--long`` simulated seconds, interleaved,
``--repeat`` times, in this process after a warm-up run (the C loops 20 times longer); the cost per macro step is the
difference of the two runs' CPU time (user + sys of this process, ``time.process_time``)
divided by the difference of their step counts, so start-up (assembly, FMU loading, the first
exchange) drops out. The best of the repetitions is reported (the machine is shared: the
others are slower by what else ran), with the median beside it, and the wall time likewise.
Run it in two checkouts one after the other to compare them (the master's restructuring was
measured that way: the per-step costs agreed within 2 % on every path).

Paths: ``in-process`` (the Python adapters under the Python loop), ``native-loop`` (the native
FMUs under the Python loop), ``native`` (the native FMUs under the C kernel), ``compiled``
(the C twins linked in, the C kernel).
"""

from __future__ import annotations

import argparse
import statistics
import time

try:
    from quadsim.orchestrator.application.api import simulate
except ImportError:  # a checkout from before the orchestrator's layers (to compare with)
    from quadsim.orchestrator.api import simulate

#: path -> (simulate's keywords, the kernel asked for (None: the master's choice), how many
#: times longer it flies: the C loops are ~50x faster, so their runs are longer for the
#: difference to stand well above the start-up's scatter). The flavour is given by the boolean
#: keywords, which every version of ``simulate`` takes.
PATHS = {"in-process": ({"in_process": True}, None, 1),
         "native-loop": ({"native": True}, False, 1),
         "native": ({"native": True}, True, 20),
         "compiled": ({"compiled": True}, None, 20)}


def _run(kwargs: dict, kernel: bool | None, stop_time: float) -> tuple[float, float]:
    """(CPU s, wall s) of one flight (every row kept in memory, no file, no plot)."""
    from quadsim.orchestrator.cosim import master

    init = master.Master.__init__

    def with_kernel(self, *a, **k):  # the native FMUs under the Python loop or the kernel
        if kernel is not None:
            k["kernel"] = kernel
        init(self, *a, **k)

    master.Master.__init__ = with_kernel
    try:
        c, w = time.process_time(), time.perf_counter()
        simulate("closed_loop", stop_time=stop_time, **kwargs)
        return time.process_time() - c, time.perf_counter() - w
    finally:
        master.Master.__init__ = init


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--short", type=float, default=1.0, help="s simulated, short run")
    p.add_argument("--long", type=float, default=6.0, help="s simulated, long run")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--paths", nargs="*", default=list(PATHS), choices=list(PATHS))
    a = p.parse_args()
    per_step: dict[str, list[tuple[float, float]]] = {name: [] for name in a.paths}
    for name in a.paths:
        _run(*PATHS[name][:2], 0.1)  # warm-up: FMUs built, libraries compiled, caches filled
    for _ in range(a.repeat):
        for name in a.paths:
            kwargs, kernel, scale = PATHS[name]
            short = _run(kwargs, kernel, a.short * scale)
            long_ = _run(kwargs, kernel, a.long * scale)
            steps = (a.long - a.short) * scale / 1e-3
            per_step[name].append(((long_[0] - short[0]) / steps * 1e6,
                                   (long_[1] - short[1]) / steps * 1e6))
    print("| path | CPU us/step best | median | wall us/step best | median |")
    print("|---|---|---|---|---|")
    for name, xs in per_step.items():
        cpu, wall = [x[0] for x in xs], [x[1] for x in xs]
        print(f"| {name} | {min(cpu):.2f} | {statistics.median(cpu):.2f} | {min(wall):.2f} | "
              f"{statistics.median(wall):.2f} |")


if __name__ == "__main__":
    main()
