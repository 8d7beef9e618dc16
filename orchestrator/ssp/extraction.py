"""Archives checked, then unpacked once per file version into a temporary folder removed at exit.

FMUs (:mod:`quadsim.orchestrator.cosim.slaves`) and SSP archives (:mod:`quadsim.orchestrator.ssp.archive`) are ZIP
files that must be unpacked before use; an :class:`ExtractionCache` unpacks each (path,
modification time, size) once into a folder below its own temporary root, which is deleted at
interpreter exit (or by :meth:`ExtractionCache.clear`; a run stopped by SIGINT or SIGTERM
exits through the interpreter's normal exit, so the folder goes then too).

Before anything is written, :func:`check_archive` reads the archive's directory and refuses,
in one line naming the archive and the member:

* a file that is not a ZIP archive, or a truncated one: the end-of-central-directory record
  must be the last thing in the file, right after the central directory it points to (a
  truncated ``.ssp`` whose tail holds a stored FMU would otherwise be read as that FMU);
* a member whose name is absolute, has a drive letter, a backslash or a ``..`` part (it would
  be written outside the folder: "zip slip");
* more than :data:`MAX_MEMBERS` members (a ZIP64 archive's own end records are read: an
  archive of many members is refused as too many, not as damaged);
* more than :data:`MAX_UNPACKED_BYTES` unpacked in all, or a member larger than
  :data:`RATIO_FLOOR_BYTES` that expands more than :data:`MAX_RATIO` times (a ZIP bomb).
  The sizes are the ones the directory declares; :mod:`zipfile` never writes more than the
  declared size of a member, so the check bounds what reaches the disk.
"""

from __future__ import annotations

import atexit
import functools
import os
import shutil
import struct
import tempfile
import zipfile
from pathlib import Path, PurePosixPath
from typing import Callable

from quadsim.orchestrator.base.errors import ArchiveError

__all__ = ["ExtractionCache", "check_archive", "safe_extract", "MAX_MEMBERS", "MAX_UNPACKED_BYTES",
           "MAX_RATIO", "RATIO_FLOOR_BYTES"]

MAX_UNPACKED_BYTES = 1 << 30
"""bytes, the most an FMU or an SSP archive may unpack to (1 GiB; the project's FMUs unpack to
about 1 MB, an archive of the quadcopter to about 6 MB)."""
MAX_RATIO = 200
"""the most a member may expand (unpacked / compressed size): source text and binaries deflate
2 to 10 times, XML up to about 30; a ZIP bomb of zeros about 1000."""
RATIO_FLOOR_BYTES = 1 << 20
"""bytes; members that unpack to less are not held to :data:`MAX_RATIO` (a small file of
repeated text may deflate far beyond it and harms nothing)."""

MAX_MEMBERS = 10_000
"""the most members (files) an FMU or an SSP archive may hold: every member becomes a file on
disk when unpacked, and the project's largest archive (the quadcopter's, six FMUs inside) has
about a hundred; 100 000 small members would be as many files written before the run."""

_EOCD = b"PK\x05\x06"
_EOCD_SIZE = 22
_ZIP64 = 0xFFFFFFFF
_LOCATOR = b"PK\x06\x07"       # ZIP64 end-of-central-directory locator (20 bytes)
_LOCATOR_SIZE = 20
_ZIP64_RECORD = b"PK\x06\x06"  # ZIP64 end-of-central-directory record (56 bytes and more)
_ZIP64_RECORD_SIZE = 56


def _mib(n: int) -> str:
    return f"{n / (1 << 20):.1f} MiB"


def _check_end_record(path: Path, label: str) -> None:
    """The end-of-central-directory record ends the file and follows its central directory."""
    size = path.stat().st_size
    if size < _EOCD_SIZE:
        raise ArchiveError(f"{label}: truncated or not a ZIP archive ({size} bytes)")
    with open(path, "rb") as fh:
        tail_len = min(size, _EOCD_SIZE + 0xFFFF)
        fh.seek(size - tail_len)
        tail = fh.read(tail_len)
    at = tail.rfind(_EOCD)
    while at >= 0:
        fields = struct.unpack("<4s4H2LH", tail[at:at + _EOCD_SIZE]) \
            if at + _EOCD_SIZE <= len(tail) else None
        if fields is not None and at + _EOCD_SIZE + fields[7] == len(tail):
            break  # this record (and its comment) ends the file
        at = tail.rfind(_EOCD, 0, at)
    if at < 0:
        raise ArchiveError(f"{label}: truncated or not a ZIP archive (no end-of-central-"
                           f"directory record at the end of its {size} bytes)")
    cd_size, cd_offset = fields[5], fields[6]
    position = size - tail_len + at
    if position >= _LOCATOR_SIZE:  # a ZIP64 archive: its own end records come first
        with open(path, "rb") as fh:
            fh.seek(position - _LOCATOR_SIZE)
            locator = fh.read(_LOCATOR_SIZE)
        if locator[:4] == _LOCATOR:
            cd_size, cd_offset, position = _zip64_directory(path, locator,
                                                             position - _LOCATOR_SIZE, label)
    if cd_offset != _ZIP64 and cd_size != _ZIP64 and cd_offset + cd_size != position:
        raise ArchiveError(f"{label}: truncated or damaged ZIP archive (its central directory "
                           f"should end at byte {cd_offset + cd_size}, the end record is at "
                           f"byte {position})")


