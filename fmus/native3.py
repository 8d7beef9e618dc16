"""The native (C) twins as FMI 3.0 co-simulation FMUs.

``quadsim build --native --fmi-version 3 [--out DIR]`` (:func:`build_native3`,
``python -m quadsim.fmus.native3 [--out DIR] [NAMES]``) writes ``<Name>.fmu`` for every
component with a C twin, default folder ``fmus/native3`` under the working directory. They
are built from the same twins (``components/native/<name>.c``) and the same generated header
and glue (:func:`.native.header_text`, :func:`.native.glue_text`) as the FMI 2.0 FMUs of
:mod:`.native`; only the wrapper differs: ``components/native/fmi3/fmi3_wrapper.c``
implements the FMI 3.0 co-simulation interface over the same ``qs_model`` contract.

Each FMU holds:

- ``modelDescription.xml`` in FMI 3.0 form (:func:`model_description3`), converted from the
  FMI 2.0 twin's: the same variables with the same names, value references, descriptions,
  causalities, variabilities, start values, units, display units, min and max, as
  ``Float64`` (Real), ``Int32`` (Integer), ``Boolean``, ``String`` and ``Enumeration``
  (with its ``EnumerationType``); one more variable, ``time`` (the independent variable FMI
  3.0 requires), with the next free value reference; the same UnitDefinitions, log
  categories and DefaultExperiment; ModelStructure ``Output`` and ``InitialUnknown``
  elements with the FMI 2.0 dependencies (the models' feedthrough) as value references;
  ``instantiationToken`` a UUID in braces derived from the description and the sources;
  ``canGetAndSetFMUState``, ``canSerializeFMUState``,
  ``canHandleVariableCommunicationStepSize``, ``hasEventMode="false"`` (no clocks: the
  controller's 1 ms sample is internal to its step);
- ``binaries/x86_64-linux/<Name>.so`` (``x86_64-darwin``/``aarch64-darwin`` on macOS) and
  ``binaries/x86_64-windows/<Name>.dll`` when ``x86_64-w64-mingw32-gcc`` is on the PATH,
  compiled as :func:`.native.compile_sources` does;
- ``sources/``: the wrapper, the twin, the shared headers, the generated ``<name>_vr.h`` and
  ``qs_fmu_glue.c``, the FMI 3.0 headers (from fmpy's ``c-code`` folder) and
  ``buildDescription.xml`` (every ``.c``, C99, sources/ on the include path, libm).
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import logging
import platform
import shutil
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Sequence
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, tostring

from ..components.catalogue import CATALOGUE
from . import native
from .native import NATIVE_SRC, NativeBuildError

__all__ = [
    "NATIVE3_DIR",
    "WRAPPER3",
    "build_description",
    "build_native3",
    "build_one3",
    "fmi3_headers",
    "instantiation_token",
    "model_description3",
    "source_files3",
]

logger = logging.getLogger(__name__)

NATIVE3_DIR = Path("fmus") / "native3"
"""Default output folder of the FMI 3.0 FMUs, relative to the working directory."""
WRAPPER3 = "fmi3_wrapper.c"
WRAPPER3_PATH = NATIVE_SRC / "fmi3" / WRAPPER3
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
MINGW = "x86_64-w64-mingw32-gcc"
TIME = "time"
"""Name of the independent variable the FMI 3.0 description adds (value reference n_vars)."""

#: FMI 2.0 type element -> FMI 3.0 variable element
TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String",
         "Enumeration": "Enumeration"}
#: attributes of a variable, in the order written (FMI 3.0 puts them on the one element)
_VAR_ATTRS = ("name", "valueReference", "description", "causality", "variability",
              "initial", "declaredType", "quantity", "unit", "displayUnit",
              "relativeQuantity", "min", "max", "nominal", "unbounded", "start")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("quadsim")
    except PackageNotFoundError:
        return "0+unknown"


def fmi3_headers() -> Path:
    """fmpy's folder with the FMI 3.0 headers."""
    folder = native.fmi_headers()
    if not (folder / "fmi3Functions.h").is_file():
        raise NativeBuildError(f"fmpy at {folder.parent} has no c-code/fmi3Functions.h")
    return folder


