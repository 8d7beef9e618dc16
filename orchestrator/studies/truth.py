"""Ground truth: every component of a scenario as ONE hybrid ODE, solved at a small step.

What is integrated
------------------
The same :class:`quadsim.components.base.Model` instances the FMUs wrap (same classes, same parameter
values, same SSD wiring), but no co-simulation: the continuous states of all components form one
vector ``X = (x_1, ..., x_n)`` and

    X' = F(t, X) = ( f_1(t, x_1, d_1, u_1), ..., f_n(t, x_n, d_n, u_n) ),
    u_i = the outputs y_j = g_j(t, x_j, d_j, u_j) of the components connected to i (SSD)

with ``f_i = Model.derivatives`` and ``g_j = Model.output``; no equation is rewritten. ``X`` is
advanced with classical RK4 at a fixed step ``h`` (default 1e-5 s) and every RK stage evaluates
the outputs of all components *from that stage's states*, in the order of the direct-feedthrough
graph (below), so algebraic couplings (plant accelerations -> IMU -> controller -> speed commands)
are resolved inside the stage instead of being held over a macro step. ``Model.constrain``
(limits, wrapping) projects each component's states after every RK4 step, as ``base.rk4`` does.

Discrete parts, exactly
-----------------------
Each model with a ``sample_period`` ``T_i`` (battery 1 ms coulomb counter, IMU noise samples,
controller sample) gets ``d_i = Model.update(t, x_i, d_i, u_i)`` at its instants ``t = k*T_i``
(integer ``k``; an instant within 1e-9 of the period counts, as in ``base.Model``). The
integration is split at every sample instant, every recording instant and every scheduled input
change, so no RK step straddles a discontinuity. At an instant the order is: outputs of all
components from the pre-update states (the models' output functions already show the sample of
that instant, ``base`` and ``sensor``/``controller`` docstrings), the recorded row, then every due
``update`` with those inputs (as at a Simulink sample hit, and as in the co-simulation, where every
component updates at ``t_k`` from the values exchanged at ``t_k``), then the integration onward.

Dependency order and cycles
---------------------------
Nodes are output ports ``(instance, output)``. An output depends on the outputs connected to the
inputs it feeds through: the model's ``feedthrough`` class attribute (every project component
declares one; checked against the models by ``tests/integration/test_truth.py``), else every
input (an unknown component: conservative). The ports are
sorted topologically (Kahn; ties by SSD instance order, then port order). A true algebraic cycle
is broken deterministically: when no port is free, the first remaining port in that order is
placed, reading the previous stage's values of its unplaced dependencies (logged as a warning).
The coulomb-counter loop motor current -> battery -> i_avail -> motor current is no cycle here:
the battery computes ``i_avail`` from the previous total ``S_{k-1}`` (thesis section 2.5.2), so it
depends on the discrete state only. The sorted ports become a schedule of ``Model.output`` calls:
a component is called again only when a port of it needs a dependency computed after its last
call (the quadcopter: battery and motors twice per stage, the others once).

What differs from the co-simulation on purpose
----------------------------------------------
No zero-order hold anywhere (inputs follow the stage states); the plant's accelerations are its
instantaneous right-hand side (its step-average output is a co-simulation coupling device of
``Plant.step``, not of the model, and the truth never calls ``step``); scheduled inputs change
exactly at their event times.

Results
-------
A structured array (``time`` then ``instance.variable``) with the same columns as
:func:`quadsim.orchestrator.application.api.simulate`, sampled every ``record_step`` (default: the SSD's macro step,
1 ms). ``quadsim truth [SCENARIO] --stop-time S --step H --output FILE.csv`` writes it.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import random
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.base import defaults
from quadsim.orchestrator.cosim.observers import PROGRESS_INTERVAL, ProgressDisplay
from quadsim.orchestrator.cosim.results import Results
from quadsim.orchestrator.ssp.model import System
from quadsim.orchestrator.base.errors import TruthError

__all__ = ["DEFAULT_STEP", "GroundTruth", "ground_truth", "feedthrough_of",
           "TruthError"]

logger = logging.getLogger(__name__)

#: default RK4 step of the ground truth, s (:data:`~quadsim.orchestrator.base.defaults.TRUTH_STEP`)
DEFAULT_STEP = defaults.TRUTH_STEP
#: s of wall time per RK4 step of the closed loop (``defaults.TRUTH_WALL_PER_STEP``)
WALL_PER_STEP = defaults.TRUTH_WALL_PER_STEP
#: an instant within this fraction of the shortest period counts as that instant (base.Model)
TIME_TOL = 1e-9
#: seeded permutations of the instance order tried for the shortest output schedule
SCHEDULE_TRIALS = 100
SCHEDULE_SEED = 0


def feedthrough_of(cls: type) -> dict[str, tuple[str, ...]]:
    """Inputs each output of ``cls`` depends on directly: its ``feedthrough`` attribute, else
    every input (conservative)."""
    inputs = tuple(p.name for p in cls.inputs)
    declared = getattr(cls, "feedthrough", None)
    if declared is None:
        return {p.name: inputs for p in cls.outputs}
    return {p.name: tuple(n for n in inputs if n in declared.get(p.name, inputs))
            for p in cls.outputs}


@dataclass
class _Inst:
    """One component instance inside the monolithic system."""

    name: str
    model: Any
    x: list
    d: list
    xs: slice                 # its states in the flat state vector
    src: list[int]            # index into the value buffer for each input
    out: slice                # its outputs in the value buffer
    period: float | None      # sample period, s
    next_k: int = 0           # index of the next sample instant


def _convert(field: dataclasses.Field, value: Any) -> Any:
    kind = field.metadata.get("kind", "real")
    if kind == "bool":
        return bool(value)
    if kind == "int":
        if float(value) != int(value):
            raise TruthError(f"parameter {field.name} needs an integer, got {value!r}")
        return int(value)
    return float(value)


def _kahn_calls(order: Sequence[str], ports: Sequence[tuple[str, str]],
                deps: Mapping[tuple[str, str], set[tuple[str, str]]]) -> tuple[list[str], list]:
    """Output calls for one instance priority ``order``: Kahn's sort of the ports, preferring
    a free port that an existing call of its instance already serves, then a free port of an
    instance all of whose remaining ports are free (one call serves them all), then the free
    port of the first instance in ``order``; on a cycle, the first remaining port in that
    order.

    Returns (instance names of the calls, [(port, unplaced dependencies) of broken cycles])."""
    prio = {n: i for i, n in enumerate(order)}
    rank = {p: (prio[p[0]], i) for i, p in enumerate(ports)}
    remaining = sorted(ports, key=rank.__getitem__)
    placed: dict[tuple[str, str], int] = {}
    calls: list[str] = []
    last_call: dict[str, int] = {}
    broken = []

    def need(port: tuple[str, str]) -> int:
        return max((placed[q] for q in deps[port] if q in placed), default=-1)

    while remaining:
        free = [p for p in remaining if deps[p] <= placed.keys()]
        reuse = [p for p in free if last_call.get(p[0], -1) > need(p)]
        blocked = {p[0] for p in remaining} - {p[0] for p in free} | \
            {p[0] for p in remaining if not deps[p] <= placed.keys()}
        whole = [p for p in free if p[0] not in blocked]
        if reuse:
            port = reuse[0]
        elif whole:
            port = whole[0]
        elif free:
            port = free[0]
        else:
            port = remaining[0]
            broken.append((port, sorted(deps[port] - placed.keys())))
        name = port[0]
        if last_call.get(name, -1) > need(port):
            placed[port] = last_call[name]
        else:
            calls.append(name)
            last_call[name] = placed[port] = len(calls) - 1
        remaining.remove(port)
    return calls, broken


class GroundTruth:
    """The monolithic hybrid ODE of a system (see the module docstring).

    Parameters
    ----------
    system : System
        the parsed ``.ssd`` (instances, connections)
    values : mapping
        ``"instance.variable" -> value`` for parameters and input start values (as
        :func:`quadsim.orchestrator.application.api.collect_values` returns them)
    events : sequence of (t, "instance.input", value)
        scheduled piecewise-constant inputs (the scenario's signal sources), s
    t0 : float
        start time, s
    """

    def __init__(self, system: System, values: Mapping[str, Any],
                 events: Sequence[tuple[float, str, float]] = (), t0: float = 0.0) -> None:
        from quadsim.components.catalogue import CATALOGUE as COMPONENTS, model_class

        self.t0 = float(t0)
        self.names = list(system.components)
        classes = {}
        for name, comp in system.components.items():
            fmu = comp.source.stem
            if fmu not in COMPONENTS:
                raise TruthError(f"component {name}: {comp.source.name} is not one of the "
                                 f"project's models ({', '.join(COMPONENTS)}); the ground truth "
                                 "needs the model's equations")
            classes[name] = model_class(fmu)
        # ---- parameters and input start values
        params: dict[str, dict[str, Any]] = {n: {} for n in self.names}
        starts: dict[str, dict[str, float]] = {n: {} for n in self.names}
        for key, value in values.items():
            inst, _, var = key.partition(".")
            if inst not in classes:
                raise TruthError(f"{key!r} names no instance of {system.name} "
                                 f"({', '.join(self.names)})")
            cls = classes[inst]
            fields = {f.name: f for f in dataclasses.fields(cls.Params)}
            if var in fields:
                params[inst][var] = _convert(fields[var], value)
            elif var in {p.name for p in cls.inputs}:
                starts[inst][var] = float(value)
            elif var in {p.name for p in cls.outputs}:
                continue  # an output start value (FMI 'calculated'): not settable
            else:
                raise TruthError(f"{key!r}: instance {inst!r} has no parameter or input {var!r}")
        # ---- value buffer: outputs of every instance, then one slot per unconnected input
        offset: dict[tuple[str, str], int] = {}
        self.vals: list[float] = []
        out_slices = {}
        for name in self.names:
            start = len(self.vals)
            for port in classes[name].outputs:
                offset[(name, port.name)] = len(self.vals)
                self.vals.append(0.0)
            out_slices[name] = slice(start, len(self.vals))
        driven = {(c.end_element, c.end_connector): (c.start_element, c.start_connector)
                  for c in system.connections}
        self.event_slots: dict[str, int] = {}
        scheduled = {target for _, target, _ in events}
        self.insts: list[_Inst] = []
        n_x = 0
        for name in self.names:
            cls = classes[name]
            p = dataclasses.replace(cls.Params(), **params[name])
            if any(f.name == "accel_output" for f in dataclasses.fields(p)):
                # the plant's step-average acceleration is a co-simulation coupling device of
                # Plant.step; the monolithic system uses its instantaneous right-hand side
                from quadsim.components.plant import ACCEL_INSTANT
                p = dataclasses.replace(p, accel_output=ACCEL_INSTANT)
            model = cls(p, name=name)
            model.reset(self.t0)
            src = []
            for port in cls.inputs:
                key = (name, port.name)
                if key in driven:
                    src.append(offset[driven[key]])
                else:
                    slot = len(self.vals)
                    self.vals.append(starts[name].get(port.name, float(port.start)))
                    offset[key] = slot
                    src.append(slot)
                    if f"{name}.{port.name}" in scheduled:
                        self.event_slots[f"{name}.{port.name}"] = slot
            model.set_inputs([self.vals[j] for j in src])
            nx = len(model.x)
            period = model.sample_period
            inst = _Inst(name, model, list(model.x), list(model.d), slice(n_x, n_x + nx), src,
                         out_slices[name], period)
            if period is not None:
                inst.next_k = int(math.ceil(self.t0 / period - TIME_TOL))
            self.insts.append(inst)
            n_x += nx
        self.n_x = n_x
        for target in scheduled:
            if target not in self.event_slots:
                raise TruthError(f"scheduled input {target} is connected or unknown")
        self.events = sorted((float(t), self.event_slots[target], float(v))
                             for t, target, v in events)
        self.offset = offset
        self.schedule = self._schedule(classes, driven)
        # record columns: every output, then scheduled and set unconnected inputs (as simulate)
        self.columns = [f"{n}.{p.name}" for n in self.names for p in classes[n].outputs]
        extra = set(self.event_slots) | {f"{n}.{v}" for n in self.names for v in starts[n]
                                         if (n, v) not in driven}
        self.columns += [k for k in sorted(extra) if k not in self.columns]
        self.rec_idx = [offset[tuple(c.split(".", 1))] for c in self.columns]

    # ------------------------------------------------------------------------------------
    def _schedule(self, classes: Mapping[str, type],
                  driven: Mapping[tuple[str, str], tuple[str, str]]) -> list[_Inst]:
        """The ``output`` calls of one stage, in dependency order (module docstring): the
        shortest schedule found over the SSD instance order, its reverse and
        :data:`SCHEDULE_TRIALS` seeded permutations of it."""
        deps: dict[tuple[str, str], set[tuple[str, str]]] = {}
        for name in self.names:
            for out, ins in feedthrough_of(classes[name]).items():
                deps[(name, out)] = {driven[(name, i)] for i in ins if (name, i) in driven}
        ports = [(n, p.name) for n in self.names for p in classes[n].outputs]
        rng = random.Random(SCHEDULE_SEED)
        orders = [list(self.names), list(reversed(self.names))]
        for _ in range(SCHEDULE_TRIALS):
            orders.append(rng.sample(self.names, len(self.names)))
        best: tuple[list[str], list] | None = None
        for order in orders:
            calls, broken = _kahn_calls(order, ports, deps)
            if best is None or len(calls) < len(best[0]):
                best = (calls, broken)
        calls, broken = best  # type: ignore[misc]
        for port, missing in broken:
            logger.warning("algebraic loop through %s.%s: it reads the previous stage's values "
                           "of %s", port[0], port[1], ", ".join(f"{a}.{b}" for a, b in missing))
        by_name = {i.name: i for i in self.insts}
        logger.debug("ground-truth output schedule: %s", " -> ".join(calls))
        return [by_name[n] for n in calls]

    # ------------------------------------------------------------------------------------
    def _outputs(self, t: float, X: list) -> None:
        """Evaluate every output at (t, X) into the value buffer, in schedule order."""
        vals = self.vals
        for inst in self.schedule:
            u = tuple([vals[j] for j in inst.src])
            vals[inst.out] = inst.model.output(t, X[inst.xs], inst.d, u)

    def _rhs(self, t: float, X: list) -> list:
        """F(t, X): outputs resolved in this stage, then every component's derivatives."""
        self._outputs(t, X)
        vals = self.vals
        dX: list = []
        for inst in self.insts:
            if inst.xs.stop > inst.xs.start:
                u = tuple([vals[j] for j in inst.src])
                dX += inst.model.derivatives(t, X[inst.xs], inst.d, u)
        return dX

    def _rk4(self, t: float, X: list, h: float) -> list:
        f = self._rhs
        k1 = f(t, X)
        hh = 0.5 * h
        k2 = f(t + hh, [a + hh * b for a, b in zip(X, k1)])
        k3 = f(t + hh, [a + hh * b for a, b in zip(X, k2)])
        k4 = f(t + h, [a + h * b for a, b in zip(X, k3)])
        h6 = h / 6.0
        Xn = [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
              for a, b1, b2, b3, b4 in zip(X, k1, k2, k3, k4)]
        for inst in self.insts:
            if inst.xs.stop > inst.xs.start:
                Xn[inst.xs] = inst.model.constrain(Xn[inst.xs])
        return Xn

    # ------------------------------------------------------------------------------------
    def run(self, stop_time: float, step: float = DEFAULT_STEP,
            record_step: float = 1e-3,
            progress: Callable[[float], None] | None = None) -> Results:
        """Integrate from t0 to ``stop_time`` and return the rows at ``t0 + k*record_step``.

        Parameters
        ----------
        stop_time : float
            s; must be t0 plus an integer number of ``record_step``
        step : float
            longest RK4 step, s (each interval between breakpoints is split into equal steps)
        record_step : float
            recording period, s
        progress : callable, optional
            ``progress(fraction)``, called each hundredth of the run and about every
            :data:`~quadsim.orchestrator.cosim.observers.PROGRESS_INTERVAL` s of wall time

        Returns
        -------
        Results
            ``time`` then :attr:`columns`
        """
        if not (step > 0 and record_step > 0):
            raise TruthError(f"step ({step!r}) and record_step ({record_step!r}) must be > 0")
        t0 = self.t0
        if not stop_time >= t0:
            raise TruthError(f"stop time {stop_time!r} s is before the start time {t0!r} s")
        n_rec = int(round((stop_time - t0) / record_step))
        if n_rec < 0 or abs((stop_time - t0) / record_step - n_rec) > TIME_TOL * max(1, n_rec):
            raise TruthError(f"stop time {stop_time!r} s is not t0 + an integer number of "
                             f"{record_step!r} s recording steps")
        periods = [i.period for i in self.insts if i.period is not None] + [record_step]
        tol = TIME_TOL * min(periods)
        rows = np.empty((n_rec + 1, 1 + len(self.columns)))
        X: list = []
        for inst in self.insts:
            X += inst.x
        events = list(self.events)
        ev = 0
        rec_k = 0
        t = t0
        vals = self.vals
        report = max(1, n_rec // 100)  # a call each hundredth, and each PROGRESS_INTERVAL s
        if isinstance(progress, ProgressDisplay) and progress.span is None:
            progress.span, progress.t0 = stop_time - t0, t0
        due = _time.perf_counter() + PROGRESS_INTERVAL
        if progress is not None:
            progress(0.0)
        while True:
            # ---- the instant t: events due (at t0 before the first row), outputs, row, updates
            if rec_k == 0:
                while ev < len(events) and events[ev][0] <= t + tol:
                    vals[events[ev][1]] = events[ev][2]
                    ev += 1
            self._outputs(t, X)
            t_rec = t0 + rec_k * record_step
            if abs(t - t_rec) <= tol:
                row = rows[rec_k]
                row[0] = t_rec
                row[1:] = [vals[j] for j in self.rec_idx]
                rec_k += 1
                if progress is not None and (rec_k % report == 0
                                             or _time.perf_counter() >= due):
                    progress(min(1.0, rec_k / (n_rec + 1)))
                    due = _time.perf_counter() + PROGRESS_INTERVAL
                if rec_k > n_rec:
                    break
            while ev < len(events) and events[ev][0] <= t + tol:
                vals[events[ev][1]] = events[ev][2]
                ev += 1
            for inst in self.insts:
                if inst.period is not None and abs(t - inst.next_k * inst.period) <= tol:
                    u = tuple([vals[j] for j in inst.src])
                    inst.d = inst.model.update(t, X[inst.xs], inst.d, u)
                    inst.next_k += 1
            # ---- the next breakpoint
            t_next = t0 + rec_k * record_step
            for inst in self.insts:
                if inst.period is not None:
                    t_next = min(t_next, inst.next_k * inst.period)
            if ev < len(events):
                t_next = min(t_next, events[ev][0])
            span = t_next - t
            if span > tol:
                n = max(1, int(math.ceil(span / step - TIME_TOL)))
                hs = span / n
                for j in range(n):
                    X = self._rk4(t + j * hs, X, hs)
            t = t_next
        for inst in self.insts:
            inst.x = X[inst.xs]
        if progress is not None:
            progress(1.0)
        return Results.from_columns(self.columns, rows)


def check_truth_horizon(stop_time: float, step: float, record_step: float | None = None,
                        t0: float = 0.0, columns: int = 0) -> int:
    """The number of RK4 steps of a ground truth from ``t0`` to ``stop_time``; refuses a
    step or a recording period that is not a positive finite number, a stop time that is not
    finite or before ``t0``, a horizon beyond
    :data:`quadsim.orchestrator.base.defaults.MAX_STEPS` steps, and rows beyond
    :data:`quadsim.orchestrator.base.defaults.MAX_RECORD_BYTES` (the ``quadsim run`` limits)."""
    from quadsim.orchestrator.application.assemble import _positive_finite, check_horizon

    step = _positive_finite(step, "the RK4 step (--step)")
    if record_step is not None:
        record_step = _positive_finite(record_step, "the recording period (--record-step)")
    n = check_horizon(t0, stop_time, step, columns=columns, stop_option="--stop-time",
                      step_option="--step", steps_name="RK4 steps",
                      record_step=record_step if record_step is not None else 1e-3)
    return n


def ground_truth(scenario_name: str | None = None, *, stop_time: float | None = None,
                 step: float = DEFAULT_STEP, record_step: float | None = None,
                 params: str | Path | None = None, overrides: Mapping[str, Any] | None = None,
                 output: str | Path | None = None, ssd: str | Path | None = None,
                 progress: Callable[[float], None] | None = None) -> np.ndarray:
    """The ground truth of a scenario (same SSD, SSV and overrides as
    :func:`quadsim.orchestrator.application.api.simulate`).

    Parameters
    ----------
    scenario_name : str, optional
        a scenario of ``quadsim.orchestrator.application.scenarios.SCENARIOS`` (default ``closed_loop``)
    stop_time : float, optional
        s (default: the scenario's)
    step : float
        RK4 step, s (default 1e-5)
    record_step : float, optional
        recording period, s (default: the SSD's macro step, 1 ms)
    params, overrides, ssd
        as for :func:`quadsim.orchestrator.application.api.simulate`
    output : path, optional
        results file to write (same columns as ``simulate``; ``.csv``, ``.parquet`` or
        ``.mat``, with the units)
    progress : callable, optional
        ``progress(fraction)``

    Returns
    -------
    numpy structured array, ``time`` then ``instance.variable`` columns
    """
    from quadsim.components.catalogue import CATALOGUE
    from quadsim.orchestrator.application.api import collect_values, scenario
    from quadsim.orchestrator.application.assemble import adapter_variables
    from quadsim.orchestrator.ssp.units import convert_units

    sc = scenario(scenario_name)
    units: dict[str, tuple[str, str]] = {}
    system, values = collect_values(sc, params, overrides, ssd, units=units)
    values = convert_units(values, units, {
        name: adapter_variables(comp.source.stem) for name, comp in system.components.items()
        if comp.source.stem in CATALOGUE})
    events = sc.events() if sc.events is not None else []
    truth = GroundTruth(system, values, events)
    t_stop = float(stop_time if stop_time is not None else sc.stop_time)
    h_rec = float(record_step or system.step_size or 1e-3)
    check_truth_horizon(t_stop, step, h_rec, truth.t0, len(truth.columns))
    started = _time.perf_counter()
    results = truth.run(t_stop, step=step, record_step=h_rec, progress=progress)
    wall = _time.perf_counter() - started
    logger.info("ground truth %s: %.3g s simulated in %.3g s wall (%.3gx real time), h = %g s",
                sc.name, t_stop, wall, t_stop / wall if wall > 0 else math.inf, step)
    if output is not None:
        from quadsim.orchestrator.cosim.recorders import write_results

        path = write_results(results, output, _truth_metadata(sc, system, values, events,
                                                              results, step, h_rec, t_stop))
        logger.info("ground truth written to %s", path)
    return results.data


def _truth_metadata(sc: Any, system: Any, values: Mapping[str, Any], events: Any,
                    results: Any, step: float, record_step: float, t_stop: float
                    ) -> dict[str, Any]:
    """The results file's metadata (:mod:`quadsim.orchestrator.cosim.recorders`): units and
    descriptions from the adapters' model descriptions."""
    from quadsim import __version__
    from quadsim.components.catalogue import CATALOGUE
    from quadsim.orchestrator.application.assemble import adapter_model, adapter_variables
    from quadsim.orchestrator.cosim.recorders import jsonable as _jsonable

    columns: dict[str, dict[str, str]] = {}
    for key in results.names[1:]:
        inst, _, var = key.partition(".")
        comp = system.components.get(inst)
        fmu = comp.source.stem if comp is not None else None
        if fmu in CATALOGUE:
            v = adapter_variables(fmu).get(var)
            columns[key] = {"unit": getattr(v, "unit", None) or "",
                            "description": adapter_model(fmu)["descriptions"].get(var, "")}
    return {"format": "quadsim-results", "project_version": __version__,
            "scenario": sc.name, "scenario_description": sc.description,
            "system": system.filename, "solver": "ground truth (monolithic RK4)",
            "step_size": step, "record_step": record_step, "start_time": 0.0,
            "stop_time": t_stop, "parameters": _jsonable(dict(values)),
            "events": [[float(t), str(k), _jsonable(v)] for t, k, v in events],
            "columns": columns}
