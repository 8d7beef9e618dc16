"""Fixed-step co-simulation master over a :class:`Slave` protocol (knows nothing about fmpy).

Call order (as libcosim's ``slave.hpp`` documents it for its slaves)
--------------------------------------------------------------------
For every slave, in the order given::

    setup_experiment(t0)
    enter_initialization_mode()
    set_values({variable: value})        # parameters and start values (SSD/SSV, overrides)
    exit_initialization_mode()

then the initial exchange (below), then for each macro step ``k = 0, 1, ..., N-1``::

    set_inputs(names, values)            # zero-order hold over the step
    do_step(t_k, n_s * h)                # only when k % n_s == 0
    get_outputs(names)                   # only when (k + 1) % n_s == 0

and finally, whatever happened, ``terminate()`` then ``free()`` on every slave (in a
``finally``; a failure in one does not stop the others).

Time
----
``t_k = t0 + k*h`` with an integer ``k`` (never ``t += h``), so there is no drift: after a
million steps of 1e-3 s the communication point is exactly the float nearest
``t0 + 1000000*0.001``. libcosim counts integer nanoseconds for the same reason.

Exchange schemes
----------------
Jacobi
    at macro step ``k`` every slave reads the outputs available at ``t_k`` (those of the
    previous macro step), then all slaves step; outputs are read after all steps.
Gauss-Seidel
    slaves step one after the other in a fixed order; a slave reads the outputs its
    predecessors in the order have just produced for ``t_{k+1}``. The order is the explicit
    ``order`` argument or a topological sort of the connection graph (edge: source component
    -> destination component). Cycles are broken deterministically: among the components not
    yet placed, all of whose predecessors are placed come first (ties by their position in the
    ``slaves`` list); if none is free (a cycle), the unplaced component that comes first in
    the ``slaves`` list is placed next, reading the others' previous outputs.

Multirate
    each slave has an integer decimation factor ``n_s`` >= 1 (its communication step is
    ``n_s*h``): it steps at ``k % n_s == 0`` over ``n_s*h`` with its inputs held, and its
    outputs are published at the end of macro step ``k + n_s - 1``, i.e. at its own
    communication point ``t_{k+n_s}``.

Couplings
    by default every input is held over the macro step (``zoh``). With ``fast_loop``
    (coupling ``ramp``, :class:`~quadsim.orchestrator.cosim.algorithms.FastLoop`) a set of
    slaves steps N times per macro step, exchanging among themselves at every sub-step, on
    ramps of their inputs from the others; the communication with the others, the results
    grid and the actions stay at ``t_k``.

Initial exchange
    after every slave has left initialisation, the outputs at ``t0`` are read, then, in the
    Gauss-Seidel order, each slave's inputs are set from its sources and its outputs re-read
    (direct feedthrough), once. Every input therefore starts from its source's ``t0`` output.

Recording
    ``record`` lists ``"instance.variable"`` names (default: every output the slaves
    declare in ``output_names``, else the connected outputs). Rows are written into a
    preallocated array at ``t0`` and after every ``record_every``-th macro step (and after the
    last step). On any exception the run stops, the rows of the completed steps are kept and a
    :class:`SimulationError` is raised carrying component, time, the FMU's message and the
    partial :class:`Results`.

Non-finite outputs
    after the initial exchange and after every macro step the output buffer is checked for
    NaN and infinity (one dot product with a zero vector: about 1 us a step). A non-finite
    output stops the run, blamed on the component that produced it, at the step it appeared;
    when a consumer refuses it first (the project's FMUs refuse non-finite inputs with
    fmi2Error), the producer is still the one named, and the consumer's refusal follows.

Signals
    SIGINT and SIGTERM (:mod:`quadsim.orchestrator.base.interrupts`): a signal that arrives during
    a macro step, even inside an FMU call, is acted on at the end of that step; the run stops
    with :class:`~quadsim.orchestrator.base.errors.RunInterrupted` (the component and time it
    arrived at, the partial results), never as a component failure.

Types
    Real connections move through one float64 output buffer (``bind_inputs``/``bind_outputs``,
    one ``ndarray.take`` per slave into preallocated input buffers, index arrays computed
    once). Integer and Boolean outputs are read with ``get_typed`` into the same buffer (exact:
    float64 holds every 32-bit integer) and sent with ``set_typed``; Strings go through a small
    store of their own. A connection between different types is refused before the run.

Observers
    the rows go to the run's observers (:mod:`.observers`): a :class:`MemoryRecorder` (the
    returned :class:`Results`: every row, or with ``keep_rows=False`` the last one, for a run
    whose rows go to a file) and any others given to :meth:`Master.run`.
"""

