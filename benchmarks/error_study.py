"""Co-simulation error against the monolithic ground truth, for five macro steps and both schemes.

For the default scenario (closed_loop) the co-simulation is run with macro steps
4, 2, 1, 0.5 and 0.25 ms, Jacobi and Gauss-Seidel, on the in-process path (bit-identical to the
FMI path, tests/integration/test_in_process_identity.py), and compared with
:func:`quadsim.orchestrator.studies.truth.ground_truth` (RK4 at ``--truth-step``, default 2.5e-5 s) on the
common 4 ms grid. Errors: max and RMS over the grid of plant.z, plant.y, battery.v_batt and
motor1.omega. The observed order is the slope p of a least-squares fit of
log(max error) = p*log(h) + c over the five steps.

With 4 ms macro steps the battery still samples its coulomb counter every 1 ms inside each
step (base.Model.step splits the step at its sample instants), and the motor keeps its 50 us
internal RK4 step.

Run: ``python benchmarks/error_study.py [--horizon 5] [--truth-step 2.5e-5]``; prints a
Markdown table and writes ``results/benchmarks/error_study.png`` and ``error_study.csv``.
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

from quadsim.orchestrator.api import simulate  # noqa: E402
from quadsim.orchestrator.studies.truth import ground_truth  # noqa: E402

logger = logging.getLogger("error_study")

STEPS = (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4)   # s, macro steps of the issue
GRID = 4e-3                                 # s, the common comparison grid
VARIABLES = ("plant.z", "plant.y", "battery.v_batt", "motor1.omega")
ALGORITHMS = ("jacobi", "gauss-seidel")
OUT_DIR = ROOT / "results" / "benchmarks"


def on_grid(r: np.ndarray, column: str, h: float, n: int) -> np.ndarray:
    """Values of ``column`` at t = k*GRID, k = 0..n, from a run recorded every h."""
    every = int(round(GRID / h))
    values = r[column][::every][: n + 1]
    t = r["time"][::every][: n + 1]
    assert np.allclose(t, np.arange(n + 1) * GRID, atol=1e-9)
    return values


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
    parser.add_argument("--out", type=Path, default=OUT_DIR)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    n = int(round(args.horizon / GRID))
    started = time.perf_counter()
    truth = ground_truth(args.scenario, stop_time=args.horizon, step=args.truth_step)
    logger.info("ground truth (h = %g s): %.1f s wall", args.truth_step,
                time.perf_counter() - started)
    ref = {v: on_grid(truth, v, 1e-3, n) for v in VARIABLES}
    table: dict[tuple[str, float, str], tuple[float, float]] = {}
    for alg in ALGORITHMS:
        for h in STEPS:
            started = time.perf_counter()
            r = simulate(args.scenario, stop_time=args.horizon, step_size=h, algorithm=alg,
                         in_process=True)
            logger.info("%s h = %g ms: %.1f s wall", alg, h * 1e3, time.perf_counter() - started)
            for v in VARIABLES:
                e = on_grid(r, v, h, n) - ref[v]
                table[(alg, h, v)] = (float(np.max(np.abs(e))), float(np.sqrt(np.mean(e * e))))
    args.out.mkdir(parents=True, exist_ok=True)
    lines = [f"Error of {args.scenario} against the ground truth (RK4, h = {args.truth_step:g} s)"
             f" over 0..{args.horizon:g} s on the {GRID * 1e3:g} ms grid: max | RMS", "",
             "| algorithm | h [ms] | " + " | ".join(VARIABLES) + " |",
             "|---|---|" + "---|" * len(VARIABLES)]
    csv = ["algorithm,h," + ",".join(f"{v}_max,{v}_rms" for v in VARIABLES)]
    for alg in ALGORITHMS:
        for h in STEPS:
            cells = [f"{table[(alg, h, v)][0]:.3e} \\| {table[(alg, h, v)][1]:.3e}"
                     for v in VARIABLES]
            lines.append(f"| {alg} | {h * 1e3:g} | " + " | ".join(cells) + " |")
            csv.append(f"{alg},{h!r}," + ",".join(f"{table[(alg, h, v)][0]!r},"
                                                  f"{table[(alg, h, v)][1]!r}" for v in VARIABLES))
        orders = [order(list(STEPS), [table[(alg, h, v)][0] for h in STEPS]) for v in VARIABLES]
        lines.append(f"| {alg} | **order** (max) | "
                     + " | ".join("n/a (exact)" if math.isnan(p) else f"{p:.2f}"
                                  for p in orders) + " |")
    text = "\n".join(lines)
    sys.stdout.write(text + "\n")
    (args.out / "error_study.md").write_text(text + "\n")
    (args.out / "error_study.csv").write_text("\n".join(csv) + "\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(VARIABLES), figsize=(4 * len(VARIABLES), 3.6))
    for ax, v in zip(axes, VARIABLES):
        for alg, style in zip(ALGORITHMS, ("o-", "s--")):
            ax.loglog([h * 1e3 for h in STEPS], [table[(alg, h, v)][0] for h in STEPS], style,
                      label=f"{alg} max")
            ax.loglog([h * 1e3 for h in STEPS], [table[(alg, h, v)][1] for h in STEPS],
                      style, alpha=0.4, label=f"{alg} RMS")
        ax.set_title(v)
        ax.set_xlabel("macro step h [ms]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("error vs ground truth")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out / "error_study.png", dpi=120)
    logger.info("wrote %s", args.out / "error_study.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
