"""The component contract: a hybrid model written once, stepped three ways.

Every subsystem (plant, motor, battery, sensor, controller, pilot) is a :class:`Model` subclass
that defines *pure functions* of (time, continuous state, discrete state, inputs, parameters):

``derivatives(t, x, d, u) -> dx``
    continuous-state derivatives, including the "integrator with limits" rule (a state sitting
    on a limit with its derivative pushing outward has derivative 0, Simulink semantics)
``constrain(x) -> x``
    projection after every integration sub-step: limits (clamp) and angle wrapping
``update(t, x, d, u) -> d``
    the discrete (sampled) part, called at every sample instant ``t = k*sample_period``
    (1 ms counters, held noise samples, discrete controllers) *before* integrating from there
``output(t, x, d, u) -> y``
    outputs, in the order of :attr:`Model.outputs`; may depend on the inputs (direct feedthrough)

``x`` is a list of floats (continuous states, order of :attr:`state_names`), ``d`` is a list of
floats (discrete states), ``u`` and ``y`` are tuples of floats in the order of
:attr:`inputs`/:attr:`outputs` (plain Python floats: the vectors have 2 to 12 entries).

The stepping, shared by every path, is :meth:`Model.step`: it advances from ``t`` to ``t + h`` with
the inputs held (zero-order hold), splitting the interval at the sample instants and using classical
RK4 sub-steps no longer than ``max_substep`` (the motor needs <= 1e-4 s, as the thesis models'
MaxStep). The FMU adapters call it inside ``do_step``; the in-process path calls the same adapters;
the ground-truth solver (quadsim.orchestrator.studies.truth) integrates the concatenated
``derivatives`` of all components at a small step and calls ``update`` at the sample instants.

Time inside a step is handled with integers: sample instants are ``k * sample_period`` with
integer ``k``, found with a tolerance of 1e-9 of the period so that 0.001*3 counts as a sample.

One communication step takes at most :data:`MAX_INNER_STEPS` inner intervals (RK4 sub-steps or
sample instants, counted as ``ceil(h/inner_period - 1e-9)``): :meth:`Model.step_refusal` words
the refusal of a longer step, which the FMUs (pythonfmu and the C twins, whose data header
carries the bound and the words) and the run's up-front checks give before any work is done.
A step of 1e6 s at the 1 ms samples would otherwise be 1e9 samples inside one call.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Sequence

from .units import check_params

__all__ = ["Port", "Model", "rk4", "MAX_INNER_STEPS", "STEP_REFUSAL"]

#: the most inner intervals (RK4 sub-steps or sample instants) one communication step may take:
#: a step of 1e6 of them takes 0.07 s of CPU in the C twins' battery and controller (samples)
#: and 0.18 s in the plant (RK4 sub-steps), so an accepted step returns well within a second;
#: the default 1 ms step takes 1 to 20
MAX_INNER_STEPS = 1_000_000

#: the words of a refused step (``str.format`` fields; the C twins get its printf form, fields in
#: this order: h, n, period, bound, largest)
STEP_REFUSAL = ("a step of {h:.6g} s needs {n:.6g} inner sub-steps or samples of {period:.6g} s, "
                "more than the {bound:.0f} one step may take: the largest step that fits is "
                "{largest:.6g} s")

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
    hh = 0.5 * h
    k1 = f(t, x)
    k2 = f(t + hh, [a + hh * b for a, b in zip(x, k1)])
    k3 = f(t + hh, [a + hh * b for a, b in zip(x, k2)])
    k4 = f(t + h, [a + h * b for a, b in zip(x, k3)])
    h6 = h / 6.0
    xn = [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
    return constrain(xn) if constrain is not None else xn


# One RK4 step of x' = deriv(t, x, d, u) (the Model.derivatives signature) for a state of n
# elements, written out element by element; {...} fields are filled by _rk4_step_for.
_RK4_TEMPLATE = """\
def rk4_{n}(deriv, t, x, d, u, h, constrain):
    hh = 0.5 * h
    th = t + hh
    h6 = h / 6.0
    [{x}] = x
    [{a}] = deriv(t, x, d, u)
    [{b}] = deriv(th, [{x_hh_a}], d, u)
    [{c}] = deriv(th, [{x_hh_b}], d, u)
    [{e}] = deriv(t + h, [{x_h_c}], d, u)
    xn = [{x_new}]
    return constrain(xn) if constrain is not None else xn
