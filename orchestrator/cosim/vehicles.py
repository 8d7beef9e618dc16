"""Many vehicles of one system of compiled twins, cloned from one initialised vehicle and
stepped in C (the kernel of :class:`quadsim.orchestrator.application.batch.Fleet`).

A :class:`Vehicles` is made from the exchange :class:`~.exchange.Layout` of one initialised
vehicle (its slaves all :class:`~.compiled.CompiledSlave`, after
:meth:`~.execution.Execution.initialize`). Each component's variables of every vehicle are the
rows of one array (``v[j]``: vehicles x variables), its private blocks the rows of another
(``extra[j]``), and one ``qs_unit`` array holds every vehicle's units, vehicle after vehicle, as
``qs_step_many`` reads them. A vehicle is a copy of the initialised template's rows; one whose
values differ from the template's for a component starts from that component's variables
before initialisation (``pre``: the start values and the run's values), gets its own values,
the parameter checks and the twin's ``initialize`` — what a run of its own makes, so its
numbers are that run's, bit for bit. Then the initial exchange (``qs_exchange_many``), then
the macro steps from each vehicle's own step counter (``qs_step_many``): vehicles restarted at
different moments have different times.
"""

from __future__ import annotations

import ctypes
from typing import Any, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.cosim.compiled import (MESSAGE_BYTES, CompiledSlave, Unit, _args,
                                                 kernel_units, library)
from quadsim.orchestrator.base.errors import SlaveError

__all__ = ["Vehicles"]

_WORDS = ctypes.sizeof(Unit) // 8


