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
           "range_text", "ParameterError"]


class ParameterError(ValueError):
    """A parameter value is impossible (for instance a non-positive mass).

    The message names the parameter and the value, so that an FMU can report it verbatim.
    """


def si(default: float, unit: str, text: str, *, positive: bool = False,
       nonnegative: bool = False, min: float | None = None, max: float | None = None,
       source: str = "", tunable: bool = False) -> Any:
    """A real-valued field with its unit, description and constraints.

    Parameters
    ----------
    default : float
        default value, in ``unit``
    unit : str
        unit string (FMI convention, e.g. ``"kg.m2"``); ``"1"`` for dimensionless
    text : str
        one-line description, in plain words (it is the FMU variable's description)
    positive, nonnegative : bool
        constraint checked by :func:`check_params`
    min, max : float, optional
        the range in which the model is physically and numerically meaningful, in ``unit``
        (inclusive); checked by :func:`check_params` and declared as the FMU variable's
        ``min``/``max``. The default must lie inside it.
    source : str
        where the value comes from (a thesis section, table, script or Simulink model), for
        the developers; not shown to users
    tunable : bool
        the value may change during a run (a fault or a wind that a run switches mid-flight):
        FMI variability ``tunable`` instead of ``fixed``
    """
    default = float(default)
    if (min is not None and default < min) or (max is not None and default > max):
        raise ValueError(f"default {default!r} outside [{min}, {max}] ({text})")
    return dataclasses.field(default=default, metadata={
        "unit": unit, "description": text, "positive": positive,
        "nonnegative": nonnegative, "min": None if min is None else float(min),
        "max": None if max is None else float(max), "source": source, "kind": "real",
        "tunable": tunable})


def switch(default: bool, text: str, *, source: str = "", tunable: bool = False) -> Any:
    """A boolean switch (a quirk of the thesis model that can be corrected, or an on/off
    feature); ``tunable`` as :func:`si`."""
    return dataclasses.field(default=bool(default), metadata={
        "unit": "", "description": text, "source": source, "kind": "bool", "tunable": tunable})


def choice(default: int, text: str, options: dict[int, str], *, source: str = "",
           labels: dict[int, str] | None = None, min: int | None = None,
           max: int | None = None, tunable: bool = False) -> Any:
    """An integer selector; ``options`` maps each allowed value to its meaning (an empty
    ``options``: any integer in [``min``, ``max``]). ``labels`` gives each option a short
    identifier (the FMU's Enumeration item names; default: made from the meaning);
    ``tunable`` as :func:`si`."""
    return dataclasses.field(default=int(default), metadata={
        "unit": "", "description": text, "source": source, "kind": "int",
        "options": dict(options), "labels": dict(labels or {}), "min": min, "max": max,
        "tunable": tunable})


def fields_of(cls_or_obj: Any) -> list[dataclasses.Field]:
    """The dataclass fields of a parameter class, in declaration order."""
    return list(dataclasses.fields(cls_or_obj))


def is_tunable(f: dataclasses.Field) -> bool:
    """Whether a parameter field was declared ``tunable`` (may change during a run)."""
    return bool(f.metadata.get("tunable", False))


def check_params(params: Any, owner: str = "") -> None:
    """Raise :class:`ParameterError` for a non-finite, non-positive, out-of-range or unknown
    value.

    ``owner`` (an FMU or instance name) prefixes the message, which names the parameter, the
    value, the unit and the allowed range.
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
            _check_range(prefix, f, value)
        elif kind == "int":
            options = f.metadata.get("options") or {}
            if options and int(value) not in options:
                allowed = ", ".join(f"{k} ({v})" for k, v in options.items())
                raise ParameterError(
                    f"{prefix}parameter {f.name} = {value!r} is not one of {allowed}")
            _check_range(prefix, f, value)


def range_text(f: dataclasses.Field) -> str | None:
    """What follows ``parameter <name> = <value>`` when a value lies outside the field's
    [min, max] (its unit, then why and the range), or None if the field has no range.

    One text for every copy of the check: :func:`check_params` here, and the native FMUs'
    wrapper, whose tables are generated from this metadata (``quadsim.fmus.native``)."""
    lo, hi = f.metadata.get("min"), f.metadata.get("max")
    if lo is None and hi is None:
        return None
    unit = (f.metadata.get("unit") or "1") if f.metadata.get("kind", "real") == "real" else ""
    u = f" {unit}" if unit and unit != "1" else ""
    bound = (f">= {lo!r}{u}" if hi is None else f"<= {hi!r}{u}" if lo is None
             else f"in [{lo!r}, {hi!r}]{u}")
    return (f"{u} is out of range: it must be {bound}, the range in which the model is "
            "physically meaningful")


def _check_range(prefix: str, f: dataclasses.Field, value: float) -> None:
    """:class:`ParameterError` if ``value`` lies outside the field's [min, max]."""
    lo, hi = f.metadata.get("min"), f.metadata.get("max")
    if (lo is None or value >= lo) and (hi is None or value <= hi):
        return
    raise ParameterError(f"{prefix}parameter {f.name} = {value!r}{range_text(f)}")
