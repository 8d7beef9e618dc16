"""The machinery every results format shares: blocks of rows, temporary files, the end.

A recorder is an observer of the master (:mod:`quadsim.orchestrator.cosim.observers`):
``start`` opens a temporary file beside the target (``.<name>.<random>.partial``, same folder,
so the last step is one rename on one file system), ``sample`` copies each row into a block of
1 MiB (:attr:`ResultsRecorder.default_block_bytes`; the C kernel's rows arrive many at a time,
``sample_block``), and every full block goes to the temporary file. Memory is the block, whatever the
length of the run. ``finish``:

- complete run: the temporary file becomes the target with one :func:`os.replace` (the sidecar
  of a CSV first); a stale ``<stem>.incomplete.<ext>`` (and its sidecar) from an earlier failed
  run at the same path is removed;
- failed or interrupted run: the rows recorded so far become ``<stem>.incomplete.<ext>``,
  its status (``complete: false``, the time the run reached, the reason) beside the rows
  (the CSV's sidecar, the Parquet footer, the MAT-file's ``status``); an earlier complete result at the
  target is never touched.

Whatever stops the writing (an error, Ctrl-C, a SIGTERM turned into an exception), the
temporary files are removed (``except BaseException``): no hidden ``.partial`` file stays.
A format subclasses :class:`ResultsRecorder` with ``_open``, ``_flush``, ``_complete``,
``_incomplete`` and ``_close_handles``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.base.errors import (ResultsFormatError, ResultsWriteError,
                                             RunInterrupted, SimulationError, SlaveError)
from quadsim.orchestrator.cosim.observers import RunInfo
from quadsim.orchestrator.cosim.recorders.metadata import columns_meta
from quadsim.orchestrator.cosim.results import INCOMPLETE_MARK, incomplete_path

__all__ = ["ResultsRecorder", "results_format", "sidecar_path", "temporary", "publish",
           "write_json", "reason_of", "BLOCK_BYTES", "MIN_BLOCK_ROWS"]

#: bytes of rows held in memory before they go to the file (the recorder's memory: its pages
#: are touched as the first block fills, then reused)
BLOCK_BYTES = 1 << 20
#: fewest rows in a block
MIN_BLOCK_ROWS = 64


def results_format(path: str | os.PathLike) -> str:
    """``"csv"``, ``"parquet"`` or ``"mat"`` from the extension of ``path``; raises
    :class:`ResultsFormatError` for any other."""
    suffix = Path(path).suffix.lower()
    fmt = {".csv": "csv", ".parquet": "parquet", ".mat": "mat"}.get(suffix)
    if fmt is None:
        raise ResultsFormatError(
            f"{path}: unknown results format {suffix or '(no extension)'!r}; the output's "
            "extension chooses it: .csv (with a .json sidecar), .parquet or .mat")
    return fmt


def sidecar_path(path: str | os.PathLike) -> Path:
    """The JSON sidecar of a CSV: ``dir/<stem>.json``."""
    p = Path(path)
    return p.with_name(p.stem + ".json")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def temporary(target: Path, tag: str = "") -> Path:
    """A new empty file ``.<name>.<tag><random>.partial`` beside ``target`` (its folder made)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.{tag}", suffix=".partial",
                                dir=target.parent)
    os.close(fd)
    return Path(name)


