"""Declaring a value's unit once, in dataclass field metadata.

``si(default, unit, text)`` returns a dataclass field whose metadata carries the unit, the
description and optional constraints. FMU model descriptions, the SSD unit checks and the
parameter validation are all generated from this metadata, so a unit is written in one place.

Units follow the FMI/SSP unit-string convention used in the model descriptions
("m", "m/s2", "rad/s", "kg.m2", "N.m.s/rad", "1" for dimensionless).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

__all__ = ["si", "switch", "choice", "fields_of", "is_tunable", "check_params",
           "ParameterError"]


class ParameterError(ValueError):
    """A parameter value is impossible (for instance a non-positive mass).

    The message names the parameter and the value, so that an FMU can report it verbatim.
    """


def si(default: float, unit: str, text: str, *, positive: bool = False,
       nonnegative: bool = False, source: str = "", tunable: bool = False) -> Any:
    """A real-valued field with its unit, description and constraints.

    Parameters
    ----------
    default : float
        default value, in ``unit``
    unit : str
        unit string (FMI convention, e.g. ``"kg.m2"``); ``"1"`` for dimensionless
    text : str
        one-line description
    positive, nonnegative : bool
        constraint checked by :func:`check_params`
    source : str
        where the value comes from (spec section), shown in generated docs
    tunable : bool
        the value may change during a run (a fault or a wind that a run switches mid-flight):
        FMI variability ``tunable`` instead of ``fixed``
    """
    return dataclasses.field(default=float(default), metadata={
        "unit": unit, "description": text, "positive": positive,
        "nonnegative": nonnegative, "source": source, "kind": "real", "tunable": tunable})


def switch(default: bool, text: str, *, source: str = "", tunable: bool = False) -> Any:
    """A boolean switch (a quirk of spec section 9 or an on/off feature); ``tunable`` as
    :func:`si`."""
    return dataclasses.field(default=bool(default), metadata={
        "unit": "", "description": text, "source": source, "kind": "bool", "tunable": tunable})


def choice(default: int, text: str, options: dict[int, str], *, source: str = "",
           tunable: bool = False) -> Any:
    """An integer selector; ``options`` maps each allowed value to its meaning; ``tunable`` as
    :func:`si`."""
    return dataclasses.field(default=int(default), metadata={
        "unit": "", "description": text, "source": source, "kind": "int",
        "options": dict(options), "tunable": tunable})


def fields_of(cls_or_obj: Any) -> list[dataclasses.Field]:
    """The dataclass fields of a parameter class, in declaration order."""
    return list(dataclasses.fields(cls_or_obj))


def is_tunable(f: dataclasses.Field) -> bool:
    """Whether a parameter field was declared ``tunable`` (may change during a run)."""
    return bool(f.metadata.get("tunable", False))


def check_params(params: Any, owner: str = "") -> None:
    """Raise :class:`ParameterError` for a non-finite, non-positive or unknown value.

    ``owner`` (an FMU or instance name) prefixes the message.
    """
    prefix = f"{owner}: " if owner else ""
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        kind = f.metadata.get("kind", "real")
        if kind == "real":
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ParameterError(f"{prefix}parameter {f.name} = {value!r} is not a finite "
                                     "number")
            if f.metadata.get("positive") and not value > 0:
                raise ParameterError(f"{prefix}parameter {f.name} = {value!r} must be > 0")
            if f.metadata.get("nonnegative") and not value >= 0:
                raise ParameterError(f"{prefix}parameter {f.name} = {value!r} must be >= 0")
        elif kind == "int":
            options = f.metadata.get("options") or {}
            if options and int(value) not in options:
                allowed = ", ".join(f"{k} ({v})" for k, v in options.items())
                raise ParameterError(
                    f"{prefix}parameter {f.name} = {value!r} is not one of {allowed}")
