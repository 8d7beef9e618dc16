"""``.csv`` results: a header line ``time,plant.x,...`` and 17 significant digits a value.

Every float64 reads back exactly; an incomplete file starts with
``# INCOMPLETE: stopped at t=<time> : <reason>``. The sidecar ``<stem>.json`` holds the run's
metadata (:mod:`.metadata`) and the completion status.
"""

from __future__ import annotations

import csv
import io
import shutil
from pathlib import Path

from quadsim.orchestrator.base.errors import ResultsWriteError
from quadsim.orchestrator.cosim.observers import RunInfo
from quadsim.orchestrator.cosim.recorders import base
from quadsim.orchestrator.cosim.recorders.base import ResultsRecorder, sidecar_path
from quadsim.orchestrator.cosim.results import CSV_DIGITS, incomplete_path

__all__ = ["CsvRecorder", "CSV_CHUNK_ROWS"]

#: rows of CSV text formatted at once (their Python floats and text, about 60 B a value, are
#: the transient memory of a flush; at 128 rows the allocator's heap settled some 5 MiB higher
#: over a long run at every row, at 32 about 1 MiB, at the same speed: bench_memory.py)
CSV_CHUNK_ROWS = 32


class CsvRecorder(ResultsRecorder):
    """``.csv`` plus the sidecar ``<stem>.json`` (module docstring)."""

    extension = ".csv"

    def _open(self, info: RunInfo) -> None:
        self._tmp = self._new_temp(self.path)
        self._fh: io.TextIOWrapper | None = open(self._tmp, "w", encoding="utf-8",
                                                 newline="\n")
        self._fh.write(",".join(self.names) + "\n")
        self._strings = bool(info.string_columns)
        width = 1 + len(info.columns)
        self._fmt = ",".join([f"%.{CSV_DIGITS}g"] * width) + "\n"

    def _flush(self) -> None:
        m = self._fill
        block = self._block[:, :m]
        if self._strings:
            w = csv.writer(self._fh, lineterminator="\n")
            for i, texts in enumerate(self._block_strings[:m]):
                w.writerow([f"{v:.{CSV_DIGITS}g}" for v in block[:, i].tolist()]
                           + list(texts))
        else:  # formatted a slice at a time: the text of a slice is all that is held
            fmt, fh = self._fmt, self._fh
            for i in range(0, m, CSV_CHUNK_ROWS):
                part = block[:, i:i + CSV_CHUNK_ROWS]
                fh.write((fmt * part.shape[1]) % tuple(part.T.ravel().tolist()))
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
        self._close_handles()
        target = incomplete_path(self.path)
        meta = self.full_metadata(error)
        out = self._new_temp(target)
        with open(out, "w", encoding="utf-8", newline="\n") as dst, \
                open(self._tmp, encoding="utf-8", newline="\n") as src:
            dst.write(meta["status"]["mark"] + "\n")
            shutil.copyfileobj(src, dst, 1 << 20)
        base.write_json(sidecar_path(target), meta)
        base.publish(out, target)
        return target
