"""Fleet and run_batch: set-up cost a vehicle, stepping throughput, worker processes.

``python benchmarks/bench_fleet.py [--vehicles 200] [--steps 2000] [--batch 64] [--batch-time 5]
[--repeat 3]``

Three measurements on ``closed_loop`` with the compiled twins, interleaved ``--repeat`` times
(after a warm-up that compiles the library), each reported as the median of the repetitions,
CPU time (user + sys: ``resource.getrusage`` of this process, plus its finished children for
the worker runs) and wall time:

1. set-up: a :class:`Fleet` of ``--vehicles`` vehicles, each with its own mass and its own IMU
   seed (so every vehicle has two components initialised again), minus a fleet of one (the
   assembly, made once a fleet), divided by the vehicles - target <= 0.3 ms of CPU a vehicle;
   beside it the set-up before the fleet (assemble, instantiate, a Master and its initialisation
   a vehicle, as run_batch did);
2. throughput in vehicle-steps per CPU-second: the C kernel alone (``qs_step_many`` called
   directly with ``--steps`` steps), ``Fleet.step(steps)`` (one call), and ``Fleet.step(1)``
   ``--steps`` times with a ``set`` of ``plant.wind_x`` and a ``get`` of ``plant.z`` between
   steps (a controller in the loop), each from t0 (the fleet reset: a step's cost depends on
   the flight's phase) - target: the fleet within 1.5x of the kernel alone;
3. ``run_batch`` of ``--batch`` vehicles to ``--batch-time`` s in this process and with
   ``workers=2``: the numbers bit for bit the same, the speed-up of the wall time.

It prints a Markdown table and the ratios to the targets.
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import resource
import statistics
import time

import numpy as np

from quadsim.orchestrator.application.assemble import assemble, instantiate
from quadsim.orchestrator.batch import Fleet, run_batch
from quadsim.orchestrator.cosim.master import Master


def _cpu(children: bool = False) -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    t = r.ru_utime + r.ru_stime
    if children:
        c = resource.getrusage(resource.RUSAGE_CHILDREN)
        t += c.ru_utime + c.ru_stime
    return t


def _timed(fn, children: bool = False):
    c, w = _cpu(children), time.perf_counter()
    out = fn()
    return _cpu(children) - c, time.perf_counter() - w, out


def _values(n: int) -> dict:
    return {"plant.m": np.linspace(0.026, 0.032, n), "imu.seed": np.arange(n)}


def setup_fleet(n: int) -> tuple[float, float]:
    """(CPU, wall) s a vehicle of a fleet of n, the fleet of one's cost taken off."""
    one = _timed(lambda: Fleet("closed_loop", 1, {k: v[:1] for k, v in _values(1).items()}))
    many = _timed(lambda: Fleet("closed_loop", n, _values(n)))
    return (many[0] - one[0]) / (n - 1), (many[1] - one[1]) / (n - 1)


def setup_before(n: int) -> tuple[float, float]:
    """(CPU, wall) s a vehicle of the set-up before the fleet: a Master a vehicle."""
    values = _values(n)

    def run() -> None:
        base = assemble("closed_loop", compiled=True, record_every=1)
        for i in range(n):
            plan = dataclasses.replace(base, values={**base.values, "plant.m": values["plant.m"][i],
                                                     "imu.seed": int(values["imu.seed"][i])})
            master = Master(instantiate(plan), plan.connections, plan.step_size,
                            algorithm=plan.algorithm, decimation=plan.decimation, t0=plan.t0,
                            order=plan.order, start_values=plan.values, record=plan.record,
                            record_every=1)
            execution = master.execution(plan.stop_time)
            execution.initialize()
            execution.layout()
    c, w, _ = _timed(run)
    return c / n, w / n


