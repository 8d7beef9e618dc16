"""The MATLAB 5.0 MAT-file encoder (the documented level-5 format, little-endian, uncompressed).

Elements are ``(type, byte count, payload padded to 8 bytes)``; a variable is an ``miMATRIX``
element holding its array flags, dimensions, name and data. :func:`char_array` and
:func:`struct_array` encode whole variables, :func:`matrix_head` and :func:`double_head` the
heads that a streaming writer (:mod:`.mat`) follows with its data, and :func:`mat_layout`
maps result columns to MATLAB struct fields.
"""

from __future__ import annotations

import re
import struct
from typing import Sequence

__all__ = ["mat_layout", "element", "field_name_length", "matrix_head", "matrix", "char_array",
           "struct_array", "double_head", "MAT_NAME_MAX", "MAT_RESERVED", "U32_MAX"]

MI_INT8, MI_INT32, MI_UINT32, MI_DOUBLE, MI_MATRIX, MI_UTF8 = 1, 5, 6, 9, 14, 16
MX_CELL, MX_STRUCT, MX_CHAR, MX_DOUBLE = 1, 2, 4, 6
#: MATLAB's longest variable or field name (namelengthmax)
MAT_NAME_MAX = 63
MAT_RESERVED = ("time", "units", "status", "metadata")
U32_MAX = 0xFFFFFFFF


def _pad(n: int) -> int:
    return -n % 8


def element(kind: int, payload: bytes) -> bytes:
    return struct.pack("<II", kind, len(payload)) + payload + b"\0" * _pad(len(payload))


def field_name_length(width: int) -> bytes:
    """A struct's field-name length in the small data element format (as MATLAB writes it)."""
    return struct.pack("<HHi", MI_INT32, 4, width)


def matrix_head(cls: int, dims: Sequence[int], name: str = "") -> bytes:
    flags = element(MI_UINT32, struct.pack("<II", cls, 0))
    return flags + element(MI_INT32, struct.pack(f"<{len(dims)}i", *dims)) + \
        element(MI_INT8, name.encode("ascii"))


def matrix(body: bytes) -> bytes:
    if len(body) > U32_MAX:
        raise ValueError("a MAT-file variable larger than 4 GiB cannot be written; use .parquet")
    return struct.pack("<II", MI_MATRIX, len(body)) + body


def char_array(text: str, name: str = "") -> bytes:
    """A 1 x n char array, stored as UTF-8 (miUTF8, as MATLAB 7 writes text)."""
    data = text.encode("utf-8")
    dims = (1, len(text)) if text else (0, 0)
    return matrix(matrix_head(MX_CHAR, dims, name) + element(MI_UTF8, data))


def struct_array(fields: Sequence[tuple[str, bytes]], name: str = "") -> bytes:
    """A 1 x 1 struct whose field values are complete (unnamed) matrix elements."""
    width = max((len(f) for f, _ in fields), default=0) + 1
    names = b"".join(f.encode("ascii").ljust(width, b"\0") for f, _ in fields)
    body = matrix_head(MX_STRUCT, (1, 1), name) + \
        field_name_length(width) + element(MI_INT8, names)
    return matrix(body + b"".join(v for _, v in fields))


def double_head(n: int, name: str = "") -> tuple[bytes, int]:
    """Header of an n x 1 double column (the 8n data bytes follow) and the element's size."""
    body_head = matrix_head(MX_DOUBLE, (n, 1), name) + struct.pack("<II", MI_DOUBLE, 8 * n)
    size = len(body_head) + 8 * n
    if size > U32_MAX:
        raise ValueError("a MAT-file column larger than 4 GiB cannot be written; use .parquet")
    return struct.pack("<II", MI_MATRIX, size) + body_head, 8 + size


def _identifier(name: str, taken: set[str]) -> str:
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not ident or not ident[0].isalpha():
        ident = "x" + ident
    ident = ident[:MAT_NAME_MAX]
    base, k = ident, 1
    while ident in taken:
        k += 1
        tail = f"_{k}"
        ident = base[:MAT_NAME_MAX - len(tail)] + tail
    taken.add(ident)
    return ident


def mat_layout(names: Sequence[str]) -> dict[str, tuple[str, str]]:
    """``column -> (struct, field)`` of the MAT file (``time`` -> ``("time", "")``)."""
    top: set[str] = set(MAT_RESERVED)
    structs: dict[str, str] = {}
    fields: dict[str, set[str]] = {}
    out: dict[str, tuple[str, str]] = {}
    for n in names:
        if n == "time":
            out[n] = ("time", "")
            continue
        inst, dot, var = n.partition(".")
        if not dot:
            inst, var = "signals", n
        if inst not in structs:
            structs[inst] = _identifier(inst, top)
            fields[inst] = set()
        out[n] = (structs[inst], _identifier(var, fields[inst]))
    return out
