"""Files that appear complete or not at all.

:func:`atomic_write` lets ``write(tmp)`` fill a temporary file beside the target (same folder,
so the final rename stays on one file system), gives it the usual permissions (the process's
umask, not the private 0600 of :func:`tempfile.mkstemp`) and moves it over the target with
:func:`os.replace`; on any failure the temporary file is removed and the target is untouched.
Results CSVs, sweep tables and plots, and SSP archives are written through it.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable

__all__ = ["atomic_write"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike, write: Callable[[Path], None]) -> Path:
    """Write ``path`` through ``write(tmp)`` and one rename; returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
