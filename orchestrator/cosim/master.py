"""The fixed-step co-simulation master: :class:`Master` checks a run's set-up and builds its
:class:`~.execution.Execution` (knows nothing about fmpy).

The master is a facade over libcosim's four roles, each a module of its own:

- :mod:`.execution`: the slaves' initialisation in the order ``setup_experiment``,
  ``enter_initialization_mode``, ``set_values`` (every slave), then
  ``exit_initialization_mode`` (every slave); the time loop ``t_k = t0 + k*h`` (integer
  ``k``: no drift); the one end of a run (every observer told once, ``terminate`` and ``free``
  on every slave, failures blamed on a component and a time, SIGINT/SIGTERM as
  :class:`~quadsim.orchestrator.base.errors.RunInterrupted`);
- :mod:`.algorithms`: the initial exchange and the macro steps. Jacobi (every slave reads the
  outputs at ``t_k``), Gauss-Seidel (in a fixed order, each slave reading its predecessors'
  fresh outputs), multirate by integer decimation, the ``ramp`` coupling's
  :class:`~.algorithms.FastLoop`, and the C kernel (:class:`~.algorithms.Kernel`, chosen by
  default when every slave is a native FMU or a compiled twin and every value is Real);
- :mod:`.observers`: the rows (:class:`~.observers.MemoryRecorder`, the results files of
  :mod:`.recorders`) and the progress (:class:`~.observers.ProgressReporter`);
- :mod:`.manipulators`: the values set between steps (:class:`~.manipulators.ScheduledActions`,
  the ``actions`` argument).

The exchange layout (one float64 output buffer, one plan a slave) is :mod:`.exchange`.

The Gauss-Seidel order is the explicit ``order`` argument or :func:`gauss_seidel_order` of the
connection graph (edge: source component -> destination component). The recorded variables
are ``record`` (default: every output the slaves declare in ``output_names``, else the
connected outputs).
"""

from __future__ import annotations

import functools
import math
from typing import Any, Callable, Iterable, Mapping, Sequence

from quadsim.orchestrator.base import defaults
from quadsim.orchestrator.cosim import algorithms
from quadsim.orchestrator.cosim.algorithms import ALGORITHMS as _ALGORITHM_CLASSES
from quadsim.orchestrator.cosim.algorithms import FastLoopSpec
from quadsim.orchestrator.cosim.execution import Execution
from quadsim.orchestrator.cosim.manipulators import ACTION_TOLERANCE, ScheduledActions
from quadsim.orchestrator.cosim.observers import PROGRESS_CALLS, ProgressReporter
from quadsim.orchestrator.cosim.protocol import Slave
from quadsim.orchestrator.cosim.results import Results

__all__ = ["Slave", "Master", "ALGORITHMS", "gauss_seidel_order", "parse_connection",
           "STEP_COUNT_TOLERANCE", "ACTION_TOLERANCE", "PROGRESS_CALLS"]

ALGORITHMS = tuple(_ALGORITHM_CLASSES)
#: relative tolerance for the stop time being an integer number of macro steps
STEP_COUNT_TOLERANCE = 1e-9


Endpoint = tuple[str, str, str, str]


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
        exchange scheme (:mod:`.algorithms`; default
        :data:`quadsim.orchestrator.base.defaults.ALGORITHM`)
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
        ``progress(fraction)`` with fraction in [0, 1]: 0.0 at the start, then about every
        0.25 s of wall time and at each hundredth of the run, 1.0 at the end
        (:class:`~.observers.ProgressReporter`)
    actions : sequence of (t, instance, variable, value), optional
        values set during the run (faults, parameter changes): at the first communication
        point ``t_k >= t`` (to 1e-9 s), before that macro step's exchange, with the slave's
        ``set_values`` (a tunable parameter or an input that no connection drives); the
        manipulator :class:`.manipulators.ScheduledActions`
    fast_loop : FastLoopSpec, optional
        the ``ramp`` coupling (:class:`.algorithms.FastLoop`): these slaves step N times per
        macro step on ramped inputs; None (default): every input held over the step (``zoh``)
    kernel : bool, optional
        True: run the steps in the C kernel (:class:`.algorithms.Kernel`; refused when a
        slave is not a native FMU or a compiled twin); False: never; None (default): when
        every slave and value allows it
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

    def execution(self, stop_time: float, observers: Sequence[Any] = (),
                  keep_rows: bool = True) -> Execution:
        """The :class:`~.execution.Execution` of a run to ``stop_time`` (s): these slaves, the
        algorithm (:func:`.algorithms.choose`), ``observers`` (and the progress, when given),
        the ``actions`` as a :class:`~.manipulators.ScheduledActions` manipulator."""
        n_steps = self.n_steps(stop_time)
        watchers = [*observers]
        if self.progress is not None:
            watchers.append(ProgressReporter(self.progress))
        actions = [ScheduledActions(self.actions)] if self.actions else []
        choose = functools.partial(algorithms.choose, algorithm=self.algorithm,
                                   step_size=self.step_size, fast_loop=self.fast_loop,
                                   kernel=self.kernel)
        return Execution(self.slaves, self.connections, self.step_size, t0=self.t0,
                         n_steps=n_steps, order=self.order, decimation=self.decimation,
                         start_values=self.start_values, record=self.record,
                         record_every=self.record_every, algorithm=choose,
                         observers=watchers, manipulators=actions, keep_rows=keep_rows)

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
        return self.execution(stop_time, observers, keep_rows).run()
