"""``quadsim info FILE``: what an FMU, a system (``.ssd``) or an SSP archive (``.ssp``) holds.

For an FMU (FMI 2.0 or 3.0): its model name, FMI version, platforms (the ``binaries/``
folders), GUID (FMI 2.0) or instantiation token (FMI 3.0), default experiment and one row per
variable (causality, variability, type, unit, start, min, max, description). For a system:
its components with their FMU files, its connections, the parameter sets it binds and the
values they give. ``--json`` prints the same as one JSON object.

The FMU is read through the project's one model-description reader
(:func:`quadsim.orchestrator.ssp.descriptions.model_description_of`, the archive checked
first, then :func:`~quadsim.orchestrator.ssp.descriptions.variables_of`); the system through
:func:`quadsim.orchestrator.ssp.read_ssd`.
"""

from __future__ import annotations

import argparse
import json
import sys
import zipfile
from pathlib import Path
from typing import Any, Sequence

__all__ = ["register", "describe", "describe_fmu", "describe_system", "table"]

#: the variable columns of an FMU's table, in order
VARIABLE_COLUMNS = ("name", "causality", "variability", "type", "unit", "start", "min", "max",
                    "description")
#: characters of a description shown in the text table (``--json`` gives it whole)
DESCRIPTION_WIDTH = 60


def register(subparsers: Any) -> None:
    """Add ``quadsim info FILE [--json]``."""
    parser = subparsers.add_parser(
        "info", help="what an FMU, a system (.ssd) or an SSP archive (.ssp) holds",
        description="Describe an FMU (name, FMI version, platforms, GUID or instantiation "
                    "token, default experiment, its variables) or a system (components and "
                    "their FMU files, connections, parameter bindings).")
    parser.add_argument("path", type=Path, metavar="FILE", help="an .fmu, .ssd or .ssp file")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of the tables")
    parser.set_defaults(execute=_execute)


def _platforms(path: Path) -> list[str]:
    """The ``binaries/<platform>/`` folders of an FMU that hold a file."""
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
    found = {n.split("/")[1] for n in names
             if n.startswith("binaries/") and n.count("/") >= 2 and not n.endswith("/")}
    return sorted(found)


def _number(text: Any) -> Any:
    """A default-experiment attribute (fmpy keeps the text) as a float, None when absent."""
    return None if text is None else float(text)


def describe_fmu(path: str | Path) -> dict[str, Any]:
    """An FMU as a dict (the ``--json`` output): ``kind`` ``"fmu"``, ``file``, ``name``,
    ``model_identifier``, ``fmi_version``, ``platforms``, ``guid`` (FMI 2.0) or
    ``instantiation_token`` (FMI 3.0), ``description``, ``generation_tool``,
    ``default_experiment`` (None when absent) and ``variables`` (one dict per variable, keys
    :data:`VARIABLE_COLUMNS`, ``start`` as written)."""
    from quadsim.orchestrator.ssp.descriptions import model_description_of, variables_of

    path = Path(path)
    md = model_description_of(path)
    version = str(md.fmiVersion)
    cs = getattr(md, "coSimulation", None)
    de = md.defaultExperiment
    out: dict[str, Any] = {
        "kind": "fmu", "file": str(path), "name": md.modelName,
        "model_identifier": getattr(cs, "modelIdentifier", None), "fmi_version": version,
        "platforms": _platforms(path)}
    if version.startswith("3"):
        out["instantiation_token"] = md.instantiationToken
    else:
        out["guid"] = md.guid
    out["description"] = md.description or ""
    out["generation_tool"] = md.generationTool or ""
    out["default_experiment"] = None if de is None else {
        "start_time": _number(de.startTime), "stop_time": _number(de.stopTime),
        "tolerance": _number(de.tolerance), "step_size": _number(de.stepSize)}
    out["variables"] = [
        {"name": v.name, "causality": v.causality, "variability": v.variability,
         "type": v.type, "unit": v.unit, "start": v.start, "min": v.min, "max": v.max,
         "description": v.description} for v in variables_of(md).values()]
    return out


def _component(comp: Any) -> dict[str, Any]:
    """One component of a system, with the model its FMU file holds (when it can be read)."""
    from quadsim.orchestrator.ssp.descriptions import model_description_of

    row = {"name": comp.name, "fmu": comp.source_uri or str(comp.source),
           "path": str(comp.source), "model": None, "fmi_version": None,
           "connectors": len(comp.connectors), "step_size": comp.step_size}
    if Path(comp.source).is_file():
        try:
            md = model_description_of(comp.source)
            row["model"], row["fmi_version"] = md.modelName, str(md.fmiVersion)
        except Exception as exc:  # noqa: BLE001 -- a broken FMU is shown, not fatal here
            row["model"] = f"unreadable: {' '.join(str(exc).split())}"
    return row


