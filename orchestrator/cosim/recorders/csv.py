"""``.csv`` results: a header ``time,plant.x,...``, then every value as C's ``%.17g`` writes
it, a float always with a ``.`` or an exponent.

17 significant digits, correctly rounded: every float64 reads back to the same bits. A value
with neither a ``.`` nor an exponent gets ``.0`` (``0.0``, ``1.0``), so plain
``pandas.read_csv`` reads every numeric column as float64; NaN is ``nan``, infinities ``inf``.
The text of a block of rows is made outside Python's loop, by ``qs_format_rows`` (``rows.c``,
built into the C kernel's library: :func:`~quadsim.orchestrator.cosim.compiled.rows_library`)
into one buffer reused for every block, whenever the run loaded that library (native and
compiled runs); otherwise by Python (:func:`text_rows`: the same text, some ten times slower,
beside a loop that is slower still). The file has no comment line: an incomplete run's file
is ``<stem>.incomplete.csv``, its sidecar ``<stem>.incomplete.json`` says ``"complete":
false``, the time reached and the reason. The sidecar ``<stem>.json`` holds the run's
metadata (:mod:`.metadata`) and the completion status.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from quadsim.orchestrator.base.errors import ResultsWriteError
from quadsim.orchestrator.cosim.observers import RunInfo
from quadsim.orchestrator.cosim.recorders import base
from quadsim.orchestrator.cosim.recorders.base import ResultsRecorder, sidecar_path
from quadsim.orchestrator.cosim.results import CSV_DIGITS, incomplete_path

__all__ = ["CsvRecorder", "CSV_CHUNK_ROWS", "value_text", "text_rows", "format_rows"]

#: rows of CSV text formatted at once (their text, about 1 kB a row in the default flight, is
#: the buffer of a flush, reused)
CSV_CHUNK_ROWS = 256
#: the longest text of one value and its comma ("-2.2250738585072014e-308,")
VALUE_BYTES = 32


def value_text(v: float) -> str:
    """One value's text (``%.17g``, with ``.0`` where it has neither ``.`` nor exponent)."""
    s = f"{v:.{CSV_DIGITS}g}"
    return s if any(c in s for c in ".eni") else s + ".0"


def text_rows(block: np.ndarray) -> bytes:
    """The CSV lines of a column-major ``block`` (width x n) in Python (no C library loaded):
    ``%.17g``, and ``%.1f`` for a whole number below 1e17 (the same digits, then ``.0``)."""
    rows = np.asarray(block, dtype=np.float64).T
    if rows.shape[1] == 0:
        return b"\n" * rows.shape[0]
    with np.errstate(invalid="ignore"):
        whole = (rows == np.floor(rows)) & (np.abs(rows) < 1e17)
    keys = np.packbits(whole, axis=1)
    formats: dict[bytes, str] = {}
    lines = []
    for key, flags in zip(map(bytes, keys), whole):
        f = formats.get(key)
        if f is None:
            f = formats[key] = ",".join("%.1f" if w else f"%.{CSV_DIGITS}g"
                                        for w in flags.tolist()) + "\n"
        lines.append(f)
    return ("".join(lines) % tuple(rows.ravel().tolist())).encode("ascii")


def format_rows(block: np.ndarray, lib: Any = None, out: np.ndarray | None = None) -> Any:
    """The CSV lines of a column-major ``block`` (width x n float64, ``block[:, i]`` row
    ``i``, rows contiguous in each column) by ``lib.qs_format_rows`` into ``out`` (returns
    a view of it), or by :func:`text_rows` when ``lib`` is None."""
    if lib is None:
        return text_rows(block)
    width, n = block.shape
    if block.dtype != np.float64 or block.strides[1] != 8:
        block = np.array(block, dtype=np.float64)  # (a copy with contiguous rows)
    stride = block.strides[0] // 8
    if out is None or out.nbytes < VALUE_BYTES * max(width, 1) * n:
        out = np.empty(VALUE_BYTES * max(width, 1) * n, dtype=np.uint8)
    m = lib.qs_format_rows(block.ctypes.data, width, n, stride, out.ctypes.data)
    return out[:m]


class CsvRecorder(ResultsRecorder):
    """``.csv`` plus the sidecar ``<stem>.json`` (module docstring)."""

    extension = ".csv"

    def _open(self, info: RunInfo) -> None:
        self._tmp = self._new_temp(self.path)
        self._fh: BinaryIO | None = open(self._tmp, "wb")
        self._fh.write((",".join(self.names) + "\n").encode("utf-8"))
        self._strings = bool(info.string_columns)
        self._out = np.empty(VALUE_BYTES * (1 + len(info.columns)) * CSV_CHUNK_ROWS,
                             dtype=np.uint8)

    def _flush(self) -> None:
        m = self._fill
        block = self._block[:, :m]
        fh = self._fh
        if self._strings:
            out = io.StringIO()
            w = csv.writer(out, lineterminator="\n")
            for i, texts in enumerate(self._block_strings[:m]):
                w.writerow(list(map(value_text, block[:, i].tolist())) + list(texts))
            fh.write(out.getvalue().encode("utf-8"))
        else:  # formatted a slice at a time: the text of a slice is all that is held
            from quadsim.orchestrator.cosim.compiled import rows_library

            lib = rows_library()  # loaded by native and compiled runs, else None
            for i in range(0, m, CSV_CHUNK_ROWS):
                fh.write(format_rows(block[:, i:i + CSV_CHUNK_ROWS], lib, self._out))
        self._block_strings.clear()
        self._fill = 0

    def _close_handles(self) -> None:
        fh = getattr(self, "_fh", None)
        if fh is not None:
            self._fh = None
            fh.close()

    def _complete(self) -> Path:
        self._close_handles()
        base.publish(self._tmp, self.path)  # the rows first: a sidecar that fails keeps them
        sidecar = sidecar_path(self.path)
        try:
            base.write_json(sidecar, self.full_metadata(None))
        except OSError as exc:
            self.written = self.path  # every row is there; only the sidecar is missing
            raise ResultsWriteError(exc.errno, f"sidecar {sidecar}: cannot write: "
                                    f"{exc.strerror or exc} (the rows are in {self.path})"
                                    ) from exc
        self._remove_stale_incomplete()
        return self.path

    def _incomplete(self, error: BaseException) -> Path:
        """The rows so far as ``<stem>.incomplete.csv`` (the same text: one rename), the
        status in its sidecar (the sidecar first, so a file never lacks its status)."""
        self._close_handles()
        target = incomplete_path(self.path)
        base.write_json(sidecar_path(target), self.full_metadata(error))
        base.publish(self._tmp, target)
        return target
