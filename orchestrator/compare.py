"""``quadsim compare``: two result files side by side.

The questions it answers are the ones of the workflows the project supports: did my swapped
component change the flight, and where; how far is the co-simulation from ``quadsim truth``;
does the in-process path still equal the FMI path; did a change of the code move any result
(``--tolerance`` makes it a regression check with an exit status).

B is compared on A's time grid: directly when the grids are equal, else linearly interpolated
inside the common time span (the report says which). For every common column the largest
absolute difference, where it occurs and the RMS difference are computed; the flight metrics
of :mod:`quadsim.orchestrator.metrics` are computed for both runs when their columns are there, and an
overlay plot and a difference plot of the main flight variables are written.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = ["Aligned", "Difference", "aligned", "align", "span", "differences",
           "metrics_table", "plot_compare", "register"]

#: the flight variables shown first in the report and drawn in the plots, when present
KEY_COLUMNS = ("plant.z", "plant.x", "plant.y", "plant.phi", "plant.theta", "plant.psi",
               "battery.v_batt", "battery.soc", "motor1.omega", "controller.thrust_cmd")
#: grids whose times agree to this (s) are the same grid
TIME_TOL = 1e-9
#: rows of the report besides the key columns (the most different ones)
MAX_OTHER_ROWS = 10


@dataclass(frozen=True)
class Difference:
    """B - A for one column on the common grid."""

    column: str
    max_abs: float    # largest |B - A|
    at_time: float    # s, where it occurs (first occurrence)
    rms: float        # root mean square of B - A

    @property
    def identical(self) -> bool:
        return self.max_abs == 0.0


@dataclass(frozen=True)
class Aligned:
    """B on A's time grid over the common span: computed once, used by every report."""

    t: np.ndarray                # s, A's instants in the common span
    keep: np.ndarray             # bool mask of those instants in A
    b_on: dict[str, np.ndarray]  # B's common columns at ``t``
    how: str                     # "same grid" or "B interpolated"


def aligned(a: np.ndarray, b: np.ndarray) -> Aligned:
    """Put B on A's time grid (restricted to the span both cover).

    ``how`` is ``"same grid"`` when B has A's instants on the common span (a shorter run of
    the same step included), else ``"B interpolated"`` (linearly). Raises ValueError for a run
    without a time column, without rows or without a common time span."""
    for name, run in (("A", a), ("B", b)):
        if "time" not in (run.dtype.names or ()):
            raise ValueError(f"{name} has no 'time' column")
        if run.size == 0:
            raise ValueError(f"{name} has no rows")
    ta, tb = np.asarray(a["time"], float), np.asarray(b["time"], float)
    common = [n for n in a.dtype.names if n != "time" and n in b.dtype.names]
    lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
    if not hi >= lo:
        raise ValueError(f"the runs share no time span (A: {ta[0]:g}..{ta[-1]:g} s, "
                         f"B: {tb[0]:g}..{tb[-1]:g} s)")
    keep = (ta >= lo - TIME_TOL) & (ta <= hi + TIME_TOL)
    t = ta[keep]
    ib = (tb >= lo - TIME_TOL) & (tb <= hi + TIME_TOL)
    if ib.sum() == t.size and np.allclose(tb[ib], t, rtol=0.0, atol=TIME_TOL):
        return Aligned(t, keep, {n: np.asarray(b[n], float)[ib] for n in common}, "same grid")
    return Aligned(t, keep, {n: np.interp(t, tb, np.asarray(b[n], float)) for n in common},
                   "B interpolated")


def align(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray], str]:
    """``(t, b_on_t, how)`` of :func:`aligned`."""
    al = aligned(a, b)
    return al.t, al.b_on, al.how


def span(a: np.ndarray, b: np.ndarray, al: Aligned | None = None
         ) -> tuple[float, float, float, float]:
    """(start, end) of the compared span and of A's: the comparison covers only the times
    both runs reached (a shorter or incomplete B leaves A's end out)."""
    t = (al or aligned(a, b)).t
    return float(t[0]), float(t[-1]), float(a["time"][0]), float(a["time"][-1])


