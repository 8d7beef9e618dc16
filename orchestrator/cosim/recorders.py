"""Results files, written while the run goes: CSV (with a JSON sidecar), Parquet and MAT.

A recorder is an observer of the master (:mod:`.observers`): ``start`` opens a temporary file
beside the target (``.<name>.<random>.partial``, same folder, so the last step is one rename on
one file system), ``sample`` copies each row into a block of 1 MiB, and every full block
goes to the temporary file. Memory is the block, whatever the length of the run. ``finish``:

- complete run: the temporary file becomes the target with one :func:`os.replace` (the sidecar
  of a CSV first); a stale ``<stem>.incomplete.<ext>`` (and its sidecar) from an earlier failed
  run at the same path is removed;
- failed or interrupted run: the rows recorded so far become ``<stem>.incomplete.<ext>``,
  marked with the time the run reached and the reason; an earlier complete result at the
  target is never touched.

Whatever stops the writing (an error, Ctrl-C, a SIGTERM turned into an exception), the
temporary files are removed (``except BaseException``): no hidden ``.partial`` file stays.

Formats, chosen by the extension of the target (:func:`recorder_for`):

``.csv``
    header line ``time,plant.x,...``; 17 significant digits (exact float64 round trip); an
    incomplete file starts with ``# INCOMPLETE: stopped at t=<time> : <reason>``. The sidecar
    ``<stem>.json`` holds the metadata (below).
``.parquet``
    one row group per block (pyarrow); each field carries ``unit`` and ``description`` in its
    field metadata, and the file's key-value metadata holds the metadata JSON under
    ``quadsim`` and the completion status under ``quadsim.status``.
``.mat``
    MATLAB 5.0 MAT-file (``load`` in MATLAB, :func:`scipy.io.loadmat`): ``time`` (n x 1), one
    struct per instance (``plant.z``, ``motor1.omega``: n x 1 doubles, String columns as n x 1
    cell arrays of char), ``units`` (``units.plant.z = 'm'``), ``status`` (``complete`` or the
    INCOMPLETE line) and ``metadata`` (the metadata JSON as char; ``jsondecode`` in MATLAB).
    Names that are not MATLAB identifiers are mapped (``metadata.mat_names``).

The metadata (:func:`run_metadata`): project version, scenario, system file, step, algorithm,
start and stop time, the parameter values used, the scheduled events, the FMUs (file, model
name, GUID), every column's unit and description, and the completion status.

:func:`read_results` reads any of the three into a pandas DataFrame with the units in
``df.attrs["units"]``; :func:`read_array` gives the structured numpy array the studies use.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import logging
import math
import os
import re
import shutil
import struct
import tempfile
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.cosim.observers import RunInfo
from quadsim.orchestrator.cosim.results import CSV_DIGITS, INCOMPLETE_MARK, incomplete_path
from quadsim.orchestrator.base.errors import ResultsWriteError

__all__ = ["FORMATS", "ResultsFormatError", "results_format", "recorder_for", "CsvRecorder",
           "ParquetRecorder", "MatRecorder", "incomplete_path", "sidecar_path", "run_metadata",
           "write_results", "read_results", "read_array", "is_incomplete", "units_of",
           "INCOMPLETE_MARK"]

logger = logging.getLogger(__name__)

# INCOMPLETE_MARK (the first characters of the line that marks an incomplete result: a CSV's
# first line, a MAT-file's status), CSV_DIGITS (17: an exact float64 round trip) and
# incomplete_path come from .results, which the readers share
#: bytes of rows held in memory before they go to the file (the recorder's memory: its pages
#: are touched as the first block fills, then reused)
BLOCK_BYTES = 1 << 20
#: fewest rows in a block
MIN_BLOCK_ROWS = 64
#: rows of CSV text formatted at once (their Python floats and text, about 60 B a value, are
#: the transient memory of a flush; at 128 rows the allocator's heap settled some 5 MiB higher
#: over a long run at every row, at 32 about 1 MiB, at the same speed: bench_memory.py)
CSV_CHUNK_ROWS = 32
#: key of the metadata JSON in a Parquet file, and of the completion status
PARQUET_KEY = b"quadsim"
PARQUET_STATUS_KEY = b"quadsim.status"
#: version of the metadata layout
METADATA_VERSION = 1


class ResultsFormatError(ValueError):
    """A results path whose extension is not one of :data:`FORMATS`."""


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


def _temporary(target: Path, tag: str = "") -> Path:
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.{tag}", suffix=".partial",
                                dir=target.parent)
    os.close(fd)
    return Path(name)


def _publish(tmp: Path, target: Path) -> None:
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, target)


def _write_json(path: Path, data: Mapping[str, Any]) -> None:
    tmp = _temporary(path)
    try:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            json.dump(data, fh, indent=1, sort_keys=False, allow_nan=False)
            fh.write("\n")
        _publish(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _jsonable(value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else repr(v)
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if value is None:
        return None
    return str(value)


def _reason_of(error: BaseException) -> str:
    """One line saying why the run stopped."""
    from quadsim.orchestrator.base.errors import RunInterrupted, SimulationError, SlaveError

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


# --------------------------------------------------------------------------------------------
# metadata
# --------------------------------------------------------------------------------------------
def run_metadata(assembly: Any, *, params: str | os.PathLike | None = None,
                 overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The metadata of a run from its :class:`~quadsim.orchestrator.application.assemble.Assembly`:
    project version, scenario, system, step, algorithm, horizon, values used, events, FMUs and
    the unit and description of every recorded column."""
    from quadsim import __version__

    sc = assembly.scenario
    models = getattr(assembly, "models", {}) or {}
    columns: dict[str, dict[str, Any]] = {"time": {"unit": "s", "description": "time"}}
    for key in assembly.record:
        inst, _, var = key.partition(".")
        v = assembly.variables.get(inst, {}).get(var)
        text = models.get(inst, {}).get("descriptions", {}).get(var)
        columns[key] = {"unit": getattr(v, "unit", None) or "",
                        "description": text or "",
                        "type": getattr(v, "type", None) or "Real"}
    fmus = {inst: {k: m.get(k) for k in ("file", "model", "guid")}
            for inst, m in models.items()}
    flavour = getattr(assembly, "flavour", None)
    return {
        "format": "quadsim-results", "metadata_version": METADATA_VERSION,
        "project": "quadsim", "project_version": __version__,
        "scenario": None if sc is None else sc.name,
        "scenario_description": None if sc is None else sc.description,
        "system": assembly.system.filename,
        "label": assembly.label,
        "start_time": assembly.t0, "stop_time": assembly.stop_time,
        "step_size": assembly.step_size, "algorithm": assembly.algorithm,
        "record_every": assembly.record_every,
        "options": {"params": None if params is None else str(params),
                    "overrides": _jsonable(dict(overrides or {}))},
        "parameters": _jsonable(dict(assembly.values)),
        "events": [[float(t), str(target), _jsonable(value)]
                   for t, target, value in assembly.events],
        "actions": [[float(a[0]), f"{a[1]}.{a[2]}", _jsonable(a[3])]
                    for a in getattr(assembly, "actions", None) or ()],
        "flavour": None if flavour is None else str(getattr(flavour, "value", flavour)),
        "fmus": fmus,
        "columns": columns,
    }


