"""The exchange layout of a run: one float64 output buffer, and one :class:`Plan` a slave.

Real connections move through one output buffer: each slave's Real outputs occupy one
contiguous slice (read with ``bind_outputs`` into a view), then its Integer and Boolean
outputs (read with ``get_typed``, exact: float64 holds every 32-bit integer). Each slave's Real
inputs are gathered with one ``ndarray.take`` into a preallocated input buffer and sent with
``bind_inputs``; the index arrays are computed once. Strings go through a small store of their
own. Both ends of a connection have one exchange type (:func:`check_types`).

:func:`build_layout` makes it from the slaves, the connections and the recorded variables;
:meth:`quadsim.orchestrator.cosim.execution.Execution.layout` is its public entry point (the
batch of :mod:`quadsim.orchestrator.application.batch` reads it too).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.cosim.algorithms import Plan
from quadsim.orchestrator.cosim.protocol import exchange_type

__all__ = ["Layout", "build_layout", "check_types", "type_of"]

Endpoint = tuple[str, str, str, str]


@dataclass
class Layout:
    """Where every exchanged value lives.

    Attributes
    ----------
    buffer : numpy.ndarray
        the output buffer (float64): Real, Integer and Boolean outputs
    plans : list of Plan
        one per slave, in the order of the slaves
    order : list of Plan
        the same plans in the Gauss-Seidel order
    record_index : numpy.ndarray
        int64 positions in ``buffer`` of the recorded numeric columns
    record_names : tuple of str
        ``"instance.variable"`` of those columns
    string_record : list of (instance, variable)
        the recorded String variables
    strings : dict
        (instance, variable) -> the current value of every exchanged String
    owners : list of (instance, variable)
        the variable held at each position of ``buffer``
    all_real : bool
        every exchanged value is Real (what the C kernel can move)
    """

    buffer: np.ndarray
    plans: list[Plan]
    order: list[Plan]
    record_index: np.ndarray
    record_names: tuple[str, ...]
    string_record: list[tuple[str, str]]
    strings: dict[tuple[str, str], str]
    owners: list[tuple[str, str]]
    all_real: bool

    @property
    def string_names(self) -> tuple[str, ...]:
        """``"instance.variable"`` of the recorded Strings."""
        return tuple(f"{a}.{v}" for a, v in self.string_record)

    @property
    def order_index(self) -> list[int]:
        """Positions in ``plans`` of the Gauss-Seidel order."""
        index = {p.name: j for j, p in enumerate(self.plans)}
        return [index[p.name] for p in self.order]


def type_of(slave: Any, name: str) -> str:
    """The exchange type of ``slave``'s variable ``name`` (Real when the slave cannot say)."""
    fn = getattr(slave, "variable_type", None)
    kind = fn(name) if fn is not None else None
    return exchange_type(kind) if kind else "Real"


def check_types(by_name: Mapping[str, Any], connections: Sequence[Endpoint]) -> None:
    """Both ends of every connection of one exchange type; raises ValueError."""
    for a, va, b, vb in connections:
        ta, tb = type_of(by_name[a], va), type_of(by_name[b], vb)
        if ta != tb:
            raise ValueError(f"connection {a}.{va} -> {b}.{vb}: {ta} output to {tb} input "
                             "(a connection joins variables of one type)")


