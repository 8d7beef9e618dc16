"""Build and validate the six pythonfmu FMUs (``python -m quadsim.fmus.build [OUT_DIR]``).

Each FMU is ``pythonfmu.builder.FmuBuilder.build_FMU`` of a generated two-line script with one
packed package under ``resources/``: a copy of ``components/`` and ``fmus/`` named for this build
and FMU (``_quadsim_plant_<digest>``, the digest over the version and every packed source).
pythonfmu's C wrapper prepends ``resources/`` to ``sys.path`` and imports the script by its
module name (``resources/slavemodule.txt``, ``plant_fmu_<digest>``), which imports the adapter
from that private package.

Several FMUs in one process. Module names are unique per FMU and build, so each FMU runs the
code it carries whatever the host has installed or imported, FMUs of different builds do not
share modules, and freeing one FMU (whose folder its importer then removes) does not break the
next. Instances never share state (each ``fmi2Instantiate`` creates a new Python object).

A hand-edited copy of an FMU keeps the original's module names; a process that loaded one of
the two refuses to instantiate the other (``fmus/_carried.py``: the carried files are compared,
and the message names both folders) rather than run the first one's code for it.

The linux64 binary is a thin FMI layer (``fmus/pythonfmu_shim.c``, compiled here with the
system's C compiler; :func:`install_shim`) with pythonfmu's own binary beside it
(:data:`PYTHONFMU_LIBRARY`): it returns ``fmi2Error`` from ``fmi2DeSerializeFMUstate`` for bytes
the FMU refuses (the instance stays usable) and empties pythonfmu's interpreter guard before
the exit-time destructors that would free it twice, in every host. Without a C compiler the FMU
keeps pythonfmu's binary alone (with a warning).

Building is idempotent: the packed files are copied from a staging folder that is rebuilt
every time, and an FMU is replaced in one rename.
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterable, Sequence

from ..components import catalogue as _catalogue
from ..components.catalogue import CATALOGUE

__all__ = ["FMUS", "FMU_DIR", "PROJECT_DIRS", "build_one", "build_all", "validate_all",
           "install_shim", "stale_sources", "main"]

logger = logging.getLogger(__name__)

SOURCE_DIR = Path(__file__).resolve().parent
"""This package's folder (``fmus/``): the adapters packed into every FMU."""
COMPONENTS_DIR = SOURCE_DIR.parent / "components"
if not COMPONENTS_DIR.is_dir():  # installed: quadsim/components beside quadsim/fmus
    from .. import components as _components
    COMPONENTS_DIR = Path(_components.__file__).resolve().parent
PROJECT_DIRS = (COMPONENTS_DIR, SOURCE_DIR)
"""Folders packed into every FMU's ``resources`` (as ``<package>/components``,
``<package>/fmus``)."""
FMU_DIR = _catalogue.FMU_DIR
"""Default output folder, relative to the working directory (never the installed package)."""
EXCLUDE = ("__pycache__", "*.pyc", "*.fmu", "built", "native", "*.so", "*.o")
PACKAGE_PREFIX = "_quadsim_"
SHIM_SOURCE = SOURCE_DIR / "pythonfmu_shim.c"
"""The FMI layer that becomes the linux64 binary of every FMU (see :func:`install_shim`)."""
PYTHONFMU_LIBRARY = "libpythonfmu-export.so"
"""The name pythonfmu's own linux64 binary gets beside that layer."""

FMUS: dict[str, str] = {name: name for name in CATALOGUE}
"""The FMU names of the catalogue (kept for callers that test membership)."""


def default_dir() -> Path:
    """``fmus/`` under the working directory."""
    return Path.cwd() / FMU_DIR


class BuildError(RuntimeError):
    """An FMU could not be built; the message names the FMU and the script."""


def _stage(dirs: Iterable[Path], into: Path, package: str) -> Path:
    """A package ``into/<package>`` holding copies of ``dirs`` (without caches and builds)."""
    root = into / package
    root.mkdir()
    (root / "__init__.py").write_text(f'"""Packed copy of quadsim {_version()} (FMU build)."""\n')
    for d in dirs:
        shutil.copytree(d, root / d.name, ignore=shutil.ignore_patterns(*EXCLUDE))
    return root


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("quadsim")
    except PackageNotFoundError:
        return "0+unknown"


