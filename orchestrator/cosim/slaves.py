"""The two transports of a component: an FMU through fmpy, or its adapter class in-process.

:class:`FmuSlave` is the whole fmpy boundary. The model description is read once per file and
the FMU extracted once per (path, modification time) into a temporary directory removed at
interpreter exit. The instance is created with ``loggingOn=True`` and a logger callback that
keeps the FMU's recent messages, so an error can quote what the FMU said. Value references are
looked up once by name; the exchange calls the raw ``fmi2SetReal``/``fmi2GetReal``/
``fmi2DoStep`` C functions with value-reference arrays and buffer pointers prepared once
(:meth:`FmuSlave.bind_inputs`, :meth:`FmuSlave.bind_outputs`), so a macro step allocates nothing.

:class:`LocalSlave` creates the same pythonfmu adapter class in this process, as the pythonfmu
tests do (``Slave(instance_name=...)``), and calls the methods the pythonfmu C wrapper calls:
``setup_experiment``, ``enter/exit_initialization_mode``, ``set_real``/``get_real`` (and the
Integer/Boolean ones) with the same value references, ``do_step``. The values passed are the
same Python floats the wrapper would pass, so the trajectories are bit-identical to the FMU
path; only the transport differs.

Both implement :class:`quadsim.orchestrator.cosim.protocol.Slave`; errors are
:class:`SlaveError` naming the instance, the FMU file (or adapter class) and the variable or
FMI call. :attr:`FmuSlave.raw_fmi` is the instance's raw FMI handle (its component and C
functions), for the C kernel of :mod:`.compiled`.

:class:`Fmu3Slave` is the same for an FMI 3.0 co-simulation FMU (fmpy's ``FMU3Slave``);
:func:`fmu_slave` makes the one or the other by the model description's ``fmiVersion``.
"""

from __future__ import annotations

import collections
import ctypes
import importlib
import logging
import os
import sys
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.cosim import pythonfmu_exit
from quadsim.orchestrator.cosim.protocol import exchange_type
from quadsim.orchestrator.base.errors import ArchiveError, SlaveError
from quadsim.orchestrator.ssp.extraction import ExtractionCache, check_archive, safe_extract
from quadsim.orchestrator.ssp.descriptions import model_description_of
from quadsim.fmus.variables import array_problem

__all__ = ["FmuSlave", "Fmu3Slave", "fmu_slave", "LocalSlave", "RawFmi",
           "clear_extraction_cache"]

logger = logging.getLogger(__name__)

#: how many of an FMU's most recent log messages are kept for error reports
KEPT_MESSAGES = 50
#: FMI 2.0 status codes (fmi2Functions.h)
FMI2_OK, FMI2_WARNING, FMI2_DISCARD, FMI2_ERROR, FMI2_FATAL, FMI2_PENDING = range(6)
STATUS_LABELS = ("ok", "warning", "discard", "error", "fatal", "pending")
_LOG_LEVELS = {FMI2_OK: logging.DEBUG, FMI2_WARNING: logging.WARNING}

_fmu_folders = ExtractionCache("quadsim_fmus_")


def clear_extraction_cache() -> None:
    """Remove every extracted FMU (call only when no FmuSlave is alive)."""
    _fmu_folders.clear()


def _unzipped(path: Path) -> str:
    """Folder holding the extracted FMU, extracted once per file version (checked first:
    :func:`quadsim.orchestrator.ssp.extraction.check_archive`)."""
    return str(_fmu_folders.folder(path, lambda fmu, folder: safe_extract(fmu, folder)))


def coerce(kind: str, value: Any) -> Any:
    """``value`` as an FMI ``kind`` (Real, Integer, Boolean, String), refusing lossy
    conversions: a Boolean takes True/False, 0/1 or "true"/"false"; an Integer takes an
    integral number but not a Boolean; a Real takes any finite or infinite number but not a
    Boolean."""
    if kind == "Boolean":
        if isinstance(value, str) and value.strip().lower() in ("true", "false"):
            return value.strip().lower() == "true"
        if isinstance(value, bool) or (isinstance(value, (int, float)) and value in (0, 1)):
            return bool(value)
        raise ValueError("not a Boolean (true/false)")
    if isinstance(value, bool):
        raise ValueError(f"a Boolean is not {'an' if kind == 'Integer' else 'a'} {kind}")
    if kind == "Integer":
        if float(value) != int(value):
            raise ValueError("not an integer")
        return int(value)
    if kind == "Real":
        return float(value)
    return str(value)


#: instance name -> FmuSlave, for the one process-wide logger callback (see _dispatch_log)
_BY_INSTANCE: "weakref.WeakValueDictionary[str, Any]" = weakref.WeakValueDictionary()
_LOGGER_CALLBACK: Any = None


def _dispatch_log(env: Any, instance: bytes | None, status: int, category: bytes | None,
                  message: bytes | None) -> None:
    """Route an FMU's log message to the FmuSlave of its instance name.

    fmpy's native logger proxy (which formats the variadic message) keeps a single Python
    callback for the whole process, the last one registered; so every FmuSlave registers this
    same dispatcher and the instance name picks the receiver."""
    name = instance.decode("utf-8", "replace") if instance else ""
    slave = _BY_INSTANCE.get(name)
    if slave is not None:
        slave._log_message(env, instance, status, category, message)
    else:
        text = message.decode("utf-8", "replace") if message else ""
        logger.log(_LOG_LEVELS.get(status, logging.ERROR), "%s: %s", name or "?", text)