from __future__ import annotations

import logging
import math
import signal
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.base import defaults
from quadsim.orchestrator.cosim.algorithms import ALGORITHMS as _ALGORITHM_CLASSES
from quadsim.orchestrator.cosim.algorithms import FastLoop, FastLoopSpec, Plan
from quadsim.orchestrator.cosim.observers import MemoryRecorder, RunInfo
from quadsim.orchestrator.cosim.protocol import Slave, exchange_type
from quadsim.orchestrator.cosim.results import Results
from quadsim.orchestrator.base import interrupts
from quadsim.orchestrator.base.errors import (ResultsWriteError, RunInterrupted, SimulationError,
                                         SlaveError)

__all__ = ["Slave", "Master", "ALGORITHMS", "gauss_seidel_order", "parse_connection"]

logger = logging.getLogger(__name__)

ALGORITHMS = tuple(_ALGORITHM_CLASSES)
#: the progress callback is called at most this many times per run (plus once at the end)
PROGRESS_CALLS = 100
#: relative tolerance for the stop time being an integer number of macro steps
STEP_COUNT_TOLERANCE = 1e-9
#: s, an action at t applies at the first communication point >= t - ACTION_TOLERANCE
ACTION_TOLERANCE = 1e-9


Endpoint = tuple[str, str, str, str]


class _NonFinite(Exception):
    """An output read in this macro step is NaN or infinite (explained by the master)."""


class _Stop(Exception):
    """A signal is pending: stop at the end of this macro step."""


def parse_connection(c: Any) -> Endpoint:
    """``(src_instance, src_variable, dst_instance, dst_variable)`` from a 4-tuple, a pair of
    ``"instance.variable"`` strings or a :class:`quadsim.orchestrator.ssp.model.Connection`."""
    if hasattr(c, "start_element"):
        if c.start_element is None or c.end_element is None:
            raise ValueError(f"{c}: connections to system connectors cannot be run by the "
                             "master (flatten the system first)")
        return (c.start_element, c.start_connector, c.end_element, c.end_connector)
    if len(c) == 2:
        a, b = c
        sa, _, va = a.partition(".")
        sb, _, vb = b.partition(".")
        return (sa, va, sb, vb)
    if len(c) == 4:
        return tuple(c)  # type: ignore[return-value]
    raise ValueError(f"cannot read connection {c!r}")


def gauss_seidel_order(names: Sequence[str], edges: Iterable[tuple[str, str]]) -> list[str]:
    """Deterministic topological order of ``names`` for edges ``(source, destination)``.

    Kahn's rule with ties broken by position in ``names``; when every remaining node has an
    unplaced predecessor (a cycle), the remaining node first in ``names`` is placed next.
    Self-loops are ignored.
    """
    pos = {n: i for i, n in enumerate(names)}
    preds: dict[str, set[str]] = {n: set() for n in names}
    for a, b in edges:
        if a != b and a in pos and b in pos:
            preds[b].add(a)
    placed: list[str] = []
    done: set[str] = set()
    remaining = list(names)
    while remaining:
        free = [n for n in remaining if preds[n] <= done]
        nxt = free[0] if free else remaining[0]
        placed.append(nxt)
        done.add(nxt)
        remaining.remove(nxt)
    return placed


