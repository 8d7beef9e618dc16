"""The one model of an FMU variable, and its one reader from a ``modelDescription.xml``.

:class:`Variable` is what the project knows of a ``<ScalarVariable>`` of an FMI 2.0 model
description: the adapters' descriptions (:mod:`.adapters`), the SSP checks and unit
conversion (:mod:`quadsim.orchestrator.ssp`), the native headers (:mod:`.native`) and the
compiled twins all read variables as this class. :func:`read_variables` reads every
``<ScalarVariable>`` of a model description tree (:mod:`xml.etree.ElementTree` or lxml);
:func:`from_fmpy` converts a variable that fmpy has read already (an FMU file run through
fmpy); :func:`by_value_reference` gives the
value-reference table the code generator and the compiled slaves index.

Attribute values follow FMI 2.0 (section 2.2.7; FMI 3.0 likewise, section 2.4.7): a variable's type element may override its
declared type's ``unit``, ``displayUnit``, ``min`` and ``max``; an absent ``causality`` is
``local``; an absent ``variability`` stays None (the standard's default is ``continuous``).
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from typing import Any, Iterable, Mapping
from xml.etree.ElementTree import fromstring

__all__ = ["Variable", "EnumerationItem", "read_variables", "read_model_identity",
           "read_fmu_variables", "from_fmpy", "by_value_reference", "start_number",
           "fmi_version_of", "TYPE_NAMES", "TYPE_NAMES3", "INITIAL_DEFAULTS"]

#: the type elements of an FMI 2.0 ``<ScalarVariable>``
TYPE_NAMES = ("Real", "Integer", "Boolean", "String", "Enumeration")
#: the variable elements of an FMI 3.0 ``<ModelVariables>`` (section 2.4.7 of FMI 3.0; Binary
#: and Clock are not read: a model with them is refused by name)
TYPE_NAMES3 = ("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
               "Int64", "UInt64", "Boolean", "String", "Enumeration")
#: FMI 2.0's default ``initial`` by variability and causality (section 2.2.7, table of the
#: combinations; a pair missing here has no ``initial``)
INITIAL_DEFAULTS = {
    "constant": {"output": "exact", "local": "exact"},
    "fixed": {"parameter": "exact", "calculatedParameter": "calculated", "local": "calculated"},
    "tunable": {"parameter": "exact", "calculatedParameter": "calculated",
                "local": "calculated"},
    "discrete": {"input": "exact", "output": "calculated", "local": "calculated"},
    "continuous": {"input": "exact", "output": "calculated", "local": "calculated"},
}


@dataclass(frozen=True)
class EnumerationItem:
    """One ``<Item>`` of an enumeration type: name, integer value, description."""

    name: str
    value: int
    description: str = ""


@dataclass(frozen=True)
class Variable:
    """One FMU variable (a ``<ScalarVariable>`` of an FMI 2.0 model description).

    The first five fields are the ones the SSP checks need, so a test may write
    ``Variable("z_const", "parameter", "Real", "m")``.

    Attributes
    ----------
    name : str
    causality : str
        ``parameter``, ``calculatedParameter``, ``input``, ``output``, ``local``,
        ``independent`` (``local`` when absent)
    type : str
        ``Real``, ``Integer``, ``Boolean``, ``String`` or ``Enumeration``
    unit : str or None
        the type element's ``unit``, else its declared type's
    variability : str or None
        as written (None when absent: the standard's default is ``continuous``)
    vr : int or None
        value reference
    start : str or None
        the ``start`` attribute as written (:func:`start_number` gives it as a float)
    description : str
        the variable's ``description`` ("" when absent)
    declared_type : str or None
        the ``declaredType`` attribute (a ``<SimpleType>`` name)
    initial : str or None
        ``exact``, ``approx`` or ``calculated``: as written, else FMI 2.0's default for the
        variability and causality (None where the standard gives none)
    display_unit : str or None
        the type element's ``displayUnit``, else its declared type's
    min, max : float or None
        bounds of a Real, Integer or Enumeration (the type element's, else its declared type's)
    items : tuple of EnumerationItem
        the items of an Enumeration's declared type (empty for other types)
    fmi_version : str
        ``2.0`` or ``3.0``: the standard of the model description (FMI 3.0 variables have the
        types of :data:`TYPE_NAMES3`)
    """

    name: str
    causality: str
    type: str
    unit: str | None = None
    variability: str | None = None
    vr: int | None = None
    start: str | None = None
    description: str = ""
    declared_type: str | None = None
    initial: str | None = None
    display_unit: str | None = None
    min: float | None = None
    max: float | None = None
    items: tuple[EnumerationItem, ...] = ()
    fmi_version: str = "2.0"

    @property
    def value_reference(self) -> int | None:
        """The value reference (FMI's name for :attr:`vr`)."""
        return self.vr


def _float(text: str | None) -> float | None:
    return None if text is None else float(text)


def _elements(parent: Any) -> list[Any]:
    """The element children of ``parent`` (lxml also yields comments)."""
    return [c for c in parent if isinstance(c.tag, str)]


def _simple_types(root: Any) -> dict[str, tuple[Any, tuple[EnumerationItem, ...]]]:
    """``<SimpleType>`` name -> (its type element, its enumeration items)."""
    out: dict[str, tuple[Any, tuple[EnumerationItem, ...]]] = {}
    for simple in root.iter("SimpleType"):
        kids = _elements(simple)
        kind = kids[0] if kids else None
        items: tuple[EnumerationItem, ...] = ()
        if kind is not None and kind.tag == "Enumeration":
            items = tuple(EnumerationItem(i.get("name"), int(i.get("value")),
                                          i.get("description") or "")
                          for i in kind.iter("Item"))
        out[simple.get("name")] = (kind, items)
    return out


def _variable(sv: Any, declared: Mapping[str, tuple[Any, tuple[EnumerationItem, ...]]]
              ) -> Variable:
    typ = _elements(sv)[0]
    dt = typ.get("declaredType")
    base, items = declared.get(dt, (None, ()))

    def attr(name: str) -> str | None:
        return typ.get(name) or (base.get(name) if base is not None else None)

    vr = sv.get("valueReference")
    causality = sv.get("causality", "local")
    initial = sv.get("initial") or INITIAL_DEFAULTS.get(
        sv.get("variability") or "continuous", {}).get(causality)
    return Variable(
        name=sv.get("name"), causality=causality, type=typ.tag,
        unit=attr("unit"), variability=sv.get("variability"),
        vr=None if vr is None else int(vr), start=typ.get("start"),
        description=sv.get("description") or "", declared_type=dt,
        initial=initial, display_unit=attr("displayUnit"),
        min=_float(attr("min")), max=_float(attr("max")), items=items)


def fmi_version_of(root: Any) -> str:
    """``2.0`` or ``3.0``: the major version of a model description's ``fmiVersion``
    (``3.0``, ``3.0.1``, ... are FMI 3.0)."""
    return "3.0" if str(root.get("fmiVersion") or "2.0").startswith("3") else "2.0"


def read_variables(root: Any) -> tuple[Variable, ...]:
    """Every variable of a model description tree, in document order: the
    ``<ScalarVariable>`` elements of FMI 2.0, the typed elements of FMI 3.0's
    ``<ModelVariables>`` (:func:`read_variables3`).

    Parameters
    ----------
    root : Element
        the ``<fmiModelDescription>`` element (:mod:`xml.etree.ElementTree` or lxml)
    """
    if fmi_version_of(root) == "3.0":
        return read_variables3(root)
    declared = _simple_types(root)
    return tuple(_variable(sv, declared) for sv in root.iter("ScalarVariable"))


def _type_definitions3(root: Any) -> dict[str, tuple[Any, tuple[EnumerationItem, ...]]]:
    """FMI 3.0 ``<TypeDefinitions>``: type name -> (its element, its enumeration items)."""
    out: dict[str, tuple[Any, tuple[EnumerationItem, ...]]] = {}
    for defs in root.iter("TypeDefinitions"):
        for el in _elements(defs):
            items = tuple(EnumerationItem(i.get("name"), int(i.get("value")),
                                          i.get("description") or "")
                          for i in el.iter("Item")) if el.tag == "EnumerationType" else ()
            out[el.get("name")] = (el, items)
    return out


def array_problem(names: Iterable[str], where: str = "") -> str:
    """The message refusing FMI 3.0 array variables ``names``."""
    listed = ", ".join(f"'{n}'" for n in names)
    return (f"{where + ': ' if where else ''}array variable(s) {listed} (a <Dimension>): "
            f"only scalar FMI 3.0 variables are supported")


def read_variables3(root: Any) -> tuple[Variable, ...]:
    """Every variable of an FMI 3.0 ``<ModelVariables>``: Float64/Float32, the integer
    types, Boolean, String and Enumeration, with the type definition's ``unit``,
    ``displayUnit``, ``min`` and ``max`` where the variable gives none (FMI 3.0 section
    2.4.7). An array variable (a ``<Dimension>`` child) or another type (Binary, Clock) is a
    ValueError naming the variables."""
    declared = _type_definitions3(root)
    out: list[Variable] = []
    arrays: list[str] = []
    unknown: list[str] = []
    for mv in root.iter("ModelVariables"):
        for el in _elements(mv):
            if any(c.tag == "Dimension" for c in _elements(el)):
                arrays.append(el.get("name"))
            elif el.tag not in TYPE_NAMES3:
                unknown.append(f"'{el.get('name')}' ({el.tag})")
            else:
                out.append(_variable3(el, declared))
    if arrays:
        raise ValueError(array_problem(arrays, root.get("modelName") or ""))
    if unknown:
        raise ValueError(f"{root.get('modelName') or ''}: variable(s) of a type not "
                         f"supported: {', '.join(unknown)}")
    return tuple(out)


def _variable3(el: Any, declared: Mapping[str, tuple[Any, tuple[EnumerationItem, ...]]]
               ) -> Variable:
    dt = el.get("declaredType")
    base, items = declared.get(dt, (None, ()))

    def attr(name: str) -> str | None:
        return el.get(name) or (base.get(name) if base is not None else None)

    vr = el.get("valueReference")
    causality = el.get("causality", "local")
    variability = el.get("variability")
    start = el.get("start")
    if start is None and el.tag == "String":  # FMI 3.0: <String><Start value="..."/>
        start = next((c.get("value") for c in _elements(el) if c.tag == "Start"), None)
    initial = el.get("initial") or INITIAL_DEFAULTS.get(
        variability or ("continuous" if el.tag.startswith("Float") else "discrete"),
        {}).get(causality)
    return Variable(
        name=el.get("name"), causality=causality, type=el.tag, unit=attr("unit"),
        variability=variability, vr=None if vr is None else int(vr), start=start,
        description=el.get("description") or "", declared_type=dt, initial=initial,
        display_unit=attr("displayUnit"), min=_float(attr("min")), max=_float(attr("max")),
        items=items, fmi_version="3.0")


def read_model_identity(root: Any) -> tuple[str | None, str | None]:
    """``(modelName, guid)`` of a model description tree."""
    return root.get("modelName"), root.get("guid")


def read_fmu_variables(path: Any) -> tuple[Variable, ...]:
    """:func:`read_variables` of the ``modelDescription.xml`` in an FMU file."""
    with zipfile.ZipFile(path) as z:
        return read_variables(fromstring(z.read("modelDescription.xml")))


def from_fmpy(v: Any, fmi_version: str = "2.0") -> Variable:
    """A :class:`Variable` from a variable fmpy read (``fmpy.model_description``): unit,
    display unit, min and max from its declared type when the variable gives none, as
    :func:`read_variables` does. fmpy fills an absent ``variability`` with ``continuous``
    (the standard's default), which :func:`read_variables` leaves None. ``fmi_version``: the
    model description's (``fmiVersion`` of fmpy's ``ModelDescription``); an FMI 3.0 array
    variable is a ValueError naming it."""
    if getattr(v, "dimensions", None):
        raise ValueError(array_problem([v.name]))
    dt = getattr(v, "declaredType", None)

    def attr(name: str) -> Any:
        value = getattr(v, name, None)
        return value if value is not None or dt is None else getattr(dt, name, None)

    items = tuple(EnumerationItem(i.name, int(i.value), i.description or "")
                  for i in (getattr(dt, "items", None) or ()))
    start = getattr(v, "start", None)
    return Variable(
        name=v.name, causality=v.causality, type=v.type, unit=attr("unit"),
        variability=v.variability, vr=getattr(v, "valueReference", None),
        start=None if start is None else str(start),
        description=getattr(v, "description", None) or "",
        declared_type=getattr(dt, "name", None), initial=getattr(v, "initial", None),
        display_unit=attr("displayUnit"), min=_float(attr("min")), max=_float(attr("max")),
        items=items, fmi_version="3.0" if v.type in TYPE_NAMES3[:10] else fmi_version)


def start_number(v: Variable) -> float:
    """The start value as a float: NaN when there is none or for a String, 1.0/0.0 for a
    Boolean (``true``/``1`` is true)."""
    if v.start is None or v.type == "String":
        return math.nan
    if v.type == "Boolean":
        return 1.0 if v.start in ("true", "1") else 0.0
    return float(v.start)


def by_value_reference(variables: Iterable[Variable], fmu: str = "") -> tuple[Variable, ...]:
    """``variables`` sorted by value reference; raises ValueError unless the value references
    are ``0..n-1`` (what the C twins' arrays index)."""
    out = sorted(variables, key=lambda v: v.vr)
    if [v.vr for v in out] != list(range(len(out))):
        raise ValueError(f"{fmu}: value references are not 0..{len(out) - 1}")
    return tuple(out)
