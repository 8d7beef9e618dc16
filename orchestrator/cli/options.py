"""What every command shares: exit statuses, the usage error, the one ``--set`` parser."""

from __future__ import annotations

import argparse
import math
import re
from typing import Any, Sequence

from quadsim.orchestrator.base.errors import UsageError

__all__ = ["Parser", "parse_at", "EXIT_OK", "EXIT_FAILURE", "EXIT_USAGE", "EXIT_SIGINT", "EXIT_SIGTERM",
           "MAX_EXIT_STATUS", "UsageError", "parse_value", "parse_set"]

EXIT_OK = 0
"""success"""
EXIT_FAILURE = 1
"""a run, a check or a file failed (the message names what)"""
EXIT_USAGE = 2
"""a malformed command line, or nothing to do"""
EXIT_SIGINT = 130
"""interrupted (Ctrl-C, SIGINT)"""
EXIT_SIGTERM = 143
"""terminated (SIGTERM)"""
MAX_EXIT_STATUS = 255
"""``quadsim validate`` exits with the number of problems, capped here"""


def parse_value(text: str) -> bool | int | float:
    """``true``/``false`` -> bool, an integer literal -> int, else a finite float."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(low)
    except ValueError:
        pass
    value = float(low)  # ValueError for junk
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not finite")
    return value


def parse_set(items: Sequence[str] | None) -> dict[str, Any]:
    """``["plant.Ixx=0.01", ...]`` -> ``{"plant.Ixx": 0.01}``.

    Raises
    ------
    UsageError
        an item without ``=``, a name that is not ``instance.variable``, or a bad value
    """
    out: dict[str, Any] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        name = name.strip()
        inst, dot, var = name.partition(".")
        if not sep or not dot or not inst or not var or not value.strip():
            raise UsageError(f"--set {item!r}: expected INSTANCE.VARIABLE=VALUE "
                             "(e.g. plant.Ixx=0.0075)")
        try:
            out[name] = parse_value(value)
        except ValueError as exc:
            raise UsageError(f"--set {item!r}: {value.strip()!r} is not a number or "
                             f"true/false ({exc})") from exc
    return out


def parse_at(items: Sequence[str] | None) -> list[tuple[float, str, Any]]:
    """``["60:motor1.health=0", ...]`` -> ``[(60.0, "motor1.health", 0), ...]``.

    Raises
    ------
    UsageError
        an item that is not ``TIME:INSTANCE.VARIABLE=VALUE`` with a finite time
    """
    out: list[tuple[float, str, Any]] = []
    for item in items or ():
        when, sep, rest = item.partition(":")
        if not sep:
            raise UsageError(f"--at {item!r}: expected TIME:INSTANCE.VARIABLE=VALUE "
                             "(e.g. 60:motor1.health=0)")
        try:
            t = float(when)
        except ValueError:
            raise UsageError(f"--at {item!r}: {when!r} is not a time in seconds") from None
        if not math.isfinite(t):
            raise UsageError(f"--at {item!r}: the time must be finite")
        try:
            (name, value), = parse_set([rest]).items()
        except UsageError as exc:
            raise UsageError(str(exc).replace("--set", "--at", 1)) from None
        out.append((t, name, value))
    return out


class Parser(argparse.ArgumentParser):
    """argparse's parser, except that an argument starting with ``-`` and a digit (``-1e-3``,
    ``-.5``, ``-1:motor1.health=0``) is a value, not an unknown option: ``--step-size -1e-3``
    then reaches the option's own check and its message, as ``--step-size=-1e-3`` does.
    (argparse takes only ``-1`` and ``-1.5`` so; no quadsim option is spelled ``-<digit>``.)
    The subcommands' parsers are of this class too (``add_subparsers`` uses the parent's)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")