"""

_RK4_STEPS: dict[int, Any] = {}  # state length -> its generated RK4 step


def _rk4_step_for(n: int):
    """``step(deriv, t, x, d, u, h, constrain) -> x(t + h)``: one classical RK4 step of
    ``x' = deriv(t, x, d, u)`` for states of length ``n``; ``constrain`` (or None) projects the
    result (limits, wrapping).

    The arithmetic is, operation for operation, the textbook form of :func:`rk4`: stage points
    ``x_i + (h/2)*k_i`` (``x_i + h*k_i`` for the last stage) and the update
    ``x_i + h/6*(k1_i + 2*k2_i + 2*k3_i + k4_i)``, evaluated left to right, so the results are
    bitwise those of the list-comprehension form. Only the loop over the elements is written
    out: the function is generated once per length from :data:`_RK4_TEMPLATE` (as
    :mod:`dataclasses` generates its methods), because a list comprehension costs about 0.5 us
    per stage for the 8 to 15 states of the plant, IMU and controller, several times the
    unrolled arithmetic. ``deriv`` must return exactly ``n`` values.
    """
    step = _RK4_STEPS.get(n)
    if step is None:
        idx = range(n)

        def names(prefix: str) -> str:
            return ", ".join(f"{prefix}{i}" for i in idx)

        source = _RK4_TEMPLATE.format(
            n=n, x=names("x"), a=names("a"), b=names("b"), c=names("c"), e=names("e"),
            x_hh_a=", ".join(f"x{i} + hh * a{i}" for i in idx),
            x_hh_b=", ".join(f"x{i} + hh * b{i}" for i in idx),
            x_h_c=", ".join(f"x{i} + h * c{i}" for i in idx),
            x_new=", ".join(f"x{i} + h6 * (a{i} + 2.0 * b{i} + 2.0 * c{i} + e{i})" for i in idx))
        namespace: dict[str, Any] = {}
        # the source is the fixed template above, filled with generated names only
        exec(compile(source, f"<rk4 step, {n} states>", "exec"), namespace)  # noqa: S102
        step = _RK4_STEPS[n] = namespace[f"rk4_{n}"]
    return step


class Model:
    """Base class of every component. Subclasses set the class attributes and override the
    pure functions; instances hold the parameters and the current state.

    Class attributes
    ----------------
    Params : type
        frozen dataclass of parameters (fields made with ``units.si``/``switch``/``choice``)
    inputs, outputs : tuple[Port, ...]
        the FMU variable contract (the FMU's inputs and outputs)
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

    def inner_period(self) -> float:
        """The shortest inner interval of a step, s: the RK4 sub-step (models with continuous
        states) or the sample period, whichever is shorter (inf: no inner loop)."""
        sub = self.substep_for(self.p) if self.state_names else math.inf
        Ts = self.sample_period
        return min(sub, Ts) if Ts is not None else sub

    def step_refusal(self, h: float) -> str | None:
        """None if a step of ``h`` seconds takes at most :data:`MAX_INNER_STEPS` inner
        intervals, else the words of its refusal (:data:`STEP_REFUSAL`)."""
        period = self.inner_period()
        n = math.ceil(h / period - 1e-9) if math.isfinite(h / period) else math.inf
        if not n > MAX_INNER_STEPS:
            return None
        return STEP_REFUSAL.format(h=h, n=n, period=period, bound=MAX_INNER_STEPS,
                                   largest=MAX_INNER_STEPS * period)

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
        """Hold the inputs ``u`` (order of :attr:`inputs`). A shorter sequence leaves the
        trailing inputs at their start values (the plant's wind and the motor's health, added
        after the thesis inputs, default to still air and a healthy motor)."""
        u = tuple(u)
        n = len(self.inputs)
        if len(u) < n:
            u += tuple(port.start for port in self.inputs[len(u):])
        self.u = u

    def current_output(self) -> tuple:
        """Outputs at the current time, state and inputs."""
        return self.output(self.t, self.x, self.d, self.u)

    def integrate(self, t: float, x: Vector, d: Vector, u: Sequence[float],
                  span: float) -> Vector:
        """Continuous state after ``span`` seconds from ``(t, x)`` with ``d`` and ``u`` held.

        The default: ``n = ceil(span/substep_for(p))`` equal RK4 sub-steps, each followed by
        :meth:`constrain`. A model may override this with an exact solution of the same
        ``derivatives`` on the sub-intervals where it applies (the motor's linear regions,
        ``quadsim.components.motor``), falling back to :meth:`rk4_substeps` elsewhere; the stepping
        itself (segments, sample instants, zero-order hold) stays in :meth:`step`.
        """
        n = int(math.ceil(span / self.substep_for(self.p) - 1e-9))
        if n < 1:
            n = 1
        return self.rk4_substeps(t, x, d, u, n, span / n)

    def rk4_substeps(self, t: float, x: Vector, d: Vector, u: Sequence[float], n: int,
                     hs: float) -> Vector:
        """``n`` RK4 sub-steps of ``hs`` from ``(t, x)``; sub-step j starts at ``t + j*hs``
        (each one :func:`_rk4_step_for`, followed by :meth:`constrain`)."""
        deriv = self.derivatives
        constrain = self.constrain
        rk4_step = _rk4_step_for(len(x))
        for j in range(n):
            x = rk4_step(deriv, t + j * hs, x, d, u, hs, constrain)
        return x

    def step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h`` with the inputs held (zero-order hold)."""
        u = self.u
        d = self.d
        x = self.x
        t_end = t + h
        has_x = bool(self.state_names)
        Ts = self.sample_period
        if Ts is None:
            if has_x:
                self.x = self.integrate(t, x, d, u, t_end - t)
            self.t = t_end
            return
        k = self._next_sample
        start = t
        tol = 1e-9 * Ts
        while True:
            ts = k * Ts
            if ts > t_end - tol:
                break
            if ts > start + tol:  # integrate up to the sample instant
                if has_x:
                    x = self.integrate(start, x, d, u, ts - start)
                start = ts
            d = self.update(ts, x, d, u)  # the sample at ts, before integrating from there
            k += 1
        if t_end > start + 1e-12 and has_x:
            x = self.integrate(start, x, d, u, t_end - start)
        self._next_sample = k
        self.x = x
        self.d = d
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
