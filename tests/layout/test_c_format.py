"""Every C file of the repository is in the one style of ``.clang-format`` (the C twins, the
FMI wrappers, the C kernel, the examples and the tests' C FMUs): ``clang-format --dry-run``
finds nothing to change. Debian's ``clang-format`` package provides the tool (``.ci/run``
installs it)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration  # runs clang-format in a subprocess

ROOT = Path(__file__).resolve().parents[2]
#: the folders that hold the project's own C (built FMUs, their unpacked copies and
#: generated headers are not committed and not looked at)
C_FOLDERS = ("components", "orchestrator", "examples", "tests", "fmus")


def _c_files() -> list[Path]:
    return sorted(f for folder in C_FOLDERS for pattern in ("*.c", "*.h")
                  for f in (ROOT / folder).rglob(pattern)
                  if not any(part.startswith(".") or part in ("__pycache__", "build")
                             for part in f.relative_to(ROOT).parts))


def test_every_c_file_is_formatted() -> None:
    tool = shutil.which("clang-format")
    assert tool, "this test needs clang-format (Debian: apt-get install clang-format)"
    files = _c_files()
    assert len(files) > 20  # the twins, the wrappers, loop.c, the examples, the test FMUs
    proc = subprocess.run([tool, "--dry-run", "--Werror", *map(str, files)], cwd=ROOT,
                          check=False, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[:2000]