def describe_system(path: str | Path) -> dict[str, Any]:
    """A system (``.ssd`` or ``.ssp``) as a dict (the ``--json`` output): ``kind``
    ``"system"``, ``file``, ``name``, ``default_experiment``, ``components`` (name, FMU file
    as written and resolved, its model and FMI version, connectors declared, step hint),
    ``connections`` (``start``, ``end``), ``parameter_sets`` (the ``.ssv`` files bound, in
    order) and ``parameters`` (name, value, the unit it was written in)."""
    from quadsim.orchestrator.ssp import read_ssd

    system = read_ssd(path)
    return {
        "kind": "system", "file": str(path), "name": system.name,
        "default_experiment": {"start_time": system.start_time,
                               "stop_time": system.stop_time, "step_size": system.step_size},
        "components": [_component(c) for c in system.components.values()],
        "connections": [{"start": c.start, "end": c.end} for c in system.connections],
        "parameter_sets": [p.name for p in system.parameter_sources],
        "parameters": [{"name": k, "value": v,
                        "unit": system.parameter_units.get(k, (None, None))[0]}
                       for k, v in system.parameters.items()]}


def describe(path: str | Path) -> dict[str, Any]:
    """:func:`describe_fmu` or :func:`describe_system`, by the file's extension."""
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.is_file():
        raise ValueError(f"{path}: no such file" if not path.exists() else f"{path}: not a file")
    if suffix == ".fmu":
        return describe_fmu(path)
    if suffix in (".ssd", ".ssp"):
        return describe_system(path)
    raise ValueError(f"{path}: not an FMU (.fmu), a system (.ssd) or an SSP archive (.ssp)")


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def table(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> list[str]:
    """``rows`` as text lines: a header, a rule, one line per row, columns padded to fit."""
    cells = [[_cell(r.get(c)) for c in columns] for r in rows]
    widths = [max([len(c), *(len(row[i]) for row in cells)]) for i, c in enumerate(columns)]

    def line(items: Sequence[str]) -> str:
        return "  ".join(s.ljust(w) for s, w in zip(items, widths)).rstrip()
    return [line(columns), line(["-" * w for w in widths]), *(line(row) for row in cells)]


def _short(text: str, width: int = DESCRIPTION_WIDTH) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= width else text[:width - 3] + "..."


def _experiment(de: dict[str, Any] | None) -> str:
    if not de or all(v is None for v in de.values()):
        return "none"
    return ", ".join(f"{k.replace('_', ' ')} {_cell(v)}" + ("" if k == "tolerance" else " s")
                     for k, v in de.items() if v is not None)


def _count(n: int, noun: str) -> str:
    """``1 component``, ``9 components``."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _fields(pairs: Sequence[tuple[str, Any]]) -> list[str]:
    """``  label: value`` lines, the values aligned."""
    width = max(len(label) for label, _ in pairs) + 2
    return [f"  {label + ':':<{width}}{_cell(value)}" for label, value in pairs]


def fmu_lines(info: dict[str, Any]) -> list[str]:
    """The text report of :func:`describe_fmu`."""
    token = ("instantiation token", info["instantiation_token"]) \
        if "instantiation_token" in info else ("GUID", info.get("guid"))
    fields = [("model", f"{info['name']} (model identifier {info['model_identifier']})"),
              ("FMI version", info["fmi_version"]),
              ("platforms", ", ".join(info["platforms"]) or "none (no binaries)"), token,
              ("default experiment", _experiment(info["default_experiment"])),
              ("generated by", info["generation_tool"] or "unknown"),
              ("description", info["description"])]
    lines = [f"FMU {info['file']}", *_fields(fields), "", f"{_count(len(info['variables']), 'variable')}:"]
    rows = [{**v, "description": _short(v["description"])} for v in info["variables"]]
    return lines + table(rows, VARIABLE_COLUMNS)


def system_lines(info: dict[str, Any]) -> list[str]:
    """The text report of :func:`describe_system`."""
    lines = [f"system {info['name']} ({info['file']})",
             *_fields([("default experiment", _experiment(info["default_experiment"]))]), "",
             f"{_count(len(info['components']), 'component')}:"]
    lines += table([{**c, "model": c["model"] or "(FMU not found)"} for c in info["components"]],
                   ("name", "fmu", "model", "fmi_version", "connectors", "step_size"))
    lines += ["", f"{_count(len(info['connections']), 'connection')}"
                  f"{':' if info['connections'] else ''}"]
    lines += [f"  {c['start']} -> {c['end']}" for c in info["connections"]]
    bound = ", ".join(info["parameter_sets"]) or "none"
    lines += ["", f"{_count(len(info['parameters']), 'parameter value')} (parameter sets "
                  f"bound: {bound}){':' if info['parameters'] else ''}"]
    if info["parameters"]:
        lines += table(info["parameters"], ("name", "value", "unit"))
    return lines


def _execute(args: argparse.Namespace) -> int:
    info = describe(args.path)
    if args.json:
        sys.stdout.write(json.dumps(info, indent=1) + "\n")
        return 0
    lines = fmu_lines(info) if info["kind"] == "fmu" else system_lines(info)
    sys.stdout.write("\n".join(lines) + "\n")
    return 0