def throughput(n: int, steps: int) -> dict[str, tuple[float, float]]:
    """Vehicle-steps per CPU-second and per wall-second of the three ways of stepping."""
    fleet = Fleet("closed_loop", n, _values(n))
    vs = fleet.vehicles
    out = {}

    def kernel() -> None:
        vs._lib.qs_step_many(ctypes.byref(vs._a), vs.k.ctypes.data, vs.failed.ctypes.data, steps)

    def loop() -> None:
        wind = np.zeros(n)
        for _ in range(steps):
            fleet.set("plant.wind_x", wind)
            fleet.step()
            fleet.get("plant.z")
    for name, fn in (("C kernel alone", kernel), ("Fleet.step(steps)", lambda: fleet.step(steps)),
                     ("Fleet.step(1) + set + get", loop)):
        fleet.reset(np.arange(n))  # each way flies the same stretch (a step's cost varies)
        c, w, _ = _timed(fn)
        out[name] = (n * steps / c, n * steps / w)
    assert not fleet.failed.any()
    return out


def workers(n: int, stop_time: float) -> dict[str, tuple[float, float, list]]:
    """(CPU, wall, results) of run_batch in this process and with workers=2."""
    variants = [{"plant.m": float(m), "imu.seed": i}
                for i, m in enumerate(np.linspace(0.026, 0.032, n))]
    out = {}
    for name, kw in (("1 process", {}), ("workers=2", {"workers": 2})):
        c, w, res = _timed(lambda: run_batch("closed_loop", variants, stop_time=stop_time,
                                             record_every=100, **kw), children=True)
        out[name] = (c, w, res)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--vehicles", type=int, default=200)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--batch-time", type=float, default=5.0)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args()
    Fleet("closed_loop", 2).step(10)  # warm-up: the library compiled and loaded
    rows: dict[str, list[tuple[float, float]]] = {}
    same = True
    for _ in range(a.repeat):
        rows.setdefault("set-up a vehicle, fleet (ms)", []).append(
            tuple(1e3 * x for x in setup_fleet(a.vehicles)))
        rows.setdefault("set-up a vehicle, a Master each (ms)", []).append(
            tuple(1e3 * x for x in setup_before(max(10, a.vehicles // 10))))
        for name, (c, w) in throughput(a.vehicles, a.steps).items():
            rows.setdefault(f"{name} (M vehicle-steps/s)", []).append((c / 1e6, w / 1e6))
        runs = workers(a.batch, a.batch_time)
        one, two = runs["1 process"][2], runs["workers=2"][2]
        same &= [r.tobytes() for r in one] == [r.tobytes() for r in two]
        for name, (c, w, _) in runs.items():
            rows.setdefault(f"run_batch {a.batch} x {a.batch_time:g} s, {name} (s)", []).append(
                (c, w))
    med = {k: (statistics.median(x[0] for x in v), statistics.median(x[1] for x in v))
           for k, v in rows.items()}
    print(f"{a.vehicles} vehicles, {a.steps} steps, {a.repeat} interleaved repetitions, medians\n")
    print("| measurement | CPU | wall |\n|---|---|---|")
    for k, (c, w) in med.items():
        print(f"| {k} | {c:.4g} | {w:.4g} |")
    setup = med["set-up a vehicle, fleet (ms)"][0]
    kernel = med["C kernel alone (M vehicle-steps/s)"][0]
    fleet = med["Fleet.step(steps) (M vehicle-steps/s)"][0]
    loop = med["Fleet.step(1) + set + get (M vehicle-steps/s)"][0]
    one = med[f"run_batch {a.batch} x {a.batch_time:g} s, 1 process (s)"][1]
    two = med[f"run_batch {a.batch} x {a.batch_time:g} s, workers=2 (s)"][1]
    print(f"\nset-up CPU a vehicle: {setup:.3f} ms, target <= 0.3 ms: {setup / 0.3:.2f} of the "
          f"target ({'met' if setup <= 0.3 else 'MISSED'})")
    for name, x in (("Fleet.step(steps)", fleet), ("Fleet.step(1) + set + get", loop)):
        print(f"{name}: the kernel alone is {kernel / x:.2f}x faster a CPU-second, target <= 1.5x "
              f"({'met' if kernel / x <= 1.5 else 'MISSED'})")
    print(f"workers=2 vs 1 process: same numbers bit for bit: {same}; wall speed-up "
          f"{one / two:.2f}x (2 cores shared with other work)")


if __name__ == "__main__":
    main()