def _columns_meta(metadata: Mapping[str, Any] | None, names: Sequence[str]
                  ) -> dict[str, dict[str, Any]]:
    given = dict((metadata or {}).get("columns", {}))
    out = {}
    for n in names:
        c = dict(given.get(n, {}))
        if n == "time":
            c.setdefault("unit", "s")
            c.setdefault("description", "time")
        c.setdefault("unit", "")
        c.setdefault("description", "")
        out[n] = c
    return out


# --------------------------------------------------------------------------------------------
# the recorders
# --------------------------------------------------------------------------------------------
class ResultsRecorder:
    """The part every format shares: blocks, temporary files, the end of the run.

    Parameters
    ----------
    path : path
        the results file (its extension is the format's)
    metadata : mapping, optional
        :func:`run_metadata` of the run (units and descriptions under ``columns``)
    block_bytes : int
        rows are written in blocks of about this many bytes
    """

    extension = ""

    def __init__(self, path: str | os.PathLike, metadata: Mapping[str, Any] | None = None,
                 block_bytes: int = BLOCK_BYTES) -> None:
        self.path = Path(path)
        self.metadata = dict(metadata or {})
        self.block_bytes = int(block_bytes)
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
                "reason": _reason_of(error)}

    def mark_line(self, status: Mapping[str, Any]) -> str:
        t = status["end_time"]
        when = f"t={t:.9g}" if t is not None else "initialisation"
        return f"{INCOMPLETE_MARK} stopped at {when} : {status['reason']}"

    def full_metadata(self, error: BaseException | None) -> dict[str, Any]:
        meta = dict(self.metadata)
        meta["columns"] = _columns_meta(self.metadata, self.names)
        meta["status"] = self.status(error)
        if error is not None:
            meta["status"]["mark"] = self.mark_line(meta["status"])
        return meta

    def _new_temp(self, target: Path, tag: str = "") -> Path:
        tmp = _temporary(target, tag)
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
        _write_json(sidecar_path(self.path), self.full_metadata(None))
        _publish(self._tmp, self.path)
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
        _write_json(sidecar_path(target), meta)
        _publish(out, target)
        return target


