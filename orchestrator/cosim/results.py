"""Simulation results: a structured numpy array with ``time`` first, and the CSV's layout.

The columns are ``time`` (s) then one ``"instance.variable"`` column per recorded variable
(``plant.z``, ``motor1.omega``, ...), in the units of the FMU variables.

Files are written by one writer, :mod:`.recorders` (a run streams its rows into it; in-memory
results go through :func:`~.recorders.write_results`): atomic, 17 significant digits, a run
that stopped early in ``<stem>.incomplete.csv`` whose sidecar's status says
``# INCOMPLETE: stopped at t=<time> : <reason>`` (files written before had that as their first
line), an earlier complete ``<stem>.csv`` left as it was. This module holds what that layout shares with readers (:data:`INCOMPLETE_MARK`,
:data:`CSV_DIGITS`, :func:`incomplete_path`) and :func:`read_csv`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np
import numpy.typing as npt

__all__ = ["Results", "read_csv", "INCOMPLETE_MARK", "CSV_DIGITS", "incomplete_path"]

#: first characters of the status line of an incomplete results file (and of the comment line
#: that began an incomplete CSV of older versions)
INCOMPLETE_MARK = "# INCOMPLETE:"
#: significant digits written for every value (float64 round trip needs 17)
CSV_DIGITS = 17


def incomplete_path(path: str | os.PathLike) -> Path:
    """``dir/<stem>.incomplete.<ext>`` for ``dir/<stem>.<ext>`` (``.csv`` without one)."""
    p = Path(path)
    return p.with_name(p.stem + ".incomplete" + (p.suffix or ".csv"))


class Results:
    """Recorded trajectories.

    Parameters
    ----------
    data : numpy structured array, shape=(n,)
        field ``time`` (s) first, then one float64 field per ``"instance.variable"``
    complete : bool
        False if the run stopped before its stop time
    reason : str
        why the run stopped (empty when complete)

    Indexing ``results["plant.z"]`` returns the column; ``len(results)`` the number of rows.
    Written to a file (any format) by :func:`quadsim.orchestrator.cosim.recorders.write_results`.
    """

    def __init__(self, data: np.ndarray, complete: bool = True, reason: str = "") -> None:
        if data.dtype.names is None or data.dtype.names[0] != "time":
            raise ValueError("results need a structured array whose first field is 'time'")
        self.data = data
        self.complete = complete
        self.reason = reason

    def with_strings(self, names: Sequence[str], rows: Sequence[Sequence[str]]) -> "Results":
        """These results with String columns ``names`` (one tuple of values per row) added
        after the numeric ones, as ``object`` fields of the array."""
        n = len(self.data)
        dtype = np.dtype(list(self.data.dtype.descr) + [(c, object) for c in names])
        data = np.empty(n, dtype=dtype)
        for c in self.data.dtype.names:
            data[c] = self.data[c]
        for j, c in enumerate(names):
            data[c] = [r[j] for r in rows[:n]] if rows else [""] * n
        self.data = data
        return self

    @classmethod
    def from_columns(cls, names: Sequence[str], values: npt.NDArray[np.float64],
                     complete: bool = True, reason: str = "") -> "Results":
        """Build from a 2-D float64 array whose first column is time, shape=(n, 1+len(names))."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        dtype = np.dtype([("time", np.float64)] + [(n, np.float64) for n in names])
        if values.ndim != 2 or values.shape[1] != len(dtype.names):
            raise ValueError(f"expected {len(dtype.names)} columns, got shape {values.shape}")
        data = values.view(dtype).reshape(-1)
        return cls(data, complete, reason)

    @property
    def names(self) -> tuple[str, ...]:
        """Column names, ``time`` first."""
        return self.data.dtype.names

    @property
    def time(self) -> npt.NDArray[np.float64]:
        """Time column, s."""
        return self.data["time"]

    @property
    def last_time(self) -> float:
        """Time of the last recorded row, s (NaN if empty)."""
        return float(self.data["time"][-1]) if len(self.data) else float("nan")

    def __getitem__(self, key: str) -> np.ndarray:
        return self.data[key]

    def __len__(self) -> int:
        return len(self.data)


def read_csv(path: str | os.PathLike) -> np.ndarray:
    """Read a results CSV (complete or incomplete) to a structured float64 array.

    Lines starting with ``#`` are skipped; the first other line holds the column names.
    """
    path = Path(path)
    with open(path, encoding="utf-8") as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    if not lines:
        raise ValueError(f"{path.name}: no header line")
    names = lines[0].strip().split(",")
    dtype = np.dtype([(n, np.float64) for n in names])
    if len(lines) == 1:
        return np.zeros(0, dtype=dtype)
    try:
        table = np.loadtxt(lines[1:], delimiter=",", dtype=np.float64, ndmin=2)
    except ValueError:  # String columns (a system with String outputs): column by column
        import csv

        rows = list(csv.reader(lines[1:]))
        columns = list(zip(*rows))
        fields, values = [], []
        for n, col in zip(names, columns):
            try:
                values.append(np.array([float(x) for x in col], dtype=np.float64))
                fields.append((n, np.float64))
            except ValueError:
                values.append(np.array(col, dtype=object))
                fields.append((n, object))
        data = np.empty(len(rows), dtype=np.dtype(fields))
        for (n, _), v in zip(fields, values):
            data[n] = v
        return data
    return np.ascontiguousarray(table).view(dtype).reshape(-1)
