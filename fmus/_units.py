"""FMI 2.0 ``<UnitDefinitions>`` from the project's unit strings.

The components declare units as FMI-style strings (``quadsim.components.units.si``): factors joined by
``.``, one ``/`` for the denominator, an integer exponent written right after a symbol or a
parenthesised group (``m/s2``, ``kg.m2``, ``N.m.s/rad``, ``kgf/(rad/s)2``, ``A.h``, ``1``).
This module turns such a string into the exponents of the FMI base units (FMI 2.0 standard,
section 2.2.2, element ``BaseUnit``: kg, m, s, A, K, mol, cd, rad, factor, offset), so that an
importer can check and convert units:

    value_in_SI_base_units = factor * value + offset

Only multiplicative units are handled (``offset`` is always 0). A symbol that is not in
:data:`SYMBOLS` makes :func:`base_unit` return ``None``; the unit is then still declared (its
name is enough for a valid model description) but without a ``BaseUnit``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

__all__ = ["BASE_NAMES", "SYMBOLS", "BaseUnit", "base_unit", "UnitSyntaxError",
           "DISPLAY_UNITS", "display_units"]

BASE_NAMES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
"""The FMI 2.0 BaseUnit exponent attributes, in the standard's order."""

STANDARD_GRAVITY = 9.80665  # m/s2, the kilogram-force definition (CGPM 1901)
SECONDS_PER_HOUR = 3600.0   # s/h

# symbol -> (factor, exponents); exponents in the order of BASE_NAMES
SYMBOLS: dict[str, tuple[float, tuple[int, ...]]] = {
    "1": (1.0, (0, 0, 0, 0, 0, 0, 0, 0)),
    "kg": (1.0, (1, 0, 0, 0, 0, 0, 0, 0)),
    "g": (1e-3, (1, 0, 0, 0, 0, 0, 0, 0)),
    "m": (1.0, (0, 1, 0, 0, 0, 0, 0, 0)),
    "s": (1.0, (0, 0, 1, 0, 0, 0, 0, 0)),
    "ms": (1e-3, (0, 0, 1, 0, 0, 0, 0, 0)),
    "h": (SECONDS_PER_HOUR, (0, 0, 1, 0, 0, 0, 0, 0)),
    "A": (1.0, (0, 0, 0, 1, 0, 0, 0, 0)),
    "mA": (1e-3, (0, 0, 0, 1, 0, 0, 0, 0)),
    "K": (1.0, (0, 0, 0, 0, 1, 0, 0, 0)),
    "mol": (1.0, (0, 0, 0, 0, 0, 1, 0, 0)),
    "cd": (1.0, (0, 0, 0, 0, 0, 0, 1, 0)),
    "rad": (1.0, (0, 0, 0, 0, 0, 0, 0, 1)),
    "deg": (math.pi / 180.0, (0, 0, 0, 0, 0, 0, 0, 1)),
    "Hz": (1.0, (0, 0, -1, 0, 0, 0, 0, 0)),
    "N": (1.0, (1, 1, -2, 0, 0, 0, 0, 0)),
    "kgf": (STANDARD_GRAVITY, (1, 1, -2, 0, 0, 0, 0, 0)),
    "J": (1.0, (1, 2, -2, 0, 0, 0, 0, 0)),
    "W": (1.0, (1, 2, -3, 0, 0, 0, 0, 0)),
    "V": (1.0, (1, 2, -3, -1, 0, 0, 0, 0)),
    "Ohm": (1.0, (1, 2, -3, -2, 0, 0, 0, 0)),
    "H": (1.0, (1, 2, -2, -2, 0, 0, 0, 0)),
    "C": (1.0, (0, 0, 1, 1, 0, 0, 0, 0)),
    "%": (1e-2, (0, 0, 0, 0, 0, 0, 0, 0)),
}


class UnitSyntaxError(ValueError):
    """A unit string that the grammar above cannot read."""


