"""The native (C) twins of the components: generated headers and the native FMU build.

The C twin of component ``Name`` is ``components/native/<name>.c`` (the catalogue's
``native`` stem); it implements the ``qs_model`` contract of ``components/native/qs_model.h``
over one array of doubles indexed by value reference, and holds the arithmetic only: every
number and word it shares with the Python model is generated here into two headers (build
products, written at build and compile time, never committed):

- ``<name>_vr.h``, from the pythonfmu adapter's own model description (the reference): one
  ``#define NAME_<variable>`` per value reference, the start values, types, causalities,
  variabilities and names;
- ``<name>_data.h``, from the Python model (:func:`data_header_text`): the module's constants
  the twin uses (:data:`TWIN_CONSTANTS`: mode and switch numbers, physical and numerical
  constants), ``max_substep`` and the state counts of the class, the pilot's signal-builder
  tables (``components/pilot.py`` PROFILES), the motor's Pade tables (``components/expm.py``),
  the parameter-check tables of ``units.check_params`` (signs, choices, [min, max] ranges and
  the words of their refusals, checked by ``qs_params.h``) and the printf forms of the model's
  own refusals (``REFUSALS``, the ``str.format`` templates its ``validate_params`` raises
  with). So a twin refuses what the Python model refuses, with the same words.

``python -m quadsim.fmus.native headers DIR`` writes both for every component.

Native FMUs (:func:`build_native`, ``quadsim build --native [--out DIR]``,
``python -m quadsim.fmus.native build [--out DIR]``). Each ``<Name>.fmu`` is a standalone FMI 2.0
co-simulation FMU, no Python anywhere:

- ``modelDescription.xml``: the pythonfmu twin's (:func:`native_model_description`): the same
  variables (names, value references, types, units, causality, variability, start values),
  unit definitions, log categories, default experiment and ModelStructure; changed are only the
  GUID (a UUID derived from the description and the C sources, so the same sources give the
  same GUID), ``generationTool``, ``generationDateAndTime``, ``needsExecutionTool="false"``, the
  state capabilities (``canGetAndSetFMUstate``, ``canSerializeFMUstate``) and a
  ``<SourceFiles>`` list;
- ``binaries/linux64/<Name>.so`` (``darwin64/<Name>.dylib`` on macOS), compiled with the
  system's C compiler (``CC``, else ``cc``, ``gcc``, ``clang``) as
  ``-std=c99 -O2 -fPIC -shared -fvisibility=hidden ... -lm``, and ``binaries/win64/<Name>.dll``
  too when ``x86_64-w64-mingw32-gcc`` is on the PATH;
- ``sources/``: every file needed to compile the FMU elsewhere: the generic wrapper
  ``fmi2_wrapper.c``, the twin ``<name>.c``, the shared helpers of ``components/native``
  (``qs_model.h``, ``qs_fmu.h``, ``qs_base.h`` and any other non-twin ``.c``/``.h`` there), the
  generated ``<name>_vr.h`` and ``<name>_data.h``, the generated glue ``qs_fmu_glue.c`` (the
  GUID, and the variable and parameter-check tables of the two headers handed to the wrapper)
  and the FMI 2.0 headers (from fmpy's
  ``c-code`` folder). Compile every ``.c`` of ``sources/`` together with ``sources/`` on the
  include path, C99, linked with libm; no ``-D`` flag is needed.

Built FMUs go under the working directory (default ``fmus/native``), never into the package.
"""

from __future__ import annotations

import argparse
import functools
import datetime
import hashlib
import logging
import math
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from typing import Sequence
from xml.etree.ElementTree import Element, SubElement, tostring

from ..components.base import MAX_INNER_STEPS, STEP_REFUSAL
from ..components import catalogue as _catalogue
from ..components.catalogue import CATALOGUE
from .variables import Variable, by_value_reference, start_number

__all__ = ["NATIVE_SRC", "NATIVE_DIR", "NativeBuildError", "model_description_xml", "variables",
           "header_text", "data_header_text", "write_headers", "glue_text", "param_tables",
           "printf_format", "TWIN_CONSTANTS", "native_model_description",
           "source_files", "find_compiler", "compile_sources", "build_native", "build_one"]

