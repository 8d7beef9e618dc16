"""Results files, written while the run goes: CSV (with a JSON sidecar), Parquet and MAT.

A recorder is an observer of the master: it streams the rows of a run into a temporary file
beside the target in blocks of 1 MiB (Parquet: 4 MiB) and publishes it with one rename when the
run completes, or as ``<stem>.incomplete.<ext>`` with the time reached and the reason (in the
CSV's sidecar, the Parquet footer, the MAT ``status``) when it stops early (:mod:`.base`). The extension of the target chooses the format (:func:`recorder_for`):

``.csv``
    :mod:`.csv`: 17 significant digits (exact float64 round trip; formatted in C, ``rows.c``),
    floats always with a ``.`` or an exponent, and a ``<stem>.json`` sidecar with the metadata
``.parquet``
    :mod:`.parquet`: one row group per block, units and descriptions in the field metadata
    and in the pandas ``attrs``
``.mat``
    :mod:`.mat`: a MATLAB 5.0 MAT-file (encoder: :mod:`.mat5`), one struct per instance

The metadata (:mod:`.metadata`, :func:`run_metadata`): project version, scenario, system file,
step, algorithm, start and stop time, the parameter values used, the scheduled events, the FMUs
(file, model name, GUID), every column's unit and description, and the completion status.
:func:`read_results` (:mod:`.readers`) reads any of the three into a pandas DataFrame with the
units in ``df.attrs["units"]``; :func:`read_array` gives the structured numpy array the
studies use.
"""

from __future__ import annotations

from quadsim.orchestrator.base.errors import ResultsFormatError
from quadsim.orchestrator.cosim.recorders.base import (BLOCK_BYTES, MIN_BLOCK_ROWS, ResultsRecorder,
                                                       publish, reason_of, results_format,
                                                       sidecar_path, temporary, write_json)
from quadsim.orchestrator.cosim.recorders.csv import CSV_CHUNK_ROWS, CsvRecorder
from quadsim.orchestrator.cosim.recorders.mat import MatRecorder
from quadsim.orchestrator.cosim.recorders.mat5 import MAT_NAME_MAX, MAT_RESERVED, mat_layout
from quadsim.orchestrator.cosim.recorders.metadata import (METADATA_VERSION, columns_meta, jsonable,
                                                           metadata_flavour, run_metadata)
from quadsim.orchestrator.cosim.recorders.parquet import (PARQUET_KEY, PARQUET_STATUS_KEY,
                                                          ParquetRecorder)
from quadsim.orchestrator.cosim.recorders.readers import (is_incomplete, read_array, read_columns,
                                                          read_results, units_of)
from quadsim.orchestrator.cosim.recorders.write import (FORMATS, RECORDERS, recorder_for,
                                                        write_results)
from quadsim.orchestrator.cosim.results import CSV_DIGITS, INCOMPLETE_MARK, incomplete_path

__all__ = ["FORMATS", "ResultsFormatError", "results_format", "recorder_for", "CsvRecorder",
           "ParquetRecorder", "MatRecorder", "incomplete_path", "sidecar_path", "run_metadata", "metadata_flavour",
           "write_results", "read_results", "read_array", "read_columns", "is_incomplete", "units_of",
           "INCOMPLETE_MARK", "ResultsRecorder", "RECORDERS", "BLOCK_BYTES", "MIN_BLOCK_ROWS",
           "CSV_CHUNK_ROWS", "CSV_DIGITS", "PARQUET_KEY", "PARQUET_STATUS_KEY",
           "METADATA_VERSION", "MAT_NAME_MAX", "MAT_RESERVED", "mat_layout", "jsonable",
           "columns_meta", "publish", "temporary", "write_json", "reason_of"]
