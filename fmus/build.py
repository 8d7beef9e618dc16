"""Build and validate the six FMUs (``python -m fmus.build [OUT_DIR]``).

Each FMU is ``pythonfmu.builder.FmuBuilder.build_FMU(script, dest, project_files=...)`` of one
adapter script (``fmus/<name>_fmu.py``) with two packed project folders, ``components/`` and
``fmus/`` (without ``__pycache__`` and built ``*.fmu`` files). Inside an FMU they sit next to the
script under ``resources/``; pythonfmu's C wrapper prepends that folder to ``sys.path`` and
imports the script by its module name (``resources/slavemodule.txt``), so the adapter imports
``components.<model>`` and ``fmus._interface`` from the packed copies.

Several FMUs in one process. ``sys.path`` gains one ``resources`` folder per instantiated FMU,
and ``components``/``fmus`` are imported once per process: the first FMU loaded (or the
installed project, in a process that imported it before) provides them to every later one.
All FMUs built by one :func:`build_all` pack the same sources, so this sharing is harmless;
do not mix FMUs built from different checkouts in one process. The adapter module names
(``plant_fmu``, ``motor_fmu``, ...) are distinct, and instances never share state (each
``fmi2Instantiate`` creates a new Python object).

Building is idempotent: the packed files are copied from a staging folder that is rebuilt
every time, and an FMU is rewritten in place.
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterable, Sequence

__all__ = ["FMUS", "FMU_DIR", "PROJECT_DIRS", "build_one", "build_all", "validate_all",
           "stale_sources", "main"]

logger = logging.getLogger(__name__)

FMU_DIR = Path(__file__).resolve().parent
"""The ``fmus/`` folder: adapter scripts, and the default output folder (built files are
git-ignored)."""
ROOT = FMU_DIR.parent
PROJECT_DIRS = (ROOT / "components", FMU_DIR)
"""Folders packed into every FMU's ``resources``."""
EXCLUDE = ("__pycache__", "*.pyc", "*.fmu", "built")

FMUS: dict[str, Path] = {
    "Plant": FMU_DIR / "plant_fmu.py",
    "Motor": FMU_DIR / "motor_fmu.py",
    "Battery": FMU_DIR / "battery_fmu.py",
    "Sensor": FMU_DIR / "sensor_fmu.py",
    "Controller": FMU_DIR / "controller_fmu.py",
    "Pilot": FMU_DIR / "pilot_fmu.py",
}
"""FMU name (and model identifier, ``<name>.fmu``) -> adapter script."""


class BuildError(RuntimeError):
    """An FMU could not be built; the message names the FMU and the script."""


def _stage(dirs: Iterable[Path], into: Path) -> list[Path]:
    """Copies of ``dirs`` under ``into`` without caches and built FMUs."""
    staged = []
    for d in dirs:
        target = into / d.name
        shutil.copytree(d, target, ignore=shutil.ignore_patterns(*EXCLUDE))
        staged.append(target)
    return staged


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def build_script(script: Path, out_dir: Path, project_dirs: Sequence[Path] = PROJECT_DIRS,
                 name: str | None = None) -> Path:
    """Build the FMU of one adapter ``script`` into ``out_dir`` (``<name>.fmu``).

    Parameters
    ----------
    script : Path
        adapter script (defines one ``ComponentSlave`` subclass)
    out_dir : Path
        destination folder (created if missing)
    project_dirs : sequence of Path
        folders packed into ``resources/`` (default: ``components/`` and ``fmus/``)
    name : str, optional
        FMU file stem; default: the slave class name (pythonfmu's model identifier)

    Returns
    -------
    Path
        the written ``.fmu``
    """
    from pythonfmu.builder import FmuBuilder

    script = Path(script).resolve()
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    dest = out_dir / f"{name}.fmu" if name else out_dir
    added = str(script.parent) not in sys.path  # pythonfmu inserts it to import the script
    with tempfile.TemporaryDirectory(prefix="quadsim_fmu_") as tmp:
        staged = _stage(project_dirs, Path(tmp))
        # the script is packed at the top of resources/, so it is excluded from the staged
        # fmus/ copy (pythonfmu refuses a project file with the script's name at the top)
        for d in staged:
            dup = d / script.name
            if dup.exists() and d.name == script.parent.name:
                dup.unlink()
        # built in the temporary folder, then moved into place in one rename: a process that
        # reads the FMU meanwhile (a sweep worker, a second quadsim) sees the old file or the
        # new one, never a partly written one
        built_dir = Path(tmp) / "built"
        built_dir.mkdir()
        try:
            built = Path(FmuBuilder.build_FMU(
                script, dest=built_dir / dest.name if name else built_dir,
                project_files=staged, canGetAndSetFMUstate=True, canSerializeFMUstate=True))
        except Exception as exc:
            raise BuildError(f"building {name or script.stem} from {script} failed: "
                             f"{type(exc).__name__}: {exc}") from exc
        finally:
            if added and str(script.parent) in sys.path:
                sys.path.remove(str(script.parent))
        path = out_dir / built.name
        fd, partial = tempfile.mkstemp(prefix=f".{built.name}.", suffix=".partial", dir=out_dir)
        os.close(fd)
        try:
            shutil.copyfile(built, partial)
            os.chmod(partial, 0o666 & ~_umask())  # mkstemp made it private
            os.replace(partial, path)
        except BaseException:
            Path(partial).unlink(missing_ok=True)
            raise
    return path