logger = logging.getLogger(__name__)

NATIVE_SRC = Path(__file__).resolve().parent.parent / "components" / "native"
if not NATIVE_SRC.is_dir():  # installed: quadsim/components/native
    from .. import components as _components
    NATIVE_SRC = Path(_components.__file__).resolve().parent / "native"

TYPE_CODES = {"Real": "R", "Integer": "I", "Boolean": "B", "Enumeration": "E", "String": "S"}
CAUSALITY_CODES = {"parameter": "p", "calculatedParameter": "c", "input": "i", "output": "o",
                   "local": "l", "independent": "t"}
VARIABILITY_CODES = {"constant": "k", "fixed": "f", "tunable": "t", "discrete": "d",
                     "continuous": "c"}


def model_description_xml(fmu: str) -> Element:
    """The pythonfmu adapter's model description of catalogue entry ``fmu`` (a fresh tree of
    the one :mod:`.adapters` makes per process)."""
    from .adapters import model_description

    return model_description(fmu)


@functools.lru_cache(maxsize=None)
def _variables(fmu: str) -> tuple[Variable, ...]:
    return by_value_reference(_scalar_variables(fmu), fmu)


def variables(fmu: str) -> tuple[Variable, ...]:
    """Every variable of catalogue entry ``fmu`` in value-reference order (``0..n-1``, what the
    twin's arrays index), read once per process from the adapter's model description
    (:class:`.variables.Variable`; the start as a number: :func:`.variables.start_number`)."""
    return _variables(fmu)


def _scalar_variables(fmu: str) -> tuple[Variable, ...]:
    from .adapters import scalar_variables

    return scalar_variables(fmu)


def c_name(variable: str) -> str:
    """A C identifier for a variable name (``state.X`` -> ``state_X``)."""
    return re.sub(r"[^0-9A-Za-z_]", "_", variable)


def header_text(fmu: str) -> str:
    """The text of ``<native>_vr.h`` for catalogue entry ``fmu``."""
    up = fmu.upper()
    vs = variables(fmu)
    n = len(vs)
    lines = [f"/* {CATALOGUE[fmu].native}_vr.h: generated by quadsim.fmus.native from the "
             f"{fmu} adapter's model description. Do not edit. */",
             f"#ifndef {up}_VR_H", f"#define {up}_VR_H", "", "#include <math.h> /* NAN */", "",
             f"#define {up}_N_VARS {n}"]
    for v in vs:
        lines.append(f"#define {up}_{c_name(v.name)} {v.vr}")

    def num(x: float) -> str:
        return "NAN" if math.isnan(x) else repr(float(x))

    lines += ["", f"static const double {up}_START[{up}_N_VARS] = {{",
              ",\n".join(f"    {num(start_number(v))}" for v in vs), "};",
              f'static const char {up}_TYPE[] = "{"".join(TYPE_CODES[v.type] for v in vs)}";',
              f'static const char {up}_CAUSALITY[] = '
              f'"{"".join(CAUSALITY_CODES[v.causality] for v in vs)}";',
              f'static const char {up}_VARIABILITY[] = '
              f'"{"".join(VARIABILITY_CODES[v.variability or "continuous"] for v in vs)}";',
              f"static const char *const {up}_NAMES[{up}_N_VARS] = {{",
              ",\n".join(f'    "{v.name}"' for v in vs), "};", "", "#endif", ""]
    return "\n".join(lines)


