"""The results table of a sweep: one row per run, written as Parquet and CSV, read back to
resume.

Columns: ``run_index, run_id, seed``, the parameters in the order written, the metrics kept,
then ``wall_time`` (s), ``error`` ("" when the run succeeded) and ``worker`` (``host:pid``).
Each file is replaced atomically (:func:`quadsim.orchestrator.base.atomic.atomic_write`), so an
interrupted sweep leaves the last complete table, never a torn one.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Iterable, Sequence

from quadsim.orchestrator.base import defaults
from quadsim.orchestrator.base.atomic import atomic_write
from quadsim.orchestrator.base.errors import ResultsWriteError

__all__ = ["TABLE_CSV", "TABLE_PARQUET", "DEFAULT_OUT", "FIXED_COLUMNS", "TAIL_COLUMNS",
           "FLAG_METRICS", "frame", "write_table", "read_table", "nan_metrics"]

TABLE_CSV = "results.csv"
TABLE_PARQUET = "results.parquet"
DEFAULT_OUT = str(defaults.SWEEP_DIR)  # parent folder of the default output folder (one per spec)
FIXED_COLUMNS = ("run_index", "run_id", "seed")
TAIL_COLUMNS = ("wall_time", "error", "worker")
FLAG_METRICS = ("lifted_off", "ground_contact", "crashed")


def nan_metrics(names: Iterable[str]) -> dict[str, Any]:
    """The metric values of a failed run: NaN, or None (missing) for the boolean flags."""
    return {n: (None if n in FLAG_METRICS else math.nan) for n in names}


def frame(rows: list[dict[str, Any]], columns: Sequence[str]):
    """The rows as a DataFrame: ``columns`` first (then any others), flags as nullable
    booleans, ``error`` as strings, sorted by ``run_index``."""
    import pandas as pd
    df = pd.DataFrame(rows)
    extra = [c for c in df.columns if c not in columns]
    df = df.reindex(columns=[*columns, *extra])
    for flag in FLAG_METRICS:
        if flag in df.columns:
            df[flag] = df[flag].astype("boolean")
    if "error" in df.columns:
        df["error"] = df["error"].fillna("").astype(str)
    if "run_index" in df.columns and len(df):
        df = df.sort_values("run_index", kind="stable").reset_index(drop=True)
    return df


def write_table(df, out_dir: Path) -> None:
    """Write ``df`` as ``results.csv`` then ``results.parquet`` in ``out_dir``, each atomically.

    The CSV first: it takes any value, so the finished runs are on disk before the Parquet
    file, which refuses a column of mixed types, is tried. If the Parquet file cannot be
    written, the older one is removed (a resume then reads the CSV) and
    :class:`~quadsim.orchestrator.base.errors.ResultsWriteError` names it and the CSV that
    keeps the rows."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write(out_dir / TABLE_CSV, lambda p: df.to_csv(p, index=False))
    try:
        atomic_write(out_dir / TABLE_PARQUET, lambda p: df.to_parquet(p, index=False))
    except Exception as exc:  # pyarrow raises its own types (ArrowTypeError, ArrowInvalid)
        (out_dir / TABLE_PARQUET).unlink(missing_ok=True)
        reason = " ".join(str(exc).split())
        raise ResultsWriteError(f"{out_dir / TABLE_PARQUET}: cannot be written "
                                f"({type(exc).__name__}: {reason}); the {len(df)} rows are "
                                f"kept in {out_dir / TABLE_CSV}") from None


def read_table(out_dir: str | os.PathLike):
    """The results table in ``out_dir`` (Parquet, else CSV; the CSV when it is the newer,
    as after a Parquet write that did not finish), or None if there is none."""
    import pandas as pd
    out_dir = Path(out_dir)
    parquet, csv = out_dir / TABLE_PARQUET, out_dir / TABLE_CSV
    if parquet.exists() and not (csv.exists() and csv.stat().st_mtime > parquet.stat().st_mtime):
        return pd.read_parquet(parquet)
    if (out_dir / TABLE_CSV).exists():
        return pd.read_csv(out_dir / TABLE_CSV, keep_default_na=True,
                           dtype={"run_id": str, "error": str}).fillna({"error": ""})
    return None