def _logger_callback() -> Any:
    global _LOGGER_CALLBACK
    if _LOGGER_CALLBACK is None:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE
        _LOGGER_CALLBACK = fmi2CallbackLoggerTYPE(_dispatch_log)  # kept alive for the process
    return _LOGGER_CALLBACK


def _preimport_adapter(unzipdir: str) -> bool:
    """Import the project's copy of a pythonfmu FMU's adapter module before instantiating it.

    Measured with pythonfmu 0.7 under fmpy in one Python process: creating the second
    instance of a pythonfmu FMU crashes the process (segmentation fault inside
    ``fmi2Instantiate``) unless the adapter's modules (``quadsim.fmus._interface`` and its imports)
    are already in ``sys.modules``; with them imported first, any number of instances work.
    The module name comes from the FMU's ``resources/slavemodule.txt``. FMUs that are not
    pythonfmu FMUs, or whose adapter is not part of this project, are left alone.
    Returns True for a pythonfmu FMU (it has the marker file).
    """
    marker = Path(unzipdir) / "resources" / "slavemodule.txt"
    if not marker.is_file():
        return False
    module = marker.read_text(encoding="utf-8").strip()
    resources = str(Path(unzipdir) / "resources")
    sys.path.insert(0, resources)
    try:
        importlib.import_module(module)  # the FMU's own copy (its module names are unique)
    except Exception as exc:  # pythonfmu reports it again, through the FMU's logger
        logger.debug("adapter module %s of %s not importable: %s", module, unzipdir, exc)
    finally:
        try:
            sys.path.remove(resources)
        except ValueError:
            pass
    return True


def _forget_resources(unzipdir: str) -> None:
    """Take a pythonfmu FMU's ``resources`` folder off ``sys.path`` again once it is loaded.

    pythonfmu 0.7 prepends it when it instantiates and never removes it; left there, it shadows
    installed packages for every later import in this process and in the processes it spawns
    (multiprocessing hands its ``sys.path`` to a child: measured, a Dask worker imported an
    FMU's packed copy instead of the installed project). The FMU's modules are imported by
    then and find their own files through their packages' paths."""
    resources = str(Path(unzipdir) / "resources")
    while resources in sys.path:
        sys.path.remove(resources)


def read_description(fmu_path: str | os.PathLike, instance_name: str) -> Any:
    """The model description of a co-simulation FMU, or :class:`SlaveError` naming the
    instance and the file (missing, unreadable, or without a co-simulation interface)."""
    path = Path(fmu_path)
    if not path.is_file():
        raise SlaveError(instance_name, f"FMU file {path} not found")
    try:
        check_archive(path)
    except ArchiveError as exc:
        raise SlaveError(instance_name, f"{exc} ({path})") from exc
    try:
        md = model_description_of(path)
    except Exception as exc:  # fmpy raises plain Exception for unreadable FMUs
        raise SlaveError(instance_name, f"{path.name}: cannot read model description: "
                         f"{exc}") from exc
    if md.coSimulation is None:
        raise SlaveError(instance_name, f"{path.name} has no co-simulation interface")
    return md


@dataclass(frozen=True)
class RawFmi:
    """The raw FMI 2.0 handle of an :class:`FmuSlave`: its component and three of the C
    functions of its binary, as ctypes function objects."""

    component: Any
    set_real: Any
    get_real: Any
    do_step: Any


class _FmuBase:
    """What the FMI 2.0 and FMI 3.0 slaves share: the FMU's log messages (kept for the
    errors, and logged), the refusal of a failed call, and the variables by name. A subclass
    sets ``instance_name``, ``fmu_path``, ``model_description``, ``messages`` and ``_vars``."""

    instance_name: str
    fmu_path: Path
    model_description: Any
    messages: collections.deque[str]
    _vars: dict[str, Any]

    def _record(self, status: int, category: bytes | None, message: bytes | None) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        self.messages.append(f"[{STATUS_LABELS[status] if 0 <= status < 6 else status}] {text}")
        logger.log(_LOG_LEVELS.get(status, logging.ERROR), "%s [%s]: %s",
                   self.instance_name, cat, text)

    def _fail(self, call: str, status: int, detail: str = "") -> None:
        label = STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else str(status)
        extra = f" ({detail})" if detail else ""
        raise SlaveError(self.instance_name, f"{self.fmu_path.name}: {call} returned "
                         f"{label}{extra}", self.messages)

    def _call(self, call: str, fn: Callable[..., Any], *args: Any) -> Any:
        try:
            return fn(*args)
        except Exception as exc:  # fmpy's FMICallException carries the status
            self._fail(call, getattr(exc, "status", FMI2_ERROR))

    def _variable(self, name: str) -> Any:
        var = self._vars.get(name)
        if var is None:
            raise SlaveError(self.instance_name, f"{self.fmu_path.name} has no variable "
                             f"'{name}'")
        return var

    def variable_type(self, name: str) -> str | None:
        """``Real``/``Integer``/``Boolean``/``String`` (the exchange kind; an Enumeration as
        Integer), None if the FMU has no such variable."""
        var = self._vars.get(name)
        return None if var is None else exchange_type(var.type)

    def input_names(self) -> list[str]:
        return [v.name for v in self.model_description.modelVariables if v.causality == "input"]


