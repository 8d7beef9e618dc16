"""The metadata of a run, as every results format stores it.

:func:`run_metadata`: project version, scenario, system file, step, algorithm, start and stop
time, the parameter values used, the scheduled events, the FMUs (file, model name, GUID),
every column's unit, description and type; the recorder adds the completion status. A CSV
keeps it in its JSON sidecar, a Parquet file in its key-value metadata, a MAT-file as the
``metadata`` char array.
"""

from __future__ import annotations

import math
import os
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ["run_metadata", "columns_meta", "jsonable", "metadata_flavour", "METADATA_VERSION",
           "nest_instances", "flatten_instances", "NESTED_KEYS"]

#: version of the metadata layout
METADATA_VERSION = 1


def jsonable(value: Any) -> Any:
    """``value`` as JSON can hold it: numpy scalars as Python numbers, a non-finite float
    as its ``repr``, mappings and sequences element by element, anything else as text."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else repr(v)
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if value is None:
        return None
    return str(value)


def run_metadata(assembly: Any, *, params: str | os.PathLike | None = None,
                 overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The metadata of a run from its :class:`~quadsim.orchestrator.application.assemble.Assembly`:
    project version, scenario, system, step, algorithm, horizon, values used, events, FMUs
    (file, model, guid or instantiation token, FMI version: ``2.0``/``3.0``, None where no FMU
    ran) and the unit and description of every recorded column."""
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
    fmus = {inst: {k: m.get(k) for k in ("file", "model", "guid", "fmi_version")}
            for inst, m in models.items()}  # fmi_version None: no FMU (in-process, compiled)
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
                    "overrides": jsonable(dict(overrides or {}))},
        "parameters": jsonable(dict(assembly.values)),
        "events": [[float(t), str(target), jsonable(value)]
                   for t, target, value in assembly.events],
        "actions": [[float(a[0]), f"{a[1]}.{a[2]}", jsonable(a[3])]
                    for a in getattr(assembly, "actions", None) or ()],
        "flavour": None if flavour is None else str(getattr(flavour, "value", flavour)),
        "fmus": fmus,
        "columns": columns,
    }


def columns_meta(metadata: Mapping[str, Any] | None, names: Sequence[str]
                 ) -> dict[str, dict[str, Any]]:
    """Unit and description of every column in ``names`` (from the ``columns`` of
    ``metadata``; ``time`` is in s; empty strings when unknown)."""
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


#: the mappings of the metadata keyed ``instance.variable`` (``columns`` holds ``time`` too):
#: nested per instance in a MAT-file, whose readers (Octave's and MATLAB's ``jsondecode``)
#: rename a dotted key (``controller.Kp_z`` becomes ``controller_Kp_z``); ``mat_names``
#: (column -> struct.field) is stored the other way round there, struct -> field -> column,
#: since a column's name need not be an identifier but the struct's and field's are
NESTED_KEYS = ("parameters", "columns")


def _nest(mapping: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        inst, dot, var = key.partition(".")
        if dot:
            out.setdefault(inst, {})[var] = value
        else:
            out[key] = value
    return out


def _flatten(mapping: Mapping[str, Any], column_info: bool) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        leaf = not isinstance(value, Mapping) or (column_info and "unit" in value)
        if leaf:
            out[key] = value
        else:
            out.update({f"{key}.{var}": v for var, v in value.items()})
    return out


def nest_instances(meta: Mapping[str, Any]) -> dict[str, Any]:
    """``meta`` with its ``instance.variable`` keys (:data:`NESTED_KEYS` and the
    ``options.overrides``) nested per instance: ``parameters.controller.Kp_z``, and
    ``mat_names`` as struct -> field -> column (marked ``"instance_keys": "nested"``)."""
    meta = dict(meta)
    for key in NESTED_KEYS:
        if isinstance(meta.get(key), Mapping):
            meta[key] = _nest(meta[key])
    if isinstance(meta.get("options"), Mapping) and \
            isinstance(meta["options"].get("overrides"), Mapping):
        meta["options"] = {**meta["options"], "overrides": _nest(meta["options"]["overrides"])}
    if isinstance(meta.get("mat_names"), Mapping):
        meta["mat_names"] = _nest({v: k for k, v in meta["mat_names"].items()})
    meta["instance_keys"] = "nested"
    return meta


def flatten_instances(meta: Mapping[str, Any]) -> dict[str, Any]:
    """The inverse of :func:`nest_instances` (``meta`` as it is when it is not nested)."""
    meta = dict(meta)
    if meta.pop("instance_keys", None) != "nested":
        return meta
    for key in NESTED_KEYS:
        if isinstance(meta.get(key), Mapping):
            meta[key] = _flatten(meta[key], key == "columns")
    if isinstance(meta.get("mat_names"), Mapping):
        meta["mat_names"] = {v: k for k, v in _flatten(meta["mat_names"], False).items()}
    if isinstance(meta.get("options"), Mapping) and \
            isinstance(meta["options"].get("overrides"), Mapping):
        meta["options"] = {**meta["options"],
                           "overrides": _flatten(meta["options"]["overrides"], False)}
    return meta
