"""Test helpers: run a built FMU through fmpy's FMU2Slave with a capturing logger, and drive an
in-process adapter with the same calls, so that the two can be compared value by value."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import fmpy
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, calloc, free)

_EXTRACTED: dict[str, str] = {}


class FmpyRunner:
    """One fmpy FMU2Slave instance with a logger that records (status, category, message)."""

    def __init__(self, fmu: Path, instance_name: str = "inst", params: dict | None = None,
                 start_time: float = 0.0) -> None:
        self.md = fmpy.read_model_description(str(fmu))
        key = str(fmu)
        if key not in _EXTRACTED:
            _EXTRACTED[key] = fmpy.extract(str(fmu))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str, str]] = []

        def log(env, name, status, category, message):  # fmi2CallbackLogger
            self.messages.append((status, (category or b"").decode(), (message or b"").decode()))

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=_EXTRACTED[key],
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=instance_name)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        for name, value in (params or {}).items():
            self.set(name, value)

    def set(self, name: str, value: Any) -> None:
        v = self.vars[name]
        vr = [v.valueReference]
        if v.type == "Real":
            self.slave.setReal(vr, [float(value)])
        elif v.type == "Integer":
            self.slave.setInteger(vr, [int(value)])
        else:
            self.slave.setBoolean(vr, [bool(value)])

    def get(self, names: Sequence[str]) -> list[float]:
        return self.slave.getReal([self.vars[n].valueReference for n in names])

    def exit_init(self) -> None:
        self.slave.exitInitializationMode()

    def step(self, t: float, h: float) -> None:
        self.slave.doStep(t, h)

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()
