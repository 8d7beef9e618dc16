"""One instance of an FMI 3.0 native FMU through fmpy's ``FMU3Slave``, with the messages it
logs recorded (FMI 3.0's logMessage callback takes the finished message: one callback per
instance, no routing by name)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np


class Native3Instance:
    """``messages`` holds what the FMU logged, as ``(status, category, text)`` (``sink``: a
    list of the caller's to log into, which outlives a refused instantiation)."""

    def __init__(self, fmu: Path, unzipdir: Path, instance: str = "inst",
                 logging_on: bool = False, token: str | None = None,
                 event_mode: bool = False,
                 sink: list[tuple[int, str, str]] | None = None) -> None:
        from fmpy import read_model_description
        from fmpy.fmi3 import FMU3Slave

        self.md = read_model_description(str(fmu))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str, str]] = [] if sink is None else sink
        self.fmu = FMU3Slave(guid=token or self.md.guid, unzipDirectory=str(unzipdir),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance)
        self.fmu.instantiate(loggingOn=logging_on, eventModeUsed=event_mode,
                             logMessage=self._log)

    def _log(self, env: Any, status: int, category: Any, message: Any) -> None:
        self.messages.append((status, (category or b"").decode(), (message or b"").decode()))

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def vrs(self, causalities: Sequence[str], kind: str = "Float64") -> list[int]:
        return [v.valueReference for v in self.md.modelVariables
                if v.causality in causalities and v.type == kind]

    def set_reals(self, vrs: Sequence[int], values: Iterable[float]) -> None:
        self.fmu.setFloat64(list(vrs), [float(x) for x in values])

    def get_reals(self, vrs: Sequence[int]) -> np.ndarray:
        return np.array(self.fmu.getFloat64(list(vrs)))

    def start(self, t0: float = 0.0) -> None:
        self.fmu.enterInitializationMode(startTime=t0)
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float) -> tuple[bool, bool, bool, float]:
        return self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def errors(self) -> list[str]:
        return [m for s, _, m in self.messages if s == 3]

    def close(self) -> None:
        self.fmu.freeInstance()
        self.fmu.freeLibrary()
