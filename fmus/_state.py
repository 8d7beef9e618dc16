"""The serialized FMU state: a versioned, data-only format (``fmi2SerializeFMUstate``).

A serialized state crosses a trust boundary: an importer may store it in a file and read it back
later, on another machine, or be handed a file someone else wrote. Reading it therefore creates
plain data only (numbers, strings, lists, tuples, dicts, numpy arrays and random generators of
the bit generators numpy ships, and the FMU's own parameter class), never objects of arbitrary
classes and never code: no pickle.

Layout (all integers big-endian)::

    offset  size  content
    0       8     magic  b"QSFMUST\\0"
    8       2     format version (FORMAT_VERSION)
    10      2     length n of the GUID
    12      n     GUID of the FMU's model description (ASCII)
    12+n    8     length m of the payload
    20+n    m     payload: UTF-8 JSON of the tagged values below
    20+n+m  32    SHA-256 of every byte before it

The payload is JSON in which every value is a JSON number, string, boolean, null or array
(a Python list), or an object with exactly one key naming its tag:

=================  ====================================================================
``{"$f": s}``      a non-finite float: ``"nan"``, ``"inf"`` or ``"-inf"``
``{"$t": [...]}``  a tuple
``{"$d": [[k, v], ...]}``  a dict (keys of any encodable, hashable kind, in order)
``{"$np": [dtype, value]}``  a numpy scalar (numeric dtypes only)
``{"$a": [dtype, shape, [values]]}``  a numpy array (numeric dtypes only)
``{"$g": [bit_generator, state]}``  a ``numpy.random.Generator`` (state: its
                   ``bit_generator.state`` dict, integers of any size)
``{"$n": [s0, s1, s2, s3, [normals]]}``  the project's noise generator
                   (:class:`quadsim.components.noise.NoiseGenerator`: its four 64-bit words
                   and the normal deviates it has drawn ahead)
``{"$p": [class name, {field: value}]}``  a parameter set (only the FMU's own class)
``{"$o": type name}``  an omitted value: a cache derived from the parameters (for
                   instance the motor's matrix-exponential tables), rebuilt after a restore
=================  ====================================================================

Floats are written with ``repr`` (shortest round-trip form), so a state read back is bit for bit
the state written. The checksum finds corrupted and truncated data; it is not a signature (anyone
can compute it). What makes a crafted state harmless is the decoder: it builds plain data only,
and the adapter checks the result against the live model (same attributes, same types, same
lengths, valid parameters) before applying any of it.
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
from typing import Any, Callable

import numpy as np

from ..components.noise import NoiseGenerator

__all__ = ["MAGIC", "FORMAT_VERSION", "StateFormatError", "Omitted", "OMITTED", "encode_state",
           "decode_state", "MAX_STATE_BYTES"]

MAGIC = b"QSFMUST\0"
FORMAT_VERSION = 1
MAX_STATE_BYTES = 256 * 1024 * 1024  # a state of these models is a few kB; refuse absurd sizes
MAX_DEPTH = 32  # nesting depth of the payload (the models' states nest 4 levels at most)
_HEAD = struct.Struct(">8sHH")
_LEN = struct.Struct(">Q")
_DIGEST = 32
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")
"""The numpy bit generators a state may contain (numpy's own; looked up by name in
``numpy.random``, nothing else)."""
NUMERIC_KINDS = "biuf"  # numpy dtype kinds allowed in arrays and scalars


class StateFormatError(ValueError):
    """A serialized state that is not one this FMU wrote: the message says what is wrong."""

    def __repr__(self) -> str:  # pythonfmu's C wrapper logs repr(exception)
        return str(self)


class Omitted:
    """Marks a value that was not serialized (a parameter-derived cache)."""

    __slots__ = ("type_name",)

    def __init__(self, type_name: str) -> None:
        self.type_name = type_name

    def __repr__(self) -> str:
        return f"<omitted {self.type_name}>"


OMITTED = Omitted("")


def _encoder(params_type: type | None) -> Callable[[Any], Any]:
    def enc(v: Any) -> Any:
        if v is None or isinstance(v, (bool, str)):
            return v
        if isinstance(v, int) and type(v) is int:
            return v
        if type(v) is float:
            return v if math.isfinite(v) else {"$f": repr(v)}
        if isinstance(v, list) and type(v) is list:
            return [enc(x) for x in v]
        if type(v) is tuple:
            return {"$t": [enc(x) for x in v]}
        if type(v) is dict:
            return {"$d": [[enc(k), enc(x)] for k, x in v.items()]}
        if isinstance(v, np.random.Generator):
            bg = v.bit_generator
            name = type(bg).__name__
            if name not in BIT_GENERATORS:
                return {"$o": f"Generator({name})"}
            return {"$g": [name, enc(bg.state)]}
        if type(v) is NoiseGenerator:
            s0, s1, s2, s3, buf = v.__getstate__()
            return {"$n": [s0, s1, s2, s3, [enc(float(x)) for x in buf]]}
        if isinstance(v, np.ndarray) and v.dtype.kind in NUMERIC_KINDS:
            return {"$a": [v.dtype.str, list(v.shape), [enc(x.item()) for x in v.ravel()]]}
        if isinstance(v, np.generic) and v.dtype.kind in NUMERIC_KINDS:
            return {"$np": [v.dtype.str, enc(v.item())]}
        if params_type is not None and type(v) is params_type:
            import dataclasses

            return {"$p": [params_type.__name__,
                           {f.name: enc(getattr(v, f.name)) for f in dataclasses.fields(v)}]}
        return {"$o": type(v).__name__}
    return enc


def _decoder(params_type: type | None) -> Callable[[Any, int], Any]:
    def dec(v: Any, depth: int) -> Any:
        if depth > MAX_DEPTH:
            raise StateFormatError("the payload nests too deeply")
        if v is None or isinstance(v, (bool, int, float, str)):
            return v
        if isinstance(v, list):
            return [dec(x, depth + 1) for x in v]
        if not isinstance(v, dict) or len(v) != 1:
            raise StateFormatError("the payload has an object without exactly one tag")
        (tag, body), = v.items()
        if tag == "$f":
            if body not in ("nan", "inf", "-inf"):
                raise StateFormatError(f"bad non-finite float {body!r}")
            return float(body)
        if tag == "$t":
            _expect(isinstance(body, list), "a tuple that is not a list")
            return tuple(dec(x, depth + 1) for x in body)
        if tag == "$d":
            _expect(isinstance(body, list) and all(isinstance(p, list) and len(p) == 2
                                                   for p in body), "a malformed dict")
            out = {}
            for k, x in body:
                key = dec(k, depth + 1)
                try:
                    hash(key)
                except TypeError:
                    raise StateFormatError("a dict key that is not hashable") from None
                out[key] = dec(x, depth + 1)
            return out
        if tag == "$np":
            _expect(isinstance(body, list) and len(body) == 2, "a malformed numpy scalar")
            dtype = _dtype(body[0])
            return dtype.type(_number(body[1]))
        if tag == "$a":
            _expect(isinstance(body, list) and len(body) == 3 and isinstance(body[1], list)
                    and isinstance(body[2], list), "a malformed array")
            dtype = _dtype(body[0])
            shape = body[1]
            _expect(all(type(n) is int and 0 <= n for n in shape), "a bad array shape")
            values = [_number(x) for x in body[2]]
            _expect(math.prod(shape) == len(values), "an array whose size does not fit its shape")
            return np.array(values, dtype=dtype).reshape(shape)
        if tag == "$g":
            _expect(isinstance(body, list) and len(body) == 2, "a malformed generator")
            name, state = body
            _expect(name in BIT_GENERATORS, f"an unknown bit generator {name!r}")
            bg = getattr(np.random, name)()
            try:
                bg.state = dec(state, depth + 1)
            except (TypeError, ValueError, KeyError) as exc:
                raise StateFormatError(f"a bad {name} generator state: {exc}") from None
            return np.random.Generator(bg)
        if tag == "$n":
            _expect(isinstance(body, list) and len(body) == 5 and isinstance(body[4], list),
                    "a malformed noise generator")
            words = body[:4]
            _expect(all(type(w) is int and 0 <= w < 2 ** 64 for w in words),
                    "a noise generator whose state words are not 64-bit integers")
            buf = [_number(x) for x in body[4]]
            _expect(all(type(x) is float for x in buf), "a noise generator with bad deviates")
            g = NoiseGenerator.__new__(NoiseGenerator)
            g.__setstate__((*words, buf))
            return g
        if tag == "$p":
            _expect(isinstance(body, list) and len(body) == 2 and isinstance(body[1], dict),
                    "a malformed parameter set")
            name, values = body
            _expect(params_type is not None and name == params_type.__name__,
                    f"a parameter set of another model ({name!r})")
            return _params(params_type, {k: dec(x, depth + 1) for k, x in values.items()})
        if tag == "$o":
            _expect(isinstance(body, str), "a malformed omitted value")
            return Omitted(body)
        raise StateFormatError(f"an unknown tag {tag!r}")
    return dec


def _expect(condition: bool, what: str) -> None:
    if not condition:
        raise StateFormatError(f"the payload has {what}")


def _dtype(text: Any) -> np.dtype:
    try:
        dtype = np.dtype(text) if isinstance(text, str) else None
    except TypeError:
        dtype = None
    if dtype is None or dtype.kind not in NUMERIC_KINDS:
        raise StateFormatError(f"the payload has a non-numeric dtype {text!r}")
    return dtype


def _number(v: Any) -> Any:
    if isinstance(v, dict) and set(v) == {"$f"} and v["$f"] in ("nan", "inf", "-inf"):
        return float(v["$f"])
    if isinstance(v, bool) or isinstance(v, (int, float)):
        return v
    raise StateFormatError("the payload has a non-numeric array element")


def _params(params_type: type, values: dict[str, Any]) -> Any:
    """The parameter set ``values`` as ``params_type``: every field present, of its kind."""
    import dataclasses

    fields = {f.name: f for f in dataclasses.fields(params_type)}
    if set(values) != set(fields):
        missing = sorted(set(fields) - set(values))
        extra = sorted(set(values) - set(fields))
        raise StateFormatError(f"the parameter set does not match {params_type.__name__} "
                               f"(missing {missing}, unknown {extra})")
    for name, f in fields.items():
        kind = f.metadata.get("kind", "real")
        v = values[name]
        ok = (type(v) is bool if kind == "bool" else
              type(v) is int if kind == "int" else type(v) is float)
        if not ok:
            raise StateFormatError(f"parameter {name} = {v!r} in the state is not a {kind}")
    return params_type(**values)


def encode_state(state: Any, guid: str, params_type: type | None = None) -> bytes:
    """The bytes of ``state`` (see the module docstring) for the FMU of ``guid``."""
    payload = json.dumps(_encoder(params_type)(state), allow_nan=False,
                         separators=(",", ":")).encode("utf-8")
    g = guid.encode("ascii")
    body = _HEAD.pack(MAGIC, FORMAT_VERSION, len(g)) + g + _LEN.pack(len(payload)) + payload
    return body + hashlib.sha256(body).digest()


def decode_state(data: bytes, guid: str, params_type: type | None = None) -> Any:
    """The state in ``data``, or :class:`StateFormatError` saying why it is not one of this
    FMU's (``guid``): wrong magic, version, GUID, length or checksum, or a malformed payload.
    Nothing but plain data is created."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise StateFormatError("a serialized state must be bytes")
    data = bytes(data)
    n = len(data)
    if n > MAX_STATE_BYTES:
        raise StateFormatError(f"the serialized state has {n} bytes, more than any state of "
                               f"this FMU ({MAX_STATE_BYTES})")
    if n < _HEAD.size + _LEN.size + _DIGEST or data[:8] != MAGIC:
        raise StateFormatError("the data is not a serialized state of a quadsim FMU (unknown "
                               "format or truncated)")
    _, version, glen = _HEAD.unpack_from(data)
    if version != FORMAT_VERSION:
        raise StateFormatError(f"the serialized state has format version {version}; this FMU "
                               f"reads version {FORMAT_VERSION}")
    pos = _HEAD.size + glen
    if n < pos + _LEN.size + _DIGEST:
        raise StateFormatError("the serialized state is truncated")
    (plen,) = _LEN.unpack_from(data, pos)
    end = pos + _LEN.size + plen
    if n != end + _DIGEST:
        what = "truncated" if n < end + _DIGEST else "longer than its header says"
        raise StateFormatError(f"the serialized state is {what} ({n} bytes, expected "
                               f"{end + _DIGEST})")
    if hashlib.sha256(data[:end]).digest() != data[end:]:
        raise StateFormatError("the serialized state is corrupt or was modified (checksum "
                               "mismatch)")
    theirs = data[_HEAD.size:pos].decode("ascii", "replace")
    if theirs != guid:
        raise StateFormatError(f"the serialized state belongs to another FMU (GUID {theirs}; "
                               f"this FMU is {guid})")
    try:
        tree = json.loads(data[pos + _LEN.size:end].decode("utf-8"),
                          parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise StateFormatError(f"the serialized state's payload is not valid: {exc}") from None
    try:
        return _decoder(params_type)(tree, 0)
    except RecursionError:
        raise StateFormatError("the payload nests too deeply") from None


def _no_constant(name: str) -> Any:
    raise StateFormatError(f"the payload has a bare {name} (non-finite floats are tagged)")