def _arrow_schema(names: Sequence[str], n_numeric: int, columns: Mapping[str, Mapping],
                  metadata: Mapping[str, Any]) -> Any:
    import pyarrow as pa

    fields = []
    for j, n in enumerate(names):
        c = columns.get(n, {})
        fm = {b"unit": str(c.get("unit", "")).encode(),
              b"description": str(c.get("description", "")).encode()}
        fields.append(pa.field(n, pa.float64() if j < n_numeric else pa.string(),
                               metadata=fm))
    return pa.schema(fields, metadata={PARQUET_KEY: json.dumps(metadata).encode()})


class ParquetRecorder(ResultsRecorder):
    """``.parquet`` (pyarrow), one row group per block (module docstring)."""

    extension = ".parquet"

    def _open(self, info: RunInfo) -> None:
        import pyarrow.parquet as pq

        self._tmp = self._new_temp(self.path)
        meta = dict(self.metadata)
        meta["columns"] = _columns_meta(self.metadata, self.names)
        self._n_numeric = 1 + len(info.columns)
        self._schema = _arrow_schema(self.names, self._n_numeric, meta["columns"], meta)
        self._writer: Any = pq.ParquetWriter(str(self._tmp), self._schema)

    def _flush(self) -> None:
        import pyarrow as pa

        m = self._fill
        arrays = [pa.array(self._block[j, :m]) for j in range(self._n_numeric)]
        for j in range(len(self.names) - self._n_numeric):
            arrays.append(pa.array([r[j] for r in self._block_strings[:m]], type=pa.string()))
        self._writer.write_table(pa.Table.from_arrays(arrays, schema=self._schema))
        self._block_strings.clear()
        self._fill = 0

    def _close_writer(self, status: Mapping[str, Any]) -> None:
        writer, self._writer = self._writer, None
        writer.add_key_value_metadata({PARQUET_STATUS_KEY: json.dumps(status).encode()})
        writer.close()

    def _close_handles(self) -> None:
        writer = getattr(self, "_writer", None)
        if writer is not None:
            self._writer = None
            try:
                writer.close()
            except Exception as exc:  # noqa: BLE001 (cleanup after an error must not hide it)
                logger.debug("closing the Parquet writer of %s: %s", self.path, exc)

    def _finish_file(self, error: BaseException | None) -> dict[str, Any]:
        status = self.status(error)
        if error is not None:
            status["mark"] = self.mark_line(status)
        self._close_writer(status)
        return status

    def _complete(self) -> Path:
        self._finish_file(None)
        _publish(self._tmp, self.path)
        self._remove_stale_incomplete()
        return self.path

    def _incomplete(self, error: BaseException) -> Path:
        self._finish_file(error)
        target = incomplete_path(self.path)
        _publish(self._tmp, target)
        return target


