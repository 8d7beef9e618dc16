"""The one catalogue of the project's components: FMU name -> model class (-> adapter).

Everything that needs the list of components reads it here: the FMU build
(:mod:`quadsim.fmus.build`, native twins included), the SSP generator, the in-process path and
the ground truth. The adapter (a ``pythonfmu.Fmi2Slave`` subclass) of an entry is made by
:func:`quadsim.fmus.adapters.adapter_class` from the model class alone, so adding a component
is one model module and one line below.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["Entry", "CATALOGUE", "model_class", "names", "FMU_DIR", "NATIVE_FMU_DIR"]


@dataclass(frozen=True)
class Entry:
    """One component.

    Attributes
    ----------
    fmu : str
        FMU name, model identifier and file stem (``Plant`` -> ``Plant.fmu``)
    module : str
        module of this package holding the model (``plant`` -> ``quadsim.components.plant``)
    model : str
        the :class:`~quadsim.components.base.Model` subclass in that module
    native : str
        stem of its C twin under ``components/native/`` (``plant`` -> ``plant.c``)
    """

    fmu: str
    module: str
    model: str
    native: str

    def model_class(self) -> type:
        """The model class (imported on first use)."""
        mod = importlib.import_module(f"{__package__}.{self.module}")
        return getattr(mod, self.model)


CATALOGUE: dict[str, Entry] = {
    e.fmu: e for e in (
        Entry("Plant", "plant", "Plant", "plant"),
        Entry("Motor", "motor", "Motor", "motor"),
        Entry("Battery", "battery", "Battery", "battery"),
        Entry("Sensor", "sensor", "Sensor", "sensor"),
        Entry("Controller", "controller", "Controller", "controller"),
        Entry("Pilot", "pilot", "Pilot", "pilot"),
        Entry("Wind", "wind", "Wind", "wind"),
    )
}
"""FMU name -> :class:`Entry`, in build order."""

FMU_DIR = Path("fmus")
"""Where ``quadsim build`` writes the pythonfmu FMUs, relative to the working directory."""

NATIVE_FMU_DIR = FMU_DIR / "native"
"""Where ``quadsim build --native`` writes the native FMUs, relative to the working directory."""


def names() -> list[str]:
    """The FMU names, in catalogue order."""
    return list(CATALOGUE)


def model_class(fmu: str) -> Any:
    """The model class of FMU ``fmu``; ``KeyError`` naming the known ones otherwise."""
    try:
        return CATALOGUE[fmu].model_class()
    except KeyError:
        raise KeyError(f"unknown component {fmu!r}; the project's components are "
                       f"{', '.join(CATALOGUE)}") from None
