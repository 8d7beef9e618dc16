"""Simulation results: a structured numpy array with ``time`` first, and its CSV form.

The columns are ``time`` (s) then one ``"instance.variable"`` column per recorded variable
(``plant.z``, ``motor1.omega``, ...), in the units of the FMU variables (DESIGN.md section 5).

Files are written atomically: the CSV goes to a temporary file in the destination folder and is
moved over the destination with :func:`os.replace`, so a reader never sees half a file. A run
that stopped early is written by :meth:`Results.write_incomplete` to ``<stem>.incomplete.csv``
whose first line is ``# INCOMPLETE: stopped at t=<time> : <reason>``; an earlier complete
``<stem>.csv`` is left as it was (a failed run never destroys a good result). Runs write their
files while they go, in any format, through :mod:`.recorders`.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Sequence

import numpy as np
import numpy.typing as npt

from quadsim.orchestrator.atomic import atomic_write

__all__ = ["Results", "read_csv", "INCOMPLETE_MARK", "incomplete_path"]

#: first characters of the comment line that marks an incomplete results file
INCOMPLETE_MARK = "# INCOMPLETE:"
#: significant digits written for every value (float64 round trip needs 17)
CSV_DIGITS = 17


def incomplete_path(path: str | os.PathLike) -> Path:
    """``dir/<stem>.incomplete.csv`` for ``dir/<stem>.csv``."""
    p = Path(path)
    return p.with_name(p.stem + ".incomplete" + (p.suffix or ".csv"))


def _atomic_write(path: Path, text: str) -> None:
    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="\n") as fh:
            fh.write(text)

    atomic_write(path, write)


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

    def _csv_text(self, header_comment: str | None = None) -> str:
        buf = io.StringIO()
        if header_comment is not None:
            buf.write(header_comment + "\n")
        if any(self.data.dtype[n] == object for n in self.names):
            return buf.getvalue() + self._csv_with_strings()
        buf.write(",".join(self.names) + "\n")
        if len(self.data):
            table = self.data.view(np.float64).reshape(len(self.data), -1) \
                if _all_float(self.data) else \
                np.column_stack([self.data[n].astype(np.float64) for n in self.names])
            np.savetxt(buf, table, delimiter=",", fmt=f"%.{CSV_DIGITS}g")
        return buf.getvalue()

    def _csv_with_strings(self) -> str:
        import csv

        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.names)
        text = [self.data.dtype[n] == object for n in self.names]
        cols = [self.data[n] for n in self.names]
        for i in range(len(self.data)):
            w.writerow([str(c[i]) if is_text else f"{float(c[i]):.{CSV_DIGITS}g}"
                        for c, is_text in zip(cols, text)])
        return buf.getvalue()

    def write_csv(self, path: str | os.PathLike) -> Path:
        """Write the CSV atomically (header line of names, then one row per record)."""
        path = Path(path)
        _atomic_write(path, self._csv_text())
        stale = incomplete_path(path)
        if stale.exists():
            stale.unlink()
        return path

    def write_incomplete(self, path: str | os.PathLike, reason: str) -> Path:
        """Write ``<stem>.incomplete.csv`` beside ``path``, first line
        ``# INCOMPLETE: stopped at t=<last time> : <reason>``; ``path`` itself is untouched."""
        target = incomplete_path(path)
        reason_line = " ".join(str(reason).split())
        comment = f"{INCOMPLETE_MARK} stopped at t={self.last_time:.9g} : {reason_line}"
        _atomic_write(target, self._csv_text(comment))
        return target


def _all_float(data: np.ndarray) -> bool:
    return all(data.dtype[n] == np.float64 for n in data.dtype.names) and \
        data.dtype.itemsize == 8 * len(data.dtype.names) and data.flags.c_contiguous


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
