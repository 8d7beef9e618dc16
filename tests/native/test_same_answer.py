"""The same parameter set gets the same answer from every flavour: refused by all with the same
words, or run to bit-identical numbers by all.

For every parameter of every component with a C twin, edge values are generated from its
``Params`` field metadata (``units.si``/``choice``): each bound, the next double (or integer)
beyond it, zero, -1, a large and a tiny magnitude, and NaN and +-inf for a Real. Each value is
given, alone, to

- the Python model through its pythonfmu adapter in-process (``--in-process``);
- the native FMU through fmpy (``--native``; one instance per FMU, reset between cases);
- the compiled twin (``--compiled``: :class:`CompiledSlave`, set, initialised and stepped as
  the master does);
- the C twin alone (the compiled twin's ``initialize`` called directly, no Python check
  before it), so the C words of every refusal are compared too.

Refused: the Python's ``ParameterError`` text (without the instance's name) must be the text
of the native FMU's logged error and of the compiled slave's error and the C twin's message.
Run: every Real output and local after initialisation and after each of 12 steps of 0.1 ms is
equal to the bit in all flavours. A non-finite value is refused when it is set by the adapter,
the FMU and the compiled slave (the first two with the Python's words) and by the C twin's
``initialize``.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from native_helpers import NativeInstance, PythonInstance, real_vrs, twin_names
from quadsim.components.catalogue import CATALOGUE

pytestmark = [pytest.mark.integration, pytest.mark.native]

STEPS = 12
H = 1e-4  # s: 1.2 ms in all, past the first 1 ms sample instants (h_int = 1e-8: 1e5 sub-steps)


def edge_values(f: dataclasses.Field) -> list[Any]:
    """The edge values of one parameter field (none for a Boolean switch)."""
    md = f.metadata
    kind = md.get("kind", "real")
    if kind == "bool":
        return []
    lo, hi = md.get("min"), md.get("max")
    if kind == "int":
        options = md.get("options") or {}
        vals = {-1, 0}
        if options:
            vals |= {min(options) - 1, max(options), max(options) + 1}
        if lo is not None:
            vals |= {int(lo), int(lo) - 1}
        if hi is not None:
            vals |= {int(hi), int(hi) + 1}
        return sorted(vals)
    vals = [0.0, -1.0, 1e300, 1e-300, math.nan, math.inf, -math.inf]
    for bound, away in ((lo, -math.inf), (hi, math.inf)):
        if bound is not None:
            vals += [bound, float(np.nextafter(bound, away))]
    out: list[float] = []
    for x in vals:
        if not any(x == y or (math.isnan(x) and math.isnan(y)) for y in out):
            out.append(x)
    return out


def cases() -> list[tuple[str, str, Any]]:
    out = []
    for fmu in twin_names():
        for f in dataclasses.fields(CATALOGUE[fmu].model_class().Params):
            out += [(fmu, f.name, x) for x in edge_values(f)]
    return out


def _strip(text: str, instance: str) -> str:
    return text.removeprefix(f"{instance}: ")


def _rows(get, vrs: list[int], step) -> np.ndarray | str:
    """The Real outputs and locals after initialisation and after each step, or the text of
    the first failure of a step."""
    rows = [np.asarray(get(vrs), dtype=float)]
    t = 0.0
    for _ in range(STEPS):
        try:
            step(t, H)
        except Exception as exc:  # noqa: BLE001 - the outcome compared is the failure
            return f"step failed: {type(exc).__name__}"
        t += H
        rows.append(np.asarray(get(vrs), dtype=float))
    return np.array(rows)


def python_outcome(fmu: str, name: str, value: Any, vrs: list[int]):
    from quadsim.components.units import ParameterError
    from quadsim.fmus._interface import FmuInputError

    py = PythonInstance(fmu, "edge")
    try:
        py.start({name: value})
    except (ParameterError, FmuInputError) as exc:  # at the exit of initialisation, at a set
        return ("refused", _strip(str(exc), "edge"))
    return ("ran", _rows(py.get_reals, vrs, py.step))


def native_outcome(inst: NativeInstance, name: str, value: Any, vrs: list[int]):
    from fmpy.fmi1 import FMICallException

    inst.messages.clear()
    inst.fmu.reset()
    try:
        inst.start({name: value})
    except FMICallException:
        errors = inst.errors()
        assert len(errors) == 1, errors
        return ("refused", _strip(errors[0], inst.name))
    return ("ran", _rows(inst.get_reals, vrs, inst.step))


def compiled_outcome(fmu: str, name: str, value: Any, vrs: list[int]):
    from quadsim.orchestrator.cosim.compiled import CompiledSlave

    s = CompiledSlave(fmu, "edge")
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    try:
        s.set_values({name: value})
        s.exit_initialization_mode()
    except Exception as exc:  # noqa: BLE001 - SlaveError, the outcome compared
        return ("refused", str(exc))

    def get(v: list[int]) -> np.ndarray:
        s._lib.qs_refresh(ctypes.byref(s.unit))
        return s.v[v].copy()
    return ("ran", _rows(get, vrs, s.do_step))


def c_twin_message(fmu: str, name: str, value: Any) -> str | None:
    """The C twin's own refusal (its initialize() on the variable array, no Python check
    first), or None when it accepts the value."""
    from quadsim.orchestrator.cosim.compiled import MESSAGE_BYTES, CompiledSlave

    s = CompiledSlave(fmu, "edge")
    s.v[s._vr(name)] = float(value)
    msg = ctypes.create_string_buffer(MESSAGE_BYTES)
    failed = ctypes.c_long(-1)
    if s._lib.qs_initialize(ctypes.byref(s.unit), 1, 0.0, msg, MESSAGE_BYTES,
                            ctypes.byref(failed)):
        return msg.value.decode()
    return None


def _same(a, b) -> bool:
    if a[0] != b[0]:
        return False
    if a[0] == "refused" or isinstance(a[1], str) or isinstance(b[1], str):
        return a[1] == b[1] if isinstance(a[1], str) == isinstance(b[1], str) else False
    return a[1].shape == b[1].shape and bool(((a[1] == b[1]) | (np.isnan(a[1]) & np.isnan(b[1])))
                                             .all())


@pytest.fixture(scope="module")
def instances(native_fmus):
    out = {}
    for fmu, (path, unzipped) in native_fmus.items():
        out[fmu] = NativeInstance(path, unzipped, f"edge_{fmu.lower()}")
    yield out
    for inst in out.values():
        inst.close()


@pytest.mark.parametrize("fmu", twin_names())
def test_edge_values_get_the_same_answer_on_every_flavour(fmu, instances):
    """Every edge value of every parameter of ``fmu``: refused with the same words by the
    Python model, the native FMU, the compiled twin and the C twin alone, or run to the same
    bits by the first three."""
    inst = instances[fmu]
    _, vrs = real_vrs(inst.md, ("output", "local"))
    problems, n_refused, n_ran = [], 0, 0
    for _, name, value in [c for c in cases() if c[0] == fmu]:
        py = python_outcome(fmu, name, value, vrs)
        nat = native_outcome(inst, name, value, vrs)
        com = compiled_outcome(fmu, name, value, vrs)
        c_msg = c_twin_message(fmu, name, value)
        where = f"{fmu}.{name} = {value!r}"
        finite = not isinstance(value, float) or math.isfinite(value)
        if py[0] == "refused":
            n_refused += 1
            if nat != py:
                problems.append(f"{where}: python {py[1]!r}, native {nat[1]!r}")
            if com[0] != "refused" or (finite and not com[1].endswith(py[1])):
                problems.append(f"{where}: python {py[1]!r}, compiled {com}")
            if c_msg != py[1]:
                problems.append(f"{where}: python {py[1]!r}, C twin {c_msg!r}")
        else:
            n_ran += 1
            if not _same(py, nat):
                problems.append(f"{where}: python ran, native {nat[0]} "
                                f"{nat[1] if nat[0] == 'refused' else 'other numbers'}")
            if not _same(py, com):
                problems.append(f"{where}: python ran, compiled {com[0]} "
                                f"{com[1] if com[0] == 'refused' else 'other numbers'}")
            if c_msg is not None:
                problems.append(f"{where}: python ran, the C twin refuses: {c_msg!r}")
    assert not problems, "\n".join(problems)
    assert n_refused > 0 and n_ran > 0
