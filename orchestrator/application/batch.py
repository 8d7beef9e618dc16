"""Many independent vehicles in one C call: the compiled twins, one system, many values.

:func:`run_batch` assembles each vehicle (a scenario with its own overrides: parameters,
seeds, start values) as :func:`quadsim.orchestrator.application.api.simulate` does, initialises its
compiled slaves in the master's order (:meth:`Execution.initialize`), and hands the exchange
layouts of all of them to ``qs_run_many`` (``cosim/loop.c``): one call steps every vehicle
through the whole run. Each vehicle's numbers are those of ``simulate(..., compiled=True)``
with the same values, bit for bit.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.application.assemble import assemble, check_keys, instantiate
from quadsim.orchestrator.cosim.compiled import run_many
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
    base = assemble(scenario, stop_time=stop_time, compiled=True, record=record,
                    record_every=record_every or 1, **assemble_kwargs)
    if base.events or base.actions:
        raise ValueError(f"{base.label}: a batch runs systems without scheduled inputs or "
                         "actions (run those with simulate)")
    where = f"{base.system.filename} (scenario {base.label})"
    executions = []
    for values in variants:
        check_keys(values, base.variables, where)
        plan = dataclasses.replace(base, values={**base.values, **values})
        master = Master(instantiate(plan), plan.connections, plan.step_size,
                        algorithm=plan.algorithm, decimation=plan.decimation, t0=plan.t0,
                        order=plan.order, start_values=plan.values, record=plan.record,
                        record_every=1)
        execution = master.execution(plan.stop_time)
        execution.initialize()
        executions.append(execution)
    first = executions[0]
    n_total = first.n_steps
    layouts = [e.layout() for e in executions]
    rec, failure = run_many(layouts, base.algorithm == "jacobi", first.t0,
                            first.step_size, n_total, record_every or n_total or 1)
    if failure is not None:
        vehicle, unit, message = failure
        name = layouts[0].plans[unit].name if 0 <= unit < len(layouts[0].plans) else "?"
        raise SlaveError(name, f"vehicle {vehicle} ({dict(variants[vehicle])}): {message}")
    dtype = np.dtype([("time", np.float64)] + [(c, np.float64) for c in layouts[0].record_names])
    return [np.ascontiguousarray(r).view(dtype).reshape(-1) for r in rec]
