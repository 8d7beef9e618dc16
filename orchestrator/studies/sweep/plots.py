"""The summary plot of a sweep: each metric against each varied parameter, and its histogram."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from quadsim.orchestrator.base.atomic import atomic_write
from quadsim.orchestrator.application.plots import project_units
from quadsim.orchestrator.studies.compare import metric_unit
from quadsim.orchestrator.studies.sweep.spec import Draw, SweepSpec

__all__ = ["plot_summary", "SUMMARY_PNG", "MAX_PLOT_METRICS", "MAX_PLOT_PARAMS",
           "DEFAULT_METRICS_PLOTTED"]

SUMMARY_PNG = "summary.png"
MAX_PLOT_METRICS = 6        # rows of the summary plot
MAX_PLOT_PARAMS = 6         # scatter columns of the summary plot
DEFAULT_METRICS_PLOTTED = ("altitude_rise_time", "altitude_overshoot", "altitude_settling_time",
                           "altitude_iae", "max_tilt", "final_soc")


def _numeric(series) -> bool:
    import pandas as pd
    return pd.api.types.is_numeric_dtype(series) and not pd.api.types.is_bool_dtype(series)


def _label(name: str, unit: str) -> str:
    """``plant.m [kg]``; ``[-]`` for a dimensionless ``1``; no brackets when unknown."""
    unit = "-" if unit == "1" else unit
    return f"{name} [{unit}]" if unit else name


def _param_units(params: list[str]) -> dict[str, str]:
    """Units of the varied ``instance.variable`` parameters (the project's adapters' model
    descriptions; a parameter they do not know is left without)."""
    try:
        return project_units(params)
    except Exception:  # a foreign instance: no unit rather than no plot
        return {}


def plot_summary(table, spec: SweepSpec, path: str | os.PathLike) -> Path:
    """Scatter of each metric against each varied parameter, plus a histogram per metric.

    Failed runs are left out; crashed runs are drawn in red. Rows: up to ``MAX_PLOT_METRICS``
    numeric metrics (the altitude ones, tilt and SOC first); columns: up to
    ``MAX_PLOT_PARAMS`` numeric varied parameters, then the histogram.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = table[table["error"] == ""] if "error" in table.columns else table
    candidates = [m for m in DEFAULT_METRICS_PLOTTED if m in spec.metric_columns()]
    candidates += [m for m in spec.metric_columns() if m not in candidates]
    shown = [m for m in candidates if m in ok.columns and _numeric(ok[m])
             and ok[m].notna().any()][:MAX_PLOT_METRICS]
    params = [p for p in spec.varied if p in ok.columns and _numeric(ok[p])
              and spec.random.get(p, Draw("normal", {})).dist != "run_seed"][:MAX_PLOT_PARAMS]
    units = _param_units(params)
    nrows, ncols = max(1, len(shown)), len(params) + 1
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.2 * ncols, 2.4 * nrows), squeeze=False)
    crashed = (ok["crashed"].fillna(False).astype(bool).to_numpy() if "crashed" in ok.columns
               else np.zeros(len(ok), dtype=bool))
    for i, m in enumerate(shown):
        y = ok[m].to_numpy(dtype=float)
        flying = y[~crashed & np.isfinite(y)]
        # the axis spans the runs that did not crash (a crash's metrics, e.g. an overshoot of
        # 10^4 %, would flatten the others); crashed runs are drawn at its edge as red x
        lim = None
        if crashed.any() and flying.size:
            lo, hi = float(flying.min()), float(flying.max())
            pad = max(0.1 * (hi - lo), 0.02 * max(abs(lo), abs(hi))) or 1.0
            lim = (lo - pad, hi + pad)
        for j, p in enumerate(params):
            ax = axes[i][j]
            x = ok[p].to_numpy(dtype=float)
            ax.scatter(x[~crashed], y[~crashed], s=8, color="tab:blue")
            if crashed.any():
                yc = y[crashed] if lim is None else np.clip(y[crashed], *lim)
                ax.scatter(x[crashed], yc, s=14, color="tab:red", marker="x", label="crashed")
            if lim is not None:
                ax.set_ylim(*lim)
            ax.ticklabel_format(axis="y", useOffset=False)
            ax.set_xlabel(_label(p, units.get(p, "")), fontsize=8)
            ax.set_ylabel(_label(m, metric_unit(m)), fontsize=8)
        ax = axes[i][-1]
        ax.hist(flying, bins=max(5, int(math.sqrt(flying.size))) if flying.size else 5,
                color="tab:gray")
        ax.ticklabel_format(axis="x", useOffset=False)
        ax.set_xlabel(_label(m, metric_unit(m)) + (" (not crashed)" if crashed.any() else ""),
                      fontsize=8)
        ax.set_ylabel("runs", fontsize=8)
    n_err = len(table) - len(ok)
    fig.suptitle(f"{spec.name} (scenario {spec.scenario}): {len(ok)} runs ({n_err} failed, "
                 f"{int(crashed.sum())} crashed)", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    atomic_write(path, lambda p: fig.savefig(p, dpi=100, format="png"))
    plt.close(fig)
    return path