# The constants each C twin reads from its Python model's module (``components/<name>.py``,
# names it defines or imports): written into ``<native>_data.h`` as ``<NAME>_<CONSTANT>``.
TWIN_CONSTANTS: dict[str, tuple[str, ...]] = {
    "Plant": ("GROUND", "CONFIG_X", "CONFIG_PLUS", "ACCEL_STEP_AVERAGE"),
    "Motor": ("LOOP_SPEED", "LOOP_OPEN", "SUPPLY_BATTERY", "SUPPLY_FIXED", "SUPPLY_UNLIMITED",
              "REGIME_INTERIOR", "REGIME_FIXED_V", "STEP_KEY_DIGITS", "LYAPUNOV_TOL",
              "HEALTHY", "H_INT_MAX"),
    "Battery": ("SECONDS_PER_HOUR", "CHARGE_BRANCH_FRACTION", "B_ZONE_FACTOR", "IT_GUARD"),
    "Pilot": ("CONSTANT", "STEP"),
    "Controller": ("CONTINUOUS", "DISCRETE", "STICK", "THROTTLE_FULL_THRUST", "STICK_ANGLE",
                   "STICK_YAW_RATE", "TS_MAX", "SAMPLE_TOL"),
    "Sensor": ("LAG_STEP_PRODUCT", "CHANNEL_SEEDS", "SAMPLE_TOL"),
    "Wind": ("FOOT", "H_MIN_FT", "H_MAX_FT", "GUST_RAMP", "SERIES_MAX_R", "SERIES_TERMS",
             "R_MAX", "SAMPLE_TOL", "N_Z", "SQRT3"),
}


def _c_literal(x: object) -> str:
    """A C literal of a Python constant: an int as an int, a float as its repr (strtod reads
    it back to the same double; parenthesised when negative), inf as INFINITY."""
    if isinstance(x, bool):
        return "1" if x else "0"
    if isinstance(x, int):
        return str(x) if x >= 0 else f"({x})"
    x = float(x)
    if math.isinf(x):
        return "INFINITY" if x > 0 else "(-INFINITY)"
    return repr(x) if x >= 0 else f"({x!r})"


def printf_format(template: str) -> tuple[str, list[str]]:
    """A ``str.format`` template of a refusal (``REFUSALS`` of a model's module) as a C printf
    format, and the names of its fields in order: ``{x!r}`` and ``{x}`` become ``%s`` (the twin
    passes the value as Python writes it, ``qs_format_double`` for a float), ``{x:.3g}`` becomes
    ``%.3g``; a literal ``%`` is doubled."""
    import string

    out, fields = [], []
    for text, name, spec, conv in string.Formatter().parse(template):
        out.append(text.replace("%", "%%"))
        if name is None:
            continue
        if spec and conv:
            raise ValueError(f"{template!r}: a field with both a conversion and a spec")
        if not re.fullmatch(r"[+-]?(\.\d+)?[eEfgG]?", spec or ""):
            raise ValueError(f"{template!r}: format spec {spec!r} has no printf form")
        out.append(f"%{spec}" if spec else "%s")
        fields.append(name)
    return "".join(out), fields


def _model_module(fmu: str):
    return sys.modules[CATALOGUE[fmu].model_class().__module__]


def _pilot_tables(up: str) -> list[str]:
    """The pilot's signal-builder tables (components/pilot.py PROFILES, profiles 0 .. n-1):
    the breakpoints of every distinct table in one array, and per profile and channel its
    first point and count."""
    from ..components import pilot

    names = [pilot.PROFILE_NAMES[k] for k in sorted(pilot.PROFILE_NAMES)]
    tables = [n for n in names if n in pilot.PROFILES]
    if names[:len(tables)] != tables:
        raise ValueError("pilot: the table profiles are not the first profile numbers")
    points: list[str] = []
    index: list[str] = []
    first: dict[tuple, int] = {}  # a table shared by several profiles is written once
    for name in tables:
        chans = []
        for ch in pilot.PROFILES[name]:
            if ch not in first:
                first[ch] = len(points)
                points += [f"    {{{_c_literal(float(t))}, {_c_literal(float(y))}}}"
                           for t, y in ch]
            chans.append(f"{{{first[ch]}, {len(ch)}}}")
        index.append(f"    {{{', '.join(chans)}}} /* {len(index)} {name} */")
    return [f"#define {up}_N_TABLE_PROFILES {len(tables)}",
            "/* breakpoints (t, value) of every channel: altitude, roll, pitch, yaw rate */",
            f"static const double {up}_POINTS[{len(points)}][2] = {{", ",\n".join(points), "};",
            "/* per table profile and channel: the first breakpoint and their count */",
            f"static const size_t {up}_CHANNELS[{up}_N_TABLE_PROFILES][4][2] = {{",
            ",\n".join(index), "};"]


