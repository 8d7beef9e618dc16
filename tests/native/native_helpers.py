"""Helpers of the native-FMU tests: one instance of a native FMU through fmpy (with its log
messages recorded) and the pythonfmu adapter in-process behind the same small interface, so a
test drives both with the same calls."""

from __future__ import annotations

import ctypes
import zipfile
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
from quadsim.components.catalogue import CATALOGUE
from quadsim.fmus.adapters import adapter_class

TWINS = ("Plant", "Battery", "Pilot")
"""The components whose C twins this test folder pins to their Python models."""


def twin_names() -> list[str]:
    """Catalogue entries whose C twin exists (what build_native builds by default)."""
    from quadsim.fmus.native import NATIVE_SRC

    return [n for n in CATALOGUE if (NATIVE_SRC / f"{CATALOGUE[n].native}.c").is_file()]


def unzip(fmu: Path, into: Path) -> Path:
    """Extract ``fmu`` into ``into`` (created) and return it."""
    into.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(into)
    return into


_LOGS: dict[str, list[tuple[int, str, str]]] = {}  # instance name -> its messages
_LOGGER: Any = None


def _dispatch(env: Any, name: Any, status: int, category: Any, message: Any) -> None:
    log = _LOGS.get((name or b"").decode())
    if log is not None:
        log.append((status, (category or b"").decode(), (message or b"").decode()))


def _logger() -> Any:
    """One logger callback for the process: fmpy's logger proxy (which formats the variadic
    message) keeps a single target, so the messages are dispatched by instance name."""
    global _LOGGER
    if _LOGGER is None:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        _LOGGER = fmi2CallbackLoggerTYPE(_dispatch)
    return _LOGGER


class NativeInstance:
    """One instance of a native FMU through fmpy's ``FMU2Slave``; ``messages`` holds what the
    FMU logged, as ``(status, category, text)``. Instance names must be distinct among the
    instances alive at one time (the messages are routed by name)."""

    def __init__(self, fmu: Path | None, unzipdir: Path, instance: str = "inst",
                 logging_on: bool = False, guid: str | None = None,
                 identifier: str | None = None) -> None:
        from fmpy import calloc, free, read_model_description
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
        )
        from fmpy.logging import addLoggerProxy

        if instance in _LOGS:
            raise ValueError(f"an instance named {instance!r} is alive already")
        # without an FMU file (a bare binary under unzipdir): the GUID and model identifier
        self.md = read_model_description(str(fmu)) if fmu is not None else None
        self.vars = {v.name: v for v in self.md.modelVariables} if self.md else {}
        self.name = instance
        self.messages: list[tuple[int, str, str]] = []
        _LOGS[instance] = self.messages
        cb = fmi2CallbackFunctions()
        cb.logger = _logger()
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(cb))
        self._keep = cb
        self.fmu = FMU2Slave(guid=guid or self.md.guid, unzipDirectory=str(unzipdir),
                             modelIdentifier=identifier or self.md.coSimulation.modelIdentifier,
                             instanceName=instance)
        self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def set(self, name: str, value: Any) -> None:
        v = self.vars[name]
        kind = "Integer" if v.type == "Enumeration" else v.type  # set with fmi2SetInteger
        getattr(self.fmu, "set" + kind)([v.valueReference], [value])

    def set_reals(self, vrs: Sequence[int], values: Iterable[float]) -> None:
        self.fmu.setReal(list(vrs), [float(x) for x in values])

    def get_reals(self, vrs: Sequence[int]) -> np.ndarray:
        return np.array(self.fmu.getReal(list(vrs)))

    def start(self, params: dict[str, Any], t0: float = 0.0) -> None:
        self.fmu.setupExperiment(startTime=t0)
        self.fmu.enterInitializationMode()
        for k, v in params.items():
            self.set(k, v)
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def errors(self) -> list[str]:
        return [m for s, _, m in self.messages if s == 3]

    def close(self) -> None:
        _LOGS.pop(self.name, None)
        self.fmu.freeInstance()
        self.fmu.freeLibrary()


