"""Long flights: a drained battery costs no more per step than the flight before it.

When the coulomb counter runs out, ``i_avail`` drops to 0 A and every motor sits on its
current clamp (reported current 0, the state i winding up, as wired). The motors step that
regime exactly (quadsim.components.motor, ``_Linear.clamped``); before, every one of their
20 sub-steps per millisecond fell back to RK4 and the step cost 2.4 to 3.8 times as much
(``python benchmarks/bench_long_flight.py`` measures the CPU time per simulated second before
and after depletion side by side). Wall time is no test on a shared machine, so this test
counts the work instead: the RK4 sub-steps the motors take.
"""

from __future__ import annotations

import numpy as np
import pytest

from quadsim.orchestrator.application.api import simulate

pytestmark = pytest.mark.integration

STOP = 6.0          # s
FADE = 0.99         # the largest fade the battery accepts: the counter empties at 2.6 s
SUBSTEPS_PER_SECOND = 4 * 20 * 1000  # four motors, 20 sub-steps of 50 us per 1 ms step


RECORD = ["battery.i_avail", "motor1.current", "plant.z"]


@pytest.fixture(scope="module")
def drained_in_process(motor_rk4_counter):
    """The in-process drained hover and the motors' RK4 sub-steps on the way."""
    with motor_rk4_counter() as counts:
        res = simulate("hover_drain", stop_time=STOP, in_process=True,
                       overrides={"battery.capacity_fade": FADE}, record=RECORD)
    return res, counts


def test_a_drained_battery_takes_no_rk4_substeps(drained_in_process) -> None:
    """In-process hover_drain on a battery faded to 1 % of its capacity: the counter
    empties within the run; from 0.2 s after that to the end, the motors take (almost) no
    RK4 sub-step: at most 20 per simulated second (the step where a clamp switches, such as
    the touchdown), against the 80 000 per second of all-RK4 stepping."""
    res, counts = drained_in_process
    t = np.asarray(res["time"])
    drained = np.asarray(res["battery.i_avail"]) <= 0.0
    assert drained.any() and not drained[0]
    empty = float(t[np.argmax(drained)])
    assert 0.3 < empty < STOP - 2.0, empty
    assert np.all(np.asarray(res["motor1.current"])[t > empty + 1e-3] == 0.0)
    window = (empty + 0.2, STOP)
    rk4 = sum(n for tt, n in counts if window[0] <= tt < window[1])
    seconds = window[1] - window[0]
    assert rk4 <= 20 * seconds, (rk4, seconds, SUBSTEPS_PER_SECOND * seconds)


@pytest.mark.native
def test_the_compiled_twins_equal_the_python_on_a_drained_battery(drained_in_process) -> None:
    """The same drained flight through the C twins linked in (``--compiled``) equals the
    in-process Python models on every recorded column to the last bit: the twins step the
    clamped regime with the same operations in the same order."""
    py, _ = drained_in_process
    c = simulate("hover_drain", stop_time=STOP, overrides={"battery.capacity_fade": FADE},
                 record=RECORD, compiled=True)
    assert py.dtype.names == c.dtype.names
    for name in py.dtype.names:
        assert np.array_equal(np.asarray(py[name]), np.asarray(c[name])), name