def _expm_tables(up: str) -> list[str]:
    """The Pade degrees, their theta_m and coefficients of components/expm.py (the motor's
    matrix exponential)."""
    from ..components import expm

    degrees = sorted(expm.THETA)
    lines = ["/* quadsim.components.expm: Pade degrees, theta_m, coefficients b_0 .. b_m */",
             f"#define {up}_EXPM_N_DEGREES {len(degrees)}",
             (f"static const int {up}_EXPM_DEGREE[{len(degrees)}] = "
              f"{{{', '.join(map(str, degrees))}}};"),
             (f"static const double {up}_EXPM_THETA[{len(degrees)}] = "
              f"{{{', '.join(_c_literal(expm.THETA[m]) for m in degrees)}}};")]
    for m in degrees:
        lines.append(f"static const double {up}_EXPM_PADE{m}[{m + 1}] = "
                     f"{{{', '.join(_c_literal(b) for b in expm.PADE[m])}}};")
    return lines


def data_header_text(fmu: str) -> str:
    """The text of ``<native>_data.h`` for catalogue entry ``fmu``: what the C twin would
    otherwise copy from the Python model. The model's constants (:data:`TWIN_CONSTANTS`,
    ``max_substep`` and the state counts of the model class), the pilot's profile tables,
    the parameter-check tables of ``units.check_params`` (sign constraints, choices, ranges
    and the words of their refusals: :func:`param_tables`, which the FMU's glue uses too) and
    the printf forms of the model's own refusals (``REFUSALS`` of its module: the same words
    as its ``validate_params``)."""
    up = fmu.upper()
    native = CATALOGUE[fmu].native
    cls = CATALOGUE[fmu].model_class()
    module = _model_module(fmu)
    names = {v.name for v in variables(fmu)}
    lines = [(f"/* {native}_data.h: generated by quadsim.fmus.native from {module.__name__} "
              f"({cls.__name__}). Do not edit. */"), f"#ifndef {up}_DATA_H", f"#define {up}_DATA_H",
             "", "#include <math.h> /* INFINITY */", "#include <stddef.h>", "",
             f'#include "{native}_vr.h"', '#include "qs_params.h"', "",
             f"/* {module.__name__} */"]
    consts = {"MAX_SUBSTEP": cls.max_substep, "MAX_INNER_STEPS": MAX_INNER_STEPS,
              "N_STATES": len(cls.state_names),
              "N_DISCRETE": len(cls.discrete_names), "N_INPUTS": len(cls.inputs)}
    for name in TWIN_CONSTANTS.get(fmu, ()):
        consts[name] = getattr(module, name)
    for name, value in consts.items():
        if name in names:
            raise ValueError(f"{fmu}: constant {name} has the name of a variable")
        if isinstance(value, tuple):
            kind = "int" if all(isinstance(x, int) for x in value) else "double"
            lines.append(f"static const {kind} {up}_{name}[{len(value)}] = "
                         f"{{{', '.join(_c_literal(x) for x in value)}}};")
        else:
            lines.append(f"#define {up}_{name} {_c_literal(value)}")
    if fmu == "Pilot":
        lines += ["", *_pilot_tables(up)]
    if fmu == "Motor":
        lines += ["", *_expm_tables(up)]
    lines += ["", "/* the parameter checks of units.check_params (qs_params.h) */",
              *param_tables(fmu), "",
              f"static const qs_param_table {up}_PARAMS = {{",
              f"    {up}_N_VARS, {up}_TYPE, {up}_CAUSALITY, {up}_NAMES, {up}_CONSTRAINT,",
              f"    {up}_OPTIONS, {up}_OPTION_TEXT, {up}_MINIMUM, {up}_MAXIMUM, {up}_RANGE_TEXT}};"]
    fmt, fields = printf_format(STEP_REFUSAL)
    lines += ["", "/* the refusal of a step of too many inner intervals (base.STEP_REFUSAL, "
              "qs_check_inner) */", f"/* arguments: {', '.join(fields)} */",
              f"#define {up}_REFUSE_STEP {_c_string(fmt)}"]
    refusals = getattr(module, "REFUSALS", {})
    if refusals:
        lines += ["", (f"/* the refusals of {cls.__name__}.validate_params (printf forms of "
                       f"{module.__name__}.REFUSALS) */")]
    for key, template in refusals.items():
        fmt, fields = printf_format(template)
        lines += [f"/* arguments: {', '.join(fields)} */",
                  f"#define {up}_REFUSE_{key.upper()} {_c_string(fmt)}"]
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def write_headers(out_dir: Path | str, names: Sequence[str] | None = None) -> list[Path]:
    """Write ``<native>_vr.h`` and ``<native>_data.h`` of every catalogue entry (or ``names``)
    into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmu in names or CATALOGUE:
        for suffix, text in (("_vr.h", header_text), ("_data.h", data_header_text)):
            p = out / f"{CATALOGUE[fmu].native}{suffix}"
            p.write_text(text(fmu))
            paths.append(p)
    return paths


NATIVE_DIR = _catalogue.NATIVE_FMU_DIR
"""Default output folder of the native FMUs, relative to the working directory."""
WRAPPER = "fmi2_wrapper.c"
GLUE = "qs_fmu_glue.c"
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
MINGW = "x86_64-w64-mingw32-gcc"
CFLAGS = ("-std=c99", "-O2")
"""C99 (with GCC this also means ``-ffp-contract=off``: no fused multiply-add, so the twins'
arithmetic rounds as Python's does) at -O2; never ``-ffast-math``."""
INSTALL_HINT = ("install a C compiler (Debian/Ubuntu: apt-get install gcc; Fedora: dnf install "
                "gcc; macOS: xcode-select --install) or set CC to one")


class NativeBuildError(OSError):
    """A native FMU cannot be built: no C compiler, a missing C twin, a failed compilation.
    The message says what is missing or what the compiler reported."""


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("quadsim")
    except PackageNotFoundError:
        return "0+unknown"


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _param_checks(fmu: str) -> dict[str, tuple[str, str | None, str | None]]:
    """Parameter name -> (constraint code, allowed values, their text) from the ``Params``
    field metadata (what ``units.check_params`` reads)."""
    import dataclasses

    params = CATALOGUE[fmu].model_class().Params
    out = {}
    for f in dataclasses.fields(params):
        md = f.metadata
        code = "+" if md.get("positive") else "0" if md.get("nonnegative") else "."
        options = md.get("options") or None
        if md.get("kind") == "int" and options:
            out[f.name] = (code, ",".join(str(int(k)) for k in options),
                           ", ".join(f"{k} ({v})" for k, v in options.items()))
        else:
            out[f.name] = (code, None, None)
    return out


def _param_ranges(fmu: str) -> dict[str, tuple[float, float, str]]:
    """Parameter name -> (min, max, the refusal's text after the value) of every parameter
    whose ``Params`` field declares a range (``units.si(min=, max=)``, ``units.choice``): the
    same bounds and words as ``units.check_params`` (``units.range_text``); a missing bound is
    -inf or +inf."""
    import dataclasses

    from ..components.units import range_text

    params = CATALOGUE[fmu].model_class().Params
    out = {}
    for f in dataclasses.fields(params):
        text = range_text(f)
        if text is not None:
            lo, hi = f.metadata.get("min"), f.metadata.get("max")
            out[f.name] = (-math.inf if lo is None else float(lo),
                           math.inf if hi is None else float(hi), text)
    return out


def _c_double(x: float) -> str:
    """A C expression for the double ``x`` (repr round-trips exactly through strtod)."""
    return "INFINITY" if x == math.inf else "-INFINITY" if x == -math.inf else repr(float(x))


def param_tables(fmu: str) -> list[str]:
    """The C tables of ``fmu``'s parameter checks (``<NAME>_CONSTRAINT``, ``_OPTIONS``,
    ``_OPTION_TEXT``, ``_MINIMUM``, ``_MAXIMUM``, ``_RANGE_TEXT``, one entry per variable), from
    the ``Params`` field metadata: the sign constraints, choices and ranges of
    ``units.check_params`` with the words of its messages."""
    up = fmu.upper()
    checks = _param_checks(fmu)
    ranges = _param_ranges(fmu)
    codes, options, texts = [], [], []
    lows, highs, range_texts = [], [], []
    for v in variables(fmu):
        param = v.causality == "parameter"
        code, opt, text = checks.get(v.name, (".", None, None)) if param \
            else (".", None, None)
        codes.append(code)
        options.append("NULL" if opt is None else _c_string(opt))
        texts.append("NULL" if text is None else _c_string(text))
        lo, hi, why = ranges.get(v.name, (-math.inf, math.inf, None)) if param \
            else (-math.inf, math.inf, None)
        lows.append(_c_double(lo))
        highs.append(_c_double(hi))
        range_texts.append("NULL" if why is None else _c_string(why))

    def table(kind: str, name: str, entries: list[str]) -> list[str]:
        return [f"static const {kind}{up}_{name}[{up}_N_VARS] = {{",
                ",\n".join(f"    {e}" for e in entries), "};"]

    return [f'static const char {up}_CONSTRAINT[] = "{"".join(codes)}";',
            *table("char *const ", "OPTIONS", options),
            *table("char *const ", "OPTION_TEXT", texts),
            *table("double ", "MINIMUM", lows), *table("double ", "MAXIMUM", highs),
            *table("char *const ", "RANGE_TEXT", range_texts)]


def glue_text(fmu: str, guid: str) -> str:
    """The text of ``qs_fmu_glue.c`` of ``fmu``: the ``qs_fmu`` table (qs_fmu.h) linking the
    wrapper to ``QS_MODEL_<NAME>``, with the GUID and the parameter-check tables of the
    twin's ``<native>_data.h`` (sign constraints, choices and ranges, from the ``Params``
    field metadata)."""
    up = fmu.upper()
    native = CATALOGUE[fmu].native
    lines = [f"/* {GLUE}: generated by quadsim.fmus.native for {fmu}.fmu. Do not edit. */",
             '#include "qs_fmu.h"', f'#include "{native}_data.h"', "",
             f"extern const qs_model QS_MODEL_{up};", "",
             "const qs_fmu QS_FMU = {",
             f"    &QS_MODEL_{up}, {_c_string(guid)}, {up}_N_VARS, {up}_START, {up}_TYPE,",
             f"    {up}_CAUSALITY, {up}_VARIABILITY, {up}_NAMES, {up}_CONSTRAINT, {up}_OPTIONS,",
             f"    {up}_OPTION_TEXT, {up}_MINIMUM, {up}_MAXIMUM, {up}_RANGE_TEXT", "};", ""]
    return "\n".join(lines)


def _twin_path(fmu: str, src: Path | None = None) -> Path:
    return Path(src or NATIVE_SRC) / f"{CATALOGUE[fmu].native}.c"


def source_files(fmu: str, src: Path | None = None) -> list[Path]:
    """The committed C files of ``fmu``'s sources: the wrapper, the twin and every shared
    helper of ``components/native`` (any ``.c``/``.h`` that is neither another component's
    twin nor generated)."""
    src = Path(src or NATIVE_SRC)
    twin = _twin_path(fmu, src)
    if not twin.is_file():
        raise NativeBuildError(f"{fmu}: its C twin {twin} does not exist")
    others = {f"{e.native}.c" for e in CATALOGUE.values()} - {twin.name}
    files = [src / WRAPPER, twin]
    for f in sorted(src.iterdir()):
        if f.suffix not in (".c", ".h") or f.name in others or f in files:
            continue
        if f.name == GLUE or f.name.endswith(("_vr.h", "_data.h")):
            continue
        files.append(f)
    return files


def fmi_headers() -> Path:
    """fmpy's folder with the FMI 2.0 headers."""
    import fmpy

    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (folder / "fmi2Functions.h").is_file():
        raise NativeBuildError(f"fmpy at {folder.parent} has no c-code/fmi2Functions.h")
    return folder


def native_model_description(fmu: str, guid: str, sources: Sequence[str]) -> Element:
    """The native FMU's model description: the pythonfmu adapter's (``to_xml()``) with a new
    ``guid``, this generator, ``needsExecutionTool="false"``, the FMU-state capabilities and
    ``<SourceFiles>`` listing the ``.c`` files of ``sources`` (names relative to sources/)."""
    root = model_description_xml(fmu)
    root.set("guid", guid)
    root.set("generationTool", f"quadsim {_version()} native twin (C99)")
    root.set("generationDateAndTime",
             datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"))
    cs = root.find("CoSimulation")
    cs.set("needsExecutionTool", "false")
    cs.set("canGetAndSetFMUstate", "true")
    cs.set("canSerializeFMUstate", "true")
    for old in cs.findall("SourceFiles"):
        cs.remove(old)
    files = SubElement(cs, "SourceFiles")
    for name in sources:
        if name.endswith(".c"):
            SubElement(files, "File", {"name": name})
    return root


def _guid(fmu: str, sources: dict[str, bytes]) -> str:
    """A UUID from the reference model description (without its own GUID and date) and the
    sources: one set of sources, one GUID."""
    md = model_description_xml(fmu)
    for key in ("guid", "generationDateAndTime"):
        md.attrib.pop(key, None)
    h = hashlib.sha256(tostring(md))
    for name in sorted(sources):
        h.update(name.encode() + b"\0" + sources[name] + b"\0")
    return str(uuid.UUID(bytes=h.digest()[:16], version=5))


def find_compiler() -> str:
    """The C compiler: ``CC`` if set, else the first of cc, gcc, clang on the PATH;
    :class:`NativeBuildError` saying what to install otherwise."""
    cc = os.environ.get("CC")
    if cc:
        if shutil.which(cc.split()[0]) is None:
            raise NativeBuildError(f"CC={cc} is not an executable on the PATH; "
                                   f"{INSTALL_HINT}")
        return cc
    for name in ("cc", "gcc", "clang"):
        if shutil.which(name):
            return name
    raise NativeBuildError(f"no C compiler found (cc, gcc or clang): {INSTALL_HINT}")


def _platform() -> tuple[str, str]:
    """(FMI platform folder, shared-library suffix) of this machine."""
    bits = 64 if sys.maxsize > 2**32 else 32
    if sys.platform.startswith("linux"):
        return f"linux{bits}", ".so"
    if sys.platform == "darwin":
        return f"darwin{bits}", ".dylib"
    if sys.platform in ("win32", "cygwin"):
        return f"win{bits}", ".dll"
    raise NativeBuildError(f"no FMI platform folder for {sys.platform}/{platform.machine()}")


def compile_sources(sources_dir: Path | str, out: Path | str, cc: str | None = None,
                    windows: bool = False) -> Path:
    """Compile every ``.c`` of ``sources_dir`` into the shared library ``out`` (what a tool
    importing the FMU from its sources does): ``cc -std=c99 -O2 -fPIC -shared
    -fvisibility=hidden -I sources *.c -o out -lm``; for ``windows`` (MinGW-w64)
    ``-shared -static-libgcc`` instead of ``-fPIC -fvisibility=hidden``."""
    src = Path(sources_dir)
    cc = cc or find_compiler()
    files = sorted(str(f) for f in src.glob("*.c"))
    if windows:
        flags = [*CFLAGS, "-shared", "-static-libgcc"]
    else:
        flags = [*CFLAGS, "-fPIC", "-shared", "-fvisibility=hidden"]
    cmd = [*cc.split(), *flags, "-I", str(src), *files, "-o", str(out), "-lm"]
    try:
        proc = subprocess.run(cmd, check=False, capture_output=True, text=True)
    except OSError as exc:
        raise NativeBuildError(f"cannot run the C compiler {cc}: {exc}; {INSTALL_HINT}") \
            from exc
    if proc.returncode != 0:
        raise NativeBuildError(f"compiling {src} failed ({' '.join(cmd)}):\n"
                               f"{proc.stderr.strip()}")
    return Path(out)


def build_one(fmu: str, out_dir: Path | str = NATIVE_DIR, cc: str | None = None) -> Path:
    """Build ``<out_dir>/<fmu>.fmu`` (see the module docstring); returns its path. The FMU
    is written whole or not at all (a temporary file renamed)."""
    if fmu not in CATALOGUE:
        raise KeyError(f"unknown component {fmu!r}; the project's components are "
                       f"{', '.join(CATALOGUE)}")
    cc = cc or find_compiler()
    native = CATALOGUE[fmu].native
    files: dict[str, bytes] = {f.name: f.read_bytes() for f in source_files(fmu)}
    files[f"{native}_vr.h"] = header_text(fmu).encode()
    files[f"{native}_data.h"] = data_header_text(fmu).encode()
    headers = fmi_headers()
    for h in FMI_HEADERS:
        files[h] = (headers / h).read_bytes()
    guid = _guid(fmu, files)
    files[GLUE] = glue_text(fmu, guid).encode()
    names = sorted(files)
    md = native_model_description(fmu, guid, names)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{fmu}.fmu"
    plat, suffix = _platform()
    with tempfile.TemporaryDirectory(prefix=f"quadsim_native_{native}_") as tmp:
        src = Path(tmp) / "sources"
        src.mkdir()
        for name, data in files.items():
            (src / name).write_bytes(data)
        binaries = {f"binaries/{plat}/{fmu}{suffix}":
                    compile_sources(src, Path(tmp) / f"{fmu}{suffix}", cc)}
        mingw = shutil.which(MINGW)
        if mingw and plat != "win64":
            binaries[f"binaries/win64/{fmu}.dll"] = compile_sources(
                src, Path(tmp) / f"{fmu}.dll", mingw, windows=True)
        partial = Path(tmp) / target.name
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml",
                        b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(md))
            for arc, path in binaries.items():
                zf.write(path, arc)
            for name in names:
                zf.writestr(f"sources/{name}", files[name])
        shutil.move(str(partial), str(target))
    return target


def build_native(out_dir: Path | str = NATIVE_DIR, names: Sequence[str] | None = None
                 ) -> list[Path]:
    """Build the native FMUs ``Plant.fmu`` ... into ``out_dir`` (default ``fmus/native`` under
    the working directory) and return their paths.

    ``names`` (default: every catalogue entry whose C twin ``components/native/<name>.c``
    exists; a missing twin is then logged and skipped) selects the FMUs; a named FMU without
    its twin is a :class:`NativeBuildError`, as is the lack of a C compiler (the message says
    what to install)."""
    cc = find_compiler()
    if names is None:
        selected = []
        for fmu in CATALOGUE:
            if _twin_path(fmu).is_file():
                selected.append(fmu)
            else:
                logger.warning("%s: no C twin %s yet; its native FMU is not built", fmu,
                               _twin_path(fmu))
    else:
        selected = list(names)
    return [build_one(fmu, out_dir, cc) for fmu in selected]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quadsim.fmus.native",
                                     description="native twins: generated headers, FMU build")
    sub = parser.add_subparsers(dest="command", required=True)
    h = sub.add_parser("headers", help="write <name>_vr.h and <name>_data.h for every component")
    h.add_argument("out", help="output folder")
    b = sub.add_parser("build", help="build the native FMUs")
    b.add_argument("--out", default=str(NATIVE_DIR), help="output folder (default: %(default)s)")
    b.add_argument("names", nargs="*", help="FMU names (default: every component with a C twin)")
    args = parser.parse_args(argv)
    if args.command == "headers":
        paths = write_headers(args.out)
    else:
        try:
            paths = build_native(args.out, args.names or None)
        except NativeBuildError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