def _zip64_directory(path: Path, locator: bytes, locator_at: int, label: str
                     ) -> tuple[int, int, int]:
    """(size, offset of the central directory, offset of the ZIP64 end record) of a ZIP64
    archive, read through the locator that precedes its end record; the ZIP64 end record must
    end where the locator begins."""
    record_at = struct.unpack("<4sLQL", locator)[2]
    with open(path, "rb") as fh:
        fh.seek(record_at)
        head = fh.read(_ZIP64_RECORD_SIZE)
    if len(head) < _ZIP64_RECORD_SIZE or head[:4] != _ZIP64_RECORD:
        raise ArchiveError(f"{label}: truncated or damaged ZIP64 archive (no ZIP64 end record "
                           f"at byte {record_at}, where its locator points)")
    record_size = struct.unpack("<Q", head[4:12])[0] + 12
    cd_size, cd_offset = struct.unpack("<QQ", head[40:56])
    if record_at + record_size != locator_at:
        raise ArchiveError(f"{label}: truncated or damaged ZIP64 archive (its ZIP64 end record "
                           f"should end at byte {record_at + record_size}, its locator is at "
                           f"byte {locator_at})")
    return cd_size, cd_offset, record_at


def _member_problem(name: str) -> str | None:
    p = PurePosixPath(name)
    if name.startswith(("/", "\\")) or p.is_absolute() or (len(name) > 1 and name[1] == ":"):
        return f"member '{name}' has an absolute path (it points outside the archive)"
    if ".." in p.parts or "\\" in name or ":" in name:
        return f"member '{name}' points outside the archive"
    return None


@functools.lru_cache(maxsize=256)
def _checked(path: str, mtime: float, size: int, label: str) -> int:
    """Unpacked size of a checked archive (cached per file version)."""
    archive = Path(path)
    _check_end_record(archive, label)
    try:
        with zipfile.ZipFile(archive) as zf:
            infos = zf.infolist()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, EOFError) as exc:
        raise ArchiveError(f"{label}: not a readable ZIP archive: {exc}") from exc
    if len(infos) > MAX_MEMBERS:
        raise ArchiveError(f"{label}: {len(infos)} members, more than the {MAX_MEMBERS} an "
                           "archive may hold (each is a file written to disk when unpacked; "
                           "an FMU holds tens): refused")
    total = 0
    for info in infos:
        problem = _member_problem(info.filename)
        if problem is not None:
            raise ArchiveError(f"{label}: {problem}")
        total += info.file_size
        if info.file_size > RATIO_FLOOR_BYTES and \
                info.file_size > MAX_RATIO * max(1, info.compress_size):
            raise ArchiveError(f"{label}: member '{info.filename}' expands "
                               f"{info.file_size / max(1, info.compress_size):.0f} times "
                               f"({_mib(info.compress_size)} -> {_mib(info.file_size)}; at "
                               f"most {MAX_RATIO} times): refused as a ZIP bomb")
        if total > MAX_UNPACKED_BYTES:
            raise ArchiveError(f"{label}: unpacks to more than {_mib(MAX_UNPACKED_BYTES)} "
                               f"(at member '{info.filename}', {_mib(total)} so far): refused")
    return total


def check_archive(path: str | os.PathLike, label: str | None = None) -> int:
    """Check a ZIP archive (FMU or SSP) before anything is unpacked; returns its unpacked size.

    Raises
    ------
    ArchiveError
        not a file, not a ZIP archive, truncated, a member outside the archive, too large
        or too compressed (see the module docstring); the message starts with ``label``
        (default: the file name) and names the member
    """
    archive = Path(path)
    label = label or archive.name
    try:
        st = archive.stat()
    except OSError as exc:
        raise ArchiveError(f"{label}: cannot read file: {exc.strerror or exc}") from exc
    if not archive.is_file():
        raise ArchiveError(f"{label}: not a file")
    return _checked(str(archive.resolve()), st.st_mtime, st.st_size, label)


def safe_extract(path: str | os.PathLike, folder: str | os.PathLike,
                 label: str | None = None) -> None:
    """:func:`check_archive`, then unpack every member into ``folder``."""
    check_archive(path, label)
    try:
        with zipfile.ZipFile(path) as zf:
            zf.extractall(folder)
    except (zipfile.BadZipFile, EOFError, ValueError) as exc:  # a CRC error, a bad header
        raise ArchiveError(f"{label or Path(path).name}: damaged ZIP archive: {exc}") from exc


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