# ---- MAT-file level 5 (the documented MATLAB 5.0 format, little-endian, uncompressed) --------
MI_INT8, MI_INT32, MI_UINT32, MI_DOUBLE, MI_MATRIX, MI_UTF8 = 1, 5, 6, 9, 14, 16
MX_CELL, MX_STRUCT, MX_CHAR, MX_DOUBLE = 1, 2, 4, 6
#: MATLAB's longest variable or field name (namelengthmax)
MAT_NAME_MAX = 63
MAT_RESERVED = ("time", "units", "status", "metadata")
_U32_MAX = 0xFFFFFFFF


def _pad(n: int) -> int:
    return -n % 8


def _element(kind: int, payload: bytes) -> bytes:
    return struct.pack("<II", kind, len(payload)) + payload + b"\0" * _pad(len(payload))


def _field_name_length(width: int) -> bytes:
    """A struct's field-name length in the small data element format (as MATLAB writes it)."""
    return struct.pack("<HHi", MI_INT32, 4, width)


def _matrix_head(cls: int, dims: Sequence[int], name: str = "") -> bytes:
    flags = _element(MI_UINT32, struct.pack("<II", cls, 0))
    return flags + _element(MI_INT32, struct.pack(f"<{len(dims)}i", *dims)) + \
        _element(MI_INT8, name.encode("ascii"))


def _matrix(body: bytes) -> bytes:
    if len(body) > _U32_MAX:
        raise ValueError("a MAT-file variable larger than 4 GiB cannot be written; use .parquet")
    return struct.pack("<II", MI_MATRIX, len(body)) + body


def _mat_char(text: str, name: str = "") -> bytes:
    """A 1 x n char array, stored as UTF-8 (miUTF8, as MATLAB 7 writes text)."""
    data = text.encode("utf-8")
    dims = (1, len(text)) if text else (0, 0)
    return _matrix(_matrix_head(MX_CHAR, dims, name) + _element(MI_UTF8, data))


def _mat_struct(fields: Sequence[tuple[str, bytes]], name: str = "") -> bytes:
    """A 1 x 1 struct whose field values are complete (unnamed) matrix elements."""
    width = max((len(f) for f, _ in fields), default=0) + 1
    names = b"".join(f.encode("ascii").ljust(width, b"\0") for f, _ in fields)
    body = _matrix_head(MX_STRUCT, (1, 1), name) + \
        _field_name_length(width) + _element(MI_INT8, names)
    return _matrix(body + b"".join(v for _, v in fields))


def _double_head(n: int, name: str = "") -> tuple[bytes, int]:
    """Header of an n x 1 double column (the 8n data bytes follow) and the element's size."""
    body_head = _matrix_head(MX_DOUBLE, (n, 1), name) + struct.pack("<II", MI_DOUBLE, 8 * n)
    size = len(body_head) + 8 * n
    if size > _U32_MAX:
        raise ValueError("a MAT-file column larger than 4 GiB cannot be written; use .parquet")
    return struct.pack("<II", MI_MATRIX, size) + body_head, 8 + size


def _mat_identifier(name: str, taken: set[str]) -> str:
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not ident or not ident[0].isalpha():
        ident = "x" + ident
    ident = ident[:MAT_NAME_MAX]
    base, k = ident, 1
    while ident in taken:
        k += 1
        tail = f"_{k}"
        ident = base[:MAT_NAME_MAX - len(tail)] + tail
    taken.add(ident)
    return ident


def mat_layout(names: Sequence[str]) -> dict[str, tuple[str, str]]:
    """``column -> (struct, field)`` of the MAT file (``time`` -> ``("time", "")``)."""
    top: set[str] = set(MAT_RESERVED)
    structs: dict[str, str] = {}
    fields: dict[str, set[str]] = {}
    out: dict[str, tuple[str, str]] = {}
    for n in names:
        if n == "time":
            out[n] = ("time", "")
            continue
        inst, dot, var = n.partition(".")
        if not dot:
            inst, var = "signals", n
        if inst not in structs:
            structs[inst] = _mat_identifier(inst, top)
            fields[inst] = set()
        out[n] = (structs[inst], _mat_identifier(var, fields[inst]))
    return out