def differences(a: np.ndarray, b: np.ndarray, al: Aligned | None = None
                ) -> tuple[list[Difference], str]:
    """:class:`Difference` of every common column (A's column order) and the alignment used."""
    al = al or aligned(a, b)
    out = []
    for name, bv in al.b_on.items():
        av = np.asarray(a[name], float)[al.keep]
        # NaN in one run and not at the same instant in the other is a difference (infinite);
        # NaN in both, or the same infinity in both, is equal
        same = (av == bv) | (np.isnan(av) & np.isnan(bv))
        d = np.where(same, 0.0, np.abs(bv - av))
        d[~same & ~np.isfinite(d)] = math.inf
        k = int(np.argmax(d))
        out.append(Difference(name, float(d[k]), float(al.t[k]),
                              float(np.sqrt(np.mean(d * d)))))
    return out, al.how


def metrics_table(a: np.ndarray, b: np.ndarray) -> list[tuple[str, Any, Any]]:
    """``(metric, A, B)`` for every flight metric both runs have the columns for."""
    from .metrics import flight_metrics

    if "plant.z" not in a.dtype.names or "plant.z" not in b.dtype.names:
        return []
    ma, mb = flight_metrics(a), flight_metrics(b)
    return [(k, ma[k], mb[k]) for k in ma]


def _fmt(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, float) and math.isnan(v):
        return "-"
    return f"{v:.6g}"


def report_lines(diffs: Sequence[Difference], how: str, metrics: Sequence[tuple],
                 labels: tuple[str, str]) -> list[str]:
    la, lb = labels
    same = [d for d in diffs if d.identical]
    lines = [f"{len(diffs)} common columns ({how}); {len(same)} identical"]
    shown = [d for d in diffs if d.column in KEY_COLUMNS]
    others = sorted((d for d in diffs if d.column not in KEY_COLUMNS and not d.identical),
                    key=lambda d: -d.max_abs)
    shown += others[:MAX_OTHER_ROWS]
    if len(others) > MAX_OTHER_ROWS:
        lines.append(f"(the key flight columns and the {MAX_OTHER_ROWS} most different others "
                     f"are listed; {len(others) - MAX_OTHER_ROWS} more differ)")
    if shown:
        lines += ["", f"| column | max |{lb} - {la}| | at t [s] | RMS |", "|---|---|---|---|"]
        lines += [f"| {d.column} | {d.max_abs:.4g} | {d.at_time:.6g} | {d.rms:.4g} |"
                  for d in shown]
    if metrics:
        lines += ["", f"| metric | {la} | {lb} |", "|---|---|---|"]
        lines += [f"| {k} | {_fmt(va)} | {_fmt(vb)} |" for k, va, vb in metrics]
    return lines


def plot_compare(a: np.ndarray, b: np.ndarray, out_dir: str | Path,
                 labels: tuple[str, str], al: Aligned | None = None) -> list[Path]:
    """``compare_overlay.png`` (A solid, B dashed) and ``compare_difference.png`` (B - A) of
    the :data:`KEY_COLUMNS` both runs have; returns the files written."""
    from .plots import _plt, _save

    al = al or aligned(a, b)
    t, b_on, keep = al.t, al.b_on, al.keep
    cols = [c for c in KEY_COLUMNS if c in b_on]
    if not cols:
        return []
    plt = _plt()
    files = []
    for stem, diff in (("compare_overlay", False), ("compare_difference", True)):
        fig, axes = plt.subplots(len(cols), 1, figsize=(9, 1.9 * len(cols)), sharex=True,
                                 squeeze=False)
        for ax, c in zip(axes[:, 0], cols):
            av = np.asarray(a[c], float)[keep]
            if diff:
                ax.plot(t, b_on[c] - av, color="tab:purple", lw=1.0)
                ax.set_ylabel(f"d {c}", fontsize=8)
            else:
                ax.plot(t, av, color="tab:blue", lw=1.2, label=labels[0])
                ax.plot(t, b_on[c], "--", color="tab:orange", lw=1.2, label=labels[1])
                ax.set_ylabel(c, fontsize=8)
                ax.legend(loc="upper right", fontsize=7)
            ax.grid(True, alpha=0.3)
        axes[-1, 0].set_xlabel("time [s]")
        axes[0, 0].set_title(f"{labels[1]} - {labels[0]}" if diff
                             else f"{labels[0]} vs {labels[1]}")
        files.append(_save(fig, Path(out_dir) / f"{stem}.png"))
    return files


