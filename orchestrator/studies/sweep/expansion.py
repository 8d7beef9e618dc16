"""Run expansion: a spec's runs, their seeds and their ids, computed one at a time.

Run ``i`` of a spec is a pure function of ``(spec, i)``: grid point ``i // n_samples`` (the
cartesian product of the axes in the order written, last axis fastest), its child seed
``numpy.random.SeedSequence(seed).spawn(N)[i]`` (made directly as
``SeedSequence(seed, spawn_key=(i,))``, the same sequence, without the other N - 1), the random
draws from that child's generator in the order written, and the run's id. Nothing is allocated
per run until a run is asked for: :func:`expand` returns a lazy :class:`Expansion` whose length
is counted (``spec.n_runs``), and iterating it is a generator, so a grid of 10^8 points with
``--max-runs 10`` computes a few runs, not 10^8.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Iterator, Mapping

import numpy as np

from quadsim.orchestrator.studies.sweep.spec import SweepSpec

__all__ = ["Run", "Expansion", "expand", "iter_runs", "run_id", "run_seed_sequence",
           "SEED_BITS", "RUN_ID_DIGITS"]

RUN_ID_DIGITS = 16          # hex digits of SHA-256 kept as run_id (64 bits)
SEED_BITS = 30              # run seeds < 2**30: a signed 32-bit FMI Integer (imu.seed) with
                            # headroom, since the sensor adds its channel offsets 1..6


@dataclass(frozen=True)
class Run:
    """One run of a sweep.

    Attributes
    ----------
    index : int
        position in the full expansion
    run_id : str
        stable hash of everything that determines the result
    seed : int
        the run's integer seed (< 2**30), from ``SeedSequence(seed).spawn(N)[index]``
    values : dict
        ``"instance.variable"`` -> value: the overrides passed to the run function
    """

    index: int
    run_id: str
    seed: int
    values: Mapping[str, Any]


def run_id(spec: SweepSpec, values: Mapping[str, Any]) -> str:
    """First 16 hex digits of the SHA-256 of the canonical JSON of what determines a result:
    scenario, stop time, step, algorithm, path and parameter values (not the run's index, so a
    rerun recognises finished runs whatever their order)."""
    doc = {"scenario": spec.scenario, "stop_time": spec.stop_time, "step_size": spec.step_size,
           "algorithm": spec.algorithm, "in_process": spec.in_process,
           # the pythonfmu FMUs under their older word, so that a study started before the
           # rename resumes where it stopped
           "path": "fmi" if spec.path == "pythonfmu" else spec.path,
           "parameters": {k: values[k] for k in sorted(values)}}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:RUN_ID_DIGITS]


def run_seed_sequence(seed: int, index: int) -> np.random.SeedSequence:
    """``SeedSequence(seed).spawn(N)[index]`` for any ``N > index``, made on its own."""
    return np.random.SeedSequence(seed, spawn_key=(index,))


class Expansion(Sequence):
    """The runs of a spec, computed on demand: ``len()`` is counted, ``[i]`` computes run ``i``,
    iteration yields them in order one at a time."""

    def __init__(self, spec: SweepSpec):
        self.spec = spec
        self._axes = list(spec.grid)
        self._sizes = [len(spec.grid[a]) for a in self._axes]
        self._n = spec.n_runs

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(self._n))]
        if i < 0:
            i += self._n
        if not 0 <= i < self._n:
            raise IndexError(f"run index {i} out of range ({self._n} runs)")
        spec = self.spec
        point = i // spec.n_samples
        coords: dict[str, Any] = {}
        for axis, size in zip(reversed(self._axes), reversed(self._sizes)):
            point, k = divmod(point, size)
            coords[axis] = spec.grid[axis][k]
        child = run_seed_sequence(spec.seed, i)
        seed = int(child.generate_state(1, np.uint32)[0]) % (1 << SEED_BITS)
        rng = np.random.default_rng(child)
        drawn = {n: d.sample(rng, seed) for n, d in spec.random.items()}
        by_name = {**spec.constants, **coords, **drawn}
        values = {n: by_name[n] for n in spec.order}
        return Run(index=i, run_id=run_id(spec, values), seed=seed, values=values)

    def __iter__(self) -> Iterator[Run]:
        return iter_runs(self.spec)

    def __repr__(self) -> str:
        return f"Expansion({self.spec.name!r}, {self._n} runs)"


def iter_runs(spec: SweepSpec, start: int = 0) -> Iterator[Run]:
    """Generator of the runs of ``spec`` from index ``start`` on, one at a time."""
    expansion = Expansion(spec)
    for i in range(start, len(expansion)):
        yield expansion[i]


def expand(spec: SweepSpec) -> Expansion:
    """The deterministic runs of ``spec`` (see the module docstring), lazily.

    Two runs with identical values (``n_samples > 1`` with nothing random, or a grid that
    repeats a value) have the same run_id and would give the same result:
    :func:`quadsim.orchestrator.studies.sweep.execute.run_sweep` runs the first and skips the
    others with a warning.
    """
    return Expansion(spec)
