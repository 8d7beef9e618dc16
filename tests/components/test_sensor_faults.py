"""IMU faults (the project's fault model on the thesis's sensor, thesis section 3.3): a bias step
adds to its channel, a stuck channel reads its value, a dropout reads 0 and overrides both.

The thesis scenarios run with no fault, where a wrong sign of the bias is invisible; these tests
set each fault on its own channel (``tests/mutants.py sensor`` checks they catch it)."""

from __future__ import annotations

import pytest

from quadsim.components.sensor import FAULT_CHANNELS, Sensor, SensorParams, apply_faults

G = 9.81
# at rest, level: the accelerometer reads (0, 0, g) as wired (plant z_ddot = 0), gyros 0
AT_REST = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_apply_faults_channel_by_channel() -> None:
    """Bias on channel 1, stuck on channel 3, dropout on 5 (with a bias and a stuck value that
    the dropout overrides), nothing on the others: exact sums and copies."""
    ch = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    none = (0.0, False, 0.0, False)
    faults = (none, (0.5, False, 0.0, False), none, (0.0, True, 7.0, False), none,
              (0.25, True, 9.0, True))
    assert apply_faults(ch, faults) == (1.0, 2.5, 3.0, 7.0, 5.0, 0.0)


@pytest.mark.parametrize("channel", FAULT_CHANNELS)
def test_a_bias_step_adds_to_its_channel_only(channel: str) -> None:
    """The sensor's outputs with a bias step of +0.125 on one channel equal the fault-free ones
    plus 0.125 on that channel (exact: one addition of a binary fraction), the others unchanged."""
    names = [port.name for port in Sensor.outputs]
    clean = Sensor(SensorParams())
    clean.set_inputs(AT_REST)
    faulty = Sensor(SensorParams(**{f"bias_step_{channel}": 0.125}))
    faulty.set_inputs(AT_REST)
    y0, y1 = clean.current_output(), faulty.current_output()
    for c in FAULT_CHANNELS:
        i = names.index(c)
        assert y1[i] == y0[i] + (0.125 if c == channel else 0.0), c