def source_digest(name: str, project_dirs: Sequence[Path] = PROJECT_DIRS) -> str:
    """12 hex digits of SHA-256 over the version, the FMU name and every packed source file:
    the suffix of the FMU's private module names (two builds of other sources never share a
    module in one process; two FMUs of one build neither)."""
    h = hashlib.sha256(f"{_version()}\0{name}\0".encode())
    for d in project_dirs:
        for f in sorted(_packed_files(Path(d))):
            h.update(f"{d.name}/{f.relative_to(d).as_posix()}\0".encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:12]


def _packed_files(d: Path) -> list[Path]:
    return [f for f in d.rglob("*") if f.suffix in (".py", ".c") and "__pycache__" not in f.parts
            and not any(p in ("native", "built") for p in f.relative_to(d).parts[:-1])]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def build_script(script: Path, out_dir: Path, project_dirs: Sequence[Path] = PROJECT_DIRS,
                 name: str | None = None, package: str | None = None) -> Path:
    """Build the FMU of one adapter ``script`` into ``out_dir`` (``<name>.fmu``).

    Parameters
    ----------
    script : Path
        adapter script (defines one ``ComponentSlave`` subclass)
    out_dir : Path
        destination folder (created if missing)
    project_dirs : sequence of Path
        folders packed into ``resources/<package>/`` (default: ``components/`` and ``fmus/``)
    name : str, optional
        FMU file stem; default: the slave class name (pythonfmu's model identifier)
    package : str, optional
        name of the packed package; default a name private to the script and the sources
        (``_quadsim_<script>_<digest>``), so that the FMU never shadows an installed
        ``quadsim`` in its host (a script of yours that imports ``quadsim.components`` then
        uses the host's; pass ``package="quadsim"`` for an FMU that must carry its own)

    Returns
    -------
    Path
        the written ``.fmu``
    """
    from pythonfmu.builder import FmuBuilder

    script = Path(script).resolve()
    if package is None:
        package = f"{PACKAGE_PREFIX}{script.stem.lower()}_{source_digest(script.stem, project_dirs)}"
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    dest = out_dir / f"{name}.fmu" if name else out_dir
    added = str(script.parent) not in sys.path  # pythonfmu inserts it to import the script
    with tempfile.TemporaryDirectory(prefix="quadsim_fmu_") as tmp:
        staged = _stage(project_dirs, Path(tmp), package)
        # built in the temporary folder, then moved into place in one rename: a process that
        # reads the FMU meanwhile (a sweep worker, a second quadsim) sees the old file or the
        # new one, never a partly written one
        built_dir = Path(tmp) / "built"
        built_dir.mkdir()
        try:
            built = Path(FmuBuilder.build_FMU(
                script, dest=built_dir / dest.name if name else built_dir,
                project_files=[staged], canGetAndSetFMUstate=True, canSerializeFMUstate=True))
        except Exception as exc:
            raise BuildError(f"building {name or script.stem} from {script} failed: "
                             f"{type(exc).__name__}: {exc}") from exc
        finally:
            if added and str(script.parent) in sys.path:
                sys.path.remove(str(script.parent))
        install_shim(built, Path(tmp))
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


def install_shim(fmu: Path, workdir: Path) -> bool:
    """Make the FMI layer of ``fmus/pythonfmu_shim.c`` the linux64 binary of the built ``fmu``
    (rewritten in place), with pythonfmu's own binary beside it as :data:`PYTHONFMU_LIBRARY`.

    The layer passes every call on and mends what pythonfmu 0.7's binary gets wrong for every
    host, Python or not: ``fmi2DeSerializeFMUstate`` of refused bytes returns ``fmi2Error``
    (the instance stays usable), and the exit-time use of a freed pointer is defused (the
    file's comment says how). Returns False, with a warning, where it cannot be built here
    (not Linux, no C compiler): the FMU then keeps pythonfmu's binary alone."""
    import subprocess
    import zipfile

    from .native import NativeBuildError, find_compiler, fmi_headers

    with zipfile.ZipFile(fmu) as z:
        binaries = [i for i in z.infolist() if i.filename.startswith("binaries/linux64/")
                    and i.filename.endswith(".so")]
    if len(binaries) != 1 or not sys.platform.startswith("linux"):
        return False
    try:
        cc, headers = find_compiler(), fmi_headers()
    except NativeBuildError as exc:
        logger.warning("%s: its linux64 binary is pythonfmu's alone (a refused FMU state is "
                       "fmi2Fatal there, and C hosts may abort at exit): %s", fmu.name, exc)
        return False
    shim = workdir / "pythonfmu_shim.so"
    cmd = [*cc.split(), "-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden",
           "-Wl,-z,nodelete", "-I", str(headers), str(SHIM_SOURCE), "-o", str(shim), "-ldl"]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{fmu.name}: compiling {SHIM_SOURCE} failed ({' '.join(cmd)}):\n"
                         f"{proc.stderr.strip()}")
    original = binaries[0]
    rewritten = workdir / f"{fmu.name}.shim"
    with zipfile.ZipFile(fmu) as z, zipfile.ZipFile(rewritten, "w", zipfile.ZIP_DEFLATED) as out:
        for info in z.infolist():
            if info.filename == original.filename:
                real = zipfile.ZipInfo(f"binaries/linux64/{PYTHONFMU_LIBRARY}", info.date_time)
                real.compress_type = zipfile.ZIP_DEFLATED
                out.writestr(real, z.read(info))
                layer = zipfile.ZipInfo(info.filename, info.date_time)
                layer.compress_type = zipfile.ZIP_DEFLATED
                out.writestr(layer, shim.read_bytes())
            else:
                out.writestr(info, z.read(info))
    os.replace(rewritten, fmu)
    return True