def source_files3(fmu: str) -> list[Path]:
    """The committed C files of ``fmu``'s FMI 3.0 sources: those of the FMI 2.0 FMU
    (:func:`.native.source_files`) with the FMI 3.0 wrapper in place of the FMI 2.0 one."""
    if not WRAPPER3_PATH.is_file():
        raise NativeBuildError(f"the FMI 3.0 wrapper {WRAPPER3_PATH} does not exist")
    return [WRAPPER3_PATH if f.name == native.WRAPPER else f for f in native.source_files(fmu)]


def instantiation_token(fmu: str, sources: dict[str, bytes]) -> str:
    """``{<uuid>}`` from the reference model description (without its GUID and date), the
    FMI version and the sources: one set of sources, one token; never an FMI 2.0 twin's."""
    md = native.model_description_xml(fmu)
    for key in ("guid", "generationDateAndTime"):
        md.attrib.pop(key, None)
    h = hashlib.sha256(b"FMI 3.0\0" + tostring(md))
    for name in sorted(sources):
        h.update(name.encode() + b"\0" + sources[name] + b"\0")
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=5)) + "}"


def _variable3(sv: Element, type_el: Element) -> Element:
    """One FMI 2.0 ScalarVariable as its FMI 3.0 element (the attributes of the ScalarVariable
    and of its type element on one element; a String start as a ``<Start value=>`` child)."""
    attrs = {**sv.attrib, **type_el.attrib}
    kind = TYPES[type_el.tag]
    start = attrs.pop("start", None)
    if kind == "Boolean" and start is not None:
        start = "true" if start in ("true", "1") else "false"
    if kind == "String" and start is not None:
        attrs.pop("start", None)
    elif start is not None:
        attrs["start"] = start
    el = Element(kind, {k: attrs[k] for k in _VAR_ATTRS if k in attrs})
    if kind == "String" and start is not None:
        SubElement(el, "Start", {"value": start})
    return el


def _unknowns(root: Element, section: str) -> list[tuple[int, str | None]]:
    """(index, dependencies) of the FMI 2.0 ModelStructure's ``section`` (1-based indices;
    dependencies None when the attribute is absent)."""
    out = []
    for u in root.findall(f"ModelStructure/{section}/Unknown"):
        out.append((int(u.get("index")), u.get("dependencies")))
    return out


def _model_structure3(root2: Element, vrs: list[str]) -> Element:
    """FMI 3.0 ModelStructure: Output and InitialUnknown per FMI 2.0 Unknown, the indices of
    the unknown and its dependencies turned into value references (``vrs[index - 1]``)."""
    ms = Element("ModelStructure")

    def refs(deps: str | None) -> dict[str, str]:
        if deps is None:
            return {}
        return {"dependencies": " ".join(vrs[int(i) - 1] for i in deps.split())}

    for section, tag in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        for index, deps in _unknowns(root2, section):
            SubElement(ms, tag, {"valueReference": vrs[index - 1], **refs(deps)})
    return ms


def _type_definitions3(root2: Element) -> Element | None:
    """The FMI 2.0 TypeDefinitions as FMI 3.0 ones (``EnumerationType`` with its items)."""
    types = root2.find("TypeDefinitions")
    if types is None or len(types) == 0:
        return None
    out = Element("TypeDefinitions")
    for st in types.findall("SimpleType"):
        enum = st.find("Enumeration")
        if enum is None:
            raise ValueError(f"type {st.get('name')}: only Enumeration types are converted")
        et = SubElement(out, "EnumerationType",
                        {k: v for k, v in st.attrib.items() if k in ("name", "description")})
        for item in enum.findall("Item"):
            SubElement(et, "Item", dict(item.attrib))
    return out


