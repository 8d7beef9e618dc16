"""``.mat`` results: a MATLAB 5.0 MAT-file (``load`` in MATLAB, :func:`scipy.io.loadmat`).

The file holds ``time`` (n x 1), one struct per instance (``plant.z``, ``motor1.omega``: n x 1
doubles, String columns as n x 1 cell arrays of char), ``units`` (``units.plant.z = 'm'``),
``status`` (``complete`` or the INCOMPLETE line) and ``metadata`` (the metadata JSON as char;
``jsondecode`` in MATLAB or GNU Octave). In that JSON the maps keyed ``instance.variable``
(``parameters``, ``columns``, ``options.overrides``) are nested per instance
(``meta.parameters.controller.Kp_z``: ``jsondecode`` would rename a dotted key), marked
``"instance_keys": "nested"`` (:func:`~.metadata.nest_instances`). Names that are not MATLAB
identifiers are mapped: ``meta.mat_names.<struct>.<field>`` is the column's own name. The encoding is :mod:`.mat5`.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any, Mapping, Sequence

from quadsim.orchestrator.cosim.observers import RunInfo
from quadsim.orchestrator.cosim.recorders import base
from quadsim.orchestrator.cosim.recorders.base import ResultsRecorder
from quadsim.orchestrator.cosim.recorders.metadata import nest_instances
from quadsim.orchestrator.cosim.recorders.mat5 import (MI_INT8, MI_MATRIX, MX_CELL, MX_STRUCT,
                                                       U32_MAX, char_array, double_head, element,
                                                       field_name_length, mat_layout, matrix,
                                                       matrix_head, struct_array)
from quadsim.orchestrator.cosim.results import incomplete_path

__all__ = ["MatRecorder"]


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
                    cells[j].append(char_array(value))
        return [matrix(matrix_head(MX_CELL, (n, 1)) + b"".join(c)) for c in cells]

    def _write_mat(self, out: Path, meta: Mapping[str, Any], status_text: str) -> None:
        """The MAT-file ``out``: ``time``, one struct per instance, ``units``, ``status``,
        ``metadata`` (the numbers copied from the scratch file in chunks)."""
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
        self._fh.flush()
        header = (f"MATLAB 5.0 MAT-file, written by quadsim {meta.get('project_version', '')}"
                  ).encode("ascii", "replace")[:116].ljust(116, b" ")
        with open(out, "wb") as dst:
            dst.write(header + b"\0" * 8 + struct.pack("<H", 0x0100) + b"IM")
            head, _ = double_head(n, "time")
            dst.write(head)
            self._copy_column(dst, 0, n)
            for struct_name, cols in groups.items():
                self._write_struct(dst, struct_name, [(c, layout[c][1]) for c in cols],
                                   col_index, cells, n)
            dst.write(_units(layout, numeric[1:] + strings, meta["columns"]))
            dst.write(char_array(status_text, "status"))
            dst.write(char_array(json.dumps(nest_instances(meta), allow_nan=False),
                                 "metadata"))

    def _copy_column(self, dst: Any, j: int, n: int) -> None:
        """The ``n`` doubles of scratch column ``j`` to ``dst``, :attr:`COPY_CHUNK` rows at a
        time."""
        src = self._fh
        done = 0
        while done < n:
            m = min(self.COPY_CHUNK, n - done)
            src.seek(8 * (j * self._capacity + done))
            dst.write(src.read(8 * m))
            done += m

    def _write_struct(self, dst: Any, name: str, fields: Sequence[tuple[str, str]],
                      col_index: Mapping[str, int], cells: Mapping[str, bytes], n: int) -> None:
        """One instance's 1 x 1 struct: ``fields`` are (column, field name); a numeric
        column is streamed from the scratch file, a String column is its cell array."""
        # the struct's size: its head, field names, then each field's element
        width = max(len(f) for _, f in fields) + 1
        names = b"".join(f.encode("ascii").ljust(width, b"\0") for _, f in fields)
        body_head = matrix_head(MX_STRUCT, (1, 1), name) + \
            field_name_length(width) + element(MI_INT8, names)
        size = len(body_head) + sum(
            double_head(n)[1] if c in col_index else len(cells[c]) for c, _ in fields)
        if size > U32_MAX:
            raise ValueError(f"instance {name}: more than 4 GiB of results, "
                             "beyond the MAT 5.0 format; use .parquet")
        dst.write(struct.pack("<II", MI_MATRIX, size) + body_head)
        for c, _ in fields:
            if c in col_index:
                dst.write(double_head(n)[0])
                self._copy_column(dst, col_index[c], n)
            else:
                dst.write(cells[c])

    def _complete(self) -> Path:
        out = self._new_temp(self.path)
        self._write_mat(out, self.full_metadata(None), "complete")
        self._close_handles()
        base.publish(out, self.path)
        self._remove_stale_incomplete()
        return self.path

    def _incomplete(self, error: BaseException) -> Path:
        target = incomplete_path(self.path)
        meta = self.full_metadata(error)
        out = self._new_temp(target)
        self._write_mat(out, meta, meta["status"]["mark"])
        self._close_handles()
        base.publish(out, target)
        return target


def _units(layout: Mapping[str, tuple[str, str]], columns: Sequence[str],
           meta_columns: Mapping[str, Mapping[str, Any]]) -> bytes:
    """The ``units`` struct: ``units.time = 's'``, one struct of unit strings per instance."""
    fields: dict[str, list[tuple[str, bytes]]] = {}
    for c in columns:
        s, f = layout[c]
        fields.setdefault(s, []).append(
            (f, char_array(str(meta_columns.get(c, {}).get("unit", "")))))
    return struct_array([("time", char_array("s"))]
                        + [(s, struct_array(fs)) for s, fs in fields.items()], "units")
