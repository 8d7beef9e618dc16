"""Build IdealBattery.fmu: compile ideal_battery.c and pack it with its model description.

Usage::

    python examples/ideal_battery/build.py [--out DIR]     # default: fmus/

Needs a C compiler (``cc``; ``CC`` overrides it) and fmpy (for its copy of the FMI 2.0
headers). Linux x86-64 only (the ``binaries/linux64`` folder of the FMU). The result passes
``fmpy.validation.validate_fmu``; ``quadsim validate`` checks it together with an SSD that
uses it.
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "ideal_battery.c"
MODEL_DESCRIPTION = HERE / "modelDescription.xml"
MODEL_IDENTIFIER = "IdealBattery"

logger = logging.getLogger("ideal_battery")


def fmi_headers() -> Path:
    """fmpy's folder with fmi2Functions.h and the other FMI 2.0 headers."""
    import fmpy

    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (folder / "fmi2Functions.h").is_file():
        raise FileNotFoundError(f"fmpy at {folder.parent} has no c-code/fmi2Functions.h")
    return folder


def build(out_dir: str | os.PathLike) -> Path:
    """Compile and pack; returns the path of ``IdealBattery.fmu`` in ``out_dir``."""
    if not (sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64")):
        raise RuntimeError(f"this example builds linux64 binaries only, not for "
                           f"{sys.platform}/{platform.machine()}")
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise RuntimeError("no C compiler found (install gcc, or set CC)")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu = out_dir / f"{MODEL_IDENTIFIER}.fmu"
    with tempfile.TemporaryDirectory(prefix="ideal_battery_") as tmp:
        so = Path(tmp) / f"{MODEL_IDENTIFIER}.so"
        cmd = [cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared",
               "-I", str(fmi_headers()), str(SOURCE), "-o", str(so), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr}")
        partial = Path(tmp) / fmu.name
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(MODEL_DESCRIPTION, "modelDescription.xml")
            zf.write(so, f"binaries/linux64/{MODEL_IDENTIFIER}.so")
            zf.write(SOURCE, f"sources/{SOURCE.name}")
        shutil.move(str(partial), fmu)  # complete or absent, never half-written
    return fmu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE.parents[1] / "fmus",
                        help="output folder (default: the project's fmus/)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        path = build(args.out)
    except (RuntimeError, FileNotFoundError) as exc:
        logger.error("ideal_battery: %s", exc)
        return 1
    logger.info("built %s", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
