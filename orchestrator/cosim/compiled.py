"""The master's exchange in C, and the compiled slaves of the C twins.

Three pieces, on ``loop.c`` and ``rows.c`` (beside this file), compiled on first use with the
system's C compiler into a cache folder (``$QUADSIM_CACHE``, else ``$XDG_CACHE_HOME/quadsim``, else
``~/.cache/quadsim``; one library per source digest, replaced atomically):

- :class:`KernelRun` (the C side of :class:`~.algorithms.Kernel`, the master's fast
  algorithm): when every slave of a run is a native FMU (``FmuSlave`` of a non-pythonfmu FMU,
  through its :attr:`~.slaves.FmuSlave.raw_fmi` functions) or a :class:`CompiledSlave` and
  every connection is Real, the macro steps run in ``qs_run``, which makes the same FMI calls
  (``fmi2SetReal``, ``fmi2DoStep``, ``fmi2GetReal``) in the same order as the Python
  algorithms. Same numbers, no Python per step. ``qs_step_many`` steps many independent
  vehicles in one call (:class:`~.vehicles.Vehicles`, the kernel of
  :class:`quadsim.orchestrator.application.batch.Fleet` and ``run_batch``).
- ``qs_format_rows`` (``rows.c``, in the same library): the text of CSV results rows
  (:mod:`.recorders.csv`, :func:`rows_library`).
- :class:`CompiledSlave`: a C twin (``components/native/<name>.c``) linked into the library
  with no FMI layer: its variables in a numpy array indexed by value reference, the same
  ``initialize``/``step``/``outputs`` calls the FMI wrapper makes. ``quadsim run --compiled``
  runs a scenario with these under the same master (and kernel): bit for bit what
  ``quadsim run --native`` gives.

The structs shared with ``loop.c`` (``qs_model``, ``qs_unit``, ``qs_run_args``) are mirrored
in ctypes (:data:`MIRRORS`); ``loop.c`` exports their sizes and field offsets (``qs_layout``)
and :func:`library` refuses a library whose layout a mirror does not match
(:func:`check_layout`), naming the struct and the field.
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

from quadsim.fmus.variables import Variable, start_number
from quadsim.orchestrator.base import interrupts
from quadsim.orchestrator.base.errors import CompileError, SlaveError

__all__ = ["library", "rows_library", "CompiledSlave", "kernel_eligible", "kernel_units",
           "KernelRun", "check_layout", "CompileError", "Unit", "RunArgs", "QsModel", "MIRRORS",
           "MESSAGE_BYTES", "build_shared"]

logger = logging.getLogger(__name__)

LOOP_SRC = Path(__file__).resolve().with_name("loop.c")
#: the CSV rows' text (``qs_format_rows``), built into the same library
ROWS_SRC = LOOP_SRC.with_name("rows.c")
MESSAGE_BYTES = 1024
#: qs_run's status when it stopped on a signal or qs_request_stop (loop.c)
STOPPED = 2
#: extra compiler flags on top of the native FMUs' (C99: no contraction into fused
#: multiply-adds, IEEE semantics kept, so the numbers stay those of the FMUs): optimise harder
#: for this machine
KERNEL_CFLAGS = tuple(os.environ.get("QUADSIM_KERNEL_CFLAGS", "").split())


class QsModel(ctypes.Structure):
    """``qs_model`` of components/native/qs_model.h."""

    _fields_ = [("name", ctypes.c_char_p), ("n_vars", ctypes.c_size_t),
                ("extra_size", ctypes.c_size_t), ("initialize", ctypes.c_void_p),
                ("step", ctypes.c_void_p), ("outputs", ctypes.c_void_p),
                ("check_step", ctypes.c_void_p)]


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


class RunArgs(ctypes.Structure):
    """``qs_run_args`` of loop.c: the arguments of ``qs_run`` and ``qs_step_many``."""

    _P, _L, _D = ctypes.c_void_p, ctypes.c_long, ctypes.c_double
    _fields_ = [("units", _P), ("n_units", _L), ("n_vehicles", _L), ("order", _P),
                ("jacobi", ctypes.c_int), ("buf", _P), ("n_buf", _L), ("k0", _L), ("k1", _L),
                ("n_total", _L), ("t0", _D), ("h", _D), ("rec_idx", _P), ("n_rec", _L),
                ("every", _L), ("rec", _P), ("n_rows", _L), ("rows", _L), ("msg", _P),
                ("msg_len", ctypes.c_size_t), ("failed", _L), ("failed_vehicle", _L),
                ("last_step", _L)]


#: C struct name -> its ctypes mirror, checked against ``qs_layout`` when the library loads
MIRRORS: dict[str, type[ctypes.Structure]] = {"qs_model": QsModel, "qs_unit": Unit,
                                               "qs_run_args": RunArgs}


class _Field(ctypes.Structure):
    """``qs_field`` of loop.c (one entry of ``qs_layout``)."""

    _fields_ = [("type", ctypes.c_char_p), ("field", ctypes.c_char_p),
                ("offset", ctypes.c_size_t), ("size", ctypes.c_size_t)]


def check_layout(lib: ctypes.CDLL, mirrors: Mapping[str, type[ctypes.Structure]],
                 source: str = "loop.c") -> None:
    """Compare each ctypes mirror with the sizes and offsets ``lib`` exports (``qs_layout``,
    written in ``source``); raises :class:`CompileError` naming the struct and the field that
    disagree."""
    exported: dict[str, dict[str, tuple[int, int]]] = {}
    table = ctypes.cast(ctypes.addressof(_Field.in_dll(lib, "qs_layout")),
                        ctypes.POINTER(_Field))
    i = 0
    while table[i].type is not None:
        e = table[i]
        exported.setdefault(e.type.decode(), {})[e.field.decode()] = (e.offset, e.size)
        i += 1
    for name, mirror in mirrors.items():
        c = exported.get(name)
        if c is None:
            raise CompileError(f"{source} exports no layout of struct {name}")
        fields = [f[0] for f in mirror._fields_]
        missing = sorted(set(c) - {""} - set(fields)) + sorted(set(fields) - set(c))
        if missing:
            raise CompileError(f"the ctypes mirror of struct {name} ({mirror.__name__}) and "
                               f"{source} disagree on field {missing[0]} (in one, not the other)")
        for f in fields:
            got = (getattr(mirror, f).offset, getattr(mirror, f).size)
            if got != c[f]:
                raise CompileError(f"the ctypes mirror of struct {name} ({mirror.__name__}) "
                                   f"disagrees with {source} on field {f}: offset {got[0]}, size "
                                   f"{got[1]} in Python, offset {c[f][0]}, size {c[f][1]} in C")
        if ctypes.sizeof(mirror) != c[""][1]:
            raise CompileError(f"the ctypes mirror of struct {name} ({mirror.__name__}) is "
                               f"{ctypes.sizeof(mirror)} bytes, {source}'s {c[''][1]}")


# --------------------------------------------------------------------------------------------
# building
# --------------------------------------------------------------------------------------------
def _cache_dir() -> Path:
    if os.environ.get("QUADSIM_CACHE"):
        return Path(os.environ["QUADSIM_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "quadsim"


def build_shared(stem: str, files: Sequence[Path], headers: Sequence[Path] = (),
                 include: Sequence[Path] = (), what: str = "C code") -> Path:
    """The shared library of the C ``files`` (with ``headers`` in the ``include`` folders),
    compiled with the native FMUs' flags (C99, -O2: IEEE arithmetic as Python's, no fused
    multiply-add) and :data:`KERNEL_CFLAGS`, cached as ``<stem><hash>.so`` by the compiler,
    the flags and every file's content; written atomically (a concurrent build or an
    interrupted one leaves no half-written library). :class:`CompileError` with the
    compiler's message names ``what`` failed."""
    from quadsim.fmus import native

    cc = native.find_compiler()  # NativeBuildError (an OSError) names what to install
    flags = [*native.CFLAGS, *KERNEL_CFLAGS]
    h = hashlib.sha256(" ".join([cc, *flags]).encode())
    for f in [*files, *headers]:
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    target = _cache_dir() / f"{stem}{h.hexdigest()[:16]}.so"
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="quadsim_build_") as tmp:
        partial = Path(tmp) / target.name
        cmd = [*cc.split(), *flags, "-fPIC", "-shared",
               *[a for d in include for a in ("-I", str(d))], *map(str, files),
               "-o", str(partial), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise CompileError(f"compiling {what} failed ({' '.join(cmd)}):\n"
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
    return target


_LIBS: dict[bool, ctypes.CDLL] = {}


def library(with_models: bool = True) -> ctypes.CDLL:
    """The loaded C library: the exchange kernel, and with ``with_models`` every C twin of the
    catalogue (``QS_MODEL_<NAME>`` symbols: the thesis's six and the wind). Compiled once per
    source version and cached."""
    if with_models in _LIBS:
        return _LIBS[with_models]
    from quadsim.components.catalogue import CATALOGUE
    from quadsim.fmus import native

    with tempfile.TemporaryDirectory(prefix="quadsim_loop_") as tmp:
        gen = Path(tmp) / "gen"
        files = [LOOP_SRC, ROWS_SRC]
        if with_models:
            names = [n for n, e in CATALOGUE.items()
                     if (native.NATIVE_SRC / f"{e.native}.c").is_file()]
            native.write_headers(gen, names)
            files += [native.NATIVE_SRC / f"{CATALOGUE[n].native}.c" for n in names]
        else:
            gen.mkdir()
        headers = sorted(native.NATIVE_SRC.glob("*.h")) + sorted(gen.glob("*.h"))
        target = build_shared(f"libquadsim_loop_{'models_' if with_models else ''}", files,
                              headers, [gen, native.NATIVE_SRC], what="the C kernel")
    lib = ctypes.CDLL(str(target))
    check_layout(lib, MIRRORS)
    P, L, D = ctypes.c_void_p, ctypes.c_long, ctypes.c_double
    lib.qs_run.argtypes = [ctypes.POINTER(RunArgs)]
    lib.qs_run.restype = ctypes.c_int
    lib.qs_initialize.argtypes = [P, L, D, ctypes.c_char_p, ctypes.c_size_t, P]
    lib.qs_initial_exchange.argtypes = [P, L, P, P, ctypes.c_char_p, ctypes.c_size_t, P]
    lib.qs_refresh.argtypes = [P]
    lib.qs_refresh.restype = None
    lib.qs_step.argtypes = [P, D, D, ctypes.c_char_p, ctypes.c_size_t]
    lib.qs_step_many.argtypes = [ctypes.POINTER(RunArgs), P, P, L]
    lib.qs_step_many.restype = L
    lib.qs_exchange_many.argtypes = [ctypes.POINTER(RunArgs), P, L, P]
    lib.qs_exchange_many.restype = L
    lib.qs_initialize_many.argtypes = [P, L, P, L, D, ctypes.c_char_p, ctypes.c_size_t, P]
    lib.qs_refresh_many.argtypes = [P, L, L]
    lib.qs_refresh_many.restype = None
    lib.qs_catch_signals.restype = ctypes.c_int
    for name in ("qs_request_stop", "qs_clear_stop", "qs_release_signals"):
        getattr(lib, name).restype = None
    lib.qs_format_rows.argtypes = [P, L, L, L, P]
    lib.qs_format_rows.restype = L
    _LIBS[with_models] = lib
    return lib


def rows_library() -> ctypes.CDLL | None:
    """A loaded library with ``qs_format_rows`` (the CSV rows' text, ``rows.c``): the one a
    native or compiled run loaded; None when none is (nothing is compiled for it)."""
    for with_models in (True, False):
        if with_models in _LIBS:
            return _LIBS[with_models]
    return None


# --------------------------------------------------------------------------------------------
# compiled slaves
# --------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def _variables(fmu: str) -> tuple[Variable, ...]:
    """The variables of ``fmu``'s model description in value-reference order (read once per
    process)."""
    from quadsim.fmus.native import variables

    return variables(fmu)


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
        self._vars = {v.name: (v.vr, "Boolean" if v.type == "Boolean" else
                               "Integer" if v.type in ("Integer", "Enumeration") else v.type)
                      for v in vs}
        self.output_names = [v.name for v in vs if v.causality == "output"]
        self._inputs = [v.name for v in vs if v.causality == "input"]
        self.v = np.array([start_number(v) for v in vs], dtype=np.float64)
        #: the variables before any value is set (a fleet's vehicles start from them)
        self.start_v = self.v.copy()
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

    def value_references(self, names: Sequence[str]) -> Any:
        """The value references of ``names`` as a ctypes ``unsigned int`` array."""
        return (ctypes.c_uint * len(names))(*[self._vr(n) for n in names])

    def setup_experiment(self, t0: float) -> None:
        self._t0 = float(t0)

    def enter_initialization_mode(self) -> None:
        pass

    def encode(self, name: str, value: Any) -> tuple[int, float]:
        """(value reference, the value as stored: a float) of ``name = value``; raises
        :class:`SlaveError` naming the variable when the value does not fit its type or a
        Real is not finite."""
        from quadsim.orchestrator.cosim.slaves import coerce

        kind = self.variable_type(name) or "Real"
        try:
            x = float(coerce(kind, value))
        except (TypeError, ValueError) as exc:
            raise SlaveError(self.instance_name, f"{self.fmu} (compiled): variable "
                             f"'{name}' ({kind}) cannot take {value!r}") from exc
        if kind == "Real" and not math.isfinite(x):
            raise SlaveError(self.instance_name, f"{self.fmu} (compiled): {name} = {x!r} "
                             "is not finite")
        return self._vr(name), x

    def set_values(self, values: Mapping[str, Any]) -> None:
        for name, value in values.items():
            vr, x = self.encode(name, value)
            self.v[vr] = x
        self.unit.dirty = 1

    def _check_parameters(self, v: np.ndarray | None = None) -> None:
        """The generic checks the FMI wrapper makes (those of the Python model's
        ``check_params``, with the same messages) before the twin's own ``initialize``, on
        ``v`` (default: this slave's variables)."""
        import dataclasses

        from quadsim.components.catalogue import model_class
        from quadsim.components.units import ParameterError, check_params

        v = self.v if v is None else v
        cls = model_class(self.fmu)
        values = {}
        for f in dataclasses.fields(cls.Params):
            if f.name in self._vars:
                x = float(v[self._vars[f.name][0]])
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
        if isinstance(s, FmuSlave) and not s.is_pythonfmu:
            continue
        return False
    return True


def kernel_units(plans: Sequence[Any]) -> tuple[Any, list[Any]]:
    """The ``qs_unit`` array of the plans (:class:`~.algorithms.Plan`) and the objects it
    points into, to be kept alive while it runs. A compiled slave's unit is copied (its
    variables are shared); a native FMU's unit holds its raw FMI functions."""
    units = (Unit * len(plans))()
    keep: list[Any] = [units]
    for u, p in zip(units, plans):
        s = p.slave
        if isinstance(s, CompiledSlave):
            ctypes.memmove(ctypes.addressof(u), ctypes.addressof(s.unit), ctypes.sizeof(Unit))
        else:
            fmi = s.raw_fmi
            u.model = None
            u.component = fmi.component
            u.set_real = ctypes.cast(fmi.set_real, ctypes.c_void_p).value
            u.get_real = ctypes.cast(fmi.get_real, ctypes.c_void_p).value
            u.do_step = ctypes.cast(fmi.do_step, ctypes.c_void_p).value
        u.n = p.n
        in_vr = s.value_references(p.in_names)
        in_src = (ctypes.c_long * len(p.src))(*[int(x) for x in p.src])
        u.n_in = len(p.in_names)
        u.in_vr = ctypes.cast(in_vr, ctypes.POINTER(ctypes.c_uint))
        u.in_src = ctypes.cast(in_src, ctypes.POINTER(ctypes.c_long))
        u.inbuf = p.inbuf.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        out_vr = s.value_references(p.out_names)
        u.n_out = len(p.out_names)
        u.out_vr = ctypes.cast(out_vr, ctypes.POINTER(ctypes.c_uint))
        u.out_off = p.out_off
        keep += [in_vr, in_src, out_vr, p.inbuf]
    return units, keep


def _args(units: Any, n_units: int, order: np.ndarray, jacobi: bool, buf: np.ndarray,
          rec_idx: np.ndarray, t0: float, h: float, n_total: int, every: int,
          msg: Any) -> RunArgs:
    """The ``qs_run_args`` both entry points share (the arrays must outlive the call)."""
    a = RunArgs()
    a.units, a.n_units, a.order = ctypes.addressof(units), n_units, order.ctypes.data
    a.jacobi, a.buf = int(jacobi), buf.ctypes.data
    a.t0, a.h, a.n_total = t0, h, n_total
    a.rec_idx, a.n_rec, a.every = rec_idx.ctypes.data, len(rec_idx), every
    a.msg, a.msg_len = ctypes.addressof(msg), ctypes.sizeof(msg)
    a.failed = a.failed_vehicle = -1
    return a


class KernelRun:
    """The C side of the :class:`~.algorithms.Kernel` algorithm: macro steps of one run in
    ``qs_run``, rows in a buffer of ``chunk // every + 2`` rows (the most a call of at most
    ``chunk`` steps writes)."""

    def __init__(self, plans: Sequence[Any], order: Sequence[int], jacobi: bool,
                 buffer: np.ndarray, record_index: np.ndarray, t0: float, h: float,
                 n_steps: int, every: int, chunk: int) -> None:
        self.plans = list(plans)
        self.units, self._keep = kernel_units(self.plans)
        self._lib = library(any(isinstance(p.slave, CompiledSlave) for p in self.plans))
        self._order = np.ascontiguousarray(order, dtype=np.int64)
        self._rec = np.ascontiguousarray(record_index, dtype=np.int64)
        self.rows = np.empty((chunk // every + 2, 1 + len(self._rec)), dtype=np.float64)
        self._msg = ctypes.create_string_buffer(MESSAGE_BYTES)
        self._args = _args(self.units, len(self.plans), self._order, jacobi, buffer, self._rec,
                           t0, h, n_steps, every, self._msg)
        self._args.rec = self.rows.ctypes.data

    def steps(self, k0: int, k1: int) -> tuple[np.ndarray, int, SlaveError | None]:
        """Steps ``k0 .. k1-1``: (the rows written, time first; the step reached, None) or,
        on a failure, (the rows written, the failing step, a :class:`SlaveError` naming the
        unit)."""
        a = self._args
        a.k0, a.k1, a.rows, a.failed = k0, k1, 0, -1
        status = self._run(a)
        rows = self.rows[:a.rows]
        if status == STOPPED:  # a signal: the steps before a.last_step are done
            return rows, a.last_step, None
        if status:
            p = self.plans[a.failed]
            text = self._msg.value.decode("utf-8", "replace")
            messages = list(getattr(p.slave, "messages", ()))
            return rows, a.last_step, SlaveError(p.name, f"{_label(p.slave)}: {text}",
                                                 messages)
        return rows, k1, None

    def _run(self, a: RunArgs) -> int:
        """``qs_run``, with the C stop handlers installed around it in the main thread while
        the run's handlers (:mod:`~quadsim.orchestrator.base.interrupts`) are: a SIGINT or
        SIGTERM then stops the call before its next macro step (the Python handler sees the
        signal as usual once the call returns)."""
        if not interrupts.handling():
            return int(self._lib.qs_run(ctypes.byref(a)))
        self._lib.qs_catch_signals()
        try:
            return int(self._lib.qs_run(ctypes.byref(a)))
        finally:
            self._lib.qs_release_signals()

    def sync_back(self) -> None:
        """Copy the compiled units' stale-output flag and time back to their slaves."""
        for u, p in zip(self.units, self.plans):
            if isinstance(p.slave, CompiledSlave):
                p.slave.unit.dirty = u.dirty
                p.slave.unit.time = u.time

    def sync_forward(self) -> None:
        """Copy the compiled slaves' stale-output flag into the units (after a set value)."""
        for u, p in zip(self.units, self.plans):
            if isinstance(p.slave, CompiledSlave):
                u.dirty = p.slave.unit.dirty

    def close(self) -> None:
        self.sync_back()
        self._keep = []


def _label(slave: Any) -> str:
    path = getattr(slave, "fmu_path", None)
    return path.name if path is not None else f"{getattr(slave, 'fmu', '?')} (compiled)"