def _bind_inputs(slave: Any, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
    binder = getattr(slave, "bind_inputs", None)
    if binder is not None:
        return binder(names, buf)
    names = list(names)
    set_inputs = slave.set_inputs

    def apply() -> None:
        set_inputs(names, buf.tolist())
    return apply


def _bind_outputs(slave: Any, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
    binder = getattr(slave, "bind_outputs", None)
    if binder is not None:
        return binder(names, buf)
    names = list(names)
    get_outputs = slave.get_outputs

    def fetch() -> None:
        buf[:] = get_outputs(names)
    return fetch


def _chain(*fns: Callable[[], None] | None) -> Callable[[], None] | None:
    live = [f for f in fns if f is not None]
    if not live:
        return None
    if len(live) == 1:
        return live[0]

    def both() -> None:
        for f in live:
            f()
    return both


def _offsets(slaves: Sequence[Any], out_names: Mapping[str, list[str]],
             types: Mapping[tuple[str, str], str]) -> dict[tuple[str, str], int]:
    """Buffer position of every output: per slave its Real outputs first (one contiguous
    view), then its Integer and Boolean ones."""
    offset: dict[tuple[str, str], int] = {}
    i = 0
    for s in slaves:
        for real in (True, False):
            for v in out_names[s.instance_name]:
                kind = types[(s.instance_name, v)]
                if (kind == "Real") if real else kind in ("Integer", "Boolean"):
                    offset[(s.instance_name, v)] = i
                    i += 1
    return offset


def _plan(s: Any, n: int, h: float, connections: Sequence[Endpoint], out_names: list[str],
          types: Mapping[tuple[str, str], str], offset: Mapping[tuple[str, str], int],
          outbuf: np.ndarray, strings: dict[tuple[str, str], str]) -> Plan:
    """The plan of slave ``s`` (decimation ``n``, communication step ``n*h``)."""
    name = s.instance_name
    real_out = [v for v in out_names if types[(name, v)] == "Real"]
    ins = [(vb, a, va) for a, va, b, vb in connections if b == name]
    real_in = [(vb, offset[(a, va)]) for vb, a, va in ins if types[(a, va)] == "Real"]
    src = np.array([o for _, o in real_in], dtype=np.int64)
    inbuf = np.zeros(len(real_in), dtype=np.float64)
    set_in = get_out = None
    if real_in:
        set_in = _bind_inputs(s, [vb for vb, _ in real_in], inbuf)
    if real_out:
        start = offset[(name, real_out[0])]
        get_out = _bind_outputs(s, real_out, outbuf[start:start + len(real_out)])
    set_in = _chain(set_in, _typed_inputs(s, ins, types, offset, outbuf, strings))
    get_out = _chain(get_out, _typed_outputs(s, out_names, types, offset, outbuf, strings))
    return Plan(s, name, n, n * h, src, inbuf, set_in, get_out, s.do_step,
                [vb for vb, _ in real_in], real_out,
                offset[(name, real_out[0])] if real_out else 0,
                tuple(a for _, a, va in ins if types[(a, va)] == "Real"))


def build_layout(slaves: Sequence[Any], connections: Sequence[Endpoint],
                 decimation: Mapping[str, int], step_size: float, record: Sequence[str],
                 order: Sequence[str]) -> Layout:
    """The buffer and the plans of ``slaves`` (every variable named in ``connections`` and
    ``record``, ``"instance.variable"``), ``order`` being the Gauss-Seidel order."""
    by_name = {s.instance_name: s for s in slaves}
    out_names: dict[str, list[str]] = {s.instance_name: [] for s in slaves}
    for a, va, _, _ in connections:
        if va not in out_names[a]:
            out_names[a].append(va)
    for key in record:
        inst, _, var = key.partition(".")
        if var not in out_names[inst]:
            out_names[inst].append(var)
    types = {(s.instance_name, v): type_of(s, v) for s in slaves
             for v in out_names[s.instance_name]}
    offset = _offsets(slaves, out_names, types)
    outbuf = np.zeros(len(offset), dtype=np.float64)
    owners: list[tuple[str, str]] = [("", "")] * len(offset)
    for key, j in offset.items():
        owners[j] = key
    all_real = all(t == "Real" for t in types.values()) and all(
        type_of(by_name[b], vb) == "Real" for _, _, b, vb in connections)
    strings: dict[tuple[str, str], str] = {}
    plans = [_plan(s, decimation[s.instance_name], step_size, connections,
                   out_names[s.instance_name], types, offset, outbuf, strings) for s in slaves]
    keys = [tuple(k.split(".", 1)) for k in record]
    numeric = [k for k, key in zip(record, keys) if types[key] != "String"]  # type: ignore
    rec_idx = np.array([offset[key] for key in keys if types[key] != "String"],  # type: ignore
                       dtype=np.int64)
    rec_str = [key for key in keys if types[key] == "String"]  # type: ignore[index]
    by_plan = {p.name: p for p in plans}
    return Layout(outbuf, plans, [by_plan[n] for n in order], rec_idx, tuple(numeric),
                  rec_str, strings, owners, all_real)  # type: ignore[arg-type]


def _typed_inputs(slave: Any, ins: list[tuple[str, str, str]],
                  types: Mapping[tuple[str, str], str], offset: Mapping[tuple[str, str], int],
                  outbuf: np.ndarray, strings: dict[tuple[str, str], str]
                  ) -> Callable[[], None] | None:
    groups: dict[str, tuple[list[str], list[Any]]] = {}
    for vb, a, va in ins:
        kind = types[(a, va)]
        if kind != "Real":
            names, srcs = groups.setdefault(kind, ([], []))
            names.append(vb)
            srcs.append(offset[(a, va)] if kind != "String" else (a, va))
    if not groups:
        return None
    set_typed = slave.set_typed
    calls = [(kind, names, np.array(srcs, dtype=np.int64) if kind != "String" else srcs)
             for kind, (names, srcs) in groups.items()]

    def apply() -> None:
        for kind, names, srcs in calls:
            if kind == "Integer":
                set_typed(kind, names, [int(v) for v in outbuf.take(srcs)])
            elif kind == "Boolean":
                set_typed(kind, names, [bool(v) for v in outbuf.take(srcs)])
            else:
                set_typed(kind, names, [strings.get(k, "") for k in srcs])
    return apply


def _typed_outputs(slave: Any, names: Sequence[str], types: Mapping[tuple[str, str], str],
                   offset: Mapping[tuple[str, str], int], outbuf: np.ndarray,
                   strings: dict[tuple[str, str], str]) -> Callable[[], None] | None:
    inst = slave.instance_name
    groups: dict[str, list[str]] = {}
    for v in names:
        kind = types[(inst, v)]
        if kind != "Real":
            groups.setdefault(kind, []).append(v)
    if not groups:
        return None
    get_typed = slave.get_typed
    calls = [(kind, vs, np.array([offset[(inst, v)] for v in vs], dtype=np.int64)
              if kind != "String" else [(inst, v) for v in vs]) for kind, vs in groups.items()]

    def fetch() -> None:
        for kind, vs, dst in calls:
            values = get_typed(kind, vs)
            if kind == "String":
                for key, value in zip(dst, values):
                    strings[key] = value
            else:
                outbuf[dst] = values
    return fetch