class MatRecorder(ResultsRecorder):
    """``.mat`` (MATLAB 5.0 MAT-file), one struct per instance (module docstring).

    The numbers go column by column into a preallocated scratch file beside the target (the
    run's row count is known at the start), String values into a second one; at the end the
    MAT-file is written from them in chunks, then renamed."""

    extension = ".mat"
    COPY_CHUNK = 1 << 13  # rows copied at once (64 KiB)

    def _open(self, info: RunInfo) -> None:
        self._width = 1 + len(info.columns)
        self._capacity = max(info.n_rows, 1)
        self._scratch = self._new_temp(self.path, "columns.")
        self._fh: Any = open(self._scratch, "r+b")
        self._fh.truncate(8 * self._width * self._capacity)
        self._text_fh: Any = None
        if info.string_columns:
            self._text_scratch = self._new_temp(self.path, "strings.")
            self._text_fh = open(self._text_scratch, "w", encoding="utf-8", newline="\n")
        self._written_rows = 0

    def _grow(self, need: int) -> None:
        """More rows than announced (never in a master run): a scratch file twice as long."""
        new = max(need, 2 * self._capacity)
        old_fh, old_path = self._fh, self._scratch
        self._scratch = self._new_temp(self.path, "columns.")
        fh = open(self._scratch, "r+b")
        fh.truncate(8 * self._width * new)
        for j in range(self._width):
            old_fh.seek(8 * j * self._capacity)
            fh.seek(8 * j * new)
            fh.write(old_fh.read(8 * self._written_rows))
        old_fh.close()
        old_path.unlink()
        self._temps.remove(old_path)
        self._fh, self._capacity = fh, new

    def _flush(self) -> None:
        m = self._fill
        start = self._written_rows
        if start + m > self._capacity:
            self._grow(start + m)
        fh = self._fh
        for j in range(self._width):
            fh.seek(8 * (j * self._capacity + start))
            fh.write(self._block[j, :m].tobytes())
        if self._text_fh is not None:
            for texts in self._block_strings[:m]:
                self._text_fh.write(json.dumps(list(texts)) + "\n")
        self._written_rows = start + m
        self._block_strings.clear()
        self._fill = 0

    def _close_handles(self) -> None:
        for attr in ("_fh", "_text_fh"):
            fh = getattr(self, attr, None)
            if fh is not None:
                setattr(self, attr, None)
                fh.close()

    def _string_cells(self, n: int) -> list[bytes]:
        """One n x 1 cell array of char per String column (two passes over the scratch)."""
        info = self.info
        k = len(info.string_columns) if info else 0
        if not k:
            return []
        self._text_fh.flush()
        cells = [[] for _ in range(k)]  # element bytes per column
        with open(self._text_scratch, encoding="utf-8") as fh:
            for line in fh:
                for j, value in enumerate(json.loads(line)):
                    cells[j].append(_mat_char(value))
        return [_matrix(_matrix_head(MX_CELL, (n, 1)) + b"".join(c)) for c in cells]

    def _write_mat(self, out: Path, meta: Mapping[str, Any], status_text: str) -> None:
        n = self._written_rows
        info = self.info
        numeric = ["time", *(info.columns if info else ())]
        strings = list(info.string_columns) if info else []
        layout = mat_layout(numeric + strings)
        meta = dict(meta)
        meta["mat_names"] = {c: ".".join(p for p in layout[c] if p) for c in layout}
        cells = dict(zip(strings, self._string_cells(n)))
        groups: dict[str, list[str]] = {}
        for c in numeric[1:] + strings:
            groups.setdefault(layout[c][0], []).append(c)
        col_index = {c: j for j, c in enumerate(numeric)}
        src = self._fh
        src.flush()

        def copy_column(dst: Any, j: int) -> None:
            done = 0
            while done < n:
                m = min(self.COPY_CHUNK, n - done)
                src.seek(8 * (j * self._capacity + done))
                dst.write(src.read(8 * m))
                done += m

        header = (f"MATLAB 5.0 MAT-file, written by quadsim {meta.get('project_version', '')}"
                  ).encode("ascii", "replace")[:116].ljust(116, b" ")
        with open(out, "wb") as dst:
            dst.write(header + b"\0" * 8 + struct.pack("<H", 0x0100) + b"IM")
            head, _ = _double_head(n, "time")
            dst.write(head)
            copy_column(dst, 0)
            for struct_name, cols in groups.items():
                # the struct's size: its head, field names, then each field's element
                width = max(len(layout[c][1]) for c in cols) + 1
                names = b"".join(layout[c][1].encode("ascii").ljust(width, b"\0")
                                 for c in cols)
                body_head = _matrix_head(MX_STRUCT, (1, 1), struct_name) + \
                    _field_name_length(width) + _element(MI_INT8, names)
                size = len(body_head) + sum(
                    _double_head(n)[1] if c in col_index else len(cells[c]) for c in cols)
                if size > _U32_MAX:
                    raise ValueError(f"instance {struct_name}: more than 4 GiB of results, "
                                     "beyond the MAT 5.0 format; use .parquet")
                dst.write(struct.pack("<II", MI_MATRIX, size) + body_head)
                for c in cols:
                    if c in col_index:
                        dst.write(_double_head(n)[0])
                        copy_column(dst, col_index[c])
                    else:
                        dst.write(cells[c])
            unit_fields: dict[str, list[tuple[str, bytes]]] = {}
            for c in numeric[1:] + strings:
                s, f = layout[c]
                unit_fields.setdefault(s, []).append(
                    (f, _mat_char(str(meta["columns"].get(c, {}).get("unit", "")))))
            dst.write(_mat_struct([("time", _mat_char("s"))]
                                  + [(s, _mat_struct(fs)) for s, fs in unit_fields.items()],
                                  "units"))
            dst.write(_mat_char(status_text, "status"))
            dst.write(_mat_char(json.dumps(meta, allow_nan=False), "metadata"))

    def _complete(self) -> Path:
        out = self._new_temp(self.path)
        self._write_mat(out, self.full_metadata(None), "complete")
        self._close_handles()
        _publish(out, self.path)
        self._remove_stale_incomplete()
        return self.path

    def _incomplete(self, error: BaseException) -> Path:
        target = incomplete_path(self.path)
        meta = self.full_metadata(error)
        out = self._new_temp(target)
        self._write_mat(out, meta, meta["status"]["mark"])
        self._close_handles()
        _publish(out, target)
        return target


