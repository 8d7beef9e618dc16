"""``.parquet`` results (pyarrow): one row group per block of 4 MiB.

Each field carries ``unit`` and ``description`` in its field metadata; the file's key-value
metadata holds the run's metadata JSON under ``quadsim``, the completion status under
``quadsim.status``, and under ``pandas`` (the key pyarrow writes for a DataFrame) the units
and descriptions as the DataFrame's ``attrs``, so plain ``pandas.read_parquet(f).attrs["units"]``
finds them. The columns are written without dictionary encoding (a float column of a flight
has few repeated values: dictionary pages only cost time, about half the writing) and with
snappy compression and statistics (pyarrow's defaults).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, Mapping, Sequence

from quadsim.orchestrator.cosim.observers import RunInfo
from quadsim.orchestrator.cosim.recorders import base
from quadsim.orchestrator.cosim.recorders.base import ResultsRecorder
from quadsim.orchestrator.cosim.recorders.metadata import columns_meta
from quadsim.orchestrator.cosim.results import incomplete_path

__all__ = ["ParquetRecorder", "PARQUET_KEY", "PARQUET_STATUS_KEY"]

logger = logging.getLogger(__name__)

#: key of the metadata JSON in a Parquet file, and of the completion status
PARQUET_KEY = b"quadsim"
PARQUET_STATUS_KEY = b"quadsim.status"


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
    attrs = {"units": {n: str(columns.get(n, {}).get("unit", "")) for n in names},
             "descriptions": {n: str(columns.get(n, {}).get("description", ""))
                              for n in names}}
    return pa.schema(fields, metadata={PARQUET_KEY: json.dumps(metadata).encode(),
                                       **_pandas_metadata(names, n_numeric, attrs)})


def _pandas_metadata(names: Sequence[str], n_numeric: int,
                     attrs: Mapping[str, Any]) -> dict[bytes, bytes]:
    """pyarrow's ``pandas`` schema metadata of a DataFrame with these columns (float64, then
    text) and these ``attrs`` (:meth:`pyarrow.Table.to_pandas` restores them)."""
    import pandas as pd
    import pyarrow as pa

    frame = pd.DataFrame({n: pd.Series([], dtype="float64" if j < n_numeric else object)
                          for j, n in enumerate(names)})
    frame.attrs = dict(attrs)
    meta = pa.Schema.from_pandas(frame, preserve_index=False).metadata or {}
    return {k: v for k, v in meta.items() if k == b"pandas"}


class ParquetRecorder(ResultsRecorder):
    """``.parquet`` (pyarrow), one row group per block (module docstring)."""

    extension = ".parquet"
    #: 4 MiB blocks, row groups of some 8000 rows of the default flight: half the time of
    #: 1 MiB ones (each row group has its own column chunks, pages and statistics)
    default_block_bytes = 4 * base.BLOCK_BYTES

    def _open(self, info: RunInfo) -> None:
        import pyarrow.parquet as pq

        self._tmp = self._new_temp(self.path)
        meta = dict(self.metadata)
        meta["columns"] = columns_meta(self.metadata, self.names)
        self._n_numeric = 1 + len(info.columns)
        self._schema = _arrow_schema(self.names, self._n_numeric, meta["columns"], meta)
        self._writer: Any = pq.ParquetWriter(str(self._tmp), self._schema, use_dictionary=False)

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
        base.publish(self._tmp, self.path)
        self._remove_stale_incomplete()
        return self.path

    def _incomplete(self, error: BaseException) -> Path:
        self._finish_file(error)
        target = incomplete_path(self.path)
        base.publish(self._tmp, target)
        return target
