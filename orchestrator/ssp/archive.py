"""The system as one SSP archive (``.ssp``): what other SSP tools import.

An SSP 1.0 archive is a ZIP file with the system structure at its root as
``SystemStructure.ssd`` and the files it references beside it; here the FMUs and the parameter
sets go to ``resources/`` and the SSD's ``source`` attributes are rewritten to point there
(everything else, the OSP annotations libcosim needs included, is kept as written).
:func:`write_ssp` makes one from an SSD and its FMUs; :func:`extract_ssp` unpacks one for
:func:`quadsim.orchestrator.ssp.read.read_ssd`, so ``quadsim run --ssd quadcopter.ssp`` runs an archive
as it runs the loose files.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from lxml import etree

from quadsim.orchestrator.base.atomic import atomic_write
from quadsim.orchestrator.base.errors import ArchiveError, SspError
from quadsim.orchestrator.ssp.extraction import ExtractionCache, check_archive, safe_extract

__all__ = ["ARCHIVE_SSD", "RESOURCES", "write_ssp", "extract_ssp"]

#: the system structure's name inside an archive (SSP 1.0, section 5)
ARCHIVE_SSD = "SystemStructure.ssd"
#: the archive folder the FMUs and parameter sets are stored in
RESOURCES = "resources"

from quadsim.orchestrator.ssp.namespaces import NS  # noqa: E402
from quadsim.orchestrator.ssp.model import System  # noqa: E402
from quadsim.orchestrator.ssp.read import read_ssd  # noqa: E402

_SSD_NS = NS["ssd"]
_archives = ExtractionCache("quadsim_ssp_")


def write_ssp(out: str | os.PathLike, ssd: str | os.PathLike,
              fmus: Mapping[str, str | os.PathLike], params: Sequence[str | os.PathLike] = (),
              check: Callable[[Any], None] | None = None) -> Path:
    """Write the SSP archive ``out`` for the system file ``ssd``.

    Parameters
    ----------
    out : path-like
        the ``.ssp`` file to write (replaced atomically: a failure leaves no partial archive)
    ssd : path-like
        the system structure; its parameter-set sources resolve relative to its folder
    fmus : mapping
        component name -> FMU file, for every component of ``ssd``
    params : sequence of path-like
        further ``.ssv`` files, bound to the whole system after the SSD's own bindings (later
        bindings take precedence)
    check : callable, optional
        called with the archive's :class:`quadsim.orchestrator.ssp.model.System` as read back, before
        the archive replaces ``out``; raising refuses the archive (``quadsim export-ssp``
        checks every connection and parameter against the FMUs, as ``quadsim run`` does)

    Returns
    -------
    Path of the archive

    Raises
    ------
    SspError
        an FMU or parameter file missing, a component without an FMU, two different files
        that would share a name in ``resources/``
    """
    ssd = Path(ssd)
    out = Path(out)
    if out.suffix.lower() != ".ssp":
        raise SspError(f"{out}: an SSP archive's name ends in .ssp")
    read_ssd(ssd)  # the loose system must be sound before it is packed
    tree = etree.parse(str(ssd))
    root = tree.getroot()
    base = ssd.resolve().parent
    members: dict[str, Path] = {}  # archive name -> file

    def add(path: Path, what: str) -> str:
        path = path.resolve()
        if not path.is_file():
            raise SspError(f"{ssd.name}: {what}: file {path} not found")
        name = f"{RESOURCES}/{path.name}"
        if name in members and members[name] != path:
            raise SspError(f"{ssd.name}: {what}: {path} and {members[name]} would both be "
                           f"stored as {name}")
        members[name] = path
        return name

    q = f"{{{_SSD_NS}}}"
    for comp in root.iter(f"{q}Component"):
        name = comp.get("name")
        if name not in fmus:
            raise SspError(f"{ssd.name}: Component {name}: no FMU given")
        comp.set("source", add(Path(fmus[name]), f"Component {name}"))
    for binding in root.iter(f"{q}ParameterBinding"):
        source = binding.get("source")
        if source is not None:
            binding.set("source", add(base / source, f"ParameterBinding {source}"))
    if params:
        system = root.find(f"{q}System")
        bindings = system.find(f"{q}ParameterBindings")
        if bindings is None:
            bindings = etree.Element(f"{q}ParameterBindings")
            # schema order of a System: Connectors, ElementGeometry, ParameterBindings, ...
            anchor = system.find(f"{q}ElementGeometry")
            if anchor is None:
                anchor = system.find(f"{q}Connectors")
            if anchor is not None:
                anchor.addnext(bindings)
            else:
                system.insert(0, bindings)
        for extra in params:
            etree.SubElement(bindings, f"{q}ParameterBinding",
                             source=add(Path(extra), f"parameter set {extra}"))
    xml = etree.tostring(tree, xml_declaration=True, encoding="UTF-8", pretty_print=True)

    def write(tmp: Path) -> None:
        with zipfile.ZipFile(tmp, "w") as zf:
            zf.writestr(ARCHIVE_SSD, xml, compress_type=zipfile.ZIP_DEFLATED)
            for name, path in sorted(members.items()):
                # FMUs are ZIP files already: stored as they are
                method = zipfile.ZIP_STORED if path.suffix == ".fmu" else zipfile.ZIP_DEFLATED
                zf.write(path, name, compress_type=method)
        unpacked = extract_ssp(tmp, label=out.name)  # what was written reads back
        packed = read_ssd(unpacked, inside=unpacked.parent)
        packed.label = f"{out.name}/{ARCHIVE_SSD}"
        if check is not None:
            check(packed)

    atomic_write(out, write)
    return out


def extract_ssp(archive: str | os.PathLike, label: str | None = None) -> Path:
    """Unpack an SSP archive (once per file version) and return its ``SystemStructure.ssd``.

    The folder is temporary and removed at interpreter exit. Nothing is unpacked from an
    archive that :func:`quadsim.orchestrator.ssp.extraction.check_archive` refuses (not a ZIP,
    truncated, members with absolute paths or ``..``, a ZIP bomb), nor from one without
    ``SystemStructure.ssd``."""
    archive = Path(archive)
    label = label or archive.name
    if not archive.is_file():
        raise SspError(f"{label}: cannot read file: no such file")

    def unpack(path: Path, folder: Path) -> None:
        try:
            check_archive(path, label)
            with zipfile.ZipFile(path) as zf:
                if ARCHIVE_SSD not in zf.namelist():
                    raise SspError(f"{label}: no {ARCHIVE_SSD} at the archive's root (SSP 1.0 "
                                   "archive layout)")
            safe_extract(path, folder, label)
        except ArchiveError as exc:
            raise SspError(str(exc)) from exc

    return _archives.folder(archive, unpack) / ARCHIVE_SSD


def read_ssp(archive: str | os.PathLike, validate: bool = True) -> System:
    """Read the system of an SSP archive (``archive.ssp/SystemStructure.ssd`` in messages)."""
    archive = Path(archive)
    ssd = extract_ssp(archive)
    return read_ssd(ssd, validate, label=f"{archive.name}/{ARCHIVE_SSD}", inside=ssd.parent)
