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

Fast path
    a slave may offer ``bind_inputs(names, buffer)`` / ``bind_outputs(names, buffer)``,
    returning zero-argument callables that move values between the slave and a float64 numpy
    buffer without allocating (``FmuSlave`` passes the buffer's pointer straight to
    ``fmi2SetReal``/``fmi2GetReal``). The exchange itself is one ``numpy.take`` per slave into
    preallocated input buffers, with index arrays computed once.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from .errors import SimulationError, SlaveError
from .results import Results

__all__ = ["Slave", "Master", "ALGORITHMS", "gauss_seidel_order", "parse_connection"]

logger = logging.getLogger(__name__)

ALGORITHMS = ("jacobi", "gauss-seidel")
#: the progress callback is called at most this many times per run (plus once at the end)
PROGRESS_CALLS = 100
#: relative tolerance for the stop time being an integer number of macro steps
STEP_COUNT_TOLERANCE = 1e-9


@runtime_checkable
class Slave(Protocol):
    """What the master needs from one component instance (FMU or in-process adapter)."""

    instance_name: str

    def setup_experiment(self, t0: float) -> None:
        """Set the start time, s."""

    def enter_initialization_mode(self) -> None:
        """Enter FMI initialisation mode."""

    def set_values(self, values: Mapping[str, Any]) -> None:
        """Set parameters and start values by variable name (Real, Integer or Boolean)."""

    def exit_initialization_mode(self) -> None:
        """Leave initialisation mode (parameter checks happen here)."""

    def set_inputs(self, names: Sequence[str], values: Sequence[float]) -> None:
        """Set Real inputs."""

    def get_outputs(self, names: Sequence[str]) -> Sequence[float]:
        """Get Real outputs."""

    def do_step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h`` (s); raise on failure."""

    def terminate(self) -> None:
        """End the simulation."""

    def free(self) -> None:
        """Release every resource."""


Endpoint = tuple[str, str, str, str]


def parse_connection(c: Any) -> Endpoint:
    """``(src_instance, src_variable, dst_instance, dst_variable)`` from a 4-tuple, a pair of
    ``"instance.variable"`` strings or a :class:`quadsim.orchestrator.system.Connection`."""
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


def _default_bind_inputs(slave: Any, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
    names = list(names)
    set_inputs = slave.set_inputs

    def apply() -> None:
        set_inputs(names, buf.tolist())
    return apply


def _default_bind_outputs(slave: Any, names: Sequence[str], buf: np.ndarray
                          ) -> Callable[[], None]:
    names = list(names)
    get_outputs = slave.get_outputs

    def fetch() -> None:
        buf[:] = get_outputs(names)
    return fetch


@dataclass
class _Plan:
    """Precomputed exchange data of one slave."""

    slave: Any
    name: str
    n: int                      # decimation factor
    h: float                    # its communication step, s
    src: np.ndarray             # indices into the output buffer for each input, int64
    inbuf: np.ndarray           # input values, float64
    set_in: Callable[[], None] | None
    get_out: Callable[[], None] | None
    do_step: Callable[[float, float], Any]


class Master:
    """Fixed-step master.

    Parameters
    ----------
    slaves : sequence of Slave
        instantiated slaves; their ``instance_name`` values must be unique
    connections : iterable
        ``(src_instance, src_var, dst_instance, dst_var)`` tuples, pairs of
        ``"instance.variable"`` strings, or :class:`quadsim.orchestrator.system.Connection` objects;
        Real variables only
    step_size : float
        macro step h, s (> 0)
    algorithm : {"jacobi", "gauss-seidel"}
        exchange scheme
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
    """

    def __init__(self, slaves: Sequence[Any], connections: Iterable[Any], step_size: float,
                 algorithm: str = "jacobi", decimation: Mapping[str, int] | None = None,
                 t0: float = 0.0, start_values: Mapping[str, Any] | None = None,
                 order: Sequence[str] | None = None, record: Sequence[str] | None = None,
                 record_every: int = 1,
                 progress: Callable[[float], None] | None = None) -> None:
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

    def _plans(self) -> tuple[np.ndarray, list[_Plan], np.ndarray]:
        """Output buffer, per-slave plans (in ``slaves`` order) and record indices."""
        out_names: dict[str, list[str]] = {s.instance_name: [] for s in self.slaves}
        for a, va, _, _ in self.connections:
            if va not in out_names[a]:
                out_names[a].append(va)
        for key in self.record:
            inst, _, var = key.partition(".")
            if var not in out_names[inst]:
                out_names[inst].append(var)
        offset: dict[tuple[str, str], int] = {}
        slices: dict[str, slice] = {}
        i = 0
        for s in self.slaves:
            start = i
            for v in out_names[s.instance_name]:
                offset[(s.instance_name, v)] = i
                i += 1
            slices[s.instance_name] = slice(start, i)
        outbuf = np.zeros(i, dtype=np.float64)
        plans: list[_Plan] = []
        for s in self.slaves:
            name = s.instance_name
            ins = [(vb, offset[(a, va)]) for a, va, b, vb in self.connections if b == name]
            in_names = [vb for vb, _ in ins]
            src = np.array([o for _, o in ins], dtype=np.int64)
            inbuf = np.zeros(len(ins), dtype=np.float64)
            set_in = get_out = None
            if in_names:
                binder = getattr(s, "bind_inputs", None)
                set_in = binder(in_names, inbuf) if binder else \
                    _default_bind_inputs(s, in_names, inbuf)
            if out_names[name]:
                view = outbuf[slices[name]]
                binder = getattr(s, "bind_outputs", None)
                get_out = binder(out_names[name], view) if binder else \
                    _default_bind_outputs(s, out_names[name], view)
            n = self.decimation[name]
            plans.append(_Plan(s, name, n, n * self.step_size, src, inbuf, set_in, get_out,
                               s.do_step))
        rec_idx = np.array([offset[(k.partition(".")[0], k.partition(".")[2])]
                            for k in self.record], dtype=np.int64)
        return outbuf, plans, rec_idx

    def run(self, stop_time: float) -> Results:
        """Run from t0 to ``stop_time`` (s) and return the recorded :class:`Results`.

        Raises
        ------
        SimulationError
            a slave or the master failed; ``.results`` holds the rows recorded so far
        ValueError
            ``stop_time`` is not t0 plus an integer number of macro steps
        """
        n_steps = self.n_steps(stop_time)
        h = self.step_size
        t0 = self.t0
        every = self.record_every
        n_rows = 1 + n_steps // every + (1 if n_steps % every else 0)
        rec = np.empty((n_rows, 1 + len(self.record)), dtype=np.float64)
        row = 0
        current: str | None = None
        t = t0
        try:
            for s in self.slaves:
                current = s.instance_name
                s.setup_experiment(t0)
                s.enter_initialization_mode()
                if self.start_values[current]:
                    s.set_values(self.start_values[current])
            for s in self.slaves:
                current = s.instance_name
                s.exit_initialization_mode()
            outbuf, plans, rec_idx = self._plans()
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
            rec[0, 0] = t0
            take(rec_idx, out=rec[0, 1:])
            row = 1
            current = None
            progress = self.progress
            report_every = max(1, -(-n_steps // PROGRESS_CALLS))  # ceil: <= 100 calls
            jacobi = self.algorithm == "jacobi"
            # tuples for the inner loop: no attribute lookups per step
            steppers = [(p.name, p.n, p.h, p.src, p.inbuf, p.set_in, p.do_step, p.get_out)
                        for p in (plans if jacobi else gs_plans)]
            getters = [(p.name, p.n, p.get_out) for p in plans if p.get_out is not None]
            for k in range(n_steps):
                t = t0 + k * h
                if jacobi:
                    for name, n, hs, src, inbuf, set_in, do_step, _g in steppers:
                        if k % n == 0:
                            current = name
                            if set_in is not None:
                                take(src, out=inbuf)
                                set_in()
                            do_step(t, hs)
                    k1 = k + 1
                    for name, n, get_out in getters:
                        if k1 % n == 0:
                            current = name
                            get_out()
                else:
                    k1 = k + 1
                    for name, n, hs, src, inbuf, set_in, do_step, get_out in steppers:
                        current = name
                        if k % n == 0:
                            if set_in is not None:
                                take(src, out=inbuf)
                                set_in()
                            do_step(t, hs)
                        if get_out is not None and k1 % n == 0:
                            get_out()
                current = None
                k1 = k + 1
                if k1 % every == 0 or k1 == n_steps:
                    r = rec[row]
                    r[0] = t0 + k1 * h
                    take(rec_idx, out=r[1:])
                    row += 1
                if progress is not None and k1 % report_every == 0:
                    progress(k1 / n_steps)
            if progress is not None and n_steps % report_every:
                progress(1.0)
            return Results.from_columns(self.record, rec[:row])
        except Exception as exc:
            partial = Results.from_columns(self.record, rec[:row].copy(), complete=False,
                                           reason=str(exc))
            if isinstance(exc, SlaveError):
                message = exc.detail  # the component is named by the SimulationError
                component = exc.instance_name
            else:
                message = f"{type(exc).__name__}: {exc}"
                component = current
            partial.reason = message
            raise SimulationError(component, t, message, partial) from exc
        finally:
            self._shutdown()

    def _shutdown(self) -> None:
        """terminate() then free() every slave; log (never raise) what fails here."""
        for s in self.slaves:
            for method in ("terminate", "free"):
                try:
                    getattr(s, method)()
                except Exception as exc:  # a slave in an error state may refuse terminate
                    logger.warning("%s: %s() failed: %s", s.instance_name, method, exc)
