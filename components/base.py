"""The component contract: a hybrid model written once, stepped three ways.

Every subsystem (plant, motor, battery, sensor, controller, pilot) is a :class:`Model` subclass
that defines *pure functions* of (time, continuous state, discrete state, inputs, parameters):

``derivatives(t, x, d, u) -> dx``
    continuous-state derivatives, including the "integrator with limits" rule (a state sitting
    on a limit with its derivative pushing outward has derivative 0, spec 1.3)
``constrain(x) -> x``
    projection after every integration sub-step: limits (clamp) and angle wrapping
``update(t, x, d, u) -> d``
    the discrete (sampled) part, called at every sample instant ``t = k*sample_period``
    (1 ms counters, held noise samples, discrete controllers) *before* integrating from there
``output(t, x, d, u) -> y``
    outputs, in the order of :attr:`Model.outputs`; may depend on the inputs (direct feedthrough)

``x`` is a list of floats (continuous states, order of :attr:`state_names`), ``d`` is a list of
floats (discrete states), ``u`` and ``y`` are tuples of floats in the order of
:attr:`inputs`/:attr:`outputs`. Plain Python floats are used on purpose: these vectors are short
(2 to 12 entries) and scalar float arithmetic is several times faster than numpy there.

The stepping, shared by every path, is :meth:`Model.step`: it advances from ``t`` to ``t + h``
with the inputs held (zero-order hold), splitting the interval at the sample instants and using
classical RK4 sub-steps no longer than ``max_substep`` (the motor needs <= 1e-4 s, spec 3.5.4).
The FMU adapters call it inside ``do_step``; the in-process path calls the same adapters; the
ground-truth solver (orchestrator.truth) integrates the concatenated ``derivatives`` of all
components at a small step and calls ``update`` at the sample instants.

Time inside a step is handled with integers: sample instants are ``k * sample_period`` with
integer ``k``, found with a tolerance of 1e-9 of the period so that 0.001*3 counts as a sample.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Sequence

from .units import check_params

__all__ = ["Port", "Model", "rk4"]

Vector = list  # list[float]


@dataclass(frozen=True)
class Port:
    """One input or output of a component: name (snake_case, the FMU variable and SSD
    connector name), unit, description and start value."""

    name: str
    unit: str
    description: str
    start: float = 0.0


def rk4(f, t: float, x: Vector, h: float, constrain=None) -> Vector:
    """One classical Runge-Kutta step of ``x' = f(t, x)`` over ``h``; ``constrain`` projects
    the result (limits, wrapping)."""
    n = len(x)
    k1 = f(t, x)
    x2 = [x[j] + 0.5 * h * k1[j] for j in range(n)]
    k2 = f(t + 0.5 * h, x2)
    x3 = [x[j] + 0.5 * h * k2[j] for j in range(n)]
    k3 = f(t + 0.5 * h, x3)
    x4 = [x[j] + h * k3[j] for j in range(n)]
    k4 = f(t + h, x4)
    h6 = h / 6.0
    xn = [x[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]) for j in range(n)]
    return constrain(xn) if constrain is not None else xn


class Model:
    """Base class of every component. Subclasses set the class attributes and override the
    pure functions; instances hold the parameters and the current state.

    Class attributes
    ----------------
    Params : type
        frozen dataclass of parameters (fields made with ``units.si``/``switch``/``choice``)
    inputs, outputs : tuple[Port, ...]
        the FMU variable contract (DESIGN.md section 2)
    state_names : tuple[str, ...]
        continuous states (with ``state_units``)
    discrete_names : tuple[str, ...]
        discrete states
    sample_period : float or None
        period of :meth:`update` in s; None if the model has no sampled part
    max_substep : float
        longest RK4 sub-step, s
    """

    Params: ClassVar[type]
    inputs: ClassVar[tuple[Port, ...]] = ()
    outputs: ClassVar[tuple[Port, ...]] = ()
    state_names: ClassVar[tuple[str, ...]] = ()
    state_units: ClassVar[tuple[str, ...]] = ()
    discrete_names: ClassVar[tuple[str, ...]] = ()
    sample_period: ClassVar[float | None] = None
    max_substep: ClassVar[float] = 1e-3

    def __init__(self, params: Any = None, name: str = "") -> None:
        self.p = params if params is not None else self.Params()
        self.name = name or type(self).__name__.lower()
        check_params(self.p, self.name)
        self.validate_params(self.p)
        self.reset()

    # ---- to be overridden -------------------------------------------------------------
    def validate_params(self, p: Any) -> None:
        """Extra parameter checks beyond the field metadata; raise units.ParameterError."""

    def initial_state(self) -> Vector:
        """Continuous state at t0 (default: zeros)."""
        return [0.0] * len(self.state_names)

    def initial_discrete(self) -> Vector:
        """Discrete state at t0 (default: zeros)."""
        return [0.0] * len(self.discrete_names)

    def derivatives(self, t: float, x: Vector, d: Vector, u: Sequence[float]) -> Vector:
        return []

    def constrain(self, x: Vector) -> Vector:
        return x

    def update(self, t: float, x: Vector, d: Vector, u: Sequence[float]) -> Vector:
        return d

    def output(self, t: float, x: Vector, d: Vector, u: Sequence[float]) -> tuple:
        raise NotImplementedError

    def substep_for(self, p: Any) -> float:
        """Longest RK4 sub-step for these parameters (override to make it a parameter)."""
        return self.max_substep

    # ---- shared machinery -------------------------------------------------------------
    def reset(self, t0: float = 0.0) -> None:
        """Put the model in its initial state at time ``t0``."""
        self.t = t0
        self.x = self.initial_state()
        self.d = self.initial_discrete()
        self.u = tuple(port.start for port in self.inputs)
        self._next_sample = 0  # index k of the next sample instant k*sample_period to process
        if self.sample_period is not None:
            self._next_sample = self._first_sample_index(t0)

    def _first_sample_index(self, t: float) -> int:
        Ts = self.sample_period
        return int(math.ceil(t / Ts - 1e-9))

    def set_inputs(self, u: Sequence[float]) -> None:
        self.u = tuple(u)

    def current_output(self) -> tuple:
        """Outputs at the current time, state and inputs."""
        return self.output(self.t, self.x, self.d, self.u)

    def step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h`` with the inputs held (zero-order hold)."""
        u = self.u
        d = self.d
        x = self.x
        hmax = self.substep_for(self.p)
        t_end = t + h
        has_x = bool(self.state_names)

        def f(tt, xx, _d=None):
            return self.derivatives(tt, xx, dref[0], u)

        dref = [d]
        segments: list[tuple[float, float, bool]] = []  # (start, end, sample at start)
        if self.sample_period is None:
            segments.append((t, t_end, False))
        else:
            Ts = self.sample_period
            k = self._next_sample
            start = t
            while True:
                ts = k * Ts
                if ts > t_end - 1e-9 * Ts:
                    break
                if ts > start + 1e-9 * Ts:
                    segments.append((start, ts, False))
                    start = ts
                segments.append((ts, ts, True))
                k += 1
            if t_end > start + 1e-12:
                segments.append((start, t_end, False))
            self._next_sample = k
        for a, b, is_sample in segments:
            if is_sample:
                dref[0] = self.update(a, x, dref[0], u)
                continue
            if not has_x:
                continue
            span = b - a
            n = max(1, int(math.ceil(span / hmax - 1e-9)))
            hs = span / n
            for j in range(n):
                x = rk4(f, a + j * hs, x, hs, self.constrain)
        self.x = x
        self.d = dref[0]
        self.t = t_end

    # ---- state save / restore (FMI get/setFMUstate) -----------------------------------
    def get_state(self) -> dict:
        """Everything needed to continue (deep copy)."""
        return copy.deepcopy({k: v for k, v in self.__dict__.items() if k != "p"})

    def set_state(self, state: dict) -> None:
        self.__dict__.update(copy.deepcopy(state))

    def with_params(self, **changes: Any) -> Any:
        """A copy of the parameters with ``changes`` applied."""
        return dataclasses.replace(self.p, **changes)
