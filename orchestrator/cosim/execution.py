"""The execution of a run: the slaves, the algorithm, the observers and the manipulators, and
the time loop that drives them (libcosim's four roles).

An :class:`Execution` owns

- the slaves (:mod:`.protocol`): initialised by :meth:`Execution.initialize` in this order::

      for every slave:  setup_experiment(t0); enter_initialization_mode(); set_values(...)
      for every slave:  exit_initialization_mode()

  and, whatever happens, ``terminate()`` then ``free()`` on every slave at the end (a failure
  in one does not stop the others);
- the exchange layout (:meth:`Execution.layout`, :mod:`.exchange`): the output buffer, one
  plan a slave, the recorded columns;
- the algorithm (:mod:`.algorithms`): the initial exchange, then the macro steps (Jacobi,
  Gauss-Seidel, the ramp coupling's fast loop, or the C kernel, which makes a chunk of steps a
  call);
- the observers (:mod:`.observers`): the rows of the results at ``t0`` and after every
  ``record_every``-th macro step (and the last), the progress;
- the manipulators (:mod:`.manipulators`): values set between macro steps (the ``--at``
  actions).

Time: ``t_k = t0 + k*h`` with an integer ``k`` (never ``t += h``), so there is no drift.

The end of a run is one path (:meth:`Execution.run`): every observer is told once
(``stopped(t)`` then ``finish(error)`` when the run stopped early, ``finish(None)`` when it
completed). A run stops early on

- a failure of a slave or of the execution: :class:`~quadsim.orchestrator.base.errors.SimulationError`
  naming the component and time, carrying the rows of the completed steps;
- a non-finite output (checked after the initial exchange and after every macro step of the
  Python algorithms: one dot product of the buffer with zeros), blamed on the component that
  produced it (the first in the Gauss-Seidel order), whoever refused it afterwards;
- SIGINT or SIGTERM (:mod:`quadsim.orchestrator.base.interrupts`): acted on at the end of the macro
  step (or kernel chunk) during which it arrived, even inside an FMU call, as
  :class:`~quadsim.orchestrator.base.errors.RunInterrupted`, never as a component failure.
"""

from __future__ import annotations

import logging
import math
import signal
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.base import interrupts
from quadsim.orchestrator.cosim.algorithms import Algorithm
from quadsim.orchestrator.cosim.exchange import Layout, build_layout, check_types
from quadsim.orchestrator.cosim.observers import MemoryRecorder, RunInfo
from quadsim.orchestrator.cosim.results import Results
from quadsim.orchestrator.base.errors import (ResultsWriteError, RunInterrupted, SimulationError,
                                         SlaveError)

__all__ = ["Execution"]

logger = logging.getLogger(__name__)

Endpoint = tuple[str, str, str, str]


class _NonFinite(Exception):
    """An output read in this macro step is NaN or infinite (explained by the execution)."""


class _Stop(Exception):
    """A signal is pending: stop at the end of this macro step."""