RECORDERS = {"csv": CsvRecorder, "parquet": ParquetRecorder, "mat": MatRecorder}
FORMATS = tuple(f".{k}" for k in RECORDERS)


def recorder_for(path: str | os.PathLike, metadata: Mapping[str, Any] | None = None,
                 **kwargs: Any) -> ResultsRecorder:
    """The recorder of ``path``'s format (:func:`results_format`)."""
    return RECORDERS[results_format(path)](path, metadata, **kwargs)


def write_results(results: Any, path: str | os.PathLike,
                  metadata: Mapping[str, Any] | None = None,
                  error: BaseException | None = None) -> Path:
    """Write in-memory :class:`~quadsim.orchestrator.cosim.results.Results` (or a structured
    array, ``time`` first) to ``path`` in its format, through the same recorder a run uses;
    with ``error``, as the incomplete result of a run stopped by it. Returns the file."""
    data = results if isinstance(results, np.ndarray) else results.data
    names = data.dtype.names
    numeric = [n for n in names[1:] if data.dtype[n] != object]
    texts = [n for n in names[1:] if data.dtype[n] == object]
    rec = recorder_for(path, metadata)
    step = float(data["time"][1] - data["time"][0]) if len(data) > 1 else 1.0
    rec.start(RunInfo(tuple(numeric), tuple(texts), float(data["time"][0]) if len(data)
                      else 0.0, step, max(len(data) - 1, 0), 1))
    try:
        cols = [np.asarray(data[n], dtype=np.float64) for n in numeric]
        table = np.column_stack(cols) if cols else np.zeros((len(data), 0))
        t = np.asarray(data["time"], dtype=np.float64)
        string_cols = [data[n] for n in texts]
        for i in range(len(data)):
            rec.sample(float(t[i]), table[i], tuple(str(c[i]) for c in string_cols))
        rec.finish(error)
    except BaseException:
        rec.abort()
        raise
    assert rec.written is not None
    return rec.written