@dataclass(frozen=True)
class BaseUnit:
    """A unit as ``factor`` times a product of base units to integer ``exponents``."""

    factor: float = 1.0
    exponents: tuple[int, ...] = field(default=(0,) * len(BASE_NAMES))

    def __mul__(self, other: "BaseUnit") -> "BaseUnit":
        return BaseUnit(self.factor * other.factor,
                        tuple(a + b for a, b in zip(self.exponents, other.exponents)))

    def __pow__(self, n: int) -> "BaseUnit":
        return BaseUnit(self.factor ** n, tuple(a * n for a in self.exponents))

    def attributes(self) -> dict[str, str]:
        """The XML attributes of ``<BaseUnit>`` (zero exponents and a unit factor omitted)."""
        attrib = {name: str(e) for name, e in zip(BASE_NAMES, self.exponents) if e != 0}
        if self.factor != 1.0:
            attrib["factor"] = repr(self.factor)
        return attrib


_TOKEN = re.compile(r"\s*(\(|\)|/|\.|[A-Za-z%]+|\d+)")


def _tokens(text: str) -> list[str]:
    out: list[str] = []
    pos = 0
    text = text.strip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            raise UnitSyntaxError(f"unit {text!r}: cannot read {text[pos:]!r}")
        out.append(m.group(1))
        pos = m.end()
    return out


class _Parser:
    """Recursive descent over ``expr := term ('/' term)?``, ``term := factor ('.' factor)*``,
    ``factor := (symbol | '1' | '(' expr ')') exponent?``."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.toks = _tokens(text)
        self.i = 0

    def peek(self) -> str | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def take(self) -> str:
        tok = self.peek()
        if tok is None:
            raise UnitSyntaxError(f"unit {self.text!r}: unexpected end")
        self.i += 1
        return tok

    def expr(self) -> BaseUnit | None:
        num = self.term()
        if self.peek() == "/":
            self.take()
            den = self.term()
            if num is None or den is None:
                return None
            return num * den ** -1
        return num

    def term(self) -> BaseUnit | None:
        result = self.factor()
        while self.peek() == ".":
            self.take()
            nxt = self.factor()
            result = None if result is None or nxt is None else result * nxt
        return result

    def factor(self) -> BaseUnit | None:
        tok = self.take()
        if tok == "(":
            value = self.expr()
            if self.take() != ")":
                raise UnitSyntaxError(f"unit {self.text!r}: missing ')'")
        elif tok in SYMBOLS:
            f, e = SYMBOLS[tok]
            value = BaseUnit(f, e)
        elif tok.isalpha() or tok == "%":
            value = None  # unknown symbol: declared without BaseUnit
        else:
            raise UnitSyntaxError(f"unit {self.text!r}: unexpected {tok!r}")
        nxt = self.peek()
        if nxt is not None and nxt.isdigit():
            n = int(self.take())
            value = None if value is None else value ** n
        return value


def base_unit(unit: str) -> BaseUnit | None:
    """The base-unit decomposition of an FMI unit string.

    Parameters
    ----------
    unit : str
        e.g. ``"N.m.s/rad"``, ``"kgf/(rad/s)2"``, ``"A.h"``, ``"1"``

    Returns
    -------
    BaseUnit or None
        None when a symbol is not in :data:`SYMBOLS`

    Raises
    ------
    UnitSyntaxError
        when the string does not follow the grammar
    """
    parser = _Parser(unit)
    value = parser.expr()
    if parser.peek() is not None:
        raise UnitSyntaxError(f"unit {unit!r}: trailing {parser.toks[parser.i:]!r}")
    return value


RAD_TO_DEG = 180.0 / math.pi       # deg per rad
RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)  # rpm per rad/s (one revolution is 2*pi rad, a minute 60 s)

DISPLAY_UNITS: dict[str, tuple[tuple[str, float], ...]] = {
    "rad": (("deg", RAD_TO_DEG),),
    "rad/s": (("rpm", RAD_S_TO_RPM), ("deg/s", RAD_TO_DEG)),
    "rad/s2": (("deg/s2", RAD_TO_DEG),),
    "A.h": (("mA.h", 1e3),),
}
"""Unit -> its ``<DisplayUnit>`` entries (name, factor), FMI 2.0 section 2.2.2: a tool shows
``factor * value`` (offset 0) in the display unit. Angles in degrees, rotor speeds in
revolutions per minute, charges in mA.h (the battery's data-sheet unit)."""


def display_units(unit: str) -> tuple[tuple[str, float], ...]:
    """The display units (name, factor) of ``unit`` (empty when it has none)."""
    return DISPLAY_UNITS.get(unit, ())
