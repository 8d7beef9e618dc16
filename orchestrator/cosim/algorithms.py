"""Exchange algorithms: how the slaves exchange and step over a macro step.

An algorithm is built on the execution's exchange layout (:class:`~.exchange.Layout`: the
output buffer and one :class:`Plan` a slave: decimation, the bound input and output transfers,
``do_step``). The execution calls

- ``initialize(t0, h, n_steps, record_every, sink)`` once: the initial exchange (every slave's
  ``t0`` outputs, then once through the Gauss-Seidel order each slave's inputs set and its
  outputs re-read);
- ``step(k, limit) -> int`` until the run is done: macro steps from ``k`` (one for the Python
  algorithms, a chunk for the C kernel, never past ``limit``), returning the number of steps
  done after them;
- ``suspend()``/``resume()`` around a manipulator's changes, ``close()`` at the end.

It records in ``current`` the instance it is calling and in ``time`` the start of the step it
is making, so that a failure names both. Adding an algorithm is one class here and one entry
in :data:`ALGORITHMS` (or a branch of :func:`choose`).

Jacobi
    every slave reads the outputs available at ``t_k`` (those of the previous macro step), then
    all slaves step; outputs are read after all steps (libcosim's fixed-step algorithm).
Gauss-Seidel
    slaves step one after the other in a fixed order; a slave reads the outputs its
    predecessors in the order have just produced for ``t_{k+1}``.

Multirate: a slave with decimation ``n`` steps at ``k % n == 0`` over ``n*h`` with its inputs
held, and publishes its outputs at the end of macro step ``k + n - 1``.

Couplings: both schemes above hold every input constant over the macro step (a zero-order
hold, coupling ``zoh``). :class:`FastLoop` (coupling ``ramp``) is the one alternative: the
same scheme for every slave but a *fast loop* of slaves (the motors and the battery), which it
steps ``N`` times per macro step, exchanging among themselves at every sub-step, with their
inputs from outside the loop as first-order holds (ramps) over the macro step instead of
constants.

The C kernel (:class:`Kernel`) is Jacobi or Gauss-Seidel with the zero-order hold in
``loop.c``, for runs whose slaves are all native FMUs or compiled twins: the same calls in the
same order, so the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["Plan", "Algorithm", "Jacobi", "GaussSeidel", "ALGORITHMS", "FastLoopSpec",
           "FastLoop", "Kernel", "KERNEL_CHUNKS", "choose"]


@dataclass
class Plan:
    """Precomputed exchange data of one slave."""

    slave: Any
    name: str
    n: int                      # decimation factor
    h: float                    # its communication step, s
    src: np.ndarray             # indices into the output buffer for each Real input, int64
    inbuf: np.ndarray           # input values, float64
    set_in: Callable[[], None] | None
    get_out: Callable[[], None] | None
    do_step: Callable[[float, float], Any]
    in_names: Sequence[str] = ()   # the Real inputs, in the order of ``src``
    out_names: Sequence[str] = ()  # the Real outputs, read into buffer[out_off:]
    out_off: int = 0
    sources: tuple[str, ...] = ()  # instance feeding each Real input (same order as src)


class Algorithm:
    """Base class: how the slaves of a :class:`~.exchange.Layout` exchange and step.

    The execution calls :meth:`initialize` once (after every slave left initialisation mode),
    then :meth:`step` until the run is done, with :meth:`suspend`/:meth:`resume` around the
    manipulators' changes and :meth:`close` at the end, whatever happened.

    Attributes
    ----------
    current : str or None
        the instance being called (a failure names it)
    time : float
        the start of the macro step being made, s (the time a failure is reported at)
    records_rows : bool
        the algorithm hands the recorded rows of its steps to the ``sink`` itself (the C
        kernel); otherwise the execution samples the buffer after each step
    """

    name = ""
    records_rows = False

    def __init__(self, layout: Any) -> None:
        self.layout = layout
        self.plans = list(layout.plans)
        self.order = list(layout.order)
        self.take = layout.buffer.take  # bound: numpy.take's wrapper costs ~0.7 us a call
        self.current: str | None = None
        self.t0 = 0.0
        self.h = 1.0
        self.time = 0.0

    def initialize(self, t0: float, step_size: float, n_steps: int, record_every: int,
                   sink: Callable[[np.ndarray], None]) -> None:
        """The initial exchange: every slave's outputs at ``t0``, then once through the
        Gauss-Seidel order each slave's inputs set from its sources and its outputs re-read
        (direct feedthrough). Every input then starts from its source's ``t0`` output."""
        self.t0, self.h, self.time = float(t0), float(step_size), float(t0)
        take = self.take
        for p in self.plans:
            self.current = p.name
            if p.get_out is not None:
                p.get_out()
        for p in self.order:
            self.current = p.name
            if p.set_in is not None:
                take(p.src, out=p.inbuf)
                p.set_in()
                if p.get_out is not None:
                    p.get_out()
        self.current = None

    def step(self, k: int, limit: int) -> int:
        """Make macro steps from ``k`` (at least one, none at or past ``limit`` unless
        ``limit <= k``); returns the number of steps done after them (``k + 1`` for one
        step). Macro step ``k`` runs from ``t_k = t0 + k*h``."""
        raise NotImplementedError

    def suspend(self) -> None:
        """Hand the slaves' state back to the slaves (a manipulator is about to set values)."""

    def resume(self) -> None:
        """Take the slaves' state over again after :meth:`suspend`."""

    def close(self) -> None:
        """The run is over (completed or not)."""


