"""Keep a process that loaded pythonfmu FMUs from corrupting its heap when it exits.

The binary that pythonfmu 0.7 puts in every FMU holds its interpreter guard in a static
``std::shared_ptr`` and clears that pointer again from an ELF destructor
(``__attribute__((destructor))``, the exported ``finalizePythonInterpreter``). At ``exit()``
the C++ static destructors run first (``__cxa_atexit``) and free the guard; the ELF destructor
then runs from ``_dl_fini`` and assigns to the destroyed pointer, decrementing the reference
count inside the freed block. Measured here under valgrind (``Invalid read of size 4`` in
``finalizePythonInterpreter``, block freed by ``__run_exit_handlers``); without valgrind it
shows, at random (it depends on where the block landed), as ``corrupted double-linked list``
and SIGABRT (exit status 134) when OpenBLAS joins its threads at exit, *after* the program
had finished and written its results. The libraries are never really unloaded before exit
(they hold unique C++ symbols), so every process that instantiated a pythonfmu FMU (through
fmpy or libcosim) is exposed.

FMUs built by this project's ``quadsim build`` on Linux carry the cure for every host: their
linux64 binary is a thin layer (``fmus/pythonfmu_shim.c``) that empties the guard from an exit
handler that runs before pythonfmu's static destructor. This module stays for FMUs without
that layer (built elsewhere, by older versions, or without a C compiler); for those, it is
the only protection, and only in a Python host that imported it.

The cure is to call ``finalizePythonInterpreter`` once more while the process is still alive:
it releases the guard (when the host already runs Python, as here, that only joins the guard's
helper thread, which has already returned), so the exit-time destructors find an empty
pointer and touch no heap. A later ``fmi2Instantiate`` simply creates a new guard.
:func:`release` does it for one loaded library (called by :meth:`FmuSlave.free`);
:func:`release_loaded` does it for every FMU binary mapped into the process and runs at
interpreter exit, which covers FMUs loaded by other importers in this process (libcosim).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import re
from typing import Any

__all__ = ["SYMBOL", "release", "release_loaded"]

#: the exported function of pythonfmu's FMU binary that releases its interpreter guard
SYMBOL = "finalizePythonInterpreter"

# a shared object inside an extracted FMU: .../binaries/<platform>/<model>.so
_FMU_BINARY = re.compile(r"(/\S.*/binaries/[^/]+/[^/]+\.so)(?: \(deleted\))?$")


def release(dll: Any) -> bool:
    """Release the interpreter guard of one loaded FMU binary (a :class:`ctypes.CDLL`).

    Returns True when the library is a pythonfmu binary (it exports :data:`SYMBOL`)."""
    try:
        function = getattr(dll, SYMBOL)
    except AttributeError:
        return False
    function.argtypes = []
    function.restype = None
    function()
    return True


def loaded_fmu_binaries(maps: str | None = None) -> list[str]:
    """Paths of the FMU shared objects mapped into this process (Linux ``/proc/self/maps``;
    an empty list elsewhere). ``maps`` replaces the file's text (for tests)."""
    if maps is None:
        try:
            with open("/proc/self/maps", encoding="utf-8", errors="replace") as f:
                maps = f.read()
        except OSError:
            return []
    paths: dict[str, None] = {}
    for line in maps.splitlines():
        match = _FMU_BINARY.search(line)
        if match:
            paths[match.group(1)] = None
    return list(paths)


def release_loaded() -> int:
    """Release the guard of every pythonfmu binary mapped into this process; returns how many.

    The libraries are looked up with ``RTLD_NOLOAD`` (already loaded ones only, matched by
    name, so an extraction folder removed meanwhile does not matter); nothing is loaded."""
    count = 0
    mode = getattr(os, "RTLD_NOLOAD", 0) | getattr(os, "RTLD_NOW", 0)
    for path in loaded_fmu_binaries():
        try:
            dll = ctypes.CDLL(path, mode=mode)
        except OSError:  # not loaded by the dynamic linker under that name
            continue
        count += release(dll)
    return count


atexit.register(release_loaded)
