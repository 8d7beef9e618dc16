"""Archives unpacked once per file version into a temporary folder removed at exit.

FMUs (:mod:`quadsim.orchestrator.cosim.slaves`) and SSP archives (:mod:`quadsim.orchestrator.ssp.archive`) are ZIP
files that must be unpacked before use; an :class:`ExtractionCache` unpacks each (path,
modification time, size) once into a folder below its own temporary root, which is deleted at
interpreter exit (or by :meth:`ExtractionCache.clear`).
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable

__all__ = ["ExtractionCache"]


class ExtractionCache:
    """Unpacked copies of archives, keyed by file version.

    Parameters
    ----------
    prefix : str
        prefix of the temporary root folder (``quadsim_fmus_``, ...)
    """

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self._root: str | None = None
        self._folders: dict[tuple[str, float, int], Path] = {}
        atexit.register(self.clear)

    def folder(self, archive: str | os.PathLike, unpack: Callable[[Path, Path], None]) -> Path:
        """The folder holding ``archive`` unpacked; ``unpack(archive, folder)`` fills a new one
        the first time a version of the file is asked for (a failed unpack leaves nothing)."""
        archive = Path(archive)
        st = archive.stat()
        key = (str(archive.resolve()), st.st_mtime, st.st_size)
        folder = self._folders.get(key)
        if folder is not None and folder.is_dir():
            return folder
        if self._root is None:
            self._root = tempfile.mkdtemp(prefix=self.prefix)
        folder = Path(tempfile.mkdtemp(prefix=archive.stem + "_", dir=self._root))
        try:
            unpack(archive, folder)
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        self._folders[key] = folder
        return folder

    def clear(self) -> None:
        """Remove every unpacked folder (only when none is in use)."""
        if self._root is not None:
            shutil.rmtree(self._root, ignore_errors=True)
            self._root = None
        self._folders.clear()
