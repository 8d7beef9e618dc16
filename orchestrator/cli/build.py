"""``quadsim build`` and ``quadsim validate``: the FMUs and the system files."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any, Sequence

from quadsim.orchestrator.cli.options import EXIT_OK, MAX_EXIT_STATUS, UsageError

logger = logging.getLogger("quadsim")

from quadsim.ssp import SSP_DIR  # noqa: E402


def add_build_arguments(parser: argparse.ArgumentParser) -> None:
    """``quadsim build [--out DIR]``."""
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="output folder (default: fmus/, with --native fmus/native/)")
    parser.add_argument("--native", action="store_true",
                        help="build the native (C) FMUs with the system's C compiler")
    parser.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                        help="with --native: FMI 2.0 (default) or FMI 3.0 co-simulation FMUs "
                        "(default folder fmus/native3/)")
    parser.set_defaults(execute=run_build)


def run_build(args: argparse.Namespace) -> int:
    from quadsim.fmus.build import FMU_DIR, build_all

    out = args.out if args.out is not None else FMU_DIR
    if args.fmi_version == 3 and not args.native:
        raise UsageError("--fmi-version 3 builds the native FMUs: add --native")
    if args.native and args.fmi_version == 3:
        from quadsim.fmus.native3 import NATIVE3_DIR, build_native3

        for path in build_native3(args.out or NATIVE3_DIR):
            logger.info("built %s", path)
        return EXIT_OK
    if args.native:
        from quadsim.fmus.native import NATIVE_DIR, build_native
    for path in (build_native(args.out or NATIVE_DIR) if args.native else build_all(out)):
        logger.info("built %s", path)
    return EXIT_OK


def add_validate_arguments(parser: argparse.ArgumentParser) -> None:
    """``quadsim validate [DIR] [--ssd FILE]``."""
    parser.add_argument("dir", nargs="?", type=Path, default=None, metavar="DIR",
                        help="folder with the .fmu files (default: fmus/; the native FMUs of "
                        "DIR/native/ and DIR/native3/ are validated too); the SSDs of ssp/ and of DIR are "
                        "checked against each. An .ssp archive instead checks "
                        "the archive: its FMUs and its SystemStructure.ssd")
    parser.add_argument("--ssd", type=Path, action="append", default=[], metavar="FILE",
                        help="check this system file (.ssd or .ssp) and the FMUs it names, "
                        "instead of the SSDs of ssp/ (repeatable); with DIR, DIR's FMUs of the "
                        "same file names stand in for the file's own")
    parser.set_defaults(execute=run_validate)


def validate_problems(fmu_dir: Path | None, ssd_dirs: Sequence[Path],
                      ssds: Sequence[Path] = ()) -> list[str]:
    """Every problem of the FMUs in ``fmu_dir`` and the .ssd files in ``ssd_dirs`` (and the
    system files or ``.ssp`` archives ``ssds``).

    FMUs are checked with ``fmpy.validation.validate_fmu`` (those of ``fmu_dir`` and those an
    SSD refers to outside it); each SSD with :func:`quadsim.orchestrator.ssp.read.read_ssd` and
    :func:`quadsim.orchestrator.ssp.check.check`, with an FMU of ``fmu_dir`` of the same file name
    standing in for the one the SSD refers to.
    """
    from fmpy.validation import validate_fmu

    from quadsim.orchestrator.application.api import foreign_components
    from quadsim.orchestrator.base.errors import ArchiveError, SspError
    from quadsim.orchestrator.ssp import check, model_description_of, read_ssd
    from quadsim.orchestrator.ssp.extraction import check_archive

    problems: list[str] = []
    fmus = sorted(fmu_dir.glob("*.fmu")) if fmu_dir is not None else []
    if fmu_dir is not None and not fmus:
        problems.append(f"{fmu_dir}: no .fmu files (run 'quadsim build')")
    validated: set[Path] = set()

    def validate(fmu: Path) -> None:
        validated.add(fmu.resolve())
        try:  # not a ZIP, truncated, a member outside the archive, a ZIP bomb: one problem
            check_archive(fmu)
        except ArchiveError as exc:
            problems.append(str(exc))
            return
        try:
            found = validate_fmu(str(fmu))
        except Exception as exc:  # fmpy raises plain Exception for unreadable archives
            found = [str(exc)]
        problems.extend(f"{fmu.name}: {' '.join(str(p).split())}" for p in found)

    def description(fmu: Path) -> Any:
        """The model description, None for an FMU whose problem validate() reported."""
        try:
            check_archive(fmu)
            return model_description_of(fmu)
        except Exception:  # ArchiveError, or fmpy's plain Exception for an unreadable one
            return None

    for fmu in fmus:
        validate(fmu)
    by_name = {f.name: f for f in fmus}
    seen: set[Path] = set()
    if fmu_dir is not None:
        logger.info("%s: %d FMU(s) validated with fmpy, %d problem(s)", fmu_dir, len(fmus),
                    len(problems))
    files = [ssd for folder in ssd_dirs for ssd in sorted(folder.glob("*.ssd"))] + list(ssds)
    if not fmus and not files:
        where = ", ".join(str(d) for d in ([fmu_dir] if fmu_dir is not None else []) + list(ssd_dirs))
        raise UsageError(f"nothing to check: no .fmu or .ssd files in {where or 'the arguments'}")
    for ssd in files:
        if ssd.resolve() in seen:
            continue
        seen.add(ssd.resolve())
        before = len(problems)
        try:
            system = read_ssd(ssd)
            mds = {}    # the FMUs of DIR standing in for the SSD's (matched by file name)
            known = {}  # every description at hand, to tell a user's replacement FMU
            for comp in system.components.values():
                local = by_name.get(Path(comp.source_uri).name)
                if local is not None:
                    md = description(local)
                    if md is not None:
                        mds[comp.name] = known[comp.name] = md
                elif comp.source.is_file():
                    if comp.source.resolve() not in validated:  # an FMU outside DIR
                        validate(comp.source)
                    md = description(comp.source)
                    if md is not None:
                        known[comp.name] = md
            problems.extend(check(system, mds, check_files=not mds,
                                  raise_on_error=False,
                                  foreign=foreign_components(known)))
        except SspError as exc:
            problems.append(str(exc))
        logger.info("%s: %d problem(s)", ssd, len(problems) - before)
    return problems


def _validate_folders(fmu_dir: Path) -> list[str]:
    """The FMUs of ``fmu_dir`` (the pythonfmu FMUs), of its ``native/`` folder (the native
    FMUs of ``quadsim build --native``) and of its ``native3/`` folder (the FMI 3.0 ones of
    ``--fmi-version 3``), each validated with fmpy, and the SSDs of ssp/ (and of ``fmu_dir``)
    checked against each set of FMUs found."""
    from quadsim.orchestrator.base.defaults import NATIVE3_FMU_DIR, NATIVE_FMU_DIR

    native_dir = fmu_dir / Path(NATIVE_FMU_DIR).name
    native3_dir = fmu_dir / Path(NATIVE3_FMU_DIR).name
    found = [d for d in (fmu_dir, native_dir, native3_dir) if any(d.glob("*.fmu"))]
    if not found:
        raise UsageError(f"nothing to check: no .fmu files in {fmu_dir} or {native_dir} (build "
                         f"them with 'quadsim build --out {fmu_dir}', or name a system with "
                         "--ssd)")
    problems = []
    for folder in found:
        problems += validate_problems(folder, [SSP_DIR, fmu_dir] if folder == fmu_dir
                                      else [SSP_DIR])
    return problems


def run_validate(args: argparse.Namespace) -> int:
    from quadsim.fmus.build import FMU_DIR

    from quadsim.orchestrator.base.errors import SspError
    from quadsim.orchestrator.ssp.archive import RESOURCES, extract_ssp

    def archive(path: Path) -> list[str]:  # its own FMUs and its SystemStructure.ssd
        try:
            unpacked = extract_ssp(path)
        except SspError as exc:  # not a ZIP, truncated, a member outside it, a ZIP bomb
            return [str(exc)]
        return validate_problems(unpacked.parent / RESOURCES, [], [path])

    def is_archive(path: Path) -> bool:
        return path.suffix.lower() == ".ssp" and not path.is_dir()

    if args.dir is not None and is_archive(args.dir):
        problems = archive(args.dir)
    elif args.ssd:
        # each file with the FMUs it names (what `quadsim run --ssd` loads), unless DIR is
        # given: then DIR's FMUs of the same file names stand in for them
        problems = []
        for ssd in args.ssd:
            if is_archive(ssd):
                problems += archive(ssd)
            else:
                problems += validate_problems(args.dir, [], [ssd])
    else:
        problems = _validate_folders(Path(args.dir if args.dir is not None else FMU_DIR))
    for p in problems:
        sys.stdout.write(p + "\n")
    logger.info("%d problem(s)", len(problems))
    return min(len(problems), MAX_EXIT_STATUS)



def register(subparsers: Any) -> None:
    add_build_arguments(subparsers.add_parser("build", help="build every FMU",
                                              description="build every FMU"))
    add_validate_arguments(subparsers.add_parser(
        "validate", help="check the FMUs and the SSDs",
        description="check the FMUs and the SSDs; exit status = number of problems"))
