"""Co-simulation error against the monolithic ground truth, for five macro steps, both schemes
and both couplings.

For the default scenario (closed_loop) the co-simulation is run with macro steps
4, 2, 1, 0.5 and 0.25 ms, Jacobi and Gauss-Seidel, each coupling of ``--coupling`` (``zoh``:
every input held over the step; ``ramp``: the motors and the battery sub-stepped on ramps of
the controller's commands, :mod:`quadsim.orchestrator.application.coupling`), on the in-process path
(bit-identical to the FMI path, tests/integration/test_in_process_identity.py), and compared
with :func:`quadsim.orchestrator.studies.truth.ground_truth` (RK4 at ``--truth-step``, default
2.5e-5 s, recorded every 0.25 ms).

States: max and RMS error of plant.z, plant.y and motor1.omega on the common 4 ms grid, and
the observed order: the slope p of a least-squares fit of log(max error) = p*log(h) + c over
the five steps.

Battery, at every macro step of each run (the truth is recorded on the finest step's grid):
the error of battery.v_batt (V) and of the charge drawn, ``Q(t) = remaining(0) -
battery.remaining(t)`` (A.s: the coulomb counter's total S_k, i_mean*t), as max | RMS, their
largest relative errors (V_batt over the whole run; the charge from 1 s on, where it is more
than 10 A.s: before, a shift of the spin-up's current burst by a fraction of a millisecond
changes the small total by several percent), their values' errors at the horizon, and the CPU
time of each run (``time.process_time``).

With 4 ms macro steps the battery still samples its coulomb counter every 1 ms inside each
step (base.Model.step splits the step at its sample instants), and the motor keeps its 50 us
internal RK4 step.

Run: ``python benchmarks/error_study.py [--horizon 5] [--truth-step 2.5e-5] [--coupling zoh
ramp]``; prints two Markdown tables (states, battery) and writes
``results/benchmarks/error_study.{md,csv,png}``.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from quadsim.orchestrator.application.api import simulate  # noqa: E402
from quadsim.orchestrator.studies.truth import ground_truth  # noqa: E402

logger = logging.getLogger("error_study")

STEPS = (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4)   # s, macro steps of the issue
GRID = 4e-3                                 # s, the common comparison grid of the states
STATES = ("plant.z", "plant.y", "motor1.omega")
VARIABLES = STATES                          # the state columns (kept name)
BATTERY = ("battery.v_batt", "charge")      # charge: drawn, A.s
ALGORITHMS = ("jacobi", "gauss-seidel")
COUPLINGS = ("zoh", "ramp")
CHARGE_FROM = 1.0                           # s, relative charge error from here on
OUT_DIR = ROOT / "results" / "benchmarks"


def on_grid(r: np.ndarray, column: str, h: float, n: int, grid: float = GRID) -> np.ndarray:
    """Values of ``column`` at t = k*grid, k = 0..n, from a run recorded every h."""
    every = int(round(grid / h))
    values = r[column][::every][: n + 1]
    t = r["time"][::every][: n + 1]
    assert np.allclose(t, np.arange(n + 1) * grid, atol=1e-9)
    return values


def charge(r: np.ndarray) -> np.ndarray:
    """Charge drawn since the start, A.s (the coulomb counter's total)."""
    return r["battery.remaining"][0] - r["battery.remaining"]


def battery_errors(r: np.ndarray, truth: np.ndarray, h: float, h_truth_rec: float
                   ) -> dict[str, float]:
    """V_batt and charge errors at every macro step of run ``r`` (module docstring)."""
    every = int(round(h / h_truth_rec))
    tr = truth[::every][: len(r)]
    assert np.allclose(tr["time"], r["time"], atol=1e-9)
    out: dict[str, float] = {}
    for name, ours, ref in (("battery.v_batt", r["battery.v_batt"], tr["battery.v_batt"]),
                            ("charge", charge(r), charge(tr))):
        e = ours - ref
        out[f"{name}_max"] = float(np.max(np.abs(e)))
        out[f"{name}_rms"] = float(np.sqrt(np.mean(e * e)))
        out[f"{name}_end"] = float(e[-1])
        window = r["time"] >= (CHARGE_FROM - 1e-9 if name == "charge" else -math.inf)
        rel = np.abs(e[window]) / np.abs(ref[window])
        out[f"{name}_rel"] = float(np.max(rel)) if rel.size else math.nan
    return out


def order(hs: list[float], errors: list[float]) -> float:
    """Slope of the least-squares line through (log h, log error); NaN with fewer than two
    non-zero errors (a variable that has not moved yet within a short horizon, such as
    ``plant.y`` before the roll doublet at 2 s, is exactly right at every step)."""
    ok = [(math.log(h), math.log(e)) for h, e in zip(hs, errors) if e > 0]
    if len(ok) < 2:
        return math.nan
    x, y = np.array(ok).T
    return float(np.polyfit(x, y, 1)[0])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="closed_loop")
    parser.add_argument("--horizon", type=float, default=5.0, help="s (default 5)")
    parser.add_argument("--truth-step", type=float, default=2.5e-5, help="RK4 step, s")
    parser.add_argument("--coupling", nargs="+", choices=COUPLINGS, default=list(COUPLINGS),
                        help="couplings to study (default: zoh ramp)")
    parser.add_argument("--out", type=Path, default=OUT_DIR)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    n = int(round(args.horizon / GRID))
    h_rec = min(STEPS)
    started = time.perf_counter()
    truth = ground_truth(args.scenario, stop_time=args.horizon, step=args.truth_step,
                         record_step=h_rec)
    logger.info("ground truth (h = %g s): %.1f s wall", args.truth_step,
                time.perf_counter() - started)
    ref = {v: on_grid(truth, v, h_rec, n) for v in STATES}
    runs = [(c, alg) for c in args.coupling for alg in ALGORITHMS]
    table: dict[tuple[str, str, float, str], tuple[float, float]] = {}
    battery: dict[tuple[str, str, float], dict[str, float]] = {}
    for coupling, alg in runs:
        for h in STEPS:
            wall, cpu = time.perf_counter(), time.process_time()
            r = simulate(args.scenario, stop_time=args.horizon, step_size=h, algorithm=alg,
                         in_process=True, coupling=coupling)
            cpu = time.process_time() - cpu
            logger.info("%s %s h = %g ms: %.1f s wall, %.1f s CPU", coupling, alg, h * 1e3,
                        time.perf_counter() - wall, cpu)
            for v in STATES:
                e = on_grid(r, v, h, n) - ref[v]
                table[(coupling, alg, h, v)] = (float(np.max(np.abs(e))),
                                                float(np.sqrt(np.mean(e * e))))
            battery[(coupling, alg, h)] = {**battery_errors(r, truth, h, h_rec), "cpu": cpu}
    args.out.mkdir(parents=True, exist_ok=True)
    lines = [(f"Error of {args.scenario} against the ground truth (RK4, h = "
              f"{args.truth_step:g} s) over 0..{args.horizon:g} s on the {GRID * 1e3:g} ms grid: "
              "max | RMS"), "",
             "| coupling | algorithm | h [ms] | " + " | ".join(STATES) + " |",
             "|---|---|---|" + "---|" * len(STATES)]
    for coupling, alg in runs:
        for h in STEPS:
            cells = [f"{table[(coupling, alg, h, v)][0]:.3e} \\| "
                     f"{table[(coupling, alg, h, v)][1]:.3e}" for v in STATES]
            lines.append(f"| {coupling} | {alg} | {h * 1e3:g} | " + " | ".join(cells) + " |")
        orders = [order(list(STEPS), [table[(coupling, alg, h, v)][0] for h in STEPS])
                  for v in STATES]
        lines.append(f"| {coupling} | {alg} | **order** (max) | "
                     + " | ".join("n/a (exact)" if math.isnan(p) else f"{p:.2f}"
                                  for p in orders) + " |")
    lines += ["", (f"Battery error at every macro step over 0..{args.horizon:g} s: V_batt [V] "
                   "and charge drawn Q [A.s] (max \\| RMS), largest relative error (V_batt: "
                   f"whole run; Q: from {CHARGE_FROM:g} s), error at {args.horizon:g} s, CPU "
                   "time of the run"), "",
              ("| coupling | algorithm | h [ms] | V_batt max \\| RMS | V_batt rel. max | "
               f"V_batt({args.horizon:g} s) | Q max \\| RMS | Q rel. max | "
               f"Q({args.horizon:g} s) | CPU [s] |"),
              "|---|---|---|---|---|---|---|---|---|---|"]
    csv = [("coupling,algorithm,h," + ",".join(f"{v}_max,{v}_rms" for v in STATES) + ","
            + ",".join(f"{b}_{s}" for b in BATTERY for s in ("max", "rms", "rel", "end"))
            + ",cpu_s")]
    for coupling, alg in runs:
        for h in STEPS:
            b = battery[(coupling, alg, h)]
            lines.append(
                f"| {coupling} | {alg} | {h * 1e3:g} "
                f"| {b['battery.v_batt_max']:.3e} \\| {b['battery.v_batt_rms']:.3e} "
                f"| {100 * b['battery.v_batt_rel']:.3f} % | {b['battery.v_batt_end']:+.2e} "
                f"| {b['charge_max']:.3e} \\| {b['charge_rms']:.3e} "
                f"| {100 * b['charge_rel']:.3f} % | {b['charge_end']:+.3e} | {b['cpu']:.1f} |")
            csv.append(f"{coupling},{alg},{h!r},"
                       + ",".join(f"{table[(coupling, alg, h, v)][0]!r},"
                                  f"{table[(coupling, alg, h, v)][1]!r}" for v in STATES) + ","
                       + ",".join(repr(b[f"{x}_{s}"]) for x in BATTERY
                                  for s in ("max", "rms", "rel", "end"))
                       + f",{b['cpu']!r}")
    text = "\n".join(lines)
    sys.stdout.write(text + "\n")
    (args.out / "error_study.md").write_text(text + "\n")
    (args.out / "error_study.csv").write_text("\n".join(csv) + "\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    panels = [*STATES, *BATTERY]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.6))
    styles = ("o-", "s--", "^-", "v--")
    for ax, v in zip(axes, panels):
        for (coupling, alg), style in zip(runs, styles):
            label = f"{coupling} {alg}"
            if v in STATES:
                maxima = [table[(coupling, alg, h, v)][0] for h in STEPS]
                rms = [table[(coupling, alg, h, v)][1] for h in STEPS]
            else:
                maxima = [battery[(coupling, alg, h)][f"{v}_max"] for h in STEPS]
                rms = [battery[(coupling, alg, h)][f"{v}_rms"] for h in STEPS]
            ax.loglog([h * 1e3 for h in STEPS], maxima, style, label=f"{label} max")
            ax.loglog([h * 1e3 for h in STEPS], rms, style, alpha=0.4, label=f"{label} RMS")
        ax.set_title("charge drawn [A.s]" if v == "charge" else v)
        ax.set_xlabel("macro step h [ms]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("error vs ground truth")
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(args.out / "error_study.png", dpi=120)
    logger.info("wrote %s", args.out / "error_study.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