class FmuSlave(_FmuBase):
    """One instance of an FMI 2.0 co-simulation FMU, through fmpy.

    Parameters
    ----------
    fmu_path : path-like
        the .fmu file
    instance_name : str
        instance name (``motor1``, ...)
    logging_on : bool
        ``loggingOn`` of ``fmi2Instantiate`` (messages go to :mod:`logging` and are kept for
        error reports)
    visible : bool
        ``visible`` of ``fmi2Instantiate``

    Attributes
    ----------
    output_names : list[str]
        the FMU's variables with causality ``output``
    messages : collections.deque of str
        the most recent log messages of the FMU
    """

    def __init__(self, fmu_path: str | os.PathLike, instance_name: str, *,
                 logging_on: bool = True, visible: bool = False) -> None:
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE,
                               fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions)
        from fmpy import calloc, free

        self.fmu_path = Path(fmu_path)
        self.instance_name = instance_name
        self.messages: collections.deque[str] = collections.deque(maxlen=KEPT_MESSAGES)
        self._fmu: Any = None
        self._initialized = False
        self._terminated = False
        self._freed = False
        self._pythonfmu = False
        md = read_description(self.fmu_path, instance_name)
        self.model_description = md
        self._vars = {v.name: v for v in md.modelVariables}
        self.output_names = [v.name for v in md.modelVariables if v.causality == "output"]

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = _logger_callback()
        _BY_INSTANCE[instance_name] = self
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(callbacks))
        except Exception as exc:  # the proxy formats variadic messages; optional
            logger.debug("fmpy logger proxy unavailable: %s", exc)
        self._callbacks = callbacks  # keep the ctypes callbacks alive
        try:
            unzipdir = _unzipped(self.fmu_path)
        except (ArchiveError, OSError) as exc:
            raise SlaveError(instance_name, f"{self.fmu_path.name}: cannot unpack: "
                             f"{exc}") from exc
        self._pythonfmu = _preimport_adapter(unzipdir)
        try:
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                            modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName=instance_name)
        except Exception as exc:  # fmpy: no binary for this platform, unloadable library
            raise SlaveError(instance_name, f"{self.fmu_path.name}: cannot load its binary: "
                             f"{exc}", self.messages) from exc
        try:
            fmu.instantiate(visible=visible, callbacks=callbacks, loggingOn=logging_on)
        except Exception as exc:  # fmi2Instantiate returned NULL
            _forget_resources(unzipdir)
            raise SlaveError(instance_name, f"{self.fmu_path.name}: fmi2Instantiate refused "
                             f"the instance (its modelDescription.xml declares guid "
                             f"'{md.guid}'; an FMU whose binary was built with another GUID "
                             f"refuses it)", self.messages) from exc
        _forget_resources(unzipdir)
        self._fmu = fmu
        self._c = fmu.component
        f = fmu._functions  # the ctypes functions fmpy loaded, with argtypes set
        self._set_real = f["fmi2SetReal"]
        self._get_real = f["fmi2GetReal"]
        self._do_step = f["fmi2DoStep"]

    # ---- the raw FMI functions (for the master's C kernel) --------------------------------
    @property
    def raw_fmi(self) -> RawFmi:
        """The instance's ``fmi2Component`` and the ctypes functions ``fmi2SetReal``,
        ``fmi2GetReal`` and ``fmi2DoStep`` fmpy loaded (argtypes set)."""
        return RawFmi(self._c, self._set_real, self._get_real, self._do_step)

    @property
    def is_pythonfmu(self) -> bool:
        """The FMU is a pythonfmu FMU (its model runs in Python: no use for a C loop)."""
        return self._pythonfmu

    def value_references(self, names: Sequence[str], kind: str = "Real") -> Any:
        """The value references of ``names`` (each of type ``kind``) as a ctypes ``unsigned
        int`` array; :class:`SlaveError` for an unknown variable or another type."""
        return self._vrs(names, kind)

    # ---- helpers -----------------------------------------------------------------------
    def _log_message(self, env: Any, instance: bytes | None, status: int,
                     category: bytes | None, message: bytes | None) -> None:
        self._record(status, category, message)

    def _vrs(self, names: Sequence[str], kind: str = "Real") -> Any:
        vrs = []
        for n in names:
            var = self._variable(n)
            if var.type != kind:
                raise SlaveError(self.instance_name, f"{self.fmu_path.name}: variable '{n}' "
                                 f"is {var.type}, expected {kind}")
            vrs.append(var.valueReference)
        return (ctypes.c_uint * len(vrs))(*vrs)

    # ---- Slave protocol ----------------------------------------------------------------
    def setup_experiment(self, t0: float) -> None:
        self._call("fmi2SetupExperiment", self._fmu.setupExperiment, None, t0)

    def enter_initialization_mode(self) -> None:
        self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)

    def set_values(self, values: Mapping[str, Any]) -> None:
        """Set parameters/start values by name; Real, Integer, Boolean and String."""
        groups: dict[str, tuple[list[int], list[Any]]] = {}
        for name, value in values.items():
            var = self._variable(name)
            kind = exchange_type(var.type)
            vr, vals = groups.setdefault(kind, ([], []))
            vr.append(var.valueReference)
            try:
                vals.append(coerce(kind, value))
            except (TypeError, ValueError) as exc:
                raise SlaveError(self.instance_name, f"{self.fmu_path.name}: variable "
                                 f"'{name}' ({var.type}) cannot take {value!r}") from exc
        setters = {"Real": self._fmu.setReal, "Integer": self._fmu.setInteger,
                   "Boolean": self._fmu.setBoolean, "String": self._fmu.setString}
        for kind, (vr, vals) in groups.items():
            self._call(f"fmi2Set{kind}", setters[kind], vr, vals)

    def exit_initialization_mode(self) -> None:
        self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)
        self._initialized = True

    def set_inputs(self, names: Sequence[str], values: Sequence[float]) -> None:
        vrs = self._vrs(names)
        buf = (ctypes.c_double * len(vrs))(*values)
        status = self._set_real(self._c, vrs, len(vrs), buf)
        if status > FMI2_WARNING:
            self._fail("fmi2SetReal", status, ", ".join(names))

    def get_outputs(self, names: Sequence[str]) -> list[float]:
        vrs = self._vrs(names)
        buf = (ctypes.c_double * len(vrs))()
        status = self._get_real(self._c, vrs, len(vrs), buf)
        if status > FMI2_WARNING:
            self._fail("fmi2GetReal", status, ", ".join(names))
        return list(buf)

    def get_values(self, names: Sequence[str]) -> dict[str, Any]:
        """Current values of any variables (Real, Integer, Boolean), by name."""
        out: dict[str, Any] = {}
        for n in names:
            var = self._variable(n)
            getter = {"Real": self._fmu.getReal, "Integer": self._fmu.getInteger,
                      "Boolean": self._fmu.getBoolean,
                      "String": self._fmu.getString}[exchange_type(var.type)]
            out[n] = getter([var.valueReference])[0]
        return out

    def _typed_vrs(self, kind: str, names: Sequence[str]) -> list[int]:
        vrs = []
        for n in names:
            var = self._variable(n)
            if exchange_type(var.type) != kind:
                raise SlaveError(self.instance_name, f"{self.fmu_path.name}: variable '{n}' "
                                 f"is {var.type}, expected {kind}")
            vrs.append(var.valueReference)
        return vrs

    def set_typed(self, kind: str, names: Sequence[str], values: Sequence[Any]) -> None:
        """Set Integer, Boolean or String variables."""
        setter = {"Integer": self._fmu.setInteger, "Boolean": self._fmu.setBoolean,
                  "String": self._fmu.setString}[kind]
        vrs = self._typed_vrs(kind, names)
        self._call(f"fmi2Set{kind}", setter, vrs, [coerce(kind, v) for v in values])

    def get_typed(self, kind: str, names: Sequence[str]) -> list[Any]:
        """Get Integer, Boolean or String variables."""
        getter = {"Integer": self._fmu.getInteger, "Boolean": self._fmu.getBoolean,
                  "String": self._fmu.getString}[kind]
        vrs = self._typed_vrs(kind, names)
        try:
            values = getter(vrs)
        except Exception as exc:
            self._fail(f"fmi2Get{kind}", getattr(exc, "status", FMI2_ERROR))
        if kind == "String":
            return [v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v)
                    for v in values]
        return list(values)

    def bind_inputs(self, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
        """A callable that sends ``buf`` (float64, contiguous) to the Real inputs ``names``."""
        vrs = self._vrs(names)
        n = len(vrs)
        ptr = buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        fn, c, fail = self._set_real, self._c, self._fail
        label = ", ".join(names)

        def apply() -> None:
            status = fn(c, vrs, n, ptr)
            if status > FMI2_WARNING:
                fail("fmi2SetReal", status, label)
        apply._keep = (buf, vrs)  # type: ignore[attr-defined]  # keep memory alive
        return apply

    def bind_outputs(self, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
        """A callable that reads the Real outputs ``names`` into ``buf`` (float64 view)."""
        if not buf.flags.c_contiguous:
            raise ValueError("output buffer must be contiguous")
        vrs = self._vrs(names)
        n = len(vrs)
        ptr = buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        fn, c, fail = self._get_real, self._c, self._fail
        label = ", ".join(names)

        def fetch() -> None:
            status = fn(c, vrs, n, ptr)
            if status > FMI2_WARNING:
                fail("fmi2GetReal", status, label)
        fetch._keep = (buf, vrs)  # type: ignore[attr-defined]
        return fetch

    def do_step(self, t: float, h: float) -> None:
        status = self._do_step(self._c, t, h, 1)
        if status > FMI2_WARNING:
            self._fail("fmi2DoStep", status, f"t={t:.9g} s, h={h:g} s")

    def get_state(self) -> Any:
        """FMU state handle (``fmi2GetFMUstate``)."""
        return self._fmu.getFMUstate()

    def set_state(self, state: Any) -> None:
        """Restore a state from :meth:`get_state` (``fmi2SetFMUstate``)."""
        self._fmu.setFMUstate(state)

    def terminate(self) -> None:
        if self._fmu is None or self._terminated or not self._initialized:
            return
        self._terminated = True
        self._call("fmi2Terminate", self._fmu.terminate)

    def free(self) -> None:
        if self._fmu is None or self._freed:
            return
        self._freed = True
        fmu = self._fmu
        fmu.fmi2FreeInstance(fmu.component)
        if self._pythonfmu:
            pythonfmu_exit.release(fmu.dll)  # see orchestrator.pythonfmu_exit
        fmu.freeLibrary()


#: FMI 3.0 variable type -> the fmpy getter/setter suffix it is exchanged with (an
#: Enumeration is an Int64 in FMI 3.0's API)
FMI3_CALLS = {"Float64": "Float64", "Float32": "Float32", "Int8": "Int8", "UInt8": "UInt8",
              "Int16": "Int16", "UInt16": "UInt16", "Int32": "Int32", "UInt32": "UInt32",
              "Int64": "Int64", "UInt64": "UInt64", "Boolean": "Boolean", "String": "String",
              "Enumeration": "Int64"}


class Fmu3Slave(_FmuBase):
    """One instance of an FMI 3.0 co-simulation FMU, through fmpy's ``FMU3Slave``.

    The same contract as :class:`FmuSlave`: ``fmi3InstantiateCoSimulation`` (no event mode,
    no early return), ``fmi3EnterInitializationMode`` with the start time of
    :meth:`setup_experiment`, the typed setters and getters (a variable is exchanged as the
    master's ``Real``/``Integer``/``Boolean``/``String`` kind and called with its own FMI 3.0
    type: ``fmi3SetFloat64``, ``fmi3SetInt32``, ``fmi3SetInt64`` for an Enumeration, ...),
    ``fmi3DoStep`` with its out-arguments (``terminateSimulation`` set by the FMU is an error
    naming ``lastSuccessfulTime``), ``fmi3Terminate``/``fmi3FreeInstance``. The FMU's log
    messages go to :mod:`logging` and the most recent are quoted in a :class:`SlaveError`.
    Array variables are refused when the model description is read.
    """

    fmi_version = "3.0"
    is_pythonfmu = False

    def __init__(self, fmu_path: str | os.PathLike, instance_name: str, *,
                 logging_on: bool = True, visible: bool = False) -> None:
        from fmpy.fmi3 import FMU3Slave

        self.fmu_path = Path(fmu_path)
        self.instance_name = instance_name
        self.messages: collections.deque[str] = collections.deque(maxlen=KEPT_MESSAGES)
        self._fmu: Any = None
        self._t0 = 0.0
        self._initialized = self._terminated = self._freed = False
        md = read_description(self.fmu_path, instance_name)
        arrays = [v.name for v in md.modelVariables if getattr(v, "dimensions", None)]
        if arrays:
            raise SlaveError(instance_name, f"{self.fmu_path.name}: "
                             + array_problem(arrays))
        self.model_description = md
        self._vars = {v.name: v for v in md.modelVariables}
        self.output_names = [v.name for v in md.modelVariables if v.causality == "output"]
        try:
            unzipdir = _unzipped(self.fmu_path)
            fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                            modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName=instance_name)
        except Exception as exc:  # no binary for this platform, unloadable library
            raise SlaveError(instance_name, f"{self.fmu_path.name}: cannot load its binary: "
                             f"{exc}", self.messages) from exc
        try:
            fmu.instantiate(visible=visible, loggingOn=logging_on, logMessage=self._log)
        except Exception as exc:  # fmi3InstantiateCoSimulation returned NULL
            raise SlaveError(instance_name, f"{self.fmu_path.name}: "
                             f"fmi3InstantiateCoSimulation refused the instance (its "
                             f"modelDescription.xml declares instantiationToken "
                             f"'{md.guid}')", self.messages) from exc
        self._fmu = fmu
        self._c = fmu.component
        f = fmu._functions  # the ctypes functions fmpy loaded, with argtypes set
        self._step = f["fmi3DoStep"]
        self._flags = [ctypes.c_bool() for _ in range(3)]
        self._last = ctypes.c_double()

    def _log(self, env: Any, status: int, category: bytes | None,
             message: bytes | None) -> None:
        self._record(status, category, message)

    def _typed_vrs(self, kind: str, names: Sequence[str]) -> list[int]:
        vrs = []
        for n in names:
            var = self._variable(n)
            if exchange_type(var.type) != kind:
                raise SlaveError(self.instance_name, f"{self.fmu_path.name}: variable '{n}' "
                                 f"is {var.type}, expected {kind}")
            vrs.append(var.valueReference)
        return vrs

    def _real_groups(self, names: Sequence[str]) -> tuple[list[int], Any, list[int], Any]:
        """The positions in ``names`` and the value references (ctypes arrays) of its
        Float64 variables, then of its Float32 variables (``names`` all exchanged as Real)."""
        vrs = self._typed_vrs("Real", names)
        i64 = [j for j, n in enumerate(names) if self._vars[n].type == "Float64"]
        i32 = [j for j, n in enumerate(names) if self._vars[n].type == "Float32"]

        def refs(idx: list[int]) -> Any:
            return (ctypes.c_uint * len(idx))(*(vrs[j] for j in idx))
        return i64, refs(i64), i32, refs(i32)

    def value_references(self, names: Sequence[str], kind: str = "Real") -> Any:
        """The value references of ``names`` (each exchanged as ``kind``), a ctypes array."""
        vrs = self._typed_vrs(kind, names)
        return (ctypes.c_uint * len(vrs))(*vrs)

    # ---- Slave protocol ----------------------------------------------------------------
    def setup_experiment(self, t0: float) -> None:
        """FMI 3.0 has no ``fmi2SetupExperiment``: the start time goes to
        ``fmi3EnterInitializationMode``."""
        self._t0 = float(t0)

    def enter_initialization_mode(self) -> None:
        self._call("fmi3EnterInitializationMode", self._fmu.enterInitializationMode, None,
                   self._t0, None)

    def exit_initialization_mode(self) -> None:
        self._call("fmi3ExitInitializationMode", self._fmu.exitInitializationMode)
        self._initialized = True

    def _set(self, names: Sequence[str], values: Sequence[Any]) -> None:
        """Set variables of any type, grouped by their FMI 3.0 type."""
        groups: dict[str, tuple[list[int], list[Any]]] = {}
        for name, value in zip(names, values):
            var = self._variable(name)
            kind = exchange_type(var.type)
            vr, vals = groups.setdefault(FMI3_CALLS[var.type], ([], []))
            vr.append(var.valueReference)
            try:
                vals.append(coerce(kind, value))
            except (TypeError, ValueError) as exc:
                raise SlaveError(self.instance_name, f"{self.fmu_path.name}: variable "
                                 f"'{name}' ({var.type}) cannot take {value!r}") from exc
        for call, (vr, vals) in groups.items():
            self._call(f"fmi3Set{call}", getattr(self._fmu, f"set{call}"), vr, vals)

    def set_values(self, values: Mapping[str, Any]) -> None:
        """Set parameters/start values by name (every scalar FMI 3.0 type)."""
        self._set(list(values), list(values.values()))

    def _get(self, names: Sequence[str]) -> list[Any]:
        out = []
        for n in names:
            var = self._variable(n)
            call = FMI3_CALLS[var.type]
            value = self._call(f"fmi3Get{call}", getattr(self._fmu, f"get{call}"),
                               [var.valueReference])[0]
            out.append(value.decode("utf-8", "replace") if isinstance(value, bytes) else value)
        return out

    def get_values(self, names: Sequence[str]) -> dict[str, Any]:
        """Current values of any variables, by name."""
        return dict(zip(names, self._get(names)))

    def set_inputs(self, names: Sequence[str], values: Sequence[float]) -> None:
        """Set Real inputs (Float64, or Float32 rounded to the nearest float32)."""
        self.bind_inputs(names, np.array(values, dtype=np.float64))()

    def get_outputs(self, names: Sequence[str]) -> list[float]:
        """Read Real outputs (a Float32 value is exact as a float)."""
        buf = np.zeros(len(names))
        self.bind_outputs(names, buf)()
        return buf.tolist()

    def set_typed(self, kind: str, names: Sequence[str], values: Sequence[Any]) -> None:
        """Set Integer (any FMI 3.0 integer type, Enumeration), Boolean or String variables."""
        self._typed_vrs(kind, names)
        self._set(names, values)

    def get_typed(self, kind: str, names: Sequence[str]) -> list[Any]:
        """Get Integer, Boolean or String variables."""
        self._typed_vrs(kind, names)
        values = self._get(names)
        return [str(v) for v in values] if kind == "String" else values

    def _exchange(self, names: Sequence[str], buf: np.ndarray, setting: bool
                  ) -> tuple[Callable[[], None], tuple[Any, ...]]:
        """The callable that sets (``setting``) or gets the Real ``names`` from or into
        ``buf``, and the objects it needs kept alive: one ``fmi3Set/GetFloat64`` straight on
        ``buf`` when every variable is Float64, else a Float64 and a Float32 call through
        scratch arrays (``buf``'s values rounded to the nearest float32 by numpy's cast on the
        way in, widened exactly on the way out)."""
        if not buf.flags.c_contiguous:
            raise ValueError("exchange buffer must be contiguous")
        i64, vr64, i32, vr32 = self._real_groups(names)
        verb = "Set" if setting else "Get"
        f = self._fmu._functions  # the ctypes functions fmpy loaded, argtypes set
        if not i32:
            return self._one_call(f[f"fmi3{verb}Float64"], f"fmi3{verb}Float64", vr64,
                                  buf, names), (buf, vr64)
        s64, s32 = np.zeros(len(i64)), np.zeros(len(i32), dtype=np.float32)
        call64 = self._one_call(f[f"fmi3{verb}Float64"], f"fmi3{verb}Float64", vr64, s64,
                                [names[j] for j in i64])
        call32 = self._one_call(f[f"fmi3{verb}Float32"], f"fmi3{verb}Float32", vr32, s32,
                                [names[j] for j in i32])

        def put() -> None:
            s64[:] = buf[i64]
            s32[:] = buf[i32]
            call64()
            call32()

        def take() -> None:
            call64()
            call32()
            buf[i64] = s64
            buf[i32] = s32
        return (put if setting else take), (buf, s64, s32, vr64, vr32)

    def _one_call(self, fn: Any, call: str, vrs: Any, array: np.ndarray,
                  names: Sequence[str]) -> Callable[[], None]:
        """``fn(instance, vrs, n, array, n)`` (a typed fmi3Get/Set of ``array``'s dtype),
        an error naming the variables if it fails; nothing when there are none."""
        n = len(vrs)
        if n == 0:
            return lambda: None
        ctype = ctypes.c_float if array.dtype == np.float32 else ctypes.c_double
        ptr = array.ctypes.data_as(ctypes.POINTER(ctype))
        c, fail, label = self._c, self._fail, ", ".join(names)

        def run() -> None:
            status = fn(c, vrs, n, ptr, n)
            if status > FMI2_WARNING:
                fail(call, status, label)
        return run

    def _bound(self, names: Sequence[str], buf: np.ndarray, setting: bool
               ) -> Callable[[], None]:
        run, keep = self._exchange(names, buf, setting)
        run._keep = keep  # type: ignore[attr-defined]  # keep memory alive
        return run

    def bind_inputs(self, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
        """A callable that sends ``buf`` (float64, contiguous) to the Real inputs: Float64
        as they are, Float32 rounded to the nearest float32."""
        return self._bound(names, buf, True)

    def bind_outputs(self, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
        """A callable that reads the Real outputs ``names`` (Float64, Float32) into ``buf``."""
        return self._bound(names, buf, False)

    def do_step(self, t: float, h: float) -> None:
        event, stop, early = self._flags
        status = self._step(self._c, t, h, True, ctypes.byref(event), ctypes.byref(stop),
                            ctypes.byref(early), ctypes.byref(self._last))
        if status > FMI2_WARNING:
            self._fail("fmi3DoStep", status, f"t={t:.9g} s, h={h:g} s")
        if stop.value:
            raise SlaveError(self.instance_name, f"{self.fmu_path.name}: fmi3DoStep(t={t:.9g}"
                             f" s, h={h:g} s) asked to terminate the simulation "
                             f"(lastSuccessfulTime {self._last.value:.9g} s)", self.messages)

    def get_state(self) -> Any:
        """FMU state handle (``fmi3GetFMUState``)."""
        return self._call("fmi3GetFMUState", self._fmu.getFMUState)

    def set_state(self, state: Any) -> None:
        """Restore a state from :meth:`get_state` (``fmi3SetFMUState``)."""
        self._call("fmi3SetFMUState", self._fmu.setFMUState, state)

    def terminate(self) -> None:
        if self._fmu is None or self._terminated or not self._initialized:
            return
        self._terminated = True
        self._call("fmi3Terminate", self._fmu.terminate)

    def free(self) -> None:
        if self._fmu is None or self._freed:
            return
        self._freed = True
        self._fmu.freeInstance()  # fmi3FreeInstance, then the library is unloaded


def fmu_slave(fmu_path: str | os.PathLike, instance_name: str, **kwargs: Any) -> Any:
    """An :class:`FmuSlave` or an :class:`Fmu3Slave`, by the model description's
    ``fmiVersion``."""
    md = read_description(fmu_path, instance_name)
    if str(md.fmiVersion).startswith("3"):
        return Fmu3Slave(fmu_path, instance_name, **kwargs)
    return FmuSlave(fmu_path, instance_name, **kwargs)


class LocalSlave:
    """A pythonfmu adapter class run in this process, with the FMU's value references.

    Parameters
    ----------
    adapter_class : type
        a ``pythonfmu.Fmi2Slave`` subclass (``quadsim.fmus.adapters.adapter_class("Motor")``,
        ...)
    instance_name : str
        instance name
    resources : str or path-like, optional
        the ``resources`` argument of the adapter (the FMU's resources folder)
    **kwargs
        further keyword arguments of the adapter's ``__init__``
    """

    def __init__(self, adapter_class: type, instance_name: str,
                 resources: str | os.PathLike | None = None, **kwargs: Any) -> None:
        from pythonfmu.variables import Boolean, Integer, Real, String

        self.instance_name = instance_name
        self.adapter_class = adapter_class
        self._label = adapter_class.__name__
        try:
            self.slave = adapter_class(instance_name=instance_name,
                                       resources=None if resources is None else str(resources),
                                       visible=False, **kwargs)
        except Exception as exc:
            raise SlaveError(instance_name, f"{self._label}: creating the adapter failed: "
                             f"{type(exc).__name__}: {exc}") from exc
        self._types = {Real: "Real", Integer: "Integer", Boolean: "Boolean", String: "String"}
        self._vars: dict[str, tuple[int, str]] = {}
        for vr, var in self.slave.vars.items():
            kind = next((k for t, k in self._types.items() if isinstance(var, t)), "?")
            self._vars[var.name] = (vr, kind)
        self.output_names = [v.name for v in self.slave.vars.values()
                             if getattr(v.causality, "name", v.causality) == "output"]
        self._initialized = False
        self._terminated = False

    def _messages(self) -> list[str]:
        queue = getattr(self.slave, "log_queue", [])
        out = [getattr(m, "msg", str(m)) for m in queue]
        queue.clear()
        return out

    def _wrap(self, call: str, exc: BaseException) -> SlaveError:
        if isinstance(exc, SlaveError):
            return exc
        return SlaveError(self.instance_name, f"{self._label}: {call} raised "
                          f"{type(exc).__name__}: {exc}", self._messages())

    def _guard(self, call: str, fn: Callable[..., Any], *args: Any) -> Any:
        try:
            return fn(*args)
        except Exception as exc:
            raise self._wrap(call, exc) from exc

    def _vr(self, name: str, kind: str | None = None) -> tuple[int, str]:
        entry = self._vars.get(name)
        if entry is None:
            raise SlaveError(self.instance_name, f"{self._label} has no variable '{name}'")
        if kind is not None and entry[1] != kind:
            raise SlaveError(self.instance_name, f"{self._label}: variable '{name}' is "
                             f"{entry[1]}, expected {kind}")
        return entry

    def _vrs(self, names: Sequence[str]) -> list[int]:
        return [self._vr(n, "Real")[0] for n in names]

    def setup_experiment(self, t0: float) -> None:
        self._guard("setup_experiment", self.slave.setup_experiment, t0, None, None)

    def enter_initialization_mode(self) -> None:
        self._guard("enter_initialization_mode", self.slave.enter_initialization_mode)

    def set_values(self, values: Mapping[str, Any]) -> None:
        for name, value in values.items():
            vr, kind = self._vr(name)
            try:
                v = coerce(kind, value)
                setter = {"Real": "set_real", "Integer": "set_integer", "Boolean": "set_boolean"
                          }.get(kind, "set_string")
                self._guard(setter, getattr(self.slave, setter), [vr], [v])
            except (TypeError, ValueError) as exc:
                raise SlaveError(self.instance_name, f"{self._label}: variable '{name}' "
                                 f"({kind}) cannot take {value!r}") from exc

    def exit_initialization_mode(self) -> None:
        self._guard("exit_initialization_mode", self.slave.exit_initialization_mode)
        self._initialized = True

    def set_inputs(self, names: Sequence[str], values: Sequence[float]) -> None:
        self._guard("set_real", self.slave.set_real, self._vrs(names),
                    [float(v) for v in values])

    def get_outputs(self, names: Sequence[str]) -> list[float]:
        return self._guard("get_real", self.slave.get_real, self._vrs(names))

    def get_values(self, names: Sequence[str]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for n in names:
            vr, kind = self._vr(n)
            getter = {"Real": self.slave.get_real, "Integer": self.slave.get_integer,
                      "Boolean": self.slave.get_boolean, "String": self.slave.get_string}[kind]
            out[n] = getter([vr])[0]
        return out

    def variable_type(self, name: str) -> str | None:
        entry = self._vars.get(name)
        return None if entry is None else entry[1]

    def input_names(self) -> list[str]:
        return [v.name for v in self.slave.vars.values()
                if getattr(v.causality, "name", v.causality) == "input"]

    def set_typed(self, kind: str, names: Sequence[str], values: Sequence[Any]) -> None:
        setter = {"Integer": "set_integer", "Boolean": "set_boolean", "String": "set_string"}[kind]
        vrs = [self._vr(n, kind)[0] for n in names]
        self._guard(setter, getattr(self.slave, setter), vrs, [coerce(kind, v) for v in values])

    def get_typed(self, kind: str, names: Sequence[str]) -> list[Any]:
        getter = {"Integer": "get_integer", "Boolean": "get_boolean", "String": "get_string"}[kind]
        vrs = [self._vr(n, kind)[0] for n in names]
        return list(self._guard(getter, getattr(self.slave, getter), vrs))

    def bind_inputs(self, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
        """``apply()``: ``set_real`` of ``names`` from ``buf``. The value references are passed
        as one tuple, the same object at every call (the adapter's plan memo then finds it
        without copying or comparing it)."""
        vrs = tuple(self._vrs(names))
        set_real, tolist, wrap = self.slave.set_real, buf.tolist, self._wrap

        def apply() -> None:
            try:
                set_real(vrs, tolist())
            except Exception as exc:
                raise wrap("set_real", exc) from exc
        return apply

    def bind_outputs(self, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
        """``fetch()``: ``get_real`` of ``names`` into ``buf``. A contiguous native float64
        buffer is filled with :meth:`struct.Struct.pack_into` (a copy of the C doubles, about
        twice as fast as numpy's conversion of a short list), any other with ``buf[:] = ``."""
        import struct

        vrs = tuple(self._vrs(names))  # one object at every call, as in bind_inputs
        get_real, wrap = self.slave.get_real, self._wrap
        if buf.dtype == np.float64 and buf.dtype.isnative and buf.flags.c_contiguous \
                and buf.flags.writeable:
            pack_into = struct.Struct(f"@{len(vrs)}d").pack_into

            def fetch() -> None:
                try:
                    pack_into(buf, 0, *get_real(vrs))
                except Exception as exc:
                    raise wrap("get_real", exc) from exc
        else:
            def fetch() -> None:
                try:
                    buf[:] = get_real(vrs)
                except Exception as exc:
                    raise wrap("get_real", exc) from exc
        return fetch

    def do_step(self, t: float, h: float) -> None:
        try:
            ok = self.slave.do_step(t, h)
        except Exception as exc:
            raise SlaveError(self.instance_name, f"{self._label}: do_step(t={t:.9g} s, "
                             f"h={h:g} s) raised {type(exc).__name__}: {exc}",
                             self._messages()) from exc
        if ok is False:
            raise SlaveError(self.instance_name, f"{self._label}: do_step(t={t:.9g} s, "
                             f"h={h:g} s) failed", self._messages())

    def get_state(self) -> Any:
        return self.slave._get_fmu_state()

    def set_state(self, state: Any) -> None:
        self.slave._set_fmu_state(state)

    def terminate(self) -> None:
        if self._terminated or not self._initialized:
            return
        self._terminated = True
        self._guard("terminate", self.slave.terminate)
        for msg in self._messages():
            logger.debug("%s: %s", self.instance_name, msg)

    def free(self) -> None:
        for msg in self._messages():
            logger.debug("%s: %s", self.instance_name, msg)