def build_one(name: str, out_dir: Path | str | None = None,
              project_dirs: Sequence[Path] = PROJECT_DIRS) -> Path:
    """Build FMU ``name`` (a catalogue name) into ``out_dir`` (default ``./fmus``), from
    ``project_dirs`` (default: this installation's ``components/`` and ``fmus/``).

    The FMU carries its own copy of the models as a package named for this build
    (``_quadsim_<name>_<digest>``) and a two-line script ``<name>_fmu_<digest>.py`` that
    makes the adapter class from it, so the FMU runs its own code whatever the host process
    has imported or installed."""
    if name not in CATALOGUE:
        raise KeyError(f"unknown FMU {name!r}; known: {', '.join(CATALOGUE)}")
    digest = source_digest(name, project_dirs)
    package = f"{PACKAGE_PREFIX}{name.lower()}_{digest}"
    with tempfile.TemporaryDirectory(prefix="quadsim_script_") as tmp:
        script = Path(tmp) / f"{name.lower()}_fmu_{digest}.py"
        script.write_text(
            f'"""{name}.fmu: the adapter of quadsim.components.{CATALOGUE[name].module}, '
            f'from the copy packed beside this file."""\n'
            f"from {package}.fmus.adapters import adapter_class\n\n\n"
            f"class {name}(adapter_class({name!r})):\n"
            f'    """{name}.fmu (defined here: pythonfmu looks the class up in this module)."""\n')
        stage = Path(tmp) / "stage"
        stage.mkdir()
        # the builder imports the script to read the model description: the packed package
        # must be importable from the script's folder meanwhile
        _stage(project_dirs, Path(tmp), package)
        try:
            return build_script(script, Path(out_dir) if out_dir is not None else default_dir(),
                                project_dirs, name=name, package=package)
        finally:
            for mod in [m for m in sys.modules if m == package or m.startswith(package + ".")
                        or m == script.stem]:
                del sys.modules[mod]


def build_all(out_dir: Path | str | None = None, names: Iterable[str] | None = None) -> list[Path]:
    """Build every FMU of the catalogue (or ``names``) into ``out_dir`` (default ``./fmus``);
    returns the paths."""
    out_dir = Path(out_dir) if out_dir is not None else default_dir()
    start = time.perf_counter()
    paths = [build_one(n, out_dir) for n in (names or FMUS)]
    logger.info("built %d FMUs into %s in %.2f s", len(paths), out_dir,
                time.perf_counter() - start)
    return paths


def stale_sources(fmu_path: Path | str, project_dirs: Sequence[Path] = PROJECT_DIRS
                  ) -> list[str]:
    """The packed project sources of an FMU that differ from (or are missing in) this checkout.

    Returns the names (``components/motor.py``, ``fmus/_interface.py``, ...) that differ,
    relative to the packed package; empty when the FMU is current.
    """
    import zipfile

    current: dict[str, bytes] = {}
    for d in project_dirs:
        for f in sorted(_packed_files(Path(d))):
            current[f"{d.name}/{f.relative_to(d).as_posix()}"] = f.read_bytes()
    with zipfile.ZipFile(fmu_path) as z:
        packed: dict[str, str] = {}
        for n in z.namelist():
            parts = n.split("/")
            if len(parts) > 3 and parts[0] == "resources" and n.endswith((".py", ".c")) \
                    and (parts[1].startswith(PACKAGE_PREFIX) or parts[1] == "quadsim"):
                packed["/".join(parts[2:])] = n
        return [name for name, data in current.items()
                if name not in packed or z.read(packed[name]) != data]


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
    parser = argparse.ArgumentParser(prog="python -m quadsim.fmus.build",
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