def publish(tmp: Path, target: Path) -> None:
    """``tmp`` becomes ``target`` in one rename, with the permissions of the process's umask
    (not the 0600 of :func:`tempfile.mkstemp`)."""
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, target)


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    """``data`` as indented JSON at ``path``, through a temporary and :func:`publish`."""
    tmp = temporary(path)
    try:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            json.dump(data, fh, indent=1, sort_keys=False, allow_nan=False)
            fh.write("\n")
        publish(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def reason_of(error: BaseException) -> str:
    """One line saying why the run stopped."""
    if isinstance(error, RunInterrupted):
        text = f"interrupted by {error.signal_name}"
        if error.component:
            text += f" (in component {error.component})"
    elif isinstance(error, SlaveError):
        text = f"component {error.instance_name} failed: {error.detail}"
    elif isinstance(error, SimulationError):
        text = str(error)
    elif isinstance(error, KeyboardInterrupt):
        text = "interrupted by SIGINT"
    elif not isinstance(error, Exception):
        text = f"interrupted ({type(error).__name__}{': ' + str(error) if str(error) else ''})"
    else:
        text = f"{type(error).__name__}: {error}"
    return " ".join(text.split())


class ResultsRecorder:
    """The part every format shares: blocks, temporary files, the end of the run.

    Parameters
    ----------
    path : path
        the results file (its extension is the format's)
    metadata : mapping, optional
        :func:`~.metadata.run_metadata` of the run (units and descriptions under ``columns``)
    block_bytes : int, optional
        rows are written in blocks of about this many bytes (default: the format's
        :attr:`default_block_bytes`)
    """

    extension = ""
    #: the block of a format (Parquet's are larger: a row group is a block)
    default_block_bytes = BLOCK_BYTES

    def __init__(self, path: str | os.PathLike, metadata: Mapping[str, Any] | None = None,
                 block_bytes: int | None = None) -> None:
        self.path = Path(path)
        self.metadata = dict(metadata or {})
        self.block_bytes = int(self.default_block_bytes if block_bytes is None else block_bytes)
        self.info: RunInfo | None = None
        self.written: Path | None = None
        self.rows = 0
        self.last_time = math.nan
        self.stop_time: float | None = None
        self.final_status: dict[str, Any] | None = None
        self._temps: list[Path] = []
        self._closed = False
        self._block = np.zeros((1, 0))
        self._block_strings: list[tuple[str, ...]] = []
        self._fill = 0

    # ---- observer protocol ---------------------------------------------------------------
    def start(self, info: RunInfo) -> None:
        self.info = info
        width = 1 + len(info.columns)
        rows = max(MIN_BLOCK_ROWS, self.block_bytes // (8 * width))
        rows = min(rows, max(info.n_rows, 1))
        # column-major: a column of the block is contiguous (Parquet and MAT want columns)
        self._block = np.empty((width, rows), dtype=np.float64)
        self._fill = 0
        try:
            with self._writing():
                self._open(info)
        except BaseException:
            self._cleanup()
            raise

    def sample(self, t: float, row: np.ndarray, strings: tuple[str, ...]) -> None:
        i = self._fill
        block = self._block
        block[0, i] = t
        block[1:, i] = row
        if strings:
            self._block_strings.append(strings)
        self._fill = i + 1
        self.rows += 1
        self.last_time = t
        if self._fill == block.shape[1]:
            with self._writing():
                self._flush()

    def sample_block(self, rows: np.ndarray, strings: Sequence[tuple[str, ...]] = ()) -> None:
        """Many rows at once (``n x width``, time first), as the C kernel records them: copied
        into the block a slice at a time, each full block written (no Python per row)."""
        n = len(rows)
        if strings:
            for i in range(n):
                self.sample(float(rows[i, 0]), rows[i, 1:], tuple(strings[i]))
            return
        done = 0
        block = self._block
        while done < n:
            k = min(n - done, block.shape[1] - self._fill)
            block[:, self._fill:self._fill + k] = rows[done:done + k].T
            self._fill += k
            done += k
            self.rows += k
            self.last_time = float(rows[done - 1, 0])
            if self._fill == block.shape[1]:
                with self._writing():
                    self._flush()

    def stopped(self, t: float) -> None:
        """The master says where a run that stops early got to (s)."""
        self.stop_time = float(t)

    def finish(self, error: BaseException | None) -> None:
        if self._closed:
            return
        self._closed = True
        self.final_status = self.status(error)
        try:
            with self._writing():
                if self._fill and not isinstance(error, ResultsWriteError):
                    self._flush()
                if error is None:
                    self.written = self._complete()
                elif self.rows and not isinstance(error, ResultsWriteError):
                    self.written = self._incomplete(error)
            # a run stopped before its first row leaves nothing (no empty marked file), nor
            # one whose file could not be written (its rows so far are lost with it)
        except BaseException:
            self._cleanup()
            raise
        self._cleanup()

    def abort(self) -> None:
        """Remove the temporary files (a run that never finished)."""
        self._closed = True
        self._cleanup()

    # ---- shared helpers ------------------------------------------------------------------
    @contextlib.contextmanager
    def _writing(self) -> Iterator[None]:
        """An OSError while writing becomes a :class:`ResultsWriteError` naming the file."""
        try:
            yield
        except ResultsWriteError:
            raise
        except OSError as exc:
            raise ResultsWriteError(exc.errno, f"results file {self.path}: cannot write: "
                                    f"{exc.strerror or exc}") from exc

    @property
    def names(self) -> list[str]:
        info = self.info
        return ["time", *(info.columns if info else ()), *(info.string_columns if info else ())]

    def status(self, error: BaseException | None) -> dict[str, Any]:
        if error is None:
            return {"complete": True, "rows": self.rows,
                    "end_time": None if self.rows == 0 else self.last_time, "reason": ""}
        reached = self.last_time if self.rows else math.nan
        if self.stop_time is not None and not (self.stop_time <= reached):
            reached = self.stop_time
        return {"complete": False, "rows": self.rows,
                "end_time": None if math.isnan(reached) else reached,
                "reason": reason_of(error)}

    def mark_line(self, status: Mapping[str, Any]) -> str:
        t = status["end_time"]
        when = f"t={t:.9g}" if t is not None else "initialisation"
        return f"{INCOMPLETE_MARK} stopped at {when} : {status['reason']}"

    def full_metadata(self, error: BaseException | None) -> dict[str, Any]:
        meta = dict(self.metadata)
        meta["columns"] = columns_meta(self.metadata, self.names)
        meta["status"] = self.status(error)
        if error is not None:
            meta["status"]["mark"] = self.mark_line(meta["status"])
        return meta

    def _new_temp(self, target: Path, tag: str = "") -> Path:
        tmp = temporary(target, tag)
        self._temps.append(tmp)
        return tmp

    def _cleanup(self) -> None:
        self._close_handles()
        for tmp in self._temps:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
        self._temps.clear()

    def _remove_stale_incomplete(self) -> None:
        """The marked result of an earlier failed run at this path (and a CSV's sidecar)."""
        stale = incomplete_path(self.path)
        for p in (stale, sidecar_path(stale)) if self.extension == ".csv" else (stale,):
            if p != self.path and p.exists():
                p.unlink()

    # ---- per format ----------------------------------------------------------------------
    def _open(self, info: RunInfo) -> None:
        raise NotImplementedError

    def _flush(self) -> None:
        raise NotImplementedError

    def _complete(self) -> Path:
        raise NotImplementedError

    def _incomplete(self, error: BaseException) -> Path:
        raise NotImplementedError

    def _close_handles(self) -> None:
        pass