def _type_of(slave: Any, name: str) -> str:
    """The exchange type of ``slave``'s variable ``name`` (Real when the slave cannot say)."""
    fn = getattr(slave, "variable_type", None)
    kind = fn(name) if fn is not None else None
    return exchange_type(kind) if kind else "Real"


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


def _tell_stop(watchers: Sequence[Any], t: float) -> None:
    """Observers with a ``stopped(t)`` method learn the time a failed run reached (s): the
    start of the step that failed (the recorders mark incomplete files with it)."""
    for w in watchers:
        fn = getattr(w, "stopped", None)
        if fn is not None:
            try:
                fn(t)
            except Exception as inner:
                logger.warning("observer %r: stopped() failed: %s", w, inner)


class Master:
    """Fixed-step master.

    Parameters
    ----------
    slaves : sequence of Slave
        instantiated slaves; their ``instance_name`` values must be unique
    connections : iterable
        ``(src_instance, src_var, dst_instance, dst_var)`` tuples, pairs of
        ``"instance.variable"`` strings, or :class:`quadsim.orchestrator.ssp.model.Connection`
        objects; Real, Integer, Boolean or String variables (both ends of one type)
    step_size : float
        macro step h, s (> 0)
    algorithm : {"jacobi", "gauss-seidel"}
        exchange scheme (:mod:`.algorithms`; default :data:`quadsim.orchestrator.base.defaults.ALGORITHM`)
    decimation : mapping of str to int, optional
        instance -> integer factor n >= 1 (communication step n*h); default 1
    t0 : float
        start time, s
    start_values : mapping, optional
        ``"instance.variable"`` -> value, applied with ``set_values`` in initialisation mode
    order : sequence of str, optional
        explicit Gauss-Seidel order (every instance exactly once)
    record : sequence of str, optional
        ``"instance.variable"`` names to record (default: all outputs, see module docstring)
    record_every : int
        record every this many macro steps (>= 1)
    progress : callable, optional
        ``progress(fraction)`` with fraction in [0, 1], called at most ~100 times
    actions : sequence of (t, instance, variable, value), optional
        values set during the run (faults, parameter changes): at the first communication
        point ``t_k >= t`` (to 1e-9 s), before that macro step's exchange, with the slave's
        ``set_values`` (a tunable parameter or an input that no connection drives)
    fast_loop : FastLoopSpec, optional
        the ``ramp`` coupling (:class:`.algorithms.FastLoop`): these slaves step N times per
        macro step on ramped inputs; None (default): every input held over the step (``zoh``)
    """

    def __init__(self, slaves: Sequence[Any], connections: Iterable[Any], step_size: float,
                 algorithm: str = defaults.ALGORITHM, decimation: Mapping[str, int] | None = None,
                 t0: float = 0.0, start_values: Mapping[str, Any] | None = None,
                 order: Sequence[str] | None = None, record: Sequence[str] | None = None,
                 record_every: int = 1,
                 progress: Callable[[float], None] | None = None,
                 actions: Sequence[tuple[float, str, str, Any]] = (),
                 fast_loop: FastLoopSpec | None = None,
                 kernel: bool | None = None) -> None:
        if algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
        if not (step_size > 0 and math.isfinite(step_size)):
            raise ValueError(f"step size must be a positive number, got {step_size!r}")
        if int(record_every) != record_every or record_every < 1:
            raise ValueError(f"record_every must be a positive integer, got {record_every!r}")
        self.slaves = list(slaves)
        self.by_name: dict[str, Any] = {}
        for s in self.slaves:
            if s.instance_name in self.by_name:
                raise ValueError(f"duplicate slave instance name {s.instance_name!r}")
            self.by_name[s.instance_name] = s
        self.connections = [parse_connection(c) for c in connections]
        self.step_size = float(step_size)
        self.algorithm = algorithm
        self.t0 = float(t0)
        self.record_every = int(record_every)
        self.progress = progress
        self.fast_loop = fast_loop
        if fast_loop is not None:
            missing = sorted(set(fast_loop.instances) - self.by_name.keys())
            if missing:
                raise ValueError(f"fast loop: no instance {', '.join(missing)}")
        self.kernel = kernel
        self.actions = sorted((float(t), str(i), str(v), x) for t, i, v, x in actions)
        for t, inst, var, _ in self.actions:
            if inst not in self.by_name:
                raise ValueError(f"action at t = {t:g} s: no instance {inst!r}")
            if not (math.isfinite(t) and t >= self.t0):
                raise ValueError(f"action {inst}.{var} at t = {t!r} s: not a time of the run")
        self.decimation = {s.instance_name: 1 for s in self.slaves}
        for name, n in (decimation or {}).items():
            if name not in self.by_name:
                raise ValueError(f"decimation given for unknown instance {name!r}")
            if int(n) != n or n < 1:
                raise ValueError(f"{name}: decimation must be a positive integer, got {n!r}")
            self.decimation[name] = int(n)
        driven: dict[tuple[str, str], tuple[str, str]] = {}
        for a, va, b, vb in self.connections:
            for inst in (a, b):
                if inst not in self.by_name:
                    raise ValueError(f"connection {a}.{va} -> {b}.{vb}: unknown instance "
                                     f"{inst!r}")
            if (b, vb) in driven:
                raise ValueError(f"input {b}.{vb} is driven twice")
            driven[(b, vb)] = (a, va)
        self.start_values: dict[str, dict[str, Any]] = {s.instance_name: {}
                                                         for s in self.slaves}
        for key, value in (start_values or {}).items():
            inst, _, var = key.partition(".")
            if inst not in self.by_name or not var:
                raise ValueError(f"start value {key!r}: no instance {inst!r} "
                                 "(names are instance.variable)")
            self.start_values[inst][var] = value
        names = [s.instance_name for s in self.slaves]
        if order is not None:
            if sorted(order) != sorted(names):
                raise ValueError(f"order {list(order)} must list every instance once: {names}")
            self.order = list(order)
        else:
            self.order = gauss_seidel_order(names, [(a, b) for a, _, b, _ in self.connections])
        self.record = list(record) if record is not None else self._default_record()
        for key in self.record:
            inst, _, var = key.partition(".")
            if inst not in self.by_name or not var:
                raise ValueError(f"record {key!r}: no instance {inst!r}")

    def _default_record(self) -> list[str]:
        out: list[str] = []
        for s in self.slaves:
            names = getattr(s, "output_names", None)
            if names is None:
                names = [va for a, va, _, _ in self.connections if a == s.instance_name]
            for v in names:
                key = f"{s.instance_name}.{v}"
                if key not in out:
                    out.append(key)
        return out

    # ------------------------------------------------------------------------------------
    def n_steps(self, stop_time: float) -> int:
        """Number of macro steps from t0 to ``stop_time``; it must be an integer."""
        if not stop_time >= self.t0:
            raise ValueError(f"stop time {stop_time!r} s is before the start time "
                             f"{self.t0!r} s")
        ratio = (stop_time - self.t0) / self.step_size
        n = int(round(ratio))
        if n < 0 or abs(ratio - n) > STEP_COUNT_TOLERANCE * max(1.0, abs(ratio)):
            raise ValueError(f"stop time {stop_time!r} s is not t0 + an integer number of "
                             f"{self.step_size!r} s steps")
        return n

    def _use_kernel(self, plans: Sequence[Plan]) -> bool:
        """Hand the loop to the C kernel: asked for (``kernel=True``), or by default when
        every slave is a native FMU or a compiled twin and every value is Real (and the
        coupling is the zero-order hold: the kernel has no fast loop)."""
        if self.fast_loop is not None:
            if self.kernel:
                raise ValueError("the C kernel holds every input over the step (zoh); the "
                                 "ramp coupling's fast loop runs in this master")
            return False
        if self.kernel is False or not self._all_real:
            return False
        from quadsim.orchestrator.cosim.compiled import kernel_eligible

        ok = kernel_eligible([p.slave for p in plans])
        if self.kernel and not ok:
            raise ValueError("the C kernel runs native FMUs and compiled twins only "
                             "(Real connections)")
        return ok

    def _run_kernel(self, plans: Sequence[Plan], gs_plans: Sequence[Plan], outbuf: np.ndarray,
                    rec_idx: np.ndarray, n_steps: int, due: list, watchers: Sequence[Any],
                    progress: Callable[[float], None] | None) -> None:
        """The step loop in C, in chunks: between chunks the actions, the progress and the
        observers (rows handed over in blocks)."""
        from quadsim.orchestrator.cosim.compiled import kernel_units, run_kernel, sync_back

        units, keep = kernel_units(plans)
        index = {p.name: j for j, p in enumerate(plans)}
        order = [index[p.name] for p in gs_plans]
        jacobi = self.algorithm == "jacobi"
        h, t0, every = self.step_size, self.t0, self.record_every
        chunk = max(1, -(-n_steps // PROGRESS_CALLS))
        rows = np.empty((chunk // every + 2, 1 + len(rec_idx)), dtype=np.float64)
        bounds = sorted({0, n_steps, *range(0, n_steps, chunk),
                         *(min(a[0], n_steps) for a in due)})
        ai = 0
        try:
            for k0, k1 in zip(bounds[:-1], bounds[1:]):
                while ai < len(due) and due[ai][0] <= k0:
                    _, inst, var, value = due[ai]
                    sync_back(units, plans)
                    self.by_name[inst].set_values({var: value})
                    j = index[inst]
                    if hasattr(plans[j].slave, "unit"):
                        units[j].dirty = plans[j].slave.unit.dirty
                    ai += 1
                n, k_reached, error = run_kernel(units, plans, order, jacobi, outbuf, k0, k1,
                                                 n_steps, t0, h, rec_idx, every, rows)
                self._kernel_time = t0 + k_reached * h
                if n:
                    block = rows[:n]
                    for w in watchers:
                        sample_block = getattr(w, "sample_block", None)
                        if sample_block is not None:
                            sample_block(block)
                        else:
                            for r in block:
                                w.sample(float(r[0]), r[1:], ())
                if error is not None:
                    raise error
                if progress is not None:
                    progress(k1 / n_steps)
                if interrupts.state.pending is not None:  # a signal during this chunk
                    raise _Stop()
        finally:
            sync_back(units, plans)
            del keep

    def _check_types(self) -> None:
        """Both ends of every connection of one exchange type; raises ValueError."""
        for a, va, b, vb in self.connections:
            ta, tb = _type_of(self.by_name[a], va), _type_of(self.by_name[b], vb)
            if ta != tb:
                raise ValueError(f"connection {a}.{va} -> {b}.{vb}: {ta} output to {tb} input "
                                 "(a connection joins variables of one type)")

    def _plans(self) -> tuple[np.ndarray, list[Plan], np.ndarray, list[tuple[str, str]]]:
        """Output buffer, per-slave plans (in ``slaves`` order), numeric record indices and
        the recorded String variables."""
        out_names: dict[str, list[str]] = {s.instance_name: [] for s in self.slaves}
        for a, va, _, _ in self.connections:
            if va not in out_names[a]:
                out_names[a].append(va)
        for key in self.record:
            inst, _, var = key.partition(".")
            if var not in out_names[inst]:
                out_names[inst].append(var)
        types = {(s.instance_name, v): _type_of(s, v) for s in self.slaves
                 for v in out_names[s.instance_name]}
        offset: dict[tuple[str, str], int] = {}
        i = 0
        for s in self.slaves:  # Real first per slave (one contiguous view), then Integer/Boolean
            for v in out_names[s.instance_name]:
                if types[(s.instance_name, v)] == "Real":
                    offset[(s.instance_name, v)] = i
                    i += 1
            for v in out_names[s.instance_name]:
                if types[(s.instance_name, v)] in ("Integer", "Boolean"):
                    offset[(s.instance_name, v)] = i
                    i += 1
        outbuf = np.zeros(i, dtype=np.float64)
        owners: list[tuple[str, str]] = [("", "")] * i
        for key, j in offset.items():
            owners[j] = key
        self._owners = owners
        self._all_real = all(t == "Real" for t in types.values()) and all(
            _type_of(self.by_name[b], vb) == "Real" for _, _, b, vb in self.connections)
        strings: dict[tuple[str, str], str] = {}
        self._strings = strings
        plans: list[Plan] = []
        for s in self.slaves:
            name = s.instance_name
            real_out = [v for v in out_names[name] if types[(name, v)] == "Real"]
            ins = [(vb, a, va) for a, va, b, vb in self.connections if b == name]
            real_in = [(vb, offset[(a, va)]) for vb, a, va in ins
                       if types[(a, va)] == "Real"]
            src = np.array([o for _, o in real_in], dtype=np.int64)
            inbuf = np.zeros(len(real_in), dtype=np.float64)
            set_in = get_out = None
            if real_in:
                set_in = _bind_inputs(s, [vb for vb, _ in real_in], inbuf)
            if real_out:
                start = offset[(name, real_out[0])]
                view = outbuf[start:start + len(real_out)]
                get_out = _bind_outputs(s, real_out, view)
            set_in = _chain(set_in, self._typed_inputs(s, ins, types, offset, outbuf, strings))
            get_out = _chain(get_out, self._typed_outputs(s, out_names[name], types, offset,
                                                          outbuf, strings))
            n = self.decimation[name]
            plans.append(Plan(s, name, n, n * self.step_size, src, inbuf, set_in, get_out,
                              s.do_step, [vb for vb, _ in real_in], real_out,
                              offset[(name, real_out[0])] if real_out else 0,
                              tuple(a for _, a, va in ins if types[(a, va)] == "Real")))
        numeric = [k for k in self.record
                   if types[tuple(k.split(".", 1))] != "String"]  # type: ignore[index]
        rec_idx = np.array([offset[tuple(k.split(".", 1))] for k in numeric],  # type: ignore
                           dtype=np.int64)
        rec_str = [tuple(k.split(".", 1)) for k in self.record
                   if types[tuple(k.split(".", 1))] == "String"]  # type: ignore[index]
        self._numeric_record = numeric
        return outbuf, plans, rec_idx, rec_str  # type: ignore[return-value]

    @staticmethod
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

    @staticmethod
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

    def run(self, stop_time: float, observers: Sequence[Any] = (),
            keep_rows: bool = True) -> Results:
        """Run from t0 to ``stop_time`` (s) and return the recorded :class:`Results`.

        ``observers`` (:mod:`.observers`) receive every recorded row besides the master's own
        :class:`MemoryRecorder`; with ``keep_rows=False`` that one keeps only the last row
        (the results are then the final row: the observers have the others).

        Raises
        ------
        SimulationError
            a slave or the master failed, or an output became non-finite (NaN, inf: the
            component that produced it is named); ``.results`` holds the rows recorded so far
        RunInterrupted
            SIGINT or SIGTERM arrived (:mod:`quadsim.orchestrator.base.interrupts`): the run stops
            at the end of the macro step during which it arrived; ``.results`` as above
        ValueError
            ``stop_time`` is not t0 plus an integer number of macro steps, or a connection
            joins variables of different types
        """
        n_steps = self.n_steps(stop_time)
        h = self.step_size
        t0 = self.t0
        every = self.record_every
        memory = MemoryRecorder(keep_rows)
        watchers = [memory, *observers]
        current: str | None = None
        algorithm = None
        outbuf: np.ndarray | None = None
        t = t0
        started = False
        signals = interrupts.state

        def where() -> tuple[str | None, float | None]:
            """(component being called, macro step time): for a signal's report."""
            name = algorithm.current if algorithm is not None else None
            return (name or current, getattr(self, "_kernel_time", t))

        signals.where = where
        try:
            self._check_types()
            for s in self.slaves:
                current = s.instance_name
                s.setup_experiment(t0)
                s.enter_initialization_mode()
                if self.start_values[current]:
                    s.set_values(self.start_values[current])
            for s in self.slaves:
                current = s.instance_name
                s.exit_initialization_mode()
            outbuf, plans, rec_idx, rec_str = self._plans()
            strings = self._strings
            info = RunInfo(tuple(self._numeric_record), tuple(f"{a}.{v}" for a, v in rec_str),
                           t0, h, n_steps, every)
            for w in watchers:
                w.start(info)
            started = True
            # the buffer's bound ``take`` (numpy.take's Python wrapper costs ~0.7 us a call)
            take = outbuf.take
            by_name = {p.name: p for p in plans}
            gs_plans = [by_name[n] for n in self.order]
            # ---- initial exchange: t0 outputs, then once through the Gauss-Seidel order
            for p in plans:
                current = p.name
                if p.get_out is not None:
                    p.get_out()
            for p in gs_plans:
                current = p.name
                if p.set_in is not None:
                    take(p.src, out=p.inbuf)
                    p.set_in()
                    if p.get_out is not None:
                        p.get_out()
            current = None
            # non-finite outputs: outbuf . zeros is 0.0 exactly when every output is finite
            # (0 * NaN and 0 * inf are NaN; no finite product overflows)
            finite_probe = np.zeros_like(outbuf)
            dot = outbuf.dot
            isfinite = math.isfinite
            if not isfinite(dot(finite_probe)):
                raise _NonFinite()
            row = np.empty(len(rec_idx), dtype=np.float64)

            def sample(time: float) -> None:
                take(rec_idx, out=row)
                texts = tuple(strings.get(k, "") for k in rec_str) if rec_str else ()
                for w in watchers:
                    w.sample(time, row, texts)

            sample(t0)
            progress = self.progress
            report_every = max(1, -(-n_steps // PROGRESS_CALLS))  # ceil: <= 100 calls
            if self.fast_loop is None:
                algorithm = _ALGORITHM_CLASSES[self.algorithm](plans, gs_plans, take)
            else:
                algorithm = FastLoop(plans, gs_plans, take, base=self.algorithm, buffer=outbuf,
                                     spec=self.fast_loop, step_size=h)
            step = algorithm.step
            # actions: the macro step at whose start each one applies
            due = [(max(0, math.ceil((ta - t0) / h - ACTION_TOLERANCE / h)), inst, var, value)
                   for ta, inst, var, value in self.actions]
            next_action = due[0][0] if due else n_steps + 1
            ai = 0
            if self._use_kernel(plans):
                algorithm = None
                self._run_kernel(plans, gs_plans, outbuf, rec_idx, n_steps, due, watchers,
                                 progress)
                for w in watchers:
                    w.finish(None)
                return memory.results()
            for k in range(n_steps):
                t = t0 + k * h
                if k >= next_action:
                    while ai < len(due) and due[ai][0] <= k:
                        _, inst, var, value = due[ai]
                        current = inst
                        logger.debug("t = %.6g s: %s.%s = %r", t, inst, var, value)
                        self.by_name[inst].set_values({var: value})
                        ai += 1
                    current = None
                    next_action = due[ai][0] if ai < len(due) else n_steps + 1
                step(k, t)
                if not isfinite(dot(finite_probe)):
                    raise _NonFinite()
                k1 = k + 1
                if k1 % every == 0 or k1 == n_steps:
                    sample(t0 + k1 * h)
                if progress is not None and k1 % report_every == 0:
                    progress(k1 / n_steps)
                if signals.pending is not None:  # the step is complete and recorded
                    raise _Stop()
            if progress is not None and n_steps % report_every:
                progress(1.0)
            for w in watchers:
                w.finish(None)
            return memory.results()
        except (Exception, KeyboardInterrupt, _Stop) as exc:  # Terminated: a KeyboardInterrupt
            if algorithm is not None and algorithm.current is not None:
                current = algorithm.current
            t = getattr(self, "_kernel_time", t)
            signum = signals.pending if signals.pending is not None else signals.received
            if isinstance(exc, interrupts.Terminated):
                signum = signal.SIGTERM
            elif isinstance(exc, KeyboardInterrupt):
                signum = signal.SIGINT if signum is None else signum
            if signum is not None and (signals.depth > 0 or not isinstance(exc, Exception)):
                # an interrupt, wherever it landed (an FMU may have turned it into an error)
                at_component, at_time = signals.at if signals.pending is not None \
                    else (current, t)
                signals.pending = None
                error: BaseException = RunInterrupted(
                    interrupts.signal_name(signum), interrupts.exit_status(signum),
                    at_component, at_time if at_time is not None else t)
                message = str(error)
                component = at_component
            else:
                component, message = self._explain(exc, current, outbuf, t)
                error = exc
            if started:
                _tell_stop(watchers, t)
                for w in watchers:
                    try:
                        w.finish(error)
                    except Exception as inner:  # an observer must not hide the failure
                        logger.warning("observer %r failed to finish: %s", w, inner)
            else:
                memory.error = error
            partial = memory.results(reason=message)
            if isinstance(error, RunInterrupted):
                error.results = partial
                raise error from None
            raise SimulationError(component, t, message, partial) from exc
        except BaseException as exc:  # SystemExit, GeneratorExit: observers learn of it
            if started:
                _tell_stop(watchers, t)
                for w in watchers:
                    try:
                        w.finish(exc)
                    except Exception as inner:
                        logger.warning("observer %r failed to finish: %s", w, inner)
            raise
        finally:
            signals.where = None
            self._shutdown()

    def _explain(self, exc: BaseException, current: str | None, outbuf: np.ndarray | None,
                 t: float) -> tuple[str | None, str]:
        """(component to blame, message) of a failure. A non-finite value among the outputs
        read in this step is blamed on the component that produced it (the first in the
        exchange order), whoever refused it afterwards."""
        if isinstance(exc, SlaveError):
            message = exc.detail  # the component is named by the SimulationError
            component: str | None = exc.instance_name
        elif isinstance(exc, _NonFinite):
            message, component = "", current
        elif isinstance(exc, ResultsWriteError):
            return None, exc.strerror or str(exc)  # the file, not a component
        else:
            message = f"{type(exc).__name__}: {exc}"
            component = current
        if outbuf is not None:
            bad = np.flatnonzero(~np.isfinite(outbuf))
            if len(bad):
                rank = {name: i for i, name in enumerate(self.order)}
                owners = sorted((rank.get(self._owners[j][0], len(rank)), j) for j in bad)
                inst, var = self._owners[owners[0][1]]
                value = float(outbuf[owners[0][1]])
                others = len({self._owners[j][0] for j in bad} - {inst})
                text = (f"output {var} became {value!r} in the macro step from t={t:.9g} s "
                        f"(the first non-finite value of the run")
                if others:
                    text += f"; {others} other component(s) too"
                text += ")"
                if component is not None and component != inst and message:
                    text += f"; then {component} failed: {message}"
                return inst, text
        return component, message or f"{type(exc).__name__}"

    def _shutdown(self) -> None:
        """terminate() then free() every slave; log (never raise) what fails here."""
        for s in self.slaves:
            for method in ("terminate", "free"):
                try:
                    getattr(s, method)()
                except Exception as exc:  # a slave in an error state may refuse terminate
                    logger.warning("%s: %s() failed: %s", s.instance_name, method, exc)
