"""``quadsim compare A B``: two runs side by side (``.csv``, ``.parquet`` or ``.mat``)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from quadsim.orchestrator.studies.compare import Headers

logger = logging.getLogger("quadsim")


def register(subparsers: Any) -> None:
    """Add ``quadsim compare A B`` (any results format)."""
    parser = subparsers.add_parser(
        "compare", help="compare two results files (differences, metrics, overlay plots)",
        description="Compare two result files: the largest and RMS difference of every common "
                    "column (B on A's time grid), the flight metrics of both, and overlay and "
                    "difference plots of the main flight variables.")
    parser.add_argument("a", type=Path, metavar="A", help="reference run (.csv, .parquet or .mat)")
    parser.add_argument("b", type=Path, metavar="B", help="compared run (.csv, .parquet or .mat)")
    parser.add_argument("--labels", default=None, metavar="A,B",
                        help="names in the report and plots (default: the file stems)")
    parser.add_argument("--plots", type=Path, default=None, metavar="DIR",
                        help="folder for compare_overlay.png and compare_difference.png")
    parser.add_argument("--tolerance", type=float, default=None, metavar="X",
                        help="exit status 1 if any common column differs by more than X "
                             "(a regression check)")
    parser.set_defaults(execute=_execute)


def _names(items: list[str], most: int = 10) -> str:
    shown = ", ".join(items[:most])
    return shown + (f" and {len(items) - most} more" if len(items) > most else "")


def _check_headers(args: argparse.Namespace) -> tuple[Headers | None, int | None]:
    """Judge the two files by their headers alone, before loading either: -> (what the
    headers share, None to go on) or (None, the exit status) after the one error line."""
    from quadsim.orchestrator.cosim.recorders import read_columns
    from quadsim.orchestrator.studies.compare import MAX_COLUMNS, headers

    names = []
    for path in (args.a, args.b):
        try:
            cols = read_columns(path)
        except Exception as exc:  # noqa: BLE001 -- pyarrow and the OS raise their own types
            logger.error("compare: %s is not a results file (%s)", path, exc)
            return None, 1
        if cols is not None and len(cols) > MAX_COLUMNS:
            logger.error("compare: %s has %d columns; compare reads at most %d (a results "
                         "file of this project has a few hundred)", path, len(cols),
                         MAX_COLUMNS)
            return None, 1
        names.append(cols)
    if names[0] is None or names[1] is None:  # a MAT-file: judged once loaded
        return None, None
    h = headers(*names)
    if not h.common:
        logger.error("compare: %s and %s have no column in common besides time", args.a.name,
                     args.b.name)
        return None, 1
    return h, None


def _header_report(h: Headers, args: argparse.Namespace) -> list[str]:
    """One warning per problem of the headers: a file that lacks columns, a column twice."""
    lines = []
    for path, missing in ((args.b, h.only_a), (args.a, h.only_b)):
        if missing:
            lines.append(f"{path.name} lacks {len(missing)} column(s) of the other file: "
                         f"{_names(missing)}")
    for path, twice in ((args.a, h.duplicates_a), (args.b, h.duplicates_b)):
        if twice:
            lines.append(f"{path.name} has {len(twice)} column name(s) written more than once "
                         f"in its header: {_names(twice)}")
    for line in lines:
        logger.warning("compare: %s", line)
    return lines


def _execute(args: argparse.Namespace) -> int:
    from quadsim.orchestrator.cosim.recorders import read_results
    from quadsim.orchestrator.studies.compare import (TIME_TOL, aligned, differences, headers,
                                                     metrics_table, plot_compare, report_lines,
                                                     span)

    h, status = _check_headers(args)
    if status is not None:
        return status
    runs, units, incomplete, scenarios = [], {}, [], []
    for path in (args.a, args.b):
        try:
            df = read_results(path)
        except Exception as exc:  # pandas, pyarrow and scipy raise their own types
            logger.error("compare: %s is not a results file (%s)", path, exc)
            return 1
        runs.append(_array(df))
        for c, u in df.attrs.get("units", {}).items():
            if u:
                units.setdefault(c, u)
        if not df.attrs.get("complete", True):
            incomplete.append(path.name)
        scenarios.append(df.attrs.get("metadata", {}).get("scenario"))
    a, b = runs
    if h is None:  # MAT-files: their loaded columns (a MAT-file holds each name once)
        h = headers(a.dtype.names, b.dtype.names)
    problems = _header_report(h, args)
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
        for path in plot_compare(a, b, args.plots, labels, al, units=units,
                                 scenarios=tuple(scenarios)):
            logger.info("plot written: %s", path)
    if args.tolerance is not None:
        if partial or incomplete:
            logger.error("compare: a regression check needs two complete runs over the same "
                         "span")
            return 1
        if problems:
            logger.error("compare: a regression check needs the same columns in both files, "
                         "each once: %s", "; ".join(problems))
            return 1
        worst = max(diffs, key=lambda d: d.max_abs, default=None)
        if worst is not None and not worst.max_abs <= args.tolerance:
            logger.error("compare: %s differs by %.4g at t = %.6g s (tolerance %g)",
                         worst.column, worst.max_abs, worst.at_time, args.tolerance)
            return 1
    return 0


def _array(df: Any) -> Any:
    """A DataFrame of :func:`read_results` as the structured array the studies take."""
    import numpy as np

    plain = df.copy(deep=False)
    plain.attrs = {}  # pandas deep-copies attrs at every df[c]: quadratic in the columns
    fields = [(str(c), np.float64 if plain[c].dtype.kind in "fiub" else object)
              for c in plain.columns]
    data = np.empty(len(plain), dtype=np.dtype(fields))
    for c, kind in fields:
        data[c] = plain[c].to_numpy(dtype=kind)
    return data
