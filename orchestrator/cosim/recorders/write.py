"""The recorder of a results path, and in-memory results written through it.

The extension of the target chooses the format (:func:`~.base.results_format`): ``.csv``
(:mod:`.csv`, with a JSON sidecar), ``.parquet`` (:mod:`.parquet`) or ``.mat`` (:mod:`.mat`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from quadsim.orchestrator.cosim.observers import RunInfo
from quadsim.orchestrator.cosim.recorders.base import ResultsRecorder, results_format
from quadsim.orchestrator.cosim.recorders.csv import CsvRecorder
from quadsim.orchestrator.cosim.recorders.mat import MatRecorder
from quadsim.orchestrator.cosim.recorders.parquet import ParquetRecorder

__all__ = ["RECORDERS", "FORMATS", "recorder_for", "write_results"]

#: format -> its recorder class
RECORDERS = {"csv": CsvRecorder, "parquet": ParquetRecorder, "mat": MatRecorder}
#: the extensions of the results files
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
