"""Many independent vehicles in one C call: the compiled twins, one system, many values.

:func:`run_batch` assembles each vehicle (a scenario with its own overrides: parameters,
seeds, start values) as :func:`quadsim.orchestrator.application.api.simulate` does, initialises its
compiled slaves, and hands all of them to ``qs_run_many`` (``cosim/loop.c``): one call steps
every vehicle through the whole run. Each vehicle's numbers are those of
``simulate(..., compiled=True)`` with the same values, bit for bit.
"""

from __future__ import annotations

import ctypes
import dataclasses
from typing import Any, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.application.assemble import _check_keys, assemble, instantiate
from quadsim.orchestrator.cosim.compiled import MESSAGE_BYTES, Unit, kernel_units, library
from quadsim.orchestrator.cosim.master import Master
from quadsim.orchestrator.base.errors import SlaveError

__all__ = ["run_batch"]


def run_batch(scenario: str | None = None, variants: Sequence[Mapping[str, Any]] = ({},), *,
              stop_time: float | None = None, record: Sequence[str] | None = None,
              record_every: int | None = None, **assemble_kwargs: Any) -> list[np.ndarray]:
    """Run many independent vehicles of one scenario, one per ``variants`` entry (its
    ``"instance.variable" -> value`` overrides: parameters, seeds, start values), with the
    compiled twins, in one C call.

    Parameters
    ----------
    scenario : str, optional
        as for :func:`quadsim.orchestrator.application.api.simulate` (its system must be the C twins')
    variants : sequence of mapping
        per vehicle, the overrides applied after the scenario's values
    stop_time : float, optional
        s (default: the scenario's)
    record : sequence of str, optional
        columns to keep (default: every output)
    record_every : int, optional
        keep every n-th macro step; None keeps only the first and the last row

    Returns
    -------
    list of numpy structured arrays, one per vehicle (``time`` then the columns)
    """
    if not variants:
        return []
    masters = []
    base = assemble(scenario, stop_time=stop_time, compiled=True, record=record,
                    record_every=record_every or 1, **assemble_kwargs)
    if base.events or base.actions:
        raise ValueError(f"{base.label}: a batch runs systems without scheduled inputs or "
                         "actions (run those with simulate)")
    where = f"{base.system.filename} (scenario {base.label})"
    for values in variants:
        _check_keys(values, base.variables, where)
        plan = dataclasses.replace(base, values={**base.values, **values})
        slaves = instantiate(plan)
        m = Master(slaves, plan.connections, plan.step_size, algorithm=plan.algorithm,
                   decimation=plan.decimation, t0=plan.t0, order=plan.order,
                   start_values=plan.values, record=plan.record, record_every=1)
        for s in m.slaves:
            s.setup_experiment(m.t0)
            s.enter_initialization_mode()
            if m.start_values[s.instance_name]:
                s.set_values(m.start_values[s.instance_name])
            s.exit_initialization_mode()
        outbuf, plans, rec_idx, _ = m._plans()
        masters.append((m, plan, outbuf, plans, rec_idx))
    m0, plan0, buf0, plans0, rec0 = masters[0]
    n_units = len(plans0)
    n_total = m0.n_steps(plan0.stop_time)
    index = {p.name: j for j, p in enumerate(plans0)}
    order = np.array([index[n] for n in m0.order], dtype=np.int64)
    units = (Unit * (n_units * len(masters)))()
    keep: list[Any] = []
    bufs = np.zeros((len(masters), len(buf0)), dtype=np.float64)
    for i, (m, plan, outbuf, plans, rec_idx) in enumerate(masters):
        vu, kept = kernel_units(plans)
        keep += [vu, kept]
        ctypes.memmove(ctypes.addressof(units) + i * n_units * ctypes.sizeof(Unit),
                       ctypes.addressof(vu), n_units * ctypes.sizeof(Unit))
    every = record_every or n_total or 1
    n_rows = 1 + n_total // every + (1 if n_total % every else 0)
    rec = np.zeros((len(masters), n_rows, 1 + len(rec0)), dtype=np.float64)
    lib = library(True)
    msg = ctypes.create_string_buffer(MESSAGE_BYTES)
    fv, fu = ctypes.c_long(-1), ctypes.c_long(-1)
    status = lib.qs_run_many(units, n_units, len(masters), order.ctypes.data,
                             int(m0.algorithm == "jacobi"), bufs.ctypes.data, bufs.shape[1],
                             n_total, m0.t0, m0.step_size,
                             np.ascontiguousarray(rec0, dtype=np.int64).ctypes.data, len(rec0),
                             every, rec.ctypes.data, n_rows, msg, MESSAGE_BYTES,
                             ctypes.byref(fv), ctypes.byref(fu))
    del keep
    if status:
        name = plans0[fu.value].name if 0 <= fu.value < n_units else "?"
        raise SlaveError(name, f"vehicle {fv.value} ({dict(variants[fv.value])}): "
                         f"{msg.value.decode('utf-8', 'replace')}")
    dtype = np.dtype([("time", np.float64)] + [(c, np.float64) for c in m0._numeric_record])
    return [np.ascontiguousarray(r).view(dtype).reshape(-1) for r in rec]