class PythonInstance:
    """The pythonfmu adapter of ``name`` in-process, with the interface of NativeInstance."""

    def __init__(self, name: str, instance: str = "inst") -> None:
        self.slave = adapter_class(name)(instance_name=instance)
        self.vars = {v.name: v for v in self.slave.vars.values()}

    def vr(self, name: str) -> int:
        return self.vars[name].value_reference

    def set(self, name: str, value: Any) -> None:
        v = self.vars[name]
        kind = type(v).__name__.lower()  # real, integer, boolean
        getattr(self.slave, f"set_{kind}")([v.value_reference], [value])

    def set_reals(self, vrs: Sequence[int], values: Iterable[float]) -> None:
        self.slave.set_real(list(vrs), [float(x) for x in values])

    def get_reals(self, vrs: Sequence[int]) -> np.ndarray:
        return np.array(self.slave.get_real(list(vrs)), dtype=float)

    def start(self, params: dict[str, Any], t0: float = 0.0) -> None:
        self.slave.setup_experiment(t0)
        self.slave.enter_initialization_mode()
        for k, v in params.items():
            self.set(k, v)
        self.slave.exit_initialization_mode()

    def step(self, t: float, h: float) -> None:
        self.slave.do_step(t, h)

    def close(self) -> None:
        pass


def real_vrs(md: Any, causalities: Sequence[str]) -> tuple[list[str], list[int]]:
    """Names and value references of the Real variables of the given causalities."""
    vs = [v for v in md.modelVariables if v.causality in causalities and v.type == "Real"]
    return [v.name for v in vs], [v.valueReference for v in vs]


def run_pair(native: NativeInstance, python: PythonInstance | NativeInstance,
             params: dict[str, Any], inputs: np.ndarray, steps: np.ndarray, t0: float = 0.0,
             times: np.ndarray | None = None, changes: dict[int, dict[str, Any]] | None = None
             ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Drive both instances with the same parameters, inputs (one row per step, the model's
    input order) and step sizes; return every output and local after initialisation and after
    each step, as (native, python) arrays of shape (steps + 1, variables), and the names.
    The communication points are t0 + h_0 + ... (summed in order), or ``times[k]``;
    ``changes[k]`` (tunable parameter -> value) is set in both before step k's inputs."""
    names, out_vrs = real_vrs(native.md, ("output", "local"))
    _, in_vrs = real_vrs(native.md, ("input",))
    a_rows, b_rows = [], []
    if times is not None:
        t0 = float(times[0])
    native.start(params, t0)
    python.start(params, t0)
    t = t0
    for k, h in enumerate(steps):
        if times is not None:
            t = float(times[k])
        for name, value in (changes or {}).get(k, {}).items():
            native.set(name, value)
            python.set(name, value)
        if in_vrs:
            native.set_reals(in_vrs, inputs[k])
            python.set_reals(in_vrs, inputs[k])
        a_rows.append(native.get_reals(out_vrs))
        b_rows.append(python.get_reals(out_vrs))
        native.step(t, float(h))
        python.step(t, float(h))
        t = t + float(h)
    a_rows.append(native.get_reals(out_vrs))
    b_rows.append(python.get_reals(out_vrs))
    return np.array(a_rows), np.array(b_rows), names


def first_difference(a: np.ndarray, b: np.ndarray, names: Sequence[str]) -> str:
    """A description of the first differing element (for assertion messages)."""
    diff = ~((a == b) | (np.isnan(a) & np.isnan(b)))
    if not diff.any():
        return "no difference"
    k, j = np.argwhere(diff)[0]
    return (f"{int(diff.sum())} values differ; first at row {k}, {names[j]}: native "
            f"{a[k, j]!r}, python {b[k, j]!r}")


def python_refusal(fmu: str, instance: str, params: dict) -> str:
    """The pythonfmu adapter's ParameterError text at fmi2ExitInitializationMode with
    ``params`` set in initialisation mode (what the native FMU must say in the same words)."""
    import pytest
    from quadsim.components.units import ParameterError

    py = adapter_class(fmu)(instance_name=instance)
    py.setup_experiment(0.0)
    py.enter_initialization_mode()
    for k, v in params.items():
        var = next(x for x in py.vars.values() if x.name == k)
        getattr(py, f"set_{type(var).__name__.lower()}")([var.value_reference], [v])
    with pytest.raises(ParameterError) as info:
        py.exit_initialization_mode()
    return str(info.value)
