"""``quadsim compare``: two result files side by side.

The questions it answers are the ones of the workflows the project supports: did my swapped
component change the flight, and where; how far is the co-simulation from ``quadsim truth``;
does the in-process path still equal the FMI path; did a change of the code move any result
(``--tolerance`` makes it a regression check with an exit status).

B is compared on A's time grid: directly when the grids are equal, else linearly interpolated
inside the common time span (the report says which). For every common column the largest
absolute difference, where it occurs and the RMS difference are computed; the flight metrics
of :mod:`quadsim.orchestrator.studies.metrics` are computed for both runs when their columns are there, and an
overlay plot and a difference plot of the main flight variables are written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = ["Aligned", "Difference", "Metric", "Headers", "MAX_COLUMNS", "aligned", "align",
           "span", "differences", "headers", "metrics_table", "plot_compare"]

#: the most columns a compared file may have: the project's widest recording (every variable
#: of every component of the largest system) has a few hundred; 10 000 read, align and report
#: in seconds, while a million-column CSV took pandas over 10 minutes to load
MAX_COLUMNS = 10_000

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


@dataclass(frozen=True)
class Headers:
    """What two results headers share and do not (``time`` aside).

    Attributes
    ----------
    common : list of str
        columns of both, in A's order
    only_a, only_b : list of str
        columns one file lacks (B lacks ``only_a``)
    duplicates_a, duplicates_b : list of str
        names written more than once in a header (a reader would rename or drop the copies)
    """

    common: list[str]
    only_a: list[str]
    only_b: list[str]
    duplicates_a: list[str]
    duplicates_b: list[str]

    @property
    def sound(self) -> bool:
        """Same columns, none twice: the condition of a regression check."""
        return not (self.only_a or self.only_b or self.duplicates_a or self.duplicates_b)


def _duplicates(names: Sequence[str]) -> list[str]:
    seen: set[str] = set()
    return list(dict.fromkeys(n for n in names if n in seen or seen.add(n)))


def headers(names_a: Sequence[str], names_b: Sequence[str]) -> Headers:
    """Compare two headers (:func:`quadsim.orchestrator.cosim.recorders.read_columns`)."""
    set_a, set_b = set(names_a) - {"time"}, set(names_b) - {"time"}
    once_a, once_b = [n for n in dict.fromkeys(names_a) if n != "time"], \
        [n for n in dict.fromkeys(names_b) if n != "time"]
    return Headers(common=[n for n in once_a if n in set_b],
                   only_a=[n for n in once_a if n not in set_b],
                   only_b=[n for n in once_b if n not in set_a],
                   duplicates_a=_duplicates(names_a), duplicates_b=_duplicates(names_b))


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
    in_b = set(b.dtype.names)  # (a tuple's `in` made this quadratic in the columns)
    common = [n for n in a.dtype.names if n != "time" and n in in_b]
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


@dataclass(frozen=True)
class Metric:
    """A metric's value, and why it could not be computed when it is NaN."""

    value: Any
    reason: str = ""

    def __str__(self) -> str:
        return _fmt(self.value, self.reason)


def metrics_table(a: np.ndarray, b: np.ndarray) -> list[tuple[str, Any, Any]]:
    """``(metric, A, B)`` for every flight metric both runs have the columns for; A and B are
    :class:`Metric` (value and, when NaN, the reason)."""
    from quadsim.orchestrator.studies.metrics import flight_metrics, nan_reasons

    if "plant.z" not in a.dtype.names or "plant.z" not in b.dtype.names:
        return []
    ma, mb = flight_metrics(a), flight_metrics(b)
    ra, rb = nan_reasons(a), nan_reasons(b)
    return [(k, Metric(ma[k], ra.get(k, "")), Metric(mb[k], rb.get(k, ""))) for k in ma]


def _fmt(v: Any, reason: str = "") -> str:
    if isinstance(v, Metric):
        return str(v)
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, float) and math.isnan(v):
        return f"n/a: {reason}" if reason else "n/a"
    return f"{v:.6g}"


#: unit of each loop's signal (the IAE is in it times s)
LOOP_UNITS = {"altitude": "m", "roll": "rad", "pitch": "rad", "yaw_rate": "rad/s"}


def metric_unit(name: str) -> str:
    """The unit of a :func:`~quadsim.orchestrator.studies.metrics.flight_metrics` entry."""
    for loop, unit in LOOP_UNITS.items():
        if name.startswith(loop + "_"):
            field = name[len(loop) + 1:]
            return {"rise_time": "s", "settling_time": "s", "overshoot": "%",
                    "iae": f"{unit}.s" if unit != "rad/s" else "rad"}.get(field, "")
    return {"final_soc": "1", "max_tilt": "rad", "contact_time": "s"}.get(name, "")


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
        lines += ["", f"| metric | unit | {la} | {lb} |", "|---|---|---|---|"]
        lines += [f"| {k} | {metric_unit(k)} | {_fmt(va)} | {_fmt(vb)} |"
                  for k, va, vb in metrics]
    return lines


def plot_compare(a: np.ndarray, b: np.ndarray, out_dir: str | Path,
                 labels: tuple[str, str], al: Aligned | None = None,
                 units: dict[str, str] | None = None,
                 scenarios: tuple[str | None, str | None] = (None, None)) -> list[Path]:
    """``compare_overlay.png`` (A solid, B dashed) and ``compare_difference.png`` (B - A) of
    the :data:`KEY_COLUMNS` both runs have; returns the files written. ``units`` (column ->
    unit, from the files) label the axes; columns of the project's system it lacks get their
    unit from the model descriptions. ``scenarios`` (from the files' metadata) head the
    titles."""
    from quadsim.orchestrator.application.plots import _plt, _save, axis_label, project_units

    al = al or aligned(a, b)
    t, b_on, keep = al.t, al.b_on, al.keep
    cols = [c for c in KEY_COLUMNS if c in b_on]
    if not cols:
        return []
    units = {**project_units(cols), **{k: v for k, v in (units or {}).items() if v}}
    plt = _plt()
    files = []
    for stem, diff in (("compare_overlay", False), ("compare_difference", True)):
        fig, axes = plt.subplots(len(cols), 1, figsize=(9, 1.9 * len(cols)), sharex=True,
                                 squeeze=False)
        for ax, c in zip(axes[:, 0], cols):
            av = np.asarray(a[c], float)[keep]
            if diff:
                ax.plot(t, b_on[c] - av, color="tab:purple", lw=1.0)
                ax.set_ylabel(axis_label(c, units, "\u0394 "), fontsize=8)
            else:
                ax.plot(t, av, color="tab:blue", lw=1.2, label=labels[0])
                ax.plot(t, b_on[c], "--", color="tab:orange", lw=1.2, label=labels[1])
                ax.set_ylabel(axis_label(c, units), fontsize=8)
                ax.legend(loc="upper right", fontsize=7)
            ax.grid(True, alpha=0.3)
        axes[-1, 0].set_xlabel("time [s]")
        sa, sb = scenarios
        head = (f"{sa}: " if sa == sb else f"{sa or '?'} vs {sb or '?'}: ") if (sa or sb) \
            else ""
        axes[0, 0].set_title(head + (f"difference {labels[1]} - {labels[0]} ({al.how})" if diff else f"{labels[0]} (solid) vs "
                                     f"{labels[1]} (dashed)"))
        files.append(_save(fig, Path(out_dir) / f"{stem}.png"))
    return files


def _is_incomplete(path: Path) -> bool:
    """The results writers mark a run that stopped early (any format)."""
    from quadsim.orchestrator.cosim.recorders import is_incomplete

    return is_incomplete(path)
