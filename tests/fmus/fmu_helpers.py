"""Test helpers: run a built FMU through fmpy's FMU2Slave with a capturing logger, and drive an
in-process adapter with the same calls, so that the two can be compared value by value."""

from __future__ import annotations

import dataclasses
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


def non_trivial_inputs(model_class, k: int) -> list[float]:
    """Deterministic, time-varying input values for step ``k``: each input's start value plus
    a small ramp and a square wave, so that every input path is exercised."""
    values = []
    for j, port in enumerate(model_class.inputs):
        scale = abs(port.start) if port.start else 1.0
        wave = 0.05 * scale * (1 if (k // (20 + 7 * j)) % 2 else -1) + 1e-3 * scale * k / 10.0
        values.append(port.start + wave)
    return values


def param_names(model_class) -> list[str]:
    return [f.name for f in dataclasses.fields(model_class.Params)]