def _log_categories3(root2: Element) -> Element | None:
    cats = root2.find("LogCategories")
    if cats is None:
        return None
    out = Element("LogCategories")
    for c in cats.findall("Category"):
        text = (c.get("description") or "").replace("fmi2", "fmi3")
        SubElement(out, "Category", {"name": c.get("name"), "description": text})
    return out


def model_description3(fmu: str, token: str) -> Element:
    """The FMI 3.0 model description of ``fmu`` (see the module docstring), converted from the
    FMI 2.0 twin's (the pythonfmu adapter's description, the reference)."""
    root2 = native.model_description_xml(fmu)
    keep = ("modelName", "description", "author", "version", "copyright", "license",
            "variableNamingConvention")
    root = Element("fmiModelDescription", {
        "fmiVersion": "3.0",
        **{k: root2.get(k) for k in keep if root2.get(k) is not None},
        "instantiationToken": token,
        "generationTool": f"quadsim {_version()} native twin (C99, FMI 3.0)",
        "generationDateAndTime":
            datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")})
    cs2 = root2.find("CoSimulation")
    SubElement(root, "CoSimulation", {
        "modelIdentifier": cs2.get("modelIdentifier"), "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false",
        "canHandleVariableCommunicationStepSize": "true", "maxOutputDerivativeOrder": "0",
        "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
        "providesEvaluateDiscreteStates": "false"})
    units = root2.find("UnitDefinitions")  # the same Unit/BaseUnit/DisplayUnit in FMI 3.0
    if units is None:
        units = Element("UnitDefinitions")
    if not any(u.get("name") == "s" for u in units.findall("Unit")):  # the unit of time
        SubElement(SubElement(units, "Unit", {"name": "s"}), "BaseUnit", {"s": "1"})
    root.append(units)
    for part in (_type_definitions3(root2), _log_categories3(root2)):
        if part is not None:
            root.append(part)
    experiment = root2.find("DefaultExperiment")
    if experiment is not None:
        root.append(experiment)
    mv = SubElement(root, "ModelVariables")
    svs = root2.findall("ModelVariables/ScalarVariable")
    names = {sv.get("name") for sv in svs}
    if TIME in names:
        raise ValueError(f"{fmu}: a variable is named {TIME!r}, the FMI 3.0 independent variable")
    SubElement(mv, "Float64", {"name": TIME, "valueReference": str(len(svs)),
                               "description": "simulation time", "causality": "independent",
                               "variability": "continuous", "unit": "s"})
    for sv in svs:
        mv.append(_variable3(sv, next(iter(sv))))
    root.append(_model_structure3(root2, [sv.get("valueReference") for sv in svs]))
    return root


def build_description(fmu: str, names: Sequence[str]) -> Element:
    """``sources/buildDescription.xml``: every ``.c`` of ``names`` as one C99 source file set,
    sources/ on the include path, linked with libm."""
    root = Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = SubElement(root, "BuildConfiguration", {"modelIdentifier": fmu})
    fs = SubElement(bc, "SourceFileSet", {"language": "C99"})
    for name in sorted(names):
        if name.endswith(".c"):
            SubElement(fs, "SourceFile", {"name": name})
    SubElement(fs, "IncludeDirectory", {"name": "."})
    SubElement(bc, "Library", {"name": "m", "external": "true",
                               "description": "the C math library (libm)"})
    return root


def _platform3() -> tuple[str, str]:
    """(FMI 3.0 platform tuple, shared-library suffix) of this machine."""
    machine = platform.machine().lower()
    arch = {"amd64": "x86_64", "x86_64": "x86_64", "arm64": "aarch64",
            "aarch64": "aarch64", "i686": "x86", "i386": "x86"}.get(machine)
    if arch is None:
        raise NativeBuildError(f"no FMI 3.0 platform tuple for the machine {machine}")
    if sys.platform.startswith("linux"):
        return f"{arch}-linux", ".so"
    if sys.platform == "darwin":
        return f"{arch}-darwin", ".dylib"
    if sys.platform in ("win32", "cygwin"):
        return f"{arch}-windows", ".dll"
    raise NativeBuildError(f"no FMI 3.0 platform tuple for {sys.platform}/{machine}")


def _xml(el: Element) -> bytes:
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(el)


def _sources3(fmu: str) -> dict[str, bytes]:
    """Every file of sources/ but the glue: name -> bytes."""
    files = {f.name: f.read_bytes() for f in source_files3(fmu)}
    files[f"{CATALOGUE[fmu].native}_vr.h"] = native.header_text(fmu).encode()
    files[f"{CATALOGUE[fmu].native}_data.h"] = native.data_header_text(fmu).encode()
    headers = fmi3_headers()
    for h in FMI3_HEADERS:
        files[h] = (headers / h).read_bytes()
    return files


def build_one3(fmu: str, out_dir: Path | str = NATIVE3_DIR, cc: str | None = None) -> Path:
    """Build ``<out_dir>/<fmu>.fmu`` as an FMI 3.0 FMU (see the module docstring); returns its
    path. The FMU is written whole or not at all (a temporary file renamed)."""
    if fmu not in CATALOGUE:
        raise KeyError(f"unknown component {fmu!r}; the project's components are "
                       f"{', '.join(CATALOGUE)}")
    cc = cc or native.find_compiler()
    files = _sources3(fmu)
    token = instantiation_token(fmu, files)
    files[native.GLUE] = native.glue_text(fmu, token).encode()
    md = model_description3(fmu, token)
    files["buildDescription.xml"] = _xml(build_description(fmu, list(files)))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{fmu}.fmu"
    plat, suffix = _platform3()
    with tempfile.TemporaryDirectory(prefix=f"quadsim_native3_{CATALOGUE[fmu].native}_") as tmp:
        src = Path(tmp) / "sources"
        src.mkdir()
        for name, data in files.items():
            (src / name).write_bytes(data)
        binaries = {f"binaries/{plat}/{fmu}{suffix}":
                    native.compile_sources(src, Path(tmp) / f"{fmu}{suffix}", cc)}
        mingw = shutil.which(MINGW)
        if mingw and plat != "x86_64-windows":
            binaries[f"binaries/x86_64-windows/{fmu}.dll"] = native.compile_sources(
                src, Path(tmp) / f"{fmu}.dll", mingw, windows=True)
        partial = Path(tmp) / target.name
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", _xml(md))
            for arc, path in binaries.items():
                zf.write(path, arc)
            for name in sorted(files):
                zf.writestr(f"sources/{name}", files[name])
        shutil.move(str(partial), str(target))
    return target


def build_native3(out_dir: Path | str = NATIVE3_DIR, names: Sequence[str] | None = None
                  ) -> list[Path]:
    """Build the FMI 3.0 FMUs ``Plant.fmu`` ... into ``out_dir`` (default ``fmus/native3``)
    and return their paths; ``names`` as for :func:`.native.build_native` (default: every
    catalogue entry with a C twin; a missing twin is then logged and skipped)."""
    cc = native.find_compiler()
    if names is None:
        selected = []
        for fmu, entry in CATALOGUE.items():
            if (NATIVE_SRC / f"{entry.native}.c").is_file():
                selected.append(fmu)
            else:
                logger.warning("%s: no C twin yet; its FMI 3.0 FMU is not built", fmu)
    else:
        selected = list(names)
    return [build_one3(fmu, out_dir, cc) for fmu in selected]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quadsim.fmus.native3",
                                     description="build the native FMI 3.0 FMUs")
    parser.add_argument("--out", default=str(NATIVE3_DIR),
                        help="output folder (default: %(default)s)")
    parser.add_argument("names", nargs="*",
                        help="FMU names (default: every component with a C twin)")
    args = parser.parse_args(argv)
    try:
        paths = build_native3(args.out, args.names or None)
    except NativeBuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