class Jacobi(Algorithm):
    """All slaves step on the outputs of the previous macro step."""

    name = "jacobi"

    def __init__(self, layout: Any) -> None:
        super().__init__(layout)
        self._steppers = [(p.name, p.n, p.h, p.src, p.inbuf, p.set_in, p.do_step)
                          for p in self.plans]
        self._getters = [(p.name, p.n, p.get_out) for p in self.plans if p.get_out is not None]

    def step(self, k: int, limit: int) -> int:
        take = self.take
        t = self.time = self.t0 + k * self.h
        for name, n, hs, src, inbuf, set_in, do_step in self._steppers:
            if k % n == 0:
                self.current = name
                if set_in is not None:
                    take(src, out=inbuf)
                    set_in()
                do_step(t, hs)
        k1 = k + 1
        for name, n, get_out in self._getters:
            if k1 % n == 0:
                self.current = name
                get_out()
        self.current = None
        return k + 1


class GaussSeidel(Algorithm):
    """Slaves step in ``order``, each on its predecessors' fresh outputs."""

    name = "gauss-seidel"

    def __init__(self, layout: Any) -> None:
        super().__init__(layout)
        self._steppers = [(p.name, p.n, p.h, p.src, p.inbuf, p.set_in, p.do_step, p.get_out)
                          for p in self.order]

    def step(self, k: int, limit: int) -> int:
        take = self.take
        t = self.time = self.t0 + k * self.h
        k1 = k + 1
        for name, n, hs, src, inbuf, set_in, do_step, get_out in self._steppers:
            self.current = name
            if k % n == 0:
                if set_in is not None:
                    take(src, out=inbuf)
                    set_in()
                do_step(t, hs)
            if get_out is not None and k1 % n == 0:
                get_out()
        self.current = None
        return k + 1


ALGORITHMS: dict[str, type[Algorithm]] = {cls.name: cls for cls in (Jacobi, GaussSeidel)}
"""Name (``--algorithm``) -> class."""


@dataclass(frozen=True)
class FastLoopSpec:
    """What :class:`FastLoop` sub-steps: made by the assembly, read by the master.

    Attributes
    ----------
    instances : tuple of str
        the slaves of the fast loop (decimation 1 each)
    substeps : int
        sub-steps per macro step, N >= 1 (each of h/N)
    hold : tuple of str
        sources whose outputs the loop holds instead of ramping (piecewise-constant signals:
        the scheduled inputs' signal source)
    """

    instances: tuple[str, ...]
    substeps: int = 4
    hold: tuple[str, ...] = ()


