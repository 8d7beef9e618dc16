"""Reading results files of every format back: a pandas DataFrame or a structured array.

:func:`read_results` reads a ``.csv`` (with its JSON sidecar), ``.parquet`` or ``.mat`` file,
complete or incomplete, into a DataFrame with the units in ``df.attrs["units"]``;
:func:`read_array` gives the structured numpy array the studies use; :func:`is_incomplete`
tells a stopped run's file cheaply. A CSV is incomplete when its sidecar says so (or, in older
files, its first line is ``# INCOMPLETE: ...``) and when its last line is cut. A MAT-file from
elsewhere reads as its top-level vectors and struct fields.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from quadsim.orchestrator.cosim.recorders.base import results_format, sidecar_path
from quadsim.orchestrator.cosim.recorders.mat5 import MAT_RESERVED
from quadsim.orchestrator.cosim.recorders.metadata import (columns_meta, flatten_instances,
                                                           metadata_flavour)
from quadsim.orchestrator.cosim.recorders.parquet import PARQUET_KEY, PARQUET_STATUS_KEY
from quadsim.orchestrator.cosim.results import INCOMPLETE_MARK

__all__ = ["read_results", "read_array", "read_columns", "units_of", "is_incomplete"]


def read_columns(path: str | os.PathLike) -> list[str] | None:
    """The column names of a results file as written, duplicates kept, read from its header
    alone (a CSV's first line after the ``#`` lines, a Parquet file's schema), so a file too
    wide to load is judged in a moment; None for a MAT-file (its names are in its body)."""
    import csv

    path = Path(path)
    fmt = results_format(path)
    if fmt == "parquet":
        import pyarrow.parquet as pq

        return list(pq.read_schema(path).names)
    if fmt != "csv":
        return None
    with open(path, encoding="utf-8", errors="replace", newline="") as fh:
        for line in fh:
            if not line.startswith("#"):
                return next(csv.reader([line]), [])
    return []


def _torn(path: Path) -> int | None:
    """The byte offset just after the last complete line of a CSV whose last line is cut (a
    copy or a write stopped mid-row), or None when the file ends with a newline."""
    with open(path, "rb") as fh:
        size = fh.seek(0, os.SEEK_END)
        if size == 0:
            return None
        fh.seek(size - 1)
        if fh.read(1) == b"\n":
            return None
        pos = size
        while pos > 0:
            start = max(0, pos - (1 << 16))
            fh.seek(start)
            chunk = fh.read(pos - start)
            k = chunk.rfind(b"\n")
            if k >= 0:
                return start + k + 1
            pos = start
        return 0


def _csv_source(path: Path) -> tuple[Any, str | None]:
    """What pandas reads (the path, or the complete lines of a torn file) and the reason a
    torn file is incomplete."""
    cut = _torn(path)
    if cut is None:
        return path, None
    with open(path, "rb") as fh:
        kept = fh.read(cut)
    reason = (f"{INCOMPLETE_MARK} torn: the last line of {path.name} is cut mid-row (byte "
              f"{cut} onwards dropped; a copy or a write that stopped)")
    return io.BytesIO(kept), reason


def _read_csv_frame(path: Path) -> tuple[Any, dict[str, Any], str | None]:
    import pandas as pd

    comments, mark = 0, None
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:  # older files marked an incomplete run on a # line
            if not line.startswith("#"):
                break
            if line.startswith(INCOMPLETE_MARK):
                mark = line.rstrip("\n")
            comments += 1
    source, torn = _csv_source(path)
    # the shortest round-trip digits read back to the same float64: pandas 3 parses exactly
    # by default, pandas 2 needs the round-trip parser
    exact = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
    df = pd.read_csv(source, skiprows=comments, **exact)
    side = sidecar_path(path)
    meta: dict[str, Any] = {}
    if side.is_file():
        with open(side, encoding="utf-8") as fh:
            meta = json.load(fh)
    for c, info in meta.get("columns", {}).items():
        if info.get("type") == "String" and c in df.columns:  # "" is read as a missing value
            df[c] = df[c].fillna("").astype(object)
    rows = meta.get("status", {}).get("rows")
    if torn is None and isinstance(rows, int) and rows != len(df):
        torn = (f"{INCOMPLETE_MARK} {path.name} has {len(df)} rows, its sidecar "
                f"{side.name} says {rows} (a file cut or changed after the run)")
    return df, meta, torn or mark


def _read_parquet_frame(path: Path) -> tuple[Any, dict[str, Any], str | None]:
    import pyarrow.parquet as pq

    pf = pq.ParquetFile(path)
    kv = pf.metadata.metadata or {}
    table = pf.read()
    meta = json.loads(kv[PARQUET_KEY]) if PARQUET_KEY in kv else {}
    if PARQUET_STATUS_KEY in kv:
        meta["status"] = json.loads(kv[PARQUET_STATUS_KEY])
    columns = meta.setdefault("columns", {})
    for f in table.schema:
        fm = f.metadata or {}
        c = columns.setdefault(f.name, {})
        if b"unit" in fm:
            c["unit"] = fm[b"unit"].decode()
        if b"description" in fm:
            c["description"] = fm[b"description"].decode()
    mark = meta.get("status", {}).get("mark")
    return table.to_pandas(), meta, mark


def _mat_text(value: Any) -> str:
    """A char cell of :func:`scipy.io.loadmat` (an empty char comes back as an empty array)."""
    if isinstance(value, str):
        return value
    arr = np.asarray(value)
    return "" if arr.size == 0 else str(arr.reshape(-1)[0])


def _read_mat_frame(path: Path) -> tuple[Any, dict[str, Any], str | None]:
    import pandas as pd
    from scipy.io import loadmat

    mat = loadmat(str(path), simplify_cells=True)
    meta = flatten_instances(json.loads(str(mat["metadata"]))) if "metadata" in mat else {}
    names = meta.get("mat_names") or {}
    if not names:  # a MAT-file from elsewhere: top-level vectors and struct fields
        for key, value in mat.items():
            if key.startswith("__") or key in MAT_RESERVED[1:]:
                continue
            if isinstance(value, dict):
                names.update({f"{key}.{f}": f"{key}.{f}" for f in value})
            else:
                names[key] = key
    cols: dict[str, Any] = {}
    for column, where in names.items():
        top, _, field = where.partition(".")
        value = mat[top][field] if field else mat[top]
        if isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray)
                                                 and value.dtype == object):
            cols[column] = np.array([_mat_text(v) for v in value], dtype=object)
        elif isinstance(value, str):  # a cell of one row
            cols[column] = np.array([value], dtype=object)
        else:
            cols[column] = np.atleast_1d(np.asarray(value, dtype=np.float64))
    status = str(mat.get("status", ""))
    mark = status if status.startswith(INCOMPLETE_MARK) else None
    return pd.DataFrame(cols), meta, mark


def read_results(path: str | os.PathLike) -> Any:
    """A results file (``.csv``, ``.parquet`` or ``.mat``, complete or incomplete) as a pandas
    DataFrame: ``time`` then the ``instance.variable`` columns.

    ``df.attrs`` holds ``units`` (column -> unit string, ``""`` when unknown),
    ``descriptions`` (column -> text), ``metadata`` (the run's metadata: scenario, step,
    algorithm, parameters, events, FMU GUIDs, status), ``complete`` (False for a run that
    stopped early, or a CSV whose last line is cut or whose row count its sidecar contradicts),
    ``stopped`` (``# INCOMPLETE: stopped at t=<time> : <reason>``, or None) and ``path``. A
    CSV without its JSON sidecar (an older file) reads with empty units; one whose first line
    is the ``# INCOMPLETE`` comment (older files) reads as incomplete.
    """
    path = Path(path)
    fmt = results_format(path)
    reader = {"csv": _read_csv_frame, "parquet": _read_parquet_frame,
              "mat": _read_mat_frame}[fmt]
    df, meta, mark = reader(path)
    meta = metadata_flavour(meta)
    cols = columns_meta(meta, list(df.columns))
    status = meta.get("status", {})
    complete = mark is None and status.get("complete", True) is not False
    df.attrs["units"] = {c: cols[c]["unit"] for c in df.columns}
    df.attrs["descriptions"] = {c: cols[c]["description"] for c in df.columns}
    df.attrs["metadata"] = meta
    df.attrs["complete"] = complete
    df.attrs["stopped"] = mark or status.get("mark")
    df.attrs["path"] = str(path)
    return df


def read_array(path: str | os.PathLike) -> np.ndarray:
    """A results file of any format as the structured array of a run (``time`` first,
    float64 columns, String columns as ``object``)."""
    df = read_results(path)
    df.attrs = {}  # pandas deep-copies attrs at every df[c]: quadratic in the columns
    fields = [(str(c), np.float64 if df[c].dtype.kind in "fiub" else object)
              for c in df.columns]
    data = np.empty(len(df), dtype=np.dtype(fields))
    for c, kind in fields:
        data[c] = df[c].to_numpy(dtype=kind) if kind is object else \
            df[c].to_numpy(dtype=np.float64)
    return data


def units_of(path: str | os.PathLike) -> dict[str, str]:
    """Column -> unit of a results file (empty strings when it carries none)."""
    return dict(read_results(path).attrs["units"])


def is_incomplete(path: str | os.PathLike) -> bool:
    """True for a results file marked INCOMPLETE (its run stopped early), read cheaply: a
    CSV's first line, a Parquet file's footer, a MAT-file's ``status`` variable."""
    path = Path(path)
    fmt = results_format(path)
    if fmt == "csv":
        side = sidecar_path(path)
        if side.is_file():
            with open(side, encoding="utf-8") as fh:
                if json.load(fh).get("status", {}).get("complete") is False:
                    return True
        with open(path, encoding="utf-8", errors="replace") as fh:
            if fh.readline().startswith(INCOMPLETE_MARK):  # older files
                return True
        return _torn(path) is not None
    if fmt == "parquet":
        import pyarrow.parquet as pq

        kv = pq.read_metadata(path).metadata or {}
        return PARQUET_STATUS_KEY in kv and \
            json.loads(kv[PARQUET_STATUS_KEY]).get("complete") is False
    from scipy.io import loadmat

    mat = loadmat(str(path), variable_names=["status"], simplify_cells=True)
    return str(mat.get("status", "")).startswith(INCOMPLETE_MARK)
