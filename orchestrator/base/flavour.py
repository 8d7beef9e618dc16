"""Which implementation runs the components of a system: one word, used by
``simulate(flavour=...)``, the assembly, the sweep spec, the results' metadata and the command
line (``--in-process``, ``--native``, ``--compiled``; none: ``pythonfmu``).

=============  ==================================================================  ==========
flavour        what runs each component                                            FMI layer
=============  ==================================================================  ==========
pythonfmu      the pythonfmu FMUs of ``quadsim build`` (``./fmus``), through fmpy  yes
native         the C twins built as FMI 2.0 FMUs (``./fmus/native``), through fmpy yes
               (with ``fmi_version=3``: as FMI 3.0 FMUs, ``./fmus/native3``)
in-process     the same pythonfmu adapter classes, called in this process          no
compiled       the C twins linked into this process                                no
=============  ==================================================================  ==========
"""

from __future__ import annotations

import enum
from typing import Any

from quadsim.orchestrator.base.errors import ScenarioError

__all__ = ["Flavour", "resolve_flavour"]

#: older spellings still accepted by :meth:`Flavour.parse` (sweep spec files: ``path = "fmi"``)
ALIASES = {"fmi": "pythonfmu"}


class Flavour(str, enum.Enum):
    """What runs the components (the value is the word used in files and messages)."""

    PYTHONFMU = "pythonfmu"
    NATIVE = "native"
    IN_PROCESS = "in-process"
    COMPILED = "compiled"

    def __str__(self) -> str:
        return self.value

    @property
    def uses_fmus(self) -> bool:
        """Components are FMU files loaded through fmpy (pythonfmu, native)."""
        return self in (Flavour.PYTHONFMU, Flavour.NATIVE)

    @classmethod
    def parse(cls, value: Any, what: str = "flavour") -> Flavour:
        """The flavour named ``value`` (a :class:`Flavour`, one of the value strings, or an
        alias of :data:`ALIASES`); anything else is a one-line :class:`ScenarioError` listing
        the values."""
        if isinstance(value, cls):
            return value
        if isinstance(value, str):
            word = ALIASES.get(value.strip().lower(), value.strip().lower())
            for member in cls:
                if member.value == word:
                    return member
        raise ScenarioError(f"unknown {what} {value!r}; one of "
                            f"{', '.join(m.value for m in cls)}")


def resolve_flavour(flavour: Any = None, *, in_process: bool = False, native: bool = False,
                    compiled: bool = False) -> Flavour:
    """The flavour of a call that may use the older keyword booleans (``in_process=True``,
    ``native=True``, ``compiled=True``) instead of ``flavour=``: at most one way of saying it
    (two booleans, or a boolean and a different ``flavour``, are refused); none: pythonfmu."""
    flags = [f for f, on in ((Flavour.IN_PROCESS, in_process), (Flavour.NATIVE, native),
                             (Flavour.COMPILED, compiled)) if on]
    if len(flags) > 1:
        raise ScenarioError("choose one of in-process, native and compiled")
    chosen = Flavour.parse(flavour) if flavour is not None else None
    if flags:
        if chosen is not None and chosen is not flags[0]:
            raise ScenarioError(f"flavour={chosen.value!r} contradicts "
                                f"{flags[0].name.lower()}=True: give one of them")
        return flags[0]
    return chosen if chosen is not None else Flavour.PYTHONFMU