class FastLoop(Algorithm):
    """The base scheme (Jacobi or Gauss-Seidel) at h, with a fast loop stepped at h/N inside.

    Every slave outside the loop exchanges exactly as under the base scheme. The loop's
    slaves step ``N`` times over ``h/N`` per macro step and exchange among themselves after
    every sub-step (in the base scheme's way: Gauss-Seidel in ``order``, Jacobi on the
    previous sub-step's outputs). An input of the loop driven from outside it is a ramp, a
    first-order hold over the macro step, sampled at the end of each sub-step
    (``theta = (j + 1)/N``)::

        u(t_k + theta*h) = y_k + theta*(y_{k+1} - y_k)          source already stepped
        u(t_k + theta*h) = y_k + theta*(y_k - y_{k-1})          otherwise (extrapolated)

    Under Gauss-Seidel a source earlier in the order than the loop has already published
    ``y_{k+1}`` (the controller's commands in the quadcopter): the ramp interpolates between
    two values the zero-order hold would use one at a time. Under Jacobi, or for a source
    later in the order, it extrapolates to first order from the last two communication
    points (the first step holds). Sources in ``spec.hold`` and decimated sources are held.

    The loop runs at the position of its first member in ``order`` (Gauss-Seidel) or after the
    other slaves have stepped (Jacobi). A slave that steps before it (the plant, on the motor
    speeds) would hold the loop's output ``y_k`` over its step, half a step late on average;
    it gets the mean of the same first-order extrapolation over its step instead, the
    midpoint value ``y_k + (y_k - y_{k-1})/2`` (``y_k`` on the first step). A slave after the
    loop in the Gauss-Seidel order reads the loop's fresh ``y_{k+1}``, as usual.

    While the loop runs, the ramped entries of the output buffer hold the ramp's value; the
    true outputs are put back before anyone else reads them (the results are the slaves'
    outputs at the communication points).
    """

    name = "fast-loop"

    def __init__(self, layout: Any, *, base: str, spec: FastLoopSpec,
                 step_size: float) -> None:
        super().__init__(layout)
        buffer = layout.buffer
        if base not in ALGORITHMS:
            raise ValueError(f"fast loop: unknown base algorithm {base!r}")
        n = int(spec.substeps)
        if n != spec.substeps or n < 1:
            raise ValueError(f"fast loop: substeps must be a positive integer, got "
                             f"{spec.substeps!r}")
        by_name = {p.name: p for p in self.plans}
        fast = set(spec.instances)
        unknown = sorted(fast - by_name.keys())
        if unknown:
            raise ValueError(f"fast loop: no instance {', '.join(unknown)}")
        for name in sorted(fast):
            if by_name[name].n != 1:
                raise ValueError(f"fast loop: {name} has decimation {by_name[name].n}; the "
                                 "loop's slaves step at every macro step")
        self.gauss_seidel = base == GaussSeidel.name
        self.buffer = buffer
        self.substeps = n
        self.hs = step_size / n
        members = [p for p in self.order if p.name in fast]
        first = next((i for i, p in enumerate(self.order) if p.name in fast), len(self.order))
        outside = [p for p in self.order if p.name not in fast]
        if self.gauss_seidel:
            before = [p for p in self.order[:first] if p.name not in fast]
            after = [p for p in self.order[first:] if p.name not in fast]
        else:
            before, after = outside, []
        self._before, self._members, self._after = before, members, after
        stepped_first = {p.name for p in before} if self.gauss_seidel else set()
        ramped: dict[int, bool] = {}  # output-buffer index -> interpolate (else extrapolate)
        for p in members:
            for idx, src in zip(p.src.tolist(), p.sources):
                if src in fast or src in spec.hold or src not in by_name or by_name[src].n != 1:
                    continue
                ramped[idx] = src in stepped_first
        # slaves stepping before the loop: their inputs from it, extrapolated to mid-step
        self._midpoint: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for p in before:
            pos = [i for i, src in enumerate(p.sources) if src in fast]
            if pos:
                self._midpoint[p.name] = (np.array(pos, dtype=np.int64), p.src[pos])
        self._previous: dict[str, np.ndarray] = {}
        self._idx = np.array(sorted(ramped), dtype=np.int64)
        self._interp = np.array([ramped[i] for i in sorted(ramped)], dtype=bool)
        self._last: np.ndarray | None = None  # ramped outputs at the previous macro step
        self._thetas = [(j + 1) / n for j in range(n)]

    def _step_one(self, p: Plan, k: int, t: float) -> None:
        """One slave outside the loop, as the base scheme steps it."""
        self.current = p.name
        if k % p.n == 0:
            if p.set_in is not None:
                self.take(p.src, out=p.inbuf)
                mid = self._midpoint.get(p.name)
                if mid is not None:
                    pos, idx = mid
                    y_k = self.buffer.take(idx)
                    y_prev = self._previous.get(p.name, y_k)
                    p.inbuf[pos] = y_k + 0.5 * (y_k - y_prev)
                    self._previous[p.name] = y_k
                p.set_in()
            p.do_step(t, p.h)
        if self.gauss_seidel and p.get_out is not None and (k + 1) % p.n == 0:
            p.get_out()

    def step(self, k: int, limit: int) -> int:
        t = self.time = self.t0 + k * self.h
        take, buf, idx = self.take, self.buffer, self._idx
        y_k = buf.take(idx)
        for p in self._before:
            self._step_one(p, k, t)
        # ---- the fast loop: N sub-steps, ramped inputs written into the buffer meanwhile
        y_now = buf.take(idx)
        y_prev = self._last if self._last is not None else y_k
        slope = np.where(self._interp, y_now - y_k, y_k - y_prev)
        self._last = y_k
        hs = self.hs
        members = self._members
        for j, theta in enumerate(self._thetas):
            if len(idx):
                buf[idx] = y_k + theta * slope
            ts = t + j * hs
            for p in members:
                self.current = p.name
                if p.set_in is not None:
                    take(p.src, out=p.inbuf)
                    p.set_in()
                p.do_step(ts, hs)
                if self.gauss_seidel and p.get_out is not None:
                    p.get_out()
            if not self.gauss_seidel:
                for p in members:
                    if p.get_out is not None:
                        self.current = p.name
                        p.get_out()
        if len(idx):
            buf[idx] = y_now
        for p in self._after:
            self._step_one(p, k, t)
        if not self.gauss_seidel:
            k1 = k + 1
            for p in self._before:
                if p.get_out is not None and k1 % p.n == 0:
                    self.current = p.name
                    p.get_out()
        self.current = None
        return k + 1