def build_one(name: str, out_dir: Path | str = FMU_DIR) -> Path:
    """Build FMU ``name`` (a key of :data:`FMUS`) into ``out_dir``; returns the ``.fmu`` path."""
    if name not in FMUS:
        raise KeyError(f"unknown FMU {name!r}; known: {', '.join(FMUS)}")
    return build_script(FMUS[name], Path(out_dir), name=name)


def build_all(out_dir: Path | str = FMU_DIR, names: Iterable[str] | None = None) -> list[Path]:
    """Build every FMU of :data:`FMUS` (or ``names``) into ``out_dir``; returns the paths."""
    start = time.perf_counter()
    paths = [build_one(n, out_dir) for n in (names or FMUS)]
    logger.info("built %d FMUs into %s in %.2f s", len(paths), out_dir,
                time.perf_counter() - start)
    return paths


def stale_sources(fmu_path: Path | str, project_dirs: Sequence[Path] = PROJECT_DIRS
                  ) -> list[str]:
    """The packed project sources of an FMU that differ from (or are missing in) this checkout.

    An FMU built from older sources may declare other variables than the adapter code that a
    Python process already imported (every pythonfmu FMU in one process shares the first
    imported ``components``/``fmus`` packages), so importers must rebuild it. Returns the
    ``resources/``-relative names that differ; empty when the FMU is current.
    """
    import zipfile

    current: dict[str, bytes] = {}
    for d in project_dirs:
        for f in sorted(Path(d).rglob("*.py")):
            if "__pycache__" in f.parts:
                continue
            current[f"{d.name}/{f.relative_to(d).as_posix()}"] = f.read_bytes()
    with zipfile.ZipFile(fmu_path) as z:
        packed = {n[len("resources/"):]: n for n in z.namelist()
                  if n.startswith("resources/") and n.endswith(".py")}
        differ = []
        for name, data in current.items():
            if name not in packed:
                # the adapter script itself sits at the top of resources/, not under fmus/
                top = Path(name).name
                if top in packed and z.read(packed[top]) == data:
                    continue
                differ.append(name)
            elif z.read(packed[name]) != data:
                differ.append(name)
    return differ


def validate_all(fmu_dir: Path | str = FMU_DIR,
                 names: Iterable[str] | None = None) -> list[str]:
    """``fmpy.validation.validate_fmu`` of every FMU in ``fmu_dir``.

    Returns
    -------
    list of str
        one entry per problem, prefixed by the FMU file name; empty when all are valid
    """
    from fmpy.validation import validate_fmu

    problems: list[str] = []
    for n in names or FMUS:
        path = Path(fmu_dir) / f"{n}.fmu"
        if not path.is_file():
            problems.append(f"{path.name}: missing (build it with `quadsim build`)")
            continue
        problems += [f"{path.name}: {p}" for p in validate_fmu(str(path))]
    return problems


def main(argv: Sequence[str] | None = None) -> int:
    """Build (and validate) the FMUs; exit status = number of validation problems."""
    parser = argparse.ArgumentParser(prog="python -m fmus.build",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("out", nargs="?", default=str(FMU_DIR), help="output folder")
    parser.add_argument("--only", nargs="*", choices=list(FMUS), help="build only these")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    build_all(args.out, args.only)
    problems = validate_all(args.out, args.only)
    for p in problems:
        logger.error("%s", p)
    return len(problems)


if __name__ == "__main__":
    sys.exit(main())
