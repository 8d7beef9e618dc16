"""``quadsim export-ssp``: the system and its FMUs as one SSP archive."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from quadsim.orchestrator.cli.options import EXIT_OK, UsageError

logger = logging.getLogger("quadsim")

from quadsim.ssp import SSP_DIR  # noqa: E402


def add_export_ssp_arguments(parser: argparse.ArgumentParser) -> None:
    """``quadsim export-ssp [--ssd FILE] [--fmu-dir DIR] [--params FILE.ssv] [--out FILE]``."""
    parser.add_argument("--ssd", type=Path, default=None, metavar="FILE",
                        help="the system to pack (default: ssp/quadcopter.ssd)")
    parser.add_argument("--fmu-dir", type=Path, default=None, metavar="DIR",
                        help="take the FMUs from DIR (by file name) instead of the SSD's paths; "
                        "the project's FMUs are built there first when missing or stale")
    parser.add_argument("--params", type=Path, action="append", default=[], metavar="FILE.ssv",
                        help="also bind this parameter set to the system (repeatable; later "
                        "ones take precedence)")
    parser.add_argument("--out", type=Path, default=None, metavar="FILE.ssp",
                        help="the archive to write (default: results/<system>.ssp)")
    parser.add_argument("--quiet", action="store_true", help="only warnings and errors")
    parser.set_defaults(execute=run_export_ssp)


def run_export_ssp(args: argparse.Namespace) -> int:
    from quadsim.orchestrator.application.api import ensure_fmus, fmu_paths, foreign_components
    from quadsim.orchestrator.cosim.slaves import read_description
    from quadsim.orchestrator.ssp.archive import write_ssp
    from quadsim.orchestrator.ssp import check, read_ssd

    ssd = args.ssd if args.ssd is not None else SSP_DIR / "quadcopter.ssd"
    system = read_ssd(ssd)
    paths = fmu_paths(system, args.fmu_dir)
    ensure_fmus(paths, args.fmu_dir)
    out = args.out if args.out is not None else Path("results") / f"{ssd.stem}.ssp"
    if out.is_dir():
        out = out / f"{ssd.stem}.ssp"
    inputs = {ssd.resolve(), *(Path(p).resolve() for p in paths.values()),
              *(p.resolve() for p in system.parameter_sources),
              *(Path(p).resolve() for p in args.params)}
    if out.resolve() in inputs:
        raise UsageError(f"--out {out} is one of the files being packed")
    descriptions = {name: read_description(path, name) for name, path in paths.items()}

    def sound(packed: Any) -> None:  # what `quadsim run --ssd` checks before it loads FMUs
        check(packed, descriptions, check_files=False,
              foreign=foreign_components(descriptions))

    path = write_ssp(out, ssd, paths, args.params, check=sound)
    n = len(system.components)
    logger.info("wrote %s (%d component%s, %.1f MiB)", path, n, "" if n == 1 else "s",
                path.stat().st_size / 2**20)
    return EXIT_OK



def register(subparsers: Any) -> None:
    text = "pack the system and its FMUs into one .ssp archive for other SSP tools"
    add_export_ssp_arguments(subparsers.add_parser("export-ssp", help=text, description=text))
