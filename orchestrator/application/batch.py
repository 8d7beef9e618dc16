"""Many independent vehicles of one system on the compiled twins: :class:`Fleet` (step them,
set their inputs, read their outputs, restart some) and :func:`run_batch` (run them all to a
stop time, in this process, in worker processes or on a Dask cluster).

A fleet assembles and checks its system once (:func:`~.assemble.assemble`), initialises one
vehicle as :func:`quadsim.orchestrator.application.api.simulate` does with the compiled twins,
and clones it for every vehicle (:class:`~quadsim.orchestrator.cosim.vehicles.Vehicles`): a
vehicle whose values differ from the system's has those components initialised again with its
values. One C call steps every vehicle. Each vehicle's numbers are those of
``simulate(..., compiled=True)`` with the same values, bit for bit.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.application.assemble import Assembly, assemble, check_keys, instantiate
from quadsim.orchestrator.base.errors import ScenarioError, SimulationError, SlaveError
from quadsim.orchestrator.cosim.master import Master
from quadsim.orchestrator.cosim.vehicles import Vehicles

__all__ = ["Fleet", "run_batch"]

Values = Mapping[str, Any] | Sequence[Mapping[str, Any]] | None


def _system_file(system: Any, folder: str) -> Path:
    """The .ssd of ``system``: a path as it is, or a :class:`~.systems.SystemSpec` written to
    ``folder``."""
    if isinstance(system, (str, Path)):
        return Path(system)
    from quadsim.orchestrator.application.systems import write_system

    return write_system(system, Path(folder))


class Fleet:
    """``n`` vehicles of one system on the compiled twins, each with its own values.

    Parameters
    ----------
    scenario : str, optional
        a scenario name, as for :func:`~quadsim.orchestrator.application.api.simulate` (None
        with ``system``: that system as it stands; both None: the default scenario)
    n : int
        vehicles
    values : mapping or sequence of mappings, optional
        per-vehicle values of parameters and start values set before initialisation:
        ``{"plant.m": array_of_n}`` (a scalar is every vehicle's), or a list of ``n`` dicts
    seeds : sequence of int, optional
        each vehicle's seed, given to every component's ``seed`` parameter (``values`` win)
    system : path or SystemSpec, optional
        an .ssd file (``ssd=`` too, as simulate takes it), or a system of
        :mod:`quadsim.orchestrator.application.systems` (:func:`~.systems.learning_system`)
    **assemble_kwargs
        as for :func:`~.assemble.assemble` (``stop_time``, ``step_size``, ``algorithm``,
        ``params``, ``overrides``, ``record``, ...)

    Attributes
    ----------
    inputs : tuple of str
        the free (unconnected) inputs, settable with :meth:`set`
    parameters : tuple of str
        the tunable parameters, settable with :meth:`set`
    outputs : tuple of str
        every output, readable with :meth:`get` (inputs and parameters are too)
    """

    def __init__(self, scenario: str | None = None, n: int = 1, values: Values = None, *,
                 seeds: Sequence[int] | None = None, system: Any = None,
                 **assemble_kwargs: Any) -> None:
        if int(n) < 1:
            raise ScenarioError(f"a fleet needs at least one vehicle (n = {n})")
        self.n = int(n)
        system = system if system is not None else assemble_kwargs.pop("ssd", None)
        assemble_kwargs.setdefault("rows_in_memory", False)
        with tempfile.TemporaryDirectory(prefix="quadsim_fleet_") as tmp:
            ssd = _system_file(system, tmp) if system is not None else None
            plan = assemble(scenario, ssd=ssd, compiled=True, **assemble_kwargs)
        self.plan: Assembly = plan
        if plan.events or plan.actions:
            raise ScenarioError(f"{plan.label}: a fleet runs systems without scheduled inputs "
                                "or actions (set inputs between steps with Fleet.set)")
        if plan.fast_loop is not None:
            raise ScenarioError(f"{plan.label}: a fleet holds every input over the step (the "
                                f"zoh coupling); the {plan.coupling} coupling runs in simulate")
        self.where = (f"{plan.system.filename} (scenario {plan.label})"
                      if plan.scenario is not None else plan.system.filename)
        self._found: dict[str, tuple[int, int, Any]] = {}
        #: Fleet.set and Fleet.get of a list of names: (columns, components) of the names
        self._columns: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._reads: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._template(plan)
        self._listings(plan)
        self._stored: dict[tuple[int, int], np.ndarray] = {}
        self._assign(np.arange(self.n), values, seeds)

    def _template(self, plan: Assembly) -> None:
        """One vehicle assembled and initialised, cloned into :attr:`vehicles`."""
        slaves = instantiate(plan)
        master = Master(slaves, plan.connections, plan.step_size, algorithm=plan.algorithm,
                        decimation=plan.decimation, t0=plan.t0, order=plan.order,
                        start_values=plan.values, record=plan.record, record_every=1)
        execution = master.execution(plan.stop_time)
        execution.initialize()
        layout = execution.layout()
        pre = []
        for p in layout.plans:
            v = p.slave.start_v.copy()
            for name, value in (execution.start_values.get(p.name) or {}).items():
                vr, x = p.slave.encode(name, value)
                v[vr] = x
            pre.append(v)
        self.vehicles = Vehicles(layout, pre, jacobi=plan.algorithm == "jacobi", t0=plan.t0,
                                 h=plan.step_size, n=self.n)
        self._unit = {p.name: j for j, p in enumerate(layout.plans)}

    def _listings(self, plan: Assembly) -> None:
        connected = {(b, vb) for _, _, b, vb in plan.connections}
        names = [(inst, v) for inst, vs in plan.variables.items() for v in vs.values()]
        self.inputs = tuple(f"{i}.{v.name}" for i, v in names
                            if v.causality == "input" and (i, v.name) not in connected)
        self.parameters = tuple(f"{i}.{v.name}" for i, v in names
                                if v.causality == "parameter" and v.variability == "tunable")
        self.outputs = tuple(f"{i}.{v.name}" for i, v in names if v.causality == "output")
        self._settable = frozenset(self.inputs + self.parameters)

    # ---- values -----------------------------------------------------------------------------
    def _locate(self, name: str) -> tuple[int, int, Any]:
        """(unit, value reference, slave) of ``"instance.variable"``; refuses an unknown one."""
        found = self._found.get(name)
        if found is not None:
            return found
        inst, _, var = str(name).partition(".")
        j = self._unit.get(inst)
        if j is None or not var:
            raise ScenarioError(f"{self.where}: {name!r} names no instance of the system "
                                f"(instances: {', '.join(self._unit)})")
        slave = self.vehicles.slaves[j]
        if slave.variable_type(var) is None:
            raise ScenarioError(f"{self.where}: {name!r}: instance {inst!r} has no variable "
                                f"{var!r}")
        self._found[name] = found = (j, slave._vr(var), slave)
        return found

    def _encode(self, name: str, values: Any, count: int) -> tuple[int, int, np.ndarray]:
        """(unit, value reference, ``count`` values as stored) of ``name``; a scalar is
        broadcast; refuses a wrong length, a value of the wrong type or a non-finite Real."""
        j, vr, slave = self._locate(name)
        var = name.partition(".")[2]
        if slave.variable_type(var) != "Real":
            raw = np.asarray(values, dtype=object)
            raw = np.full(count, values, dtype=object) if raw.ndim == 0 else raw
            self._check_length(name, raw, count)
            try:
                return j, vr, np.array([slave.encode(var, x)[1] for x in raw], dtype=np.float64)
            except SlaveError as exc:
                raise ScenarioError(f"{self.where}: {name}: {exc.detail}") from None
        try:
            out = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"{self.where}: {name}: not numbers ({exc})") from None
        out = np.full(count, out) if out.ndim == 0 else out
        self._check_length(name, out, count)
        if not np.isfinite(out).all():
            bad = int(np.flatnonzero(~np.isfinite(out))[0])
            raise ScenarioError(f"{self.where}: {name} = {float(out[bad])!r} (vehicle {bad} "
                                "of those given) is not finite")
        return j, vr, out

    def _check_length(self, name: str, values: np.ndarray, count: int) -> None:
        if values.shape != (count,):
            raise ScenarioError(f"{self.where}: {name}: {values.size} values for {count} "
                                f"vehicles (give one value or {count})")

    def _per_vehicle(self, which: np.ndarray, values: Values,
                     seeds: Sequence[int] | None) -> dict[str, tuple[np.ndarray, Any]]:
        """name -> (positions in ``which``, their values) of ``values`` and ``seeds``."""
        m = len(which)
        out: dict[str, tuple[np.ndarray, Any]] = {}
        if seeds is not None:
            keys = [f"{i}.seed" for i, s in zip(self._unit, self.vehicles.slaves)
                    if s.variable_type("seed") is not None]
            if not keys:
                raise ScenarioError(f"{self.where}: seeds given, but no component has a seed")
            out.update({k: (np.arange(m), seeds) for k in keys})
        if values is None:
            return out
        if isinstance(values, Mapping):
            out.update({k: (np.arange(m), x) for k, x in values.items()})
            return out
        dicts = list(values)
        if len(dicts) != m:
            raise ScenarioError(f"{self.where}: {len(dicts)} sets of values for {m} vehicles")
        for k in dict.fromkeys(k for d in dicts for k in d):
            idx = np.array([i for i, d in enumerate(dicts) if k in d], dtype=np.int64)
            out[k] = (idx, [dicts[i][k] for i in idx])
        return out

    def _assign(self, which: np.ndarray, values: Values, seeds: Sequence[int] | None) -> None:
        """Store the values of the vehicles ``which`` and restart them from the template."""
        given = self._per_vehicle(which, values, seeds)
        check_keys(given, self.plan.variables, self.where)
        for name, (idx, x) in given.items():
            j, vr, enc = self._encode(name, x, len(idx))
            stored = self._stored.setdefault((j, vr),
                                             np.full(self.n, self.vehicles.pre[j][vr]))
            stored[which[idx]] = enc
        changes: list[dict[int, tuple[np.ndarray, np.ndarray]]] = [{} for _ in self._unit]
        for (j, vr), stored in self._stored.items():
            sel = which[stored[which] != self.vehicles.pre[j][vr]]
            if len(sel):
                changes[j][vr] = (sel, stored[sel])
        self.vehicles.clone(which, changes)

    # ---- the public steps -------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance every vehicle by ``n`` macro steps, in one C call. A vehicle that fails
        stays where it stopped (:attr:`failed`, until :meth:`reset`), the others make their
        steps; then :class:`SimulationError` names the first one, its component and time."""
        if int(n) < 0:
            raise ScenarioError(f"{self.where}: step(n = {n}): n must be >= 0")
        failure = self.vehicles.step(int(n))
        if failure is not None:
            i, unit, message = failure
            raise SimulationError(self.vehicles.plans[unit].name, float(self.time[i]),
                                  f"{self.where}: vehicle {i}: {message}")

    def set(self, name: str | Sequence[str], values: Any) -> None:
        """Set the free input or tunable parameter ``name`` of every vehicle: an array of
        :attr:`n` values, or one value for all; for a list of names, an array of :attr:`n`
        rows, one column a name (Real variables)."""
        if not isinstance(name, str):
            self._set_columns(list(name), values)
            return
        if name not in self._settable:
            self._locate(name)
            raise ScenarioError(f"{self.where}: {name!r} is not a free input or a tunable "
                                f"parameter (free inputs: {', '.join(self.inputs) or 'none'}; "
                                f"{len(self.parameters)} tunable parameters: Fleet.parameters;"
                                " other parameters are set at construction or by reset)")
        j, vr, enc = self._encode(name, values, self.n)
        self.vehicles.set(j, vr, enc)

    def _set_columns(self, names: list[str], values: Any) -> None:
        """Fleet.set of a list of names: the columns of ``values`` (n, len(names))."""
        found = self._columns.get(tuple(names))
        if found is None:
            for one in names:
                if one not in self._settable:
                    self.set(one, 0.0)  # the refusal of the one name
                if self._locate(one)[2].variable_type(one.partition(".")[2]) != "Real":
                    raise ScenarioError(f"{self.where}: set: {one} is not a Real (set it alone)")
            found = self._columns[tuple(names)] = self.vehicles.columns(
                [self._locate(one)[:2] for one in names])
        arr = np.asarray(values, dtype=np.float64)
        if arr.shape != (self.n, len(names)):
            raise ScenarioError(f"{self.where}: set: values of shape {arr.shape} for "
                                f"{self.n} vehicles and {len(names)} names")
        if not np.isfinite(arr).all():
            bad = np.argwhere(~np.isfinite(arr))[0]
            self.set(names[bad[1]], arr[:, bad[1]])  # the refusal of that name
        self.vehicles.write(*found, arr)

    def get(self, name: str | Sequence[str], out: np.ndarray | None = None) -> np.ndarray:
        """The variable ``name`` (an output, an input, a parameter) of every vehicle: an array
        of :attr:`n`; for a list of names, an array of :attr:`n` rows, one column a name
        (written into ``out``, a float64 array of that shape, if given)."""
        if not isinstance(name, str):
            key = tuple(name)
            found = self._reads.get(key)
            if found is None:
                found = self._reads[key] = self.vehicles.columns(
                    [self._locate(one)[:2] for one in key])
            return self.vehicles.read(*found, out=out)
        j, vr, _ = self._locate(name)
        if out is None:
            return self.vehicles.get(j, vr)
        out[:] = self.vehicles.get(j, vr)
        return out

    def reset(self, indices: Any, values: Values = None, seeds: Sequence[int] | None = None
              ) -> None:
        """Restart the vehicles ``indices`` (positions, or a boolean mask of :attr:`n`) at
        t0, from their values changed by ``values`` and ``seeds`` (one entry per vehicle
        restarted, as at construction); the other vehicles keep going."""
        idx = np.asarray(indices)
        if idx.dtype == bool:
            if idx.shape != (self.n,):
                raise ScenarioError(f"{self.where}: reset: a mask of {idx.size} for {self.n} "
                                    "vehicles")
            idx = np.flatnonzero(idx)
        idx = np.atleast_1d(idx).astype(np.int64)
        if len(idx) and (idx.min() < 0 or idx.max() >= self.n):
            raise ScenarioError(f"{self.where}: reset: vehicle {int(idx.max())} of {self.n}")
        if len(np.unique(idx)) != len(idx):
            raise ScenarioError(f"{self.where}: reset: a vehicle named twice")
        self._assign(idx, values, seeds)

    @property
    def time(self) -> np.ndarray:
        """Each vehicle's time, s."""
        return self.vehicles.time

    @property
    def failed(self) -> np.ndarray:
        """True for the vehicles that failed (they stay where they stopped until reset)."""
        return self.vehicles.failed >= 0

    @property
    def step_size(self) -> float:
        """The macro step, s."""
        return self.plan.step_size


# --------------------------------------------------------------------------------------------
# run_batch
# --------------------------------------------------------------------------------------------
def _run_here(scenario: str | None, variants: Sequence[Mapping[str, Any]], first: int,
              stop_time: float | None, record: Sequence[str] | None,
              record_every: int | None, assemble_kwargs: Mapping[str, Any]) -> list[np.ndarray]:
    """The vehicles ``variants`` (numbered from ``first`` in messages) in this process."""
    fleet = Fleet(scenario, len(variants), list(variants), stop_time=stop_time, record=record,
                  record_every=record_every or 1, rows_in_memory=True, **assemble_kwargs)
    vs = fleet.vehicles
    n_total = fleet.plan.n_steps
    every = record_every or n_total or 1
    n_rows = 1 + n_total // every + (1 if n_total % every else 0)
    rows = np.zeros((len(variants), n_rows, 1 + len(vs._rec)), dtype=np.float64)
    vs.first_rows(rows)
    failure = vs.step(n_total, rows, every)
    if failure is not None:
        vehicle, unit, message = failure
        raise SlaveError(vs.plans[unit].name, f"vehicle {first + vehicle} "
                         f"({dict(variants[vehicle])}): {message}")
    dtype = np.dtype([("time", np.float64)] + [(c, np.float64) for c in vs.record_names])
    return [np.ascontiguousarray(r).view(dtype).reshape(-1) for r in rows]


def _chunks(n: int, parts: int) -> list[tuple[int, int]]:
    """``parts`` contiguous (start, stop) ranges of ``n`` items, as equal as can be."""
    bounds = np.linspace(0, n, max(1, min(parts, n)) + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def run_batch(scenario: str | None = None, variants: Sequence[Mapping[str, Any]] = ({},), *,
              stop_time: float | None = None, record: Sequence[str] | None = None,
              record_every: int | None = None, workers: int | None = None, client: Any = None,
              **assemble_kwargs: Any) -> list[np.ndarray]:
    """Run many independent vehicles of one scenario, one per ``variants`` entry (its
    ``"instance.variable" -> value`` overrides: parameters, seeds, start values), with the
    compiled twins (a :class:`Fleet` stepped to the stop time).

    Parameters
    ----------
    scenario : str, optional
        as for :func:`quadsim.orchestrator.application.api.simulate` (its system must be the C
        twins'); ``ssd=`` or ``system=`` (in ``assemble_kwargs``) runs a system instead, as
        :class:`Fleet` takes it
    variants : sequence of mapping
        per vehicle, the overrides applied after the scenario's values
    stop_time : float, optional
        s (default: the scenario's)
    record : sequence of str, optional
        columns to keep (default: every output)
    record_every : int, optional
        keep every n-th macro step; None keeps only the first and the last row
    workers : int, optional
        split the vehicles over this many processes of this machine
    client : dask.distributed.Client, optional
        split them over the workers of this Dask cluster (one task per worker thread)

    Returns
    -------
    list of numpy structured arrays, one per vehicle (``time`` then the columns): the same
    numbers, bit for bit, however the vehicles are split
    """
    variants = [dict(v) for v in variants]
    if not variants:
        return []
    args = (stop_time, record, record_every, dict(assemble_kwargs))
    if client is not None:
        parts = _chunks(len(variants), max(1, sum(client.nthreads().values())))
        futures = [client.submit(_run_here, scenario, variants[a:b], a, *args, pure=False)
                   for a, b in parts]
        return [r for part in client.gather(futures) for r in part]
    if workers is not None and int(workers) > 1:
        from concurrent.futures import ProcessPoolExecutor

        parts = _chunks(len(variants), int(workers))
        with ProcessPoolExecutor(max_workers=len(parts)) as pool:
            done = [pool.submit(_run_here, scenario, variants[a:b], a, *args) for a, b in parts]
            return [r for f in done for r in f.result()]
    return _run_here(scenario, variants, 0, *args)
