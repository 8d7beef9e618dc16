"""What changes a run from outside between macro steps: the manipulators of an execution.

A manipulator acts at communication points: :meth:`Manipulator.start` once before the first
step, then :meth:`Manipulator.apply` before macro step ``k`` whenever ``k >= next_step``. The
execution hands the slaves' state back to them around it (the C kernel copies its units back
and forth), so one piece of code serves every algorithm.

- :class:`ScheduledActions`: values set during the run (faults, parameter changes: the
  ``--at`` actions), each at the first communication point ``t_k >= t`` (to
  :data:`ACTION_TOLERANCE`), with the slave's ``set_values`` (a tunable parameter or an input
  that no connection drives).

Scheduled inputs that drive connected inputs over the run (a signal builder or a
From-Workspace block of the thesis's Simulink models) are a slave instead,
:class:`~quadsim.orchestrator.cosim.signals.SignalSource`: connected like a component, they are
part of the exchange and of the results.
"""

from __future__ import annotations

import logging
import math
from typing import Any, Mapping, Protocol, Sequence

__all__ = ["Manipulator", "ScheduledActions", "ACTION_TOLERANCE"]

logger = logging.getLogger(__name__)

#: s, an action at t applies at the first communication point >= t - ACTION_TOLERANCE
ACTION_TOLERANCE = 1e-9


class Manipulator(Protocol):
    """Sets values of the slaves between macro steps."""

    next_step: int
    """The macro step before which it acts next (past the run's last step: never)."""
    current: str | None
    """The instance it is calling (a failure names it), else None."""

    def start(self, slaves: Mapping[str, Any], t0: float, step_size: float,
              n_steps: int) -> None:
        """Called once, after the initial exchange."""

    def apply(self, k: int) -> None:
        """Act before macro step ``k`` (from ``t0 + k*h``); update ``next_step``."""


class ScheduledActions:
    """``actions``: ``(t, instance, variable, value)``, applied in time order, each before
    the macro step at whose start ``t_k >= t - ACTION_TOLERANCE``."""

    def __init__(self, actions: Sequence[tuple[float, str, str, Any]]) -> None:
        self.actions = sorted((float(t), str(i), str(v), x) for t, i, v, x in actions)
        self.next_step = 0
        self.current: str | None = None
        self._due: list[tuple[int, str, str, Any]] = []
        self._slaves: Mapping[str, Any] = {}
        self._i = 0
        self._t0, self._h = 0.0, 1.0

    def start(self, slaves: Mapping[str, Any], t0: float, step_size: float,
              n_steps: int) -> None:
        h = step_size
        self._slaves, self._t0, self._h = slaves, t0, h
        self._due = [(max(0, math.ceil((ta - t0) / h - ACTION_TOLERANCE / h)), inst, var, x)
                     for ta, inst, var, x in self.actions]
        self._i = 0
        self._never = n_steps + 1
        self.next_step = self._due[0][0] if self._due else self._never

    def apply(self, k: int) -> None:
        due, i = self._due, self._i
        while i < len(due) and due[i][0] <= k:
            _, inst, var, value = due[i]
            self.current = inst
            logger.debug("t = %.6g s: %s.%s = %r", self._t0 + k * self._h, inst, var, value)
            self._slaves[inst].set_values({var: value})
            i += 1
            self._i = i
        self.current = None
        self.next_step = due[i][0] if i < len(due) else self._never