class Execution:
    """One run of ``n_steps`` macro steps of ``step_size`` from ``t0``.

    Parameters
    ----------
    slaves : sequence of Slave
        with unique ``instance_name`` values
    connections : sequence of (src_instance, src_variable, dst_instance, dst_variable)
    step_size, t0 : float
        macro step h and start time, s
    n_steps : int
        macro steps of the run
    order : sequence of str
        the Gauss-Seidel order (every instance once)
    decimation : mapping of str to int
        instance -> its integer factor n (communication step n*h), every instance
    start_values : mapping of str to mapping
        instance -> ``{variable: value}`` set in initialisation mode
    record : sequence of str
        ``"instance.variable"`` columns of the results
    record_every : int
        a row every this many macro steps (and after the last)
    algorithm : callable
        ``algorithm(layout) -> Algorithm`` (:func:`.algorithms.choose`)
    observers, manipulators : sequence
        besides the execution's own :class:`MemoryRecorder` (``keep_rows``: every row, else
        the last one)
    """

    def __init__(self, slaves: Sequence[Any], connections: Sequence[Endpoint],
                 step_size: float, *, t0: float, n_steps: int, order: Sequence[str],
                 decimation: Mapping[str, int], start_values: Mapping[str, Mapping[str, Any]],
                 record: Sequence[str], record_every: int,
                 algorithm: Callable[[Layout], Algorithm], observers: Sequence[Any] = (),
                 manipulators: Sequence[Any] = (), keep_rows: bool = True) -> None:
        self.slaves = list(slaves)
        self.by_name = {s.instance_name: s for s in self.slaves}
        self.connections = list(connections)
        self.step_size, self.t0 = float(step_size), float(t0)
        self.n_steps = int(n_steps)
        self.order = list(order)
        self.decimation = dict(decimation)
        self.start_values = start_values
        self.record = list(record)
        self.record_every = int(record_every)
        self.memory = MemoryRecorder(keep_rows)
        self.observers = [self.memory, *observers]
        self.manipulators = list(manipulators)
        self.choose = algorithm
        self.algorithm: Algorithm | None = None
        self.current: str | None = None  # the instance being called outside the algorithm
        self._layout: Layout | None = None
        self._started = False
        self._made = 0  # macro steps the time loop has completed

    # ---- the public steps of a run --------------------------------------------------------
    def initialize(self) -> None:
        """Check the connections' types, then set up, enter initialisation, set the start
        values of every slave in turn, then leave initialisation mode, every slave in turn."""
        check_types(self.by_name, self.connections)
        for s in self.slaves:
            self.current = s.instance_name
            s.setup_experiment(self.t0)
            s.enter_initialization_mode()
            if self.start_values.get(self.current):
                s.set_values(self.start_values[self.current])
        for s in self.slaves:
            self.current = s.instance_name
            s.exit_initialization_mode()

    def layout(self) -> Layout:
        """The exchange layout (made once, after :meth:`initialize`)."""
        if self._layout is None:
            self._layout = build_layout(self.slaves, self.connections, self.decimation,
                                        self.step_size, self.record, self.order)
        return self._layout

    def where(self) -> tuple[str | None, float]:
        """(the component being called, the start of the macro step being made, s)."""
        a = self.algorithm
        return (self._who(), a.time if a is not None else self.t0)

    def run(self) -> Results:
        """Initialise, run every macro step, and return the recorded :class:`Results`.

        Raises :class:`SimulationError` or :class:`RunInterrupted` (``.results``: the rows
        recorded so far), see the module docstring."""
        signals = interrupts.state
        signals.where = self.where
        try:
            try:
                self._start()
                self._loop()
            except BaseException as exc:  # Terminated is a KeyboardInterrupt
                return self._end(exc)
            return self._end(None)
        finally:
            signals.where = None
            if self.algorithm is not None:
                self.algorithm.close()
            self._shutdown()

    # ---- the run ------------------------------------------------------------------------
    def _start(self) -> None:
        self.initialize()
        layout = self.layout()
        self.algorithm = algorithm = self.choose(layout)
        info = RunInfo(layout.record_names, layout.string_names, self.t0, self.step_size,
                       self.n_steps, self.record_every)
        for w in self.observers:
            w.start(info)
        self._started = True
        self._sample = self._sampler(layout)
        algorithm.initialize(self.t0, self.step_size, self.n_steps, self.record_every,
                             self._sample_block)
        self.current = None
        if not math.isfinite(layout.buffer.dot(np.zeros_like(layout.buffer))):
            raise _NonFinite()
        self._sample(self.t0)
        for m in self.manipulators:
            m.start(self.by_name, self.t0, self.step_size, self.n_steps)

    def _loop(self) -> None:
        """The time loop: a step (or a chunk of steps) of the algorithm, the non-finite check,
        the row, the signals; at the steps where one is due, the step observers, the signals,
        then the manipulators (:meth:`_events`)."""
        assert self.algorithm is not None and self._layout is not None
        n, every, t0, h = self.n_steps, self.record_every, self.t0, self.step_size
        step, sample, signals = self.algorithm.step, self._sample, interrupts.state
        # outputs . zeros is 0.0 exactly when every output is finite (0*NaN and 0*inf are NaN)
        dot, zeros, isfinite = self._layout.buffer.dot, np.zeros_like(self._layout.buffer), \
            math.isfinite
        check = not self.algorithm.records_rows  # the kernel: its consumers refuse in C
        next_row = n + 1 if self.algorithm.records_rows else min(every, n)
        next_event = self._events(0)
        k = 0
        while k < n:
            k = self._made = step(k, next_event)
            if check and not isfinite(dot(zeros)):
                raise _NonFinite()
            if k >= next_row:
                sample(t0 + k * h)
                next_row = k + every if k + every < n else n  # noqa: FURB136 (faster)
            if k >= next_event:
                next_event = self._events(k)
            elif signals.pending is not None:  # the step is complete and recorded
                raise _Stop()

    def _events(self, k: int) -> int:
        """After ``k`` macro steps: ``step_complete(k)`` of the step observers due, the signals
        (a pending one stops the run here), then the manipulations due before step ``k`` (the
        algorithm hands the slaves' state back meanwhile). Returns the next step at which one
        is due (at most ``n_steps``)."""
        n = self.n_steps
        due = n
        for w in self.observers:
            at = getattr(w, "next_step", None)
            if at is not None:
                if at <= k:
                    w.step_complete(k)
                    at = w.next_step
                due = min(due, at)
        if k and interrupts.state.pending is not None:  # (one before the run: after step 0)
            raise _Stop()
        if k < n and any(m.next_step <= k for m in self.manipulators):
            assert self.algorithm is not None
            self.algorithm.suspend()
            self.algorithm.time = self.t0 + k * self.step_size
            for m in self.manipulators:
                if m.next_step <= k:
                    m.apply(k)
            self.algorithm.resume()
        return min([due, *(m.next_step for m in self.manipulators)])

    def _sampler(self, layout: Layout) -> Callable[[float], None]:
        """``sample(t)``: one row from the buffer to every observer (its lookups made once:
        it runs after every recorded step)."""
        take, index = layout.buffer.take, layout.record_index
        row = np.empty(len(index), dtype=np.float64)
        strings, string_record = layout.strings, layout.string_record
        samplers = [w.sample for w in self.observers]

        def sample(t: float) -> None:
            take(index, out=row)
            texts = tuple(strings.get(k, "") for k in string_record) if string_record else ()
            for fn in samplers:
                fn(t, row, texts)
        return sample

    def _sample_block(self, block: np.ndarray) -> None:
        """Rows the algorithm recorded (time first) to every observer."""
        for w in self.observers:
            sample_block = getattr(w, "sample_block", None)
            if sample_block is not None:
                sample_block(block)
            else:
                for r in block:
                    w.sample(float(r[0]), r[1:], ())

    # ---- the end ------------------------------------------------------------------------
    def _end(self, exc: BaseException | None) -> Results:
        """The one end of a run: tell every observer once, then return the results or raise
        what stopped the run. A results file that cannot be completed fails a run that
        completed (the observers after it are told so)."""
        outcome = self._classify(exc) if exc is not None else None
        if self._started:
            late = self._notify(outcome[0] if outcome is not None else None)
            if outcome is None and late is not None:
                exc, outcome = late, self._classify(late)
        if outcome is None:
            return self.memory.results()
        error, component, message = outcome
        self.memory.error = error
        if not isinstance(exc, (Exception, KeyboardInterrupt)):
            raise exc  # type: ignore[misc]  # SystemExit, GeneratorExit: as they are
        partial = self.memory.results(reason=message)
        if isinstance(error, RunInterrupted):
            error.results = partial
            raise error from None
        raise SimulationError(component, self._time(), message, partial) from exc

    def _notify(self, error: BaseException | None) -> BaseException | None:
        """``stopped(t)`` (a run that stopped early) and ``finish(error)`` to every observer,
        once each. Returns the failure of a ``finish`` of a completed run, if any."""
        late: BaseException | None = None
        for w in self.observers:
            if error is not None:
                stopped = getattr(w, "stopped", None)
                if stopped is not None:
                    try:
                        stopped(self._time())
                    except Exception as inner:
                        logger.warning("observer %r: stopped() failed: %s", w, inner)
            try:
                w.finish(error)
            except Exception as inner:  # an observer must not hide the failure
                if error is not None:
                    logger.warning("observer %r failed to finish: %s", w, inner)
                else:
                    error = late = inner
        return late

    def _classify(self, exc: BaseException) -> tuple[BaseException, str | None, str]:
        """(what the observers are told, the component to blame, the message)."""
        if not isinstance(exc, (Exception, KeyboardInterrupt)):
            return exc, None, ""
        interrupts.acknowledge()  # the run ends here: a pending SIGTERM needs no escalation
        signals = interrupts.state
        signum = signals.pending if signals.pending is not None else signals.received
        if isinstance(exc, interrupts.Terminated):
            signum = signal.SIGTERM
        elif isinstance(exc, KeyboardInterrupt):
            signum = signal.SIGINT if signum is None else signum
        t = self._time()
        if signum is not None and (signals.depth > 0 or not isinstance(exc, Exception)):
            # an interrupt, wherever it landed (an FMU may have turned it into an error)
            at_component, at_time = signals.at if signals.pending is not None \
                else (self._who(), t)
            if isinstance(exc, _Stop) and self._made:
                # stopped at the check after a completed step (the kernel: after the step it
                # was running, loop.c): that step is the one reported, wherever between the
                # last check and this one the signal landed
                at_time = self.t0 + (self._made - 1) * self.step_size
            signals.pending = None
            signals.ending = True  # a further signal must not break the partial results
            error = RunInterrupted(interrupts.signal_name(signum),
                                   interrupts.exit_status(signum), at_component,
                                   at_time if at_time is not None else t)
            return error, at_component, str(error)
        component, message = self._explain(exc, self._who(), t)
        return exc, component, message

    def _explain(self, exc: BaseException, current: str | None, t: float
                 ) -> tuple[str | None, str]:
        """(component to blame, message) of a failure. A non-finite value among the outputs
        read in this step is blamed on the component that produced it (the first in the
        Gauss-Seidel order), whoever refused it afterwards."""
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
        if self._layout is not None:
            blame = self._non_finite(t)
            if blame is not None:
                inst, text = blame
                if component is not None and component != inst and message:
                    text += f"; then {component} failed: {message}"
                return inst, text
        return component, message or f"{type(exc).__name__}"

    def _non_finite(self, t: float) -> tuple[str, str] | None:
        """(producer, text) of the first non-finite output in the buffer, or None."""
        assert self._layout is not None
        buffer, owners = self._layout.buffer, self._layout.owners
        bad = np.flatnonzero(~np.isfinite(buffer))
        if not len(bad):
            return None
        rank = {name: i for i, name in enumerate(self.order)}
        first = min((rank.get(owners[j][0], len(rank)), j) for j in bad)[1]
        inst, var = owners[first]
        others = len({owners[j][0] for j in bad} - {inst})
        text = (f"output {var} became {float(buffer[first])!r} in the macro step from "
                f"t={t:.9g} s (the first non-finite value of the run")
        if others:
            text += f"; {others} other component(s) too"
        return inst, text + ")"

    def _who(self) -> str | None:
        """The instance being called: by the algorithm, a manipulator, or the execution."""
        a = self.algorithm
        if a is not None and a.current is not None:
            return a.current
        for m in self.manipulators:
            if getattr(m, "current", None) is not None:
                return m.current
        return self.current

    def _time(self) -> float:
        return self.algorithm.time if self.algorithm is not None else self.t0

    def _shutdown(self) -> None:
        """terminate() then free() every slave; log (never raise) what fails here."""
        for s in self.slaves:
            for method in ("terminate", "free"):
                try:
                    getattr(s, method)()
                except Exception as exc:  # a slave in an error state may refuse terminate
                    logger.warning("%s: %s() failed: %s", s.instance_name, method, exc)
