"""SSP 1.0: reading, checking, generating and packing system structures and parameter sets.

``read_ssd(path)`` reads an ``.ssd`` file or an ``.ssp`` archive; ``read_ssv(path)`` a parameter
set; ``check(system, descriptions)`` checks a system against its FMUs' model descriptions.
Modules: :mod:`.system` (the data model, reader, checks, writer), :mod:`.archive` (``.ssp``
archives), :mod:`.extraction` (unpacking
cache), :mod:`.namespaces`, :mod:`.units` (parameter-value units).
"""

from __future__ import annotations

import os
from pathlib import Path

from quadsim.orchestrator.ssp.system import (Component, Connection, Connector, System,
                                             Variable, check, model_description_of, read_ssv,
                                             variables_of)
from quadsim.orchestrator.ssp.system import read_ssd as read_ssd_file

__all__ = ["read_ssd", "read_ssd_file", "read_ssv", "check", "System", "Component",
           "Connection", "Connector", "Variable", "variables_of", "model_description_of"]


def read_ssd(path: str | os.PathLike, validate: bool = True) -> System:
    """Read a system: an ``.ssd`` file, or an SSP archive (``.ssp``, unpacked once into a
    temporary folder; messages name ``archive.ssp/SystemStructure.ssd``)."""
    if Path(path).suffix.lower() == ".ssp":
        from quadsim.orchestrator.ssp.archive import read_ssp

        return read_ssp(path, validate)
    return read_ssd_file(path, validate)
