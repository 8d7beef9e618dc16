"""The variables of an FMU, as the SSP checks read them, and the cached model descriptions.

:func:`model_description_of` reads an FMU file's model description with fmpy once per path and
modification time (the archive checked first); :func:`variables_of` turns a description (fmpy's,
a model description tree, or a test's mapping) into ``{name: Variable}``, the project's one
variable model (:mod:`quadsim.fmus.variables`).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any

from quadsim.fmus.variables import Variable, from_fmpy, read_variables

__all__ = ["variables_of", "model_description_of"]


def variables_of(description: Any) -> dict[str, Variable]:
    """Normalise a model description to ``{name: Variable}``.

    Parameters
    ----------
    description : fmpy ModelDescription, Element or mapping
        an fmpy model description (``modelVariables``: :func:`quadsim.fmus.variables.from_fmpy`),
        a ``<fmiModelDescription>`` element tree (:func:`quadsim.fmus.variables.read_variables`),
        or a mapping of variable name to a :class:`Variable` or to a dict with keys
        ``causality``, ``type`` and optional ``unit``, ``variability`` (the fake descriptions of
        the tests)
    """
    if hasattr(description, "modelVariables"):
        version = "3.0" if str(getattr(description, "fmiVersion", "2.0")).startswith("3") \
            else "2.0"
        return {v.name: from_fmpy(v, version) for v in description.modelVariables}
    if hasattr(description, "iter") and hasattr(description, "tag"):
        return {v.name: v for v in read_variables(description)}
    out = {}
    for name, v in description.items():
        if isinstance(v, Variable):
            out[name] = v
        else:
            out[name] = Variable(name, v["causality"], v.get("type", "Real"), v.get("unit"),
                                 v.get("variability"))
    return out


@functools.lru_cache(maxsize=64)
def _cached_model_description(path: str, mtime: float) -> Any:
    from fmpy import read_model_description

    return read_model_description(path, validate=False)


def model_description_of(fmu: str | os.PathLike) -> Any:
    """The fmpy model description of an FMU file, cached by path and modification time.

    The FMU is checked as an archive first
    (:func:`quadsim.orchestrator.ssp.extraction.check_archive`: not a ZIP, truncated, a
    member outside it, a ZIP bomb raise :class:`~quadsim.orchestrator.base.errors.ArchiveError`)."""
    from quadsim.orchestrator.ssp.extraction import check_archive

    p = os.path.abspath(fmu)
    check_archive(p, Path(p).name)
    return _cached_model_description(p, os.path.getmtime(p))
