"""Exchange algorithms: how one macro step moves values between the slaves.

An algorithm gets the master's per-slave plans (:class:`Plan`: decimation, the bound input and
output transfers, ``do_step``) and the output buffer's ``take``, and implements ``step(k, t)``:
macro step ``k`` from ``t``. It records in ``current`` the instance it is calling, so that a
failure names it. Adding an algorithm is one class here and one entry in :data:`ALGORITHMS`.

Jacobi
    every slave reads the outputs available at ``t_k`` (those of the previous macro step), then
    all slaves step; outputs are read after all steps (libcosim's fixed-step algorithm).
Gauss-Seidel
    slaves step one after the other in a fixed order; a slave reads the outputs its
    predecessors in the order have just produced for ``t_{k+1}``.

Multirate: a slave with decimation ``n`` steps at ``k % n == 0`` over ``n*h`` with its inputs
held, and publishes its outputs at the end of macro step ``k + n - 1``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["Plan", "Algorithm", "Jacobi", "GaussSeidel", "ALGORITHMS"]


@dataclass
class Plan:
    """Precomputed exchange data of one slave."""

    slave: Any
    name: str
    n: int                      # decimation factor
    h: float                    # its communication step, s
    src: np.ndarray             # indices into the output buffer for each Real input, int64
    inbuf: np.ndarray           # input values, float64
    set_in: Callable[[], None] | None
    get_out: Callable[[], None] | None
    do_step: Callable[[float, float], Any]
    in_names: Sequence[str] = ()   # the Real inputs, in the order of ``src``
    out_names: Sequence[str] = ()  # the Real outputs, read into buffer[out_off:]
    out_off: int = 0


class Algorithm:
    """Base class: ``step(k, t)`` advances every slave over macro step ``k``."""

    name = ""

    def __init__(self, plans: Sequence[Plan], order: Sequence[Plan],
                 take: Callable[..., Any]) -> None:
        self.plans = list(plans)
        self.order = list(order)
        self.take = take
        self.current: str | None = None

    def step(self, k: int, t: float) -> None:
        raise NotImplementedError


class Jacobi(Algorithm):
    """All slaves step on the outputs of the previous macro step."""

    name = "jacobi"

    def __init__(self, plans: Sequence[Plan], order: Sequence[Plan],
                 take: Callable[..., Any]) -> None:
        super().__init__(plans, order, take)
        self._steppers = [(p.name, p.n, p.h, p.src, p.inbuf, p.set_in, p.do_step)
                          for p in self.plans]
        self._getters = [(p.name, p.n, p.get_out) for p in self.plans if p.get_out is not None]

    def step(self, k: int, t: float) -> None:
        take = self.take
        for name, n, hs, src, inbuf, set_in, do_step in self._steppers:
            if k % n == 0:
                self.current = name
                if set_in is not None:
                    take(src, out=inbuf)
                    set_in()
                do_step(t, hs)
        k1 = k + 1
        for name, n, get_out in self._getters:
            if k1 % n == 0:
                self.current = name
                get_out()
        self.current = None


class GaussSeidel(Algorithm):
    """Slaves step in ``order``, each on its predecessors' fresh outputs."""

    name = "gauss-seidel"

    def __init__(self, plans: Sequence[Plan], order: Sequence[Plan],
                 take: Callable[..., Any]) -> None:
        super().__init__(plans, order, take)
        self._steppers = [(p.name, p.n, p.h, p.src, p.inbuf, p.set_in, p.do_step, p.get_out)
                          for p in self.order]

    def step(self, k: int, t: float) -> None:
        take = self.take
        k1 = k + 1
        for name, n, hs, src, inbuf, set_in, do_step, get_out in self._steppers:
            self.current = name
            if k % n == 0:
                if set_in is not None:
                    take(src, out=inbuf)
                    set_in()
                do_step(t, hs)
            if get_out is not None and k1 % n == 0:
                get_out()
        self.current = None


ALGORITHMS: dict[str, type[Algorithm]] = {cls.name: cls for cls in (Jacobi, GaussSeidel)}
"""Name (``--algorithm``) -> class."""
