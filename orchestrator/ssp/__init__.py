"""SSP 1.0: reading, checking, writing and packing system structures and parameter sets.

``read_ssd(path)`` reads an ``.ssd`` file or an ``.ssp`` archive; ``read_ssv(path)`` a parameter
set; ``check(system, descriptions)`` checks a system against its FMUs' model descriptions.
Modules: :mod:`.model` (the dataclasses), :mod:`.read` (``.ssd``/``.ssv`` readers),
:mod:`.units` (parameter values written in a unit), :mod:`.descriptions` (the FMUs' variables
and the cached model descriptions), :mod:`.check`, :mod:`.write` (``.ssd`` writer),
:mod:`.archive` (``.ssp`` archives), :mod:`.extraction` (unpacking cache), :mod:`.namespaces`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

# eager: the function shadows its submodule's name (light: no lxml, no fmpy)
from quadsim.orchestrator.ssp.check import check

if TYPE_CHECKING:
    from quadsim.orchestrator.ssp.model import System

#: public name -> (submodule, its name there), imported on first use (PEP 562): the model
#: (``quadsim.orchestrator.ssp.model``) loads without lxml, which only reading needs
_SOURCES = {
    "model_description_of": ("descriptions", "model_description_of"),
    "variables_of": ("descriptions", "variables_of"),
    **{n: ("model", n) for n in ("Component", "Connection", "Connector", "System", "Variable")},
    "read_ssd_file": ("read", "read_ssd"),
    "read_ssv": ("read", "read_ssv"),
    "read_ssv_units": ("read", "read_ssv_units"),
    "convert_units": ("units", "convert_units"),
    "write_ssd": ("write", "write_ssd"),
}

__all__ = ["read_ssd", "read_ssd_file", "read_ssv", "check", "System", "Component",
           "Connection", "Connector", "Variable", "variables_of", "model_description_of",
           "read_ssv_units", "convert_units", "write_ssd"]


def read_ssd(path: str | os.PathLike, validate: bool = True) -> System:
    """Read a system: an ``.ssd`` file, or an SSP archive (``.ssp``, unpacked once into a
    temporary folder; messages name ``archive.ssp/SystemStructure.ssd``)."""
    if Path(path).suffix.lower() == ".ssp":
        from quadsim.orchestrator.ssp.archive import read_ssp

        return read_ssp(path, validate)
    from quadsim.orchestrator.ssp.read import read_ssd as read_ssd_file

    return read_ssd_file(path, validate)


def __getattr__(name: str) -> Any:
    source = _SOURCES.get(name)
    if source is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f"{__name__}.{source[0]}"), source[1])
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