# --------------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------------
def _read_csv_frame(path: Path) -> tuple[Any, dict[str, Any], str | None]:
    import pandas as pd

    comments, mark = 0, None
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if not line.startswith("#"):
                break
            if line.startswith(INCOMPLETE_MARK):
                mark = line.rstrip("\n")
            comments += 1
    # 17 digits read back to the same float64: pandas 3 parses exactly by default, pandas 2
    # needs the round-trip parser
    exact = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
    df = pd.read_csv(path, skiprows=comments, **exact)
    side = sidecar_path(path)
    meta: dict[str, Any] = {}
    if side.is_file():
        with open(side, encoding="utf-8") as fh:
            meta = json.load(fh)
    for c, info in meta.get("columns", {}).items():
        if info.get("type") == "String" and c in df.columns:  # "" is read as a missing value
            df[c] = df[c].fillna("").astype(object)
    return df, meta, mark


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
    meta = json.loads(str(mat["metadata"])) if "metadata" in mat else {}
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
    stopped early), ``stopped`` (the INCOMPLETE line, or None) and ``path``. A CSV without its
    JSON sidecar (an older file) reads with empty units.
    """
    path = Path(path)
    fmt = results_format(path)
    reader = {"csv": _read_csv_frame, "parquet": _read_parquet_frame,
              "mat": _read_mat_frame}[fmt]
    df, meta, mark = reader(path)
    meta = metadata_flavour(meta)
    cols = _columns_meta(meta, list(df.columns))
    status = meta.get("status", {})
    complete = mark is None and status.get("complete", True) is not False
    df.attrs["units"] = {c: cols[c]["unit"] for c in df.columns}
    df.attrs["descriptions"] = {c: cols[c]["description"] for c in df.columns}
    df.attrs["metadata"] = meta
    df.attrs["complete"] = complete
    df.attrs["stopped"] = mark or status.get("mark")
    df.attrs["path"] = str(path)
    return df


def metadata_flavour(meta: Mapping[str, Any]) -> dict[str, Any]:
    """``meta`` with its ``flavour`` (what ran the components: pythonfmu, native, in-process,
    compiled) filled in for files written before the key existed, from their ``in_process``
    flag or their FMUs' ``transport`` ("in-process" or "FMI")."""
    meta = dict(meta)
    if meta.get("flavour") is None:
        transports = {m.get("transport") for m in (meta.get("fmus") or {}).values()
                      if isinstance(m, Mapping)}
        if "in_process" in meta or transports - {None}:
            meta["flavour"] = "in-process" if meta.get("in_process") or \
                transports == {"in-process"} else "pythonfmu"
    return meta


def read_array(path: str | os.PathLike) -> np.ndarray:
    """A results file of any format as the structured array of a run (``time`` first,
    float64 columns, String columns as ``object``)."""
    df = read_results(path)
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
        with open(path, encoding="utf-8", errors="replace") as fh:
            return fh.readline().startswith(INCOMPLETE_MARK)
    if fmt == "parquet":
        import pyarrow.parquet as pq

        kv = pq.read_metadata(path).metadata or {}
        return PARQUET_STATUS_KEY in kv and \
            json.loads(kv[PARQUET_STATUS_KEY]).get("complete") is False
    from scipy.io import loadmat

    mat = loadmat(str(path), variable_names=["status"], simplify_cells=True)
    return str(mat.get("status", "")).startswith(INCOMPLETE_MARK)
