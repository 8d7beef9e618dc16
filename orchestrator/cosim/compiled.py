"""The master's exchange in C, and the compiled slaves of the C twins.

Two pieces, both on ``loop.c`` (beside this file), compiled on first use with the system's C
compiler into a cache folder (``$QUADSIM_CACHE``, else ``$XDG_CACHE_HOME/quadsim``, else
``~/.cache/quadsim``; one library per source digest, replaced atomically):

- :func:`kernel_units` + :func:`run_kernel`: the fast kernel of the master. When every slave of
  a run is a native FMU (``FmuSlave`` of a non-pythonfmu FMU) or a :class:`CompiledSlave` and
  every connection is Real, :class:`~.master.Master` hands the step loop to ``qs_run``, which
  makes the same FMI calls (``fmi2SetReal``, ``fmi2DoStep``, ``fmi2GetReal``) in the same order
  as the Python loop, through the function pointers fmpy loaded. Same numbers, no Python per
  step.
- :class:`CompiledSlave`: a C twin (``components/native/<name>.c``) linked into the library
  with no FMI layer: its variables in a numpy array indexed by value reference, the same
  ``initialize``/``step``/``outputs`` calls the FMI wrapper makes. ``quadsim run --compiled``
  runs a scenario with these under the same master (and kernel): bit for bit what
  ``quadsim run --native`` gives. :func:`quadsim.orchestrator.application.batch.run_batch` steps many
  independent vehicles in one call.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import logging
import math
import os
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.base.errors import SlaveError

__all__ = ["library", "CompiledSlave", "kernel_eligible", "kernel_units", "run_kernel",
           "CompileError", "Unit", "MESSAGE_BYTES"]

logger = logging.getLogger(__name__)

LOOP_SRC = Path(__file__).resolve().with_name("loop.c")
MESSAGE_BYTES = 1024
#: extra compiler flags on top of the native FMUs' (C99: no contraction into fused multiply-adds, IEEE
#: semantics kept, so the numbers stay those of the FMUs): optimise harder for this machine
KERNEL_CFLAGS = tuple(os.environ.get("QUADSIM_KERNEL_CFLAGS", "").split())


class CompileError(OSError):
    """The C kernel or the compiled twins could not be built (the message says what to
    install or what the compiler printed)."""


class QsModel(ctypes.Structure):
    """``qs_model`` of components/native/qs_model.h."""

    _fields_ = [("name", ctypes.c_char_p), ("n_vars", ctypes.c_size_t),
                ("extra_size", ctypes.c_size_t), ("initialize", ctypes.c_void_p),
                ("step", ctypes.c_void_p), ("outputs", ctypes.c_void_p)]


class Unit(ctypes.Structure):
    """``qs_unit`` of loop.c."""

    _fields_ = [("model", ctypes.c_void_p), ("v", ctypes.POINTER(ctypes.c_double)),
                ("extra", ctypes.c_void_p), ("dirty", ctypes.c_int), ("time", ctypes.c_double),
                ("component", ctypes.c_void_p), ("set_real", ctypes.c_void_p),
                ("get_real", ctypes.c_void_p), ("do_step", ctypes.c_void_p),
                ("n", ctypes.c_long), ("n_in", ctypes.c_long),
                ("in_vr", ctypes.POINTER(ctypes.c_uint)), ("in_src", ctypes.POINTER(ctypes.c_long)),
                ("inbuf", ctypes.POINTER(ctypes.c_double)), ("n_out", ctypes.c_long),
                ("out_vr", ctypes.POINTER(ctypes.c_uint)), ("out_off", ctypes.c_long)]


# --------------------------------------------------------------------------------------------
# building
# --------------------------------------------------------------------------------------------
def _cache_dir() -> Path:
    if os.environ.get("QUADSIM_CACHE"):
        return Path(os.environ["QUADSIM_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "quadsim"


_LIBS: dict[bool, ctypes.CDLL] = {}


def library(with_models: bool = True) -> ctypes.CDLL:
    """The loaded C library: the exchange kernel, and with ``with_models`` every C twin of the
    catalogue (``QS_MODEL_<NAME>`` symbols: the thesis's six and the wind). Compiled once per
    source version and cached."""
    if with_models in _LIBS:
        return _LIBS[with_models]
    from quadsim.components.catalogue import CATALOGUE
    from quadsim.fmus import native

    cc = native.find_compiler()  # NativeBuildError (an OSError) names what to install
    with tempfile.TemporaryDirectory(prefix="quadsim_loop_") as tmp:
        gen = Path(tmp) / "gen"
        files = [LOOP_SRC]
        if with_models:
            names = [n for n, e in CATALOGUE.items() if (native.NATIVE_SRC / f"{e.native}.c").is_file()]
            native.write_headers(gen, names)
            files += [native.NATIVE_SRC / f"{CATALOGUE[n].native}.c" for n in names]
        else:
            gen.mkdir()
        headers = sorted(native.NATIVE_SRC.glob("*.h")) + sorted(gen.glob("*.h"))
        flags = [*native.CFLAGS, *KERNEL_CFLAGS]
        h = hashlib.sha256(" ".join([cc, *flags]).encode())
        for f in [*files, *headers]:
            h.update(f.name.encode() + b"\0" + f.read_bytes())
        digest = h.hexdigest()[:16]
        target = _cache_dir() / f"libquadsim_loop_{'models_' if with_models else ''}{digest}.so"
        if not target.is_file():
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = Path(tmp) / target.name
            cmd = [*cc.split(), *flags, "-fPIC", "-shared", "-I", str(gen), "-I",
                   str(native.NATIVE_SRC), *map(str, files), "-o", str(partial), "-lm"]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                raise CompileError(f"compiling the C kernel failed ({' '.join(cmd)}):\n"
                                   f"{proc.stderr.strip()}")
            fd, staged = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
            os.close(fd)
            try:
                Path(staged).write_bytes(partial.read_bytes())
                os.chmod(staged, 0o755)
                os.replace(staged, target)
            except BaseException:
                Path(staged).unlink(missing_ok=True)
                raise
    lib = ctypes.CDLL(str(target))
    P, L, D = ctypes.c_void_p, ctypes.c_long, ctypes.c_double
    lib.qs_run.argtypes = [P, L, P, ctypes.c_int, P, L, L, L, D, D, P, L, L, P, P, ctypes.c_char_p,
                           ctypes.c_size_t, P]
    lib.qs_run.restype = ctypes.c_int
    lib.qs_initialize.argtypes = [P, L, D, ctypes.c_char_p, ctypes.c_size_t, P]
    lib.qs_initial_exchange.argtypes = [P, L, P, P, ctypes.c_char_p, ctypes.c_size_t, P]
    lib.qs_refresh.argtypes = [P]
    lib.qs_refresh.restype = None
    lib.qs_step.argtypes = [P, D, D, ctypes.c_char_p, ctypes.c_size_t]
    lib.qs_run_many.argtypes = [P, L, L, P, ctypes.c_int, P, L, L, D, D, P, L, L, P, L,
                                ctypes.c_char_p, ctypes.c_size_t, P, P]
    _LIBS[with_models] = lib
    return lib


# --------------------------------------------------------------------------------------------
# compiled slaves
# --------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def _variables(fmu: str) -> tuple[dict, ...]:
    """The variables of ``fmu``'s model description (read once per process)."""
    from quadsim.fmus.native import variables

    return tuple(variables(fmu))


class CompiledSlave:
    """A C twin in this process, with its pythonfmu twin's value references (no FMI layer).

    Parameters
    ----------
    fmu : str
        catalogue name (``Plant``, ...)
    instance_name : str
        instance name
    """

    def __init__(self, fmu: str, instance_name: str) -> None:
        self.fmu = fmu
        self.instance_name = instance_name
        lib = library(True)
        try:
            self._model = QsModel.in_dll(lib, f"QS_MODEL_{fmu.upper()}")
        except ValueError:
            raise SlaveError(instance_name, f"{fmu} has no C twin in components/native") from None
        vs = _variables(fmu)
        self._vars = {v["name"]: (v["vr"], "Boolean" if v["type"] == "Boolean" else
                                  "Integer" if v["type"] in ("Integer", "Enumeration") else
                                  v["type"]) for v in vs}
        self.output_names = [v["name"] for v in vs if v["causality"] == "output"]
        self._inputs = [v["name"] for v in vs if v["causality"] == "input"]
        self.v = np.array([v["start"] for v in vs], dtype=np.float64)
        self.extra = np.zeros(max(1, self._model.extra_size), dtype=np.uint8)
        self.unit = Unit()
        self.unit.model = ctypes.addressof(self._model)
        self.unit.v = self.v.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self.unit.extra = self.extra.ctypes.data
        self.unit.n = 1
        self._lib = lib
        self._msg = ctypes.create_string_buffer(MESSAGE_BYTES)
        self._t0 = 0.0

    # ---- Slave protocol --------------------------------------------------------------------
    def variable_type(self, name: str) -> str | None:
        entry = self._vars.get(name)
        return None if entry is None else entry[1]

    def input_names(self) -> list[str]:
        return list(self._inputs)

    def _vr(self, name: str) -> int:
        entry = self._vars.get(name)
        if entry is None:
            raise SlaveError(self.instance_name, f"{self.fmu} (compiled) has no variable "
                             f"'{name}'")
        return entry[0]

    def setup_experiment(self, t0: float) -> None:
        self._t0 = float(t0)

    def enter_initialization_mode(self) -> None:
        pass

    def set_values(self, values: Mapping[str, Any]) -> None:
        from quadsim.orchestrator.cosim.slaves import coerce

        for name, value in values.items():
            kind = self.variable_type(name) or "Real"
            try:
                x = float(coerce(kind, value))
            except (TypeError, ValueError) as exc:
                raise SlaveError(self.instance_name, f"{self.fmu} (compiled): variable "
                                 f"'{name}' ({kind}) cannot take {value!r}") from exc
            if kind == "Real" and not math.isfinite(x):
                raise SlaveError(self.instance_name, f"{self.fmu} (compiled): {name} = {x!r} "
                                 "is not finite")
            self.v[self._vr(name)] = x
        self.unit.dirty = 1

    def _check_parameters(self) -> None:
        """The generic checks the FMI wrapper makes (those of the Python model's
        ``check_params``, with the same messages) before the twin's own ``initialize``."""
        import dataclasses

        from quadsim.components.catalogue import model_class
        from quadsim.components.units import ParameterError, check_params

        cls = model_class(self.fmu)
        values = {}
        for f in dataclasses.fields(cls.Params):
            if f.name in self._vars:
                x = float(self.v[self._vars[f.name][0]])
                kind = f.metadata.get("kind", "real")
                values[f.name] = bool(x) if kind == "bool" else int(x) if kind == "int" else x
        try:
            check_params(cls.Params(**values), self.instance_name)
        except (ParameterError, TypeError, ValueError) as exc:
            raise SlaveError(self.instance_name, f"{self.fmu} (compiled): {exc}") from exc

    def exit_initialization_mode(self) -> None:
        self._check_parameters()
        failed = ctypes.c_long(-1)
        if self._lib.qs_initialize(ctypes.byref(self.unit), 1, self._t0, self._msg,
                                   MESSAGE_BYTES, ctypes.byref(failed)):
            raise SlaveError(self.instance_name, f"{self.fmu} (compiled): "
                             f"{self._msg.value.decode('utf-8', 'replace')}")

    def set_inputs(self, names: Sequence[str], values: Sequence[float]) -> None:
        for n, x in zip(names, values):
            if not math.isfinite(x):
                raise SlaveError(self.instance_name, f"{self.fmu} (compiled): input {n} = "
                                 f"{x!r} is not finite")
            self.v[self._vr(n)] = x
        self.unit.dirty = 1

    def get_outputs(self, names: Sequence[str]) -> list[float]:
        self._lib.qs_refresh(ctypes.byref(self.unit))
        return [float(self.v[self._vr(n)]) for n in names]

    def set_typed(self, kind: str, names: Sequence[str], values: Sequence[Any]) -> None:
        self.set_values(dict(zip(names, values)))

    def get_typed(self, kind: str, names: Sequence[str]) -> list[Any]:
        self._lib.qs_refresh(ctypes.byref(self.unit))
        conv = bool if kind == "Boolean" else int
        return [conv(self.v[self._vr(n)]) for n in names]

    def bind_inputs(self, names: Sequence[str], buf: np.ndarray):
        vrs = np.array([self._vr(n) for n in names], dtype=np.int64)
        v, unit = self.v, self.unit

        def apply() -> None:
            if not np.isfinite(buf).all():
                bad = names[int(np.flatnonzero(~np.isfinite(buf))[0])]
                raise SlaveError(self.instance_name, f"{self.fmu} (compiled): input {bad} is "
                                 "not finite")
            v[vrs] = buf
            unit.dirty = 1
        return apply

    def bind_outputs(self, names: Sequence[str], buf: np.ndarray):
        vrs = np.array([self._vr(n) for n in names], dtype=np.int64)
        v, refresh, ref = self.v, self._lib.qs_refresh, ctypes.byref(self.unit)

        def fetch() -> None:
            refresh(ref)
            v.take(vrs, out=buf)
        return fetch

    def do_step(self, t: float, h: float) -> None:
        if self._lib.qs_step(ctypes.byref(self.unit), t, h, self._msg, MESSAGE_BYTES):
            raise SlaveError(self.instance_name, f"{self.fmu} (compiled): doStep(t={t:g}, "
                             f"h={h:g}) failed: {self._msg.value.decode('utf-8', 'replace')}")

    def terminate(self) -> None:
        pass

    def free(self) -> None:
        pass


# --------------------------------------------------------------------------------------------
# the kernel
# --------------------------------------------------------------------------------------------
def kernel_eligible(slaves: Sequence[Any]) -> bool:
    """True when every slave is a native FMU or a compiled slave (no Python per step needed)."""
    from quadsim.orchestrator.cosim.slaves import FmuSlave

    for s in slaves:
        if isinstance(s, CompiledSlave):
            continue
        if isinstance(s, FmuSlave) and not s._pythonfmu:
            continue
        return False
    return True


def _vr_array(slave: Any, names: Sequence[str]) -> Any:
    if isinstance(slave, CompiledSlave):
        return (ctypes.c_uint * len(names))(*[slave._vr(n) for n in names])
    return slave._vrs(names)


def kernel_units(plans: Sequence[Any]) -> tuple[Any, list[Any]]:
    """The ``qs_unit`` array of the master's plans (and the objects it points into, to be
    kept alive while it runs)."""
    units = (Unit * len(plans))()
    keep: list[Any] = [units]
    for u, p in zip(units, plans):
        s = p.slave
        if isinstance(s, CompiledSlave):
            ctypes.memmove(ctypes.addressof(u), ctypes.addressof(s.unit), ctypes.sizeof(Unit))
        else:
            u.model = None
            u.component = s._c
            u.set_real = ctypes.cast(s._set_real, ctypes.c_void_p).value
            u.get_real = ctypes.cast(s._get_real, ctypes.c_void_p).value
            u.do_step = ctypes.cast(s._do_step, ctypes.c_void_p).value
        u.n = p.n
        in_vr = _vr_array(s, p.in_names)
        in_src = (ctypes.c_long * len(p.src))(*[int(x) for x in p.src])
        u.n_in = len(p.in_names)
        u.in_vr = ctypes.cast(in_vr, ctypes.POINTER(ctypes.c_uint))
        u.in_src = ctypes.cast(in_src, ctypes.POINTER(ctypes.c_long))
        u.inbuf = p.inbuf.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        out_vr = _vr_array(s, p.out_names)
        u.n_out = len(p.out_names)
        u.out_vr = ctypes.cast(out_vr, ctypes.POINTER(ctypes.c_uint))
        u.out_off = p.out_off
        keep += [in_vr, in_src, out_vr, p.inbuf]
    return units, keep


def sync_back(units: Any, plans: Sequence[Any]) -> None:
    """Copy the compiled units' stale-output flag and time back to their slaves."""
    for u, p in zip(units, plans):
        if isinstance(p.slave, CompiledSlave):
            p.slave.unit.dirty = u.dirty
            p.slave.unit.time = u.time


def run_kernel(units: Any, plans: Sequence[Any], order: Sequence[int], jacobi: bool,
               outbuf: np.ndarray, k0: int, k1: int, n_total: int, t0: float, h: float,
               rec_idx: np.ndarray, every: int, rows: np.ndarray
               ) -> tuple[int, int, SlaveError | None]:
    """Steps ``k0 .. k1-1`` in C; recorded rows go to ``rows`` (2-D float64, time first).
    Returns (rows written, the step reached, None) or, on a failure, (rows written, the
    failing step, a :class:`SlaveError` naming the unit)."""
    lib = library(any(isinstance(p.slave, CompiledSlave) for p in plans))
    order_arr = np.ascontiguousarray(order, dtype=np.int64)
    rec = np.ascontiguousarray(rec_idx, dtype=np.int64)
    written = ctypes.c_long(0)
    failed = ctypes.c_long(-1)
    msg = ctypes.create_string_buffer(MESSAGE_BYTES)
    status = lib.qs_run(units, len(plans), order_arr.ctypes.data, int(jacobi),
                        outbuf.ctypes.data, k0, k1, n_total, t0, h, rec.ctypes.data, len(rec),
                        every, rows.ctypes.data, ctypes.byref(written), msg, MESSAGE_BYTES,
                        ctypes.byref(failed))
    if status:
        p = plans[failed.value]
        text = msg.value.decode("utf-8", "replace")
        messages = list(getattr(p.slave, "messages", ()))
        step = ctypes.c_long.in_dll(lib, "qs_last_step").value
        return written.value, step, SlaveError(p.name, f"{_label(p.slave)}: {text}", messages)
    return written.value, k1, None


def _label(slave: Any) -> str:
    path = getattr(slave, "fmu_path", None)
    return path.name if path is not None else f"{getattr(slave, 'fmu', '?')} (compiled)"
