"""Parameter values written in a unit, converted to their FMU variable's unit.

An ``ssv:Real`` may carry a ``unit``; before a run the value becomes the FMU variable's unit
through the FMI 2.0 base units (:mod:`quadsim.fmus._units`, the project's one unit table).
"""

from __future__ import annotations

import logging
from typing import Any, Mapping

from quadsim.fmus._units import UnitSyntaxError, base_unit
from quadsim.fmus.variables import Variable
from quadsim.orchestrator.base.errors import SspError

__all__ = ["convert_units"]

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
