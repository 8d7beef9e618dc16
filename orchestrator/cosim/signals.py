"""Scheduled inputs: a slave whose outputs are piecewise-constant signals.

The thesis models drive some inputs from a signal builder or a From-Workspace block that is not
a subsystem (the motor-loop step, the thrust-stand replay, the chirp); :class:`SignalSource` is
that block, connected like a component.
"""

from __future__ import annotations

import bisect
from typing import Any, Mapping, Sequence

from quadsim.orchestrator.cosim.protocol import SlaveBase

__all__ = ["SignalSource"]

#: s, an event at t takes effect at the first communication point >= t - EVENT_TOLERANCE
EVENT_TOLERANCE = 1e-9


class SignalSource(SlaveBase):
    """Piecewise-constant outputs from ``events``.

    ``events`` are ``(t, "instance.input", value)``; the output for that input takes ``value``
    at the first communication point ``>= t`` (to 1e-9 s) and holds it. Before the first event
    it holds ``initial[target]``. Outputs are named ``instance__input``.
    """

    instance_name = "signals"

    def __init__(self, events: Sequence[tuple[float, str, float]],
                 initial: Mapping[str, float]) -> None:
        by_target: dict[str, list[tuple[float, float]]] = {}
        for t, target, value in events:
            by_target.setdefault(target, []).append((float(t), float(value)))
        self.targets = list(by_target)
        self.output_names = [self.output_name(t) for t in self.targets]
        self._times = [[t for t, _ in sorted(v, key=lambda e: e[0])] for v in by_target.values()]
        self._values = [[x for _, x in sorted(v, key=lambda e: e[0])]
                        for v in by_target.values()]
        self._initial = [float(initial.get(t, 0.0)) for t in self.targets]
        self._index = {n: i for i, n in enumerate(self.output_names)}
        self._now = self._initial[:]
        self.t = 0.0

    @staticmethod
    def output_name(target: str) -> str:
        return target.replace(".", "__")

    def _at(self, t: float) -> None:
        for j, times in enumerate(self._times):
            i = bisect.bisect_right(times, t + EVENT_TOLERANCE) - 1
            self._now[j] = self._values[j][i] if i >= 0 else self._initial[j]

    def setup_experiment(self, t0: float) -> None:
        self.t = t0

    def set_values(self, values: Mapping[str, Any]) -> None:
        pass

    def exit_initialization_mode(self) -> None:
        self._at(self.t)

    def get_outputs(self, names: Sequence[str]) -> list[float]:
        index = self._index
        return [self._now[index[n]] for n in names]

    def do_step(self, t: float, h: float) -> None:
        self.t = t + h
        self._at(self.t)
