"""Which FMU's code an instance runs: the check that refuses a second FMU whose private
modules have the name of loaded ones but other contents.

pythonfmu 0.7 imports an FMU's script by the module name in ``resources/slavemodule.txt``, and
Python imports a module name once per process. quadsim's builder names the script and the
packed package for the code they carry (``_quadsim_motor_<digest>``, see fmus/build.py), so two
builds of other code never share a name. A copy of an FMU whose carried files were edited by
hand keeps the names of the original, and without this check it would silently run the
original's code (whichever of the two was loaded first). The digest here is taken over the
files themselves when this copy of the package is first imported inside an FMU; every later
instance compares the files of its own FMU with it and is refused when they differ, with a
message naming both folders.
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

__all__ = ["FmuCodeConflict", "PACKAGE_ROOT", "LOADED_DIGEST", "carried_digest", "check_carried"]

PACKAGE_ROOT = Path(__file__).resolve().parents[1]
"""The packed package this module belongs to (``<resources>/_quadsim_<name>_<digest>`` inside
an extracted FMU; the project's own folder in-process)."""

MARKER = "slavemodule.txt"
SKIPPED = ("__pycache__",)  # written by Python into an extracted FMU after it was loaded


class FmuCodeConflict(RuntimeError):
    """A second FMU carries other code under the module names of one already loaded."""

    def __repr__(self) -> str:  # pythonfmu's C wrapper logs repr(exception)
        return str(self)


def _script(resources: Path) -> Path | None:
    marker = resources / MARKER
    if not marker.is_file():
        return None
    return resources / (marker.read_text(encoding="utf-8").strip() + ".py")


def carried_digest(resources: Path | str, package: str) -> str | None:
    """SHA-256 (hex) over the script named by ``resources/slavemodule.txt`` and every file
    of ``resources/<package>`` (relative names and contents, caches left out); None when
    ``resources`` is not the resources folder of a pythonfmu FMU."""
    resources = Path(resources)
    script = _script(resources)
    root = resources / package
    if script is None or not root.is_dir():
        return None
    h = hashlib.sha256()
    files = [script] if script.is_file() else []
    files += sorted(f for f in root.rglob("*") if f.is_file()
                    and not any(p in SKIPPED for p in f.relative_to(root).parts))
    for f in files:
        h.update(f.relative_to(resources).as_posix().encode() + b"\0")
        h.update(f.read_bytes() + b"\0")
    return h.hexdigest()


LOADED_DIGEST = carried_digest(PACKAGE_ROOT.parent, PACKAGE_ROOT.name)
"""The digest of the files this process imported this package from (None outside an FMU)."""

_checked: dict[str, str | None] = {}


def check_carried(resources: str | None, instance_name: str) -> None:
    """:class:`FmuCodeConflict` when the FMU whose ``resources`` folder pythonfmu passed to an
    instance carries other files than the ones this process loaded under the same module
    names; nothing in-process, outside an FMU, or for the very folder the code came from."""
    if LOADED_DIGEST is None or not resources:
        return
    folder = Path(resources.removeprefix("file://")).resolve()
    if folder == PACKAGE_ROOT.parent:
        return
    key = str(folder)
    if key not in _checked:
        _checked[key] = carried_digest(folder, PACKAGE_ROOT.name)
    if _checked[key] == LOADED_DIGEST:
        return
    script = _script(folder)
    conflict = FmuCodeConflict(
        f"{instance_name}: this FMU ({folder / PACKAGE_ROOT.name}, script {script}) carries "
        f"other code than the FMU this process loaded first under the same module names "
        f"({PACKAGE_ROOT}); a process can run only one of them (a copy whose carried files "
        f"were edited by hand keeps the original's module names). Rebuild the edited FMU with "
        f"`quadsim build` so that its modules are named for its code, or run it in another "
        f"process")
    # pythonfmu passes the message to the importer's logger only with loggingOn: say it here too
    logging.getLogger(__name__).error("%s", conflict)
    raise conflict