class Kernel(Algorithm):
    """The zero-order-hold exchange in C (``qs_run`` of ``loop.c``): Jacobi or Gauss-Seidel
    over native FMUs (their raw FMI functions) and compiled twins, with the same calls in the
    same order as :class:`Jacobi` and :class:`GaussSeidel`, hence the same numbers.

    :meth:`step` runs a chunk of macro steps per call: up to ``limit`` (the next manipulation
    or observer call), at most :data:`KERNEL_CHUNKS` chunks a run; a SIGINT or SIGTERM stops a
    chunk before its next macro step (``KernelRun``). The rows recorded in C go to the
    ``sink`` in blocks.
    """

    name = "kernel"
    records_rows = True

    def __init__(self, layout: Any, *, jacobi: bool) -> None:
        super().__init__(layout)
        self.jacobi = bool(jacobi)
        self._run: Any = None

    def initialize(self, t0: float, step_size: float, n_steps: int, record_every: int,
                   sink: Callable[[np.ndarray], None]) -> None:
        super().initialize(t0, step_size, n_steps, record_every, sink)
        from quadsim.orchestrator.cosim.compiled import KernelRun

        self._chunk = max(1, -(-n_steps // KERNEL_CHUNKS))
        self._run = KernelRun(self.plans, self.layout.order_index, self.jacobi,
                              self.layout.buffer, self.layout.record_index, t0, step_size,
                              n_steps, record_every, self._chunk)
        self._sink = sink

    def step(self, k: int, limit: int) -> int:
        end = min(limit, (k // self._chunk + 1) * self._chunk)
        rows, reached, error = self._run.steps(k, end)
        self.time = self.t0 + reached * self.h
        if len(rows):
            self._sink(rows)
        if error is not None:
            raise error
        return reached  # end, or fewer when a signal stopped the chunk (loop.c)

    def suspend(self) -> None:
        self._run.sync_back()

    def resume(self) -> None:
        self._run.sync_forward()

    def close(self) -> None:
        if self._run is not None:
            self._run.close()


#: the C kernel runs a run in at most this many chunks (between them: signals, progress)
KERNEL_CHUNKS = 100


def choose(layout: Any, algorithm: str, *, step_size: float,
           fast_loop: FastLoopSpec | None = None, kernel: bool | None = None) -> Algorithm:
    """The algorithm of a run: the ramp coupling's :class:`FastLoop` when ``fast_loop`` is
    given; else the :class:`Kernel` when asked for (``kernel=True``), or by default when every
    slave is a native FMU or a compiled twin and every value is Real; else the Python
    ``algorithm`` (:data:`ALGORITHMS`)."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {tuple(ALGORITHMS)}, got {algorithm!r}")
    if fast_loop is not None:
        if kernel:
            raise ValueError("the C kernel holds every input over the step (zoh); the ramp "
                             "coupling's fast loop runs in this master")
        return FastLoop(layout, base=algorithm, spec=fast_loop, step_size=step_size)
    if kernel is not False and layout.all_real:
        from quadsim.orchestrator.cosim.compiled import kernel_eligible

        ok = kernel_eligible([p.slave for p in layout.plans])
        if kernel and not ok:
            raise ValueError("the C kernel runs native FMUs and compiled twins only "
                             "(Real connections)")
        if ok:
            return Kernel(layout, jacobi=algorithm == Jacobi.name)
    return ALGORITHMS[algorithm](layout)