def _is_incomplete(path: Path) -> bool:
    """The results writer marks a run that stopped early in its first line."""
    with open(path, encoding="utf-8", errors="replace") as f:
        return f.readline().startswith("# INCOMPLETE")


# --------------------------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------------------------
def register(subparsers: Any) -> None:
    """Add ``quadsim compare A.csv B.csv``."""
    parser = subparsers.add_parser(
        "compare", help="compare two result CSVs (differences, metrics, overlay plots)",
        description="Compare two result files: the largest and RMS difference of every common "
                    "column (B on A's time grid), the flight metrics of both, and overlay and "
                    "difference plots of the main flight variables.")
    parser.add_argument("a", type=Path, metavar="A.csv", help="reference run")
    parser.add_argument("b", type=Path, metavar="B.csv", help="compared run")
    parser.add_argument("--labels", default=None, metavar="A,B",
                        help="names in the report and plots (default: the file stems)")
    parser.add_argument("--plots", type=Path, default=None, metavar="DIR",
                        help="folder for compare_overlay.png and compare_difference.png")
    parser.add_argument("--tolerance", type=float, default=None, metavar="X",
                        help="exit status 1 if any common column differs by more than X "
                             "(a regression check)")
    parser.set_defaults(execute=_execute)


def _execute(args: argparse.Namespace) -> int:
    import logging

    from .results import read_csv

    logger = logging.getLogger("quadsim")
    runs = []
    for path in (args.a, args.b):
        try:
            runs.append(read_csv(path))
        except (ValueError, IndexError) as exc:
            logger.error("compare: %s is not a results CSV (%s)", path, exc)
            return 1
    a, b = runs
    incomplete = [p.name for p in (args.a, args.b) if _is_incomplete(p)]
    labels = tuple(args.labels.split(",", 1)) if args.labels else (args.a.stem, args.b.stem)
    if len(labels) != 2 or labels[0] == labels[1]:
        labels = (f"A ({args.a.name})", f"B ({args.b.name})")
    try:
        al = aligned(a, b)
        diffs, how = differences(a, b, al)
        t0, t1, a0, a1 = span(a, b, al)
    except ValueError as exc:
        logger.error("compare: %s: %s", f"{args.a.name} vs {args.b.name}", exc)
        return 1
    partial = t0 > a0 + TIME_TOL or t1 < a1 - TIME_TOL
    if partial:
        logger.warning("compare: only t = %g..%g s of A's %g..%g s is compared (B is shorter)",
                       t0, t1, a0, a1)
    for name in incomplete:
        logger.warning("compare: %s is marked INCOMPLETE (its run stopped early)", name)
    if not diffs:
        logger.error("compare: %s and %s have no column in common besides time", args.a.name,
                     args.b.name)
        return 1
    for line in report_lines(diffs, how, metrics_table(a, b), labels):
        sys.stdout.write(line + "\n")
    if args.plots is not None:
        for path in plot_compare(a, b, args.plots, labels, al):
            logger.info("plot written: %s", path)
    if args.tolerance is not None:
        if partial or incomplete:
            logger.error("compare: a regression check needs two complete runs over the same "
                         "span")
            return 1
        worst = max(diffs, key=lambda d: d.max_abs, default=None)
        if worst is not None and not worst.max_abs <= args.tolerance:
            logger.error("compare: %s differs by %.4g at t = %.6g s (tolerance %g)",
                         worst.column, worst.max_abs, worst.at_time, args.tolerance)
            return 1
    return 0
