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

from quadsim.orchestrator.ssp.check import check
from quadsim.orchestrator.ssp.descriptions import model_description_of, variables_of
from quadsim.orchestrator.ssp.model import Component, Connection, Connector, System, Variable
from quadsim.orchestrator.ssp.read import read_ssd as read_ssd_file
from quadsim.orchestrator.ssp.read import read_ssv, read_ssv_units
from quadsim.orchestrator.ssp.units import convert_units
from quadsim.orchestrator.ssp.write import write_ssd

__all__ = ["read_ssd", "read_ssd_file", "read_ssv", "check", "System", "Component",
           "Connection", "Connector", "Variable", "variables_of", "model_description_of",
           "read_ssv_units", "convert_units", "write_ssd"]


def read_ssd(path: str | os.PathLike, validate: bool = True) -> System:
    """Read a system: an ``.ssd`` file, or an SSP archive (``.ssp``, unpacked once into a
    temporary folder; messages name ``archive.ssp/SystemStructure.ssd``)."""
    if Path(path).suffix.lower() == ".ssp":
        from quadsim.orchestrator.ssp.archive import read_ssp

        return read_ssp(path, validate)
    return read_ssd_file(path, validate)
