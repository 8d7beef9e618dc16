"""Parameter values checked against their FMU variable: type, then unit.

:func:`check_types` refuses a value whose type the variable cannot take (a ``String`` for a
``Real``, as a connection between them is refused). An ``ssv:Real`` may carry a ``unit``;
before a run the value becomes the FMU variable's unit through the FMI 2.0 base units
(:mod:`quadsim.fmus._units`, the project's one unit table): :func:`convert_units`.
"""

from __future__ import annotations

import logging
from typing import Any, Mapping

from quadsim.fmus._units import UnitSyntaxError, base_unit
from quadsim.fmus.variables import Variable
from quadsim.orchestrator.base.errors import SspError
from quadsim.orchestrator.ssp.check import ssp_type

__all__ = ["convert_units", "check_types", "value_type"]

#: the SSP value type of a Python value (a parameter set's ``ssv:Real``, ``ssv:Integer``,
#: ``ssv:Boolean``, ``ssv:String`` are read as float, int, bool, str)
_VALUE_TYPES = ((bool, "Boolean"), (int, "Integer"), (float, "Real"), (str, "String"))
#: variable type (SSP 1.0, :func:`quadsim.orchestrator.ssp.check.ssp_type`) -> the value types
#: it takes without loss: an Integer is a Real; an integral Real an Integer; 0 and 1 Booleans
_ACCEPTS = {"Real": {"Real", "Integer"}, "Integer": {"Integer", "integral Real"},
            "Enumeration": {"Integer", "integral Real"}, "Boolean": {"Boolean", "0 or 1"},
            "String": {"String"}}


def value_type(value: Any) -> str:
    """``Real``, ``Integer``, ``Boolean`` or ``String`` (the SSP type of a Python or numpy
    value), else the Python type's name."""
    kind = getattr(getattr(value, "dtype", None), "kind", None)  # a numpy scalar
    if kind is not None and getattr(value, "ndim", 1) == 0:
        return {"b": "Boolean", "i": "Integer", "u": "Integer", "f": "Real",
                "U": "String"}.get(kind, type(value).__name__)
    return next((name for kind, name in _VALUE_TYPES if isinstance(value, kind)),
                type(value).__name__)


def _fits(value: Any, var_type: str) -> bool:
    kind = value_type(value)
    accepts = _ACCEPTS.get(var_type)
    if accepts is None:  # a type this project does not exchange: the FMU decides
        return True
    if kind in accepts:
        return True
    if kind == "Real" and "integral Real" in accepts:
        return float(value).is_integer()
    if kind == "Integer" and "0 or 1" in accepts:
        return value in (0, 1)
    return False


def check_types(values: Mapping[str, Any], variables: Mapping[str, Mapping[str, Variable]],
                origins: Mapping[str, str], where: str) -> None:
    """Refuse a value of a type its variable cannot take, before anything runs.

    Parameters
    ----------
    values : mapping
        ``"instance.variable"`` -> value (names already checked)
    variables : mapping
        instance -> {variable name: :class:`Variable`}
    origins : mapping
        ``"instance.variable"`` -> the file or option that wrote the value (default ``where``)
    where : str
        the run (system file and scenario)

    Raises
    ------
    SspError
        ``<file>: Parameter 'plant.m': value 'abc' is a String, the variable is a Real``
    """
    for key, value in values.items():
        inst, _, name = key.partition(".")
        var = variables.get(inst, {}).get(name)
        if var is None:
            continue
        wanted = ssp_type(var.type) or "Real"
        if not _fits(value, wanted):
            raise SspError(f"{origins.get(key, where)}: Parameter '{key}': value {value!r} is "
                           f"{_article(value_type(value))} {value_type(value)}, the variable "
                           f"is {_article(wanted)} {wanted}"
                           f"{'' if var.type == wanted else f' ({var.type})'}; types must match, "
                           "as along a connection")


def _article(word: str) -> str:
    return "an" if word[:1].lower() in "aeiou" else "a"

logger = logging.getLogger(__name__)


def convert_units(values: Mapping[str, Any], units: Mapping[str, tuple[str, str]],
                  variables: Mapping[str, Mapping[str, Variable]]) -> dict[str, Any]:
    """``values`` with every value written in a unit converted to its FMU variable's unit.

    The conversion goes through the FMI 2.0 base units (:func:`quadsim.fmus._units.base_unit`,
    the project's one unit table): ``v_var = v * factor(unit) / factor(var unit)`` when both
    have the same base-unit exponents (``deg`` -> ``rad``, ``g`` -> ``kg``, ``mA`` -> ``A``,
    ``kgf`` -> ``N``). A variable that declares no unit takes the value as written.

    Parameters
    ----------
    values : mapping
        ``"instance.variable"`` -> value
    units : mapping
        ``"instance.variable"`` -> (unit, file that wrote it), for the values with a unit
    variables : mapping
        instance -> {variable name: :class:`Variable`}

    Raises
    ------
    SspError
        ``<file>: Parameter '<name>': unit '<u>' ...`` for a unit that is unknown or not
        convertible to the variable's (``pilot.z_const`` in ``rad``: the variable is in ``m``)
    """
    out = dict(values)
    for key, (unit, source) in units.items():
        if key not in out:
            continue
        inst, _, name = key.partition(".")
        var = variables.get(inst, {}).get(name)
        if var is None or var.unit is None or var.unit == unit:
            continue
        where = f"{source}: Parameter '{key}': unit '{unit}'"
        try:
            given = base_unit(unit)
        except UnitSyntaxError:
            given = None
        if given is None:
            raise SspError(f"{where} is unknown (the variable's unit is '{var.unit}'; known "
                           "symbols: the FMI base units and their multiples in "
                           "quadsim.fmus._units.SYMBOLS)")
        try:
            wanted = base_unit(var.unit)
        except UnitSyntaxError:
            wanted = None
        if wanted is None or wanted.exponents != given.exponents:
            raise SspError(f"{where} is not convertible to the variable's unit "
                           f"'{var.unit}'")
        value = out[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        out[key] = float(value) * given.factor / wanted.factor
        logger.info("%s: %s = %r %s applied as %r %s", source, key, value, unit, out[key],
                    var.unit)
    return out
