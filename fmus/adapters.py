"""The pythonfmu adapter class of every catalogued component.

``adapter_class("Plant")`` is a :class:`~._interface.ComponentSlave` subclass named ``Plant``
whose ``model_class`` is the catalogue's model: no arithmetic and no variable list here, all of
it comes from :mod:`._interface` and the model. The FMU build writes a two-line script that
calls this function (:mod:`.build`); the in-process path calls it directly.
"""

from __future__ import annotations

from functools import lru_cache

from ..components.catalogue import CATALOGUE, model_class
from ._interface import ComponentSlave

__all__ = ["adapter_class"]


@lru_cache(maxsize=None)
def adapter_class(fmu: str) -> type[ComponentSlave]:
    """The adapter of catalogue entry ``fmu`` (one class per name and process)."""
    model = model_class(fmu)
    doc = (f"FMU adapter: {model.__module__}.{model.__name__} as ``{fmu}.fmu``. Every variable, "
           "unit and check comes from the model and ``ComponentSlave``.")
    cls = type(fmu, (ComponentSlave,), {"model_class": model, "__doc__": doc,
                                        "__module__": __name__})
    cls.__qualname__ = fmu
    return cls


for _name in CATALOGUE:  # importable as attributes too: quadsim.fmus.adapters.Plant
    globals()[_name] = adapter_class(_name)
