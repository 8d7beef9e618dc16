"""Memory of a run whose rows go to a file is flat: it does not grow with the horizon.

Measured with :mod:`tracemalloc` (the bytes Python and numpy allocate, counted exactly and the
same on every run: no timing, no RSS), on the master with two cheap slaves and a CSV recorder,
recording every macro step. A run five times longer allocates at its peak what the short one
does, to within a bound far below what keeping its extra rows would take (which the same
measurement sees when the rows are kept).
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from quadsim.orchestrator.cosim import recorders as R
from quadsim.orchestrator.cosim.master import Master
from quadsim.orchestrator.cosim.observers import MemoryRecorder, RunInfo
from quadsim.orchestrator.cosim.protocol import SlaveBase

WIDTH = 20          # outputs of the source: a row is 21 float64 values with time
STEP = 1e-3         # s
SHORT = 7_000       # macro steps: more rows than one recorder block (1 MiB / 168 B = 6241)
LONG = 5 * SHORT
#: allowed difference of the peaks, bytes: a few interpreter-level allocations (a dict or
#: list resized, a larger int) may differ; rows kept would be (LONG - SHORT) * 168 B = 4.7 MB
BOUND = 64 << 10


class Ramp(SlaveBase):
    """``y_j = j * t``: WIDTH outputs, no input."""

    def __init__(self, name: str) -> None:
        self.instance_name = name
        self.output_names = tuple(f"y{j}" for j in range(WIDTH))
        self._t = 0.0
        self._scale = np.arange(WIDTH, dtype=np.float64)

    def variable_type(self, name: str) -> str | None:
        return "Real" if name in self.output_names else None

    def get_outputs(self, names):
        return (self._scale * self._t).tolist()

    def bind_outputs(self, names, buf):
        scale = self._scale

        def fetch() -> None:
            np.multiply(scale, self._t, out=buf)
        return fetch

    def do_step(self, t: float, h: float) -> None:
        self._t = t + h


def _peak(n_steps: int, folder, keep_rows: bool) -> tuple[int, int]:
    """(tracemalloc peak during the run, rows in the file) of ``n_steps`` steps."""
    out = folder / f"run_{n_steps}_{keep_rows}.csv"
    rec = R.recorder_for(out, {})
    master = Master([Ramp("src")], [], STEP)
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        master.run(n_steps * STEP, observers=[rec], keep_rows=keep_rows)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    with open(out) as fh:
        rows = sum(1 for _ in fh) - 1
    return peak, rows


@pytest.mark.slow
def test_memory_of_a_run_to_a_file_is_independent_of_the_horizon(tmp_path):
    _peak(10, tmp_path, keep_rows=False)  # one-time allocations (imports, caches) first
    short, n_short = _peak(SHORT, tmp_path, keep_rows=False)
    long, n_long = _peak(LONG, tmp_path, keep_rows=False)
    assert (n_short, n_long) == (SHORT + 1, LONG + 1)  # every row reached the file
    assert long - short <= BOUND, (short, long)
    # the measurement sees rows kept in memory: the preallocated table of every row
    kept, _ = _peak(LONG, tmp_path, keep_rows=True)
    assert kept - long >= (LONG + 1) * (WIDTH + 1) * 8 - BOUND, (long, kept)


def test_memory_recorder_without_rows_keeps_the_last_one():
    info = RunInfo(("a", "b"), (), 0.0, 0.5, 5, 1)
    rec = MemoryRecorder(keep_rows=False)
    rec.start(info)
    assert rec._rows.shape == (1, 3)  # one row allocated, whatever the run's length
    rec.sample(0.0, np.array([1.0, 2.0]), ())
    rec.sample_block(np.array([[0.5, 3.0, 4.0], [1.0, 5.0, 6.0]]))
    rec.sample(1.5, np.array([7.0, 8.0]), ())
    rec.finish(None)
    res = rec.results()
    assert rec.rows == 4
    assert res.names == ("time", "a", "b")
    assert res.data.tolist() == [(1.5, 7.0, 8.0)]


def test_recorder_block_is_bounded_by_construction(tmp_path):
    """The block a recorder holds is at most BLOCK_BYTES (or MIN_BLOCK_ROWS rows), whatever
    the number of rows announced."""
    for n_steps, width in [(10**9, 80), (10**6, 5000), (10, 3)]:
        rec = R.recorder_for(tmp_path / f"b{width}.csv", {})
        rec.start(RunInfo(tuple(f"c{j}" for j in range(width)), (), 0.0, 1e-3, n_steps, 1))
        try:
            rows = rec._block.shape[1]
            assert rec._block.nbytes <= max(R.BLOCK_BYTES, 8 * (width + 1) * R.MIN_BLOCK_ROWS)
            assert rows == min(max(R.MIN_BLOCK_ROWS, R.BLOCK_BYTES // (8 * (width + 1))),
                               n_steps + 1)
        finally:
            rec.abort()


def test_simulate_without_rows_writes_the_same_file_and_returns_the_last_row(tmp_path):
    """``keep_rows=False`` (what ``quadsim run`` passes): the same file byte for byte, the
    last row returned, the plots drawn from the file read back."""
    import quadsim
    from quadsim.orchestrator.application.api import simulate

    kept = simulate("closed_loop", stop_time=0.05, in_process=True,
                    output=tmp_path / "kept" / "run.csv")
    last = simulate("closed_loop", stop_time=0.05, in_process=True, keep_rows=False,
                    output=tmp_path / "flat" / "run.csv", plots=tmp_path / "plots")
    assert (tmp_path / "flat" / "run.csv").read_bytes() == \
        (tmp_path / "kept" / "run.csv").read_bytes()
    assert len(kept) == 51 and len(last) == 1
    assert last.dtype == kept.dtype and last[0].tolist() == kept[-1].tolist()
    back = quadsim.read_results(tmp_path / "flat" / "run.csv")
    assert back["time"].iloc[-1] == last["time"][0]
    drawn = sorted(p.suffix for p in (tmp_path / "plots").iterdir())
    assert drawn and set(drawn) == {".png"}, drawn


def test_keep_rows_false_needs_a_file():
    from quadsim.orchestrator.application.api import simulate

    with pytest.raises(ValueError, match="needs an output file"):
        simulate("closed_loop", stop_time=0.01, in_process=True, keep_rows=False)


def test_the_command_line_keeps_no_rows_in_memory(monkeypatch, tmp_path):
    from quadsim.orchestrator.application import api
    from quadsim.orchestrator.cli import main

    seen = {}

    def fake_run_scenario(name, **kwargs):
        seen.update(kwargs, name=name)
        return {name: np.zeros(1, dtype=[("time", np.float64)])}

    monkeypatch.setattr(api, "run_scenario", fake_run_scenario)
    assert main(["run", "closed_loop", "--output", str(tmp_path / "x.csv"), "--no-plots",
                 "--quiet"]) == 0
    assert seen["name"] == "closed_loop" and seen["keep_rows"] is False