class Vehicles:
    """``n`` vehicles cloned from the initialised vehicle of ``layout``.

    Parameters
    ----------
    layout : Layout
        of one vehicle whose slaves (every one a compiled slave) are initialised
    pre : sequence of numpy.ndarray
        per slave (the order of ``layout.plans``), its variables before initialisation
    jacobi : bool
        Jacobi, else Gauss-Seidel in the layout's order
    t0, h : float
        start time and macro step, s
    n : int
        vehicles
    """

    def __init__(self, layout: Any, pre: Sequence[np.ndarray], *, jacobi: bool, t0: float,
                 h: float, n: int) -> None:
        self.plans = list(layout.plans)
        self.slaves: list[CompiledSlave] = [p.slave for p in self.plans]
        if not all(isinstance(s, CompiledSlave) for s in self.slaves):
            raise ValueError("a fleet runs compiled twins only")
        self.n, self.n_units, self.t0, self.h = int(n), len(self.plans), float(t0), float(h)
        self.pre = [np.array(p, dtype=np.float64) for p in pre]
        self.post = [s.v.copy() for s in self.slaves]
        self.post_extra = [s.extra.copy() for s in self.slaves]
        widths = [len(s.v) for s in self.slaves]
        #: where component j's variables start in a row of :attr:`values`
        self.offsets = np.concatenate([[0], np.cumsum(widths)[:-1]]).astype(np.int64)
        #: every component's variables of a vehicle in one row (v[j] are column blocks of it,
        #: so a read of variables of several components is one gather)
        self.values = np.empty((self.n, int(sum(widths))))
        self.v = [self.values[:, o:o + w] for o, w in zip(self.offsets, widths)]
        width = [-(-len(s.extra) // 16) * 16 for s in self.slaves]  # rows 16-byte aligned
        self.extra = [np.zeros((self.n, w), dtype=np.uint8) for w in width]
        self._template, self._keep = kernel_units(self.plans)
        n_in = [max(1, len(p.in_names)) for p in self.plans]
        self._in_off = np.concatenate([[0], np.cumsum(n_in)[:-1]]).astype(np.int64)
        self.inbuf = np.zeros((self.n, int(sum(n_in))))
        self.buf = np.zeros((self.n, len(layout.buffer)))
        self.units = (Unit * (self.n * self.n_units))()
        self._words = np.frombuffer(self.units, dtype=np.uint64).reshape(
            self.n, self.n_units, _WORDS)
        self._clone_units()
        self._dirty = self._field("dirty", np.int32)
        self._time = self._field("time", np.float64)
        self._bases = [ctypes.addressof(self.units) + j * ctypes.sizeof(Unit)
                       for j in range(self.n_units)]
        # k and failed are only ever updated in place: the kernel and the gym's evaluation
        # (quadsim/gym/evaluate.c) hold pointers to them for the fleet's lifetime
        self.k = np.zeros(self.n, dtype=np.int64)
        self.failed = np.full(self.n, -1, dtype=np.int64)
        self._lib = library(True)
        self._order = np.ascontiguousarray(layout.order_index, dtype=np.int64)
        self._rec = np.ascontiguousarray(layout.record_index, dtype=np.int64)
        self.record_names = tuple(layout.record_names)
        self._msg = ctypes.create_string_buffer(MESSAGE_BYTES)
        self._a = _args(self.units, self.n_units, self._order, jacobi, self.buf, self._rec,
                        self.t0, self.h, 0, 1, self._msg)
        self._a.n_vehicles, self._a.n_buf = self.n, self.buf.shape[1]
        self._call = (ctypes.byref(self._a), self.k.ctypes.data, self.failed.ctypes.data)

    def _field(self, name: str, dtype: Any = np.uint64) -> np.ndarray:
        """The field ``name`` of every unit as a (vehicle, unit) view of ``dtype``."""
        off = getattr(Unit, name).offset
        size = np.dtype(dtype).itemsize
        raw = self._words.view(np.uint8).reshape(self.n, self.n_units, _WORDS * 8)
        return raw[:, :, off:off + size].view(dtype)[:, :, 0]

    def _clone_units(self) -> None:
        """Every vehicle's units: the template's, pointing at the vehicle's own rows."""
        template = np.frombuffer(self._template, dtype=np.uint64).reshape(self.n_units, _WORDS)
        self._words[:] = template
        v, extra, inbuf = self._field("v"), self._field("extra"), self._field("inbuf")
        rows = np.arange(self.n, dtype=np.uint64)
        for j in range(self.n_units):
            v[:, j] = self.v[j].ctypes.data + rows * np.uint64(self.v[j].strides[0])
            extra[:, j] = self.extra[j].ctypes.data + rows * np.uint64(self.extra[j].strides[0])
            inbuf[:, j] = (self.inbuf.ctypes.data + rows * np.uint64(self.inbuf.strides[0])
                           + np.uint64(8 * self._in_off[j]))

    # ---- set-up and restarts ----------------------------------------------------------------
    def clone(self, which: np.ndarray, values: Sequence[Mapping[int, tuple[np.ndarray,
                                                                           np.ndarray]]]) -> None:
        """Restart the vehicles ``which`` (int64 positions) as copies of the initialised
        template; ``values[j]``: for component j, value reference -> (vehicles, values) of the
        vehicles whose value differs from the template's (those are initialised again).
        Raises :class:`SlaveError` naming the component and the vehicle."""
        which = np.ascontiguousarray(which, dtype=np.int64)
        dirty, time = self._dirty, self._time
        for j, s in enumerate(self.slaves):
            self.v[j][which] = self.post[j]
            self.extra[j][which, :len(self.post_extra[j])] = self.post_extra[j]
            dirty[which, j] = s.unit.dirty
            time[which, j] = s.unit.time
            changed = sorted({int(i) for idx, _ in values[j].values() for i in idx})
            if changed:
                self._initialize(j, np.array(changed, dtype=np.int64), values[j])
        self.buf[which] = 0.0
        self.inbuf[which] = 0.0
        self.k[which] = 0
        failed = np.full(self.n, -1, dtype=np.int64)
        if self._lib.qs_exchange_many(ctypes.byref(self._a), which.ctypes.data, len(which),
                                      failed.ctypes.data):
            i = int(np.flatnonzero(failed >= 0)[0])
            raise SlaveError(self.plans[failed[i]].name, f"vehicle {i}: "
                             f"{self._msg.value.decode('utf-8', 'replace')}")
        self.failed[which] = -1

    def _initialize(self, j: int, changed: np.ndarray,
                    values: Mapping[int, tuple[np.ndarray, np.ndarray]]) -> None:
        """Component j of the vehicles ``changed``: from its variables before initialisation,
        with their values, checked and initialised as a run of its own is."""
        s, v = self.slaves[j], self.v[j]
        v[changed] = self.pre[j]
        self.extra[j][changed] = 0
        for vr, (idx, x) in values.items():
            v[idx, vr] = x
        for i in changed:
            try:
                s._check_parameters(v[i])
            except SlaveError as exc:
                raise SlaveError(s.instance_name, f"vehicle {int(i)}: {exc.detail}") from None
        failed = ctypes.c_long(-1)
        if self._lib.qs_initialize_many(self._bases[j], self.n_units, changed.ctypes.data, len(changed),
                                        self.t0, self._msg, MESSAGE_BYTES, ctypes.byref(failed)):
            raise SlaveError(s.instance_name, f"{s.fmu} (compiled), vehicle {failed.value}: "
                             f"{self._msg.value.decode('utf-8', 'replace')}")

    # ---- stepping, values -------------------------------------------------------------------
    def step(self, n: int, rows: np.ndarray | None = None,
             every: int = 1) -> tuple[int, int, str] | None:
        """``n`` macro steps of every vehicle that has not failed; with ``rows`` (vehicle, row,
        time then the recorded columns), rows 1.. get a row after every ``every``-th step and
        the last. Returns None, or (the first failing vehicle, its unit, the message): the
        failed vehicles stay where they stopped (:attr:`failed`), the others made their
        steps."""
        a = self._a
        if rows is not None:
            a.rec, a.n_rows = rows.ctypes.data + rows.strides[1], rows.shape[1]
            a.every, a.n_total = max(1, int(every)), int(n)
        try:
            count = self._lib.qs_step_many(*self._call, n)
        finally:
            a.rec = None
        if count < 0:  # the kernel's stop flag: a signal arrived during the call
            raise KeyboardInterrupt
        if count:
            i = a.failed_vehicle
            return i, int(self.failed[i]), self._msg.value.decode("utf-8", "replace")
        return None

    def set(self, j: int, vr: int, values: np.ndarray) -> None:
        """Variable ``vr`` of component j of every vehicle (its outputs become stale)."""
        self.v[j][:, vr] = values
        self._dirty[:, j] = 1

    def get(self, j: int, vr: int) -> np.ndarray:
        """Variable ``vr`` of component j of every vehicle (stale outputs recomputed first)."""
        self._lib.qs_refresh_many(self._bases[j], self.n, self.n_units)
        return self.v[j][:, vr].copy()

    def columns(self, pairs: Sequence[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
        """The columns of :attr:`values` of the (component j, value reference) ``pairs`` and
        the components they belong to: the arguments of :meth:`read` and :meth:`write`."""
        flat = np.array([self.offsets[j] + vr for j, vr in pairs], dtype=np.int64)
        return flat, np.array(sorted({j for j, _ in pairs}), dtype=np.int64)

    def read(self, flat: np.ndarray, units: np.ndarray,
             out: np.ndarray | None = None) -> np.ndarray:
        """The columns ``flat`` of :attr:`values` of every vehicle (n rows; into ``out`` if
        given); the components ``units`` with stale outputs (a value set since their last
        step) recomputed first."""
        if self._dirty[:, units].any():
            for j in units:
                self._lib.qs_refresh_many(self._bases[j], self.n, self.n_units)
        return np.take(self.values, flat, axis=1, out=out)

    def write(self, flat: np.ndarray, units: np.ndarray, values: np.ndarray) -> None:
        """The columns ``flat`` of every vehicle set to ``values`` (n rows); the outputs of the
        components ``units`` become stale."""
        self.values[:, flat] = values
        self._dirty[:, units] = 1

    @property
    def time(self) -> np.ndarray:
        """Each vehicle's time, s (``t0 + k*h``)."""
        return self.t0 + self.k.astype(np.float64) * self.h

    def first_rows(self, rows: np.ndarray) -> None:
        """Row 0 of ``rows``: t0 and the recorded columns after the initial exchange."""
        rows[:, 0, 0] = self.t0
        rows[:, 0, 1:] = self.buf[:, self._rec]
