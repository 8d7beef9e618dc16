"""Fixtures of every test folder."""

from __future__ import annotations

import contextlib
import logging

import pytest


@pytest.fixture(autouse=True)
def _drop_cli_log_handler():
    """``main`` installs a root stderr handler bound to this test's captured stream; remove it
    afterwards so later tests do not write to a closed stream."""
    root = logging.getLogger()
    level = root.level
    yield
    for h in [h for h in root.handlers if getattr(h, "_quadsim", False)]:
        root.removeHandler(h)
    root.setLevel(level)


@pytest.fixture
def exact_steps(monkeypatch):
    """Count the motor's exact steps: ``exact_steps(names, keep=None)`` wraps those methods of
    ``quadsim.components.motor._Linear`` (whole, substep, coast, clamped) and returns a dict,
    name -> how many calls returned a state (``keep(linear_data)`` True, if given)."""
    import quadsim.components.motor as motor_module

    def count(names, keep=None) -> dict:
        used = dict.fromkeys(names, 0)
        for name in names:
            original = getattr(motor_module._Linear, name)

            def counted(self, x, u, h, _o=original, _n=name):
                r = _o(self, x, u, h)
                used[_n] += r is not None and (keep is None or keep(self))
                return r
            monkeypatch.setattr(motor_module._Linear, name, counted)
        return used
    return count


@contextlib.contextmanager
def _counting_motor_rk4():
    """Within: every RK4 sub-step run a motor takes is noted in the yielded list as
    (start time, number of sub-steps) (quadsim.components.base.Model.rk4_substeps)."""
    from quadsim.components import base
    from quadsim.components.motor import Motor

    counts: list[tuple[float, int]] = []
    original = base.Model.rk4_substeps

    def counted(self, t, x, d, u, n, hs):
        if isinstance(self, Motor):
            counts.append((t, n))
        return original(self, t, x, d, u, n, hs)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(base.Model, "rk4_substeps", counted)
        yield counts


@pytest.fixture(scope="session")
def motor_rk4_counter():
    """``with motor_rk4_counter() as counts:`` counts the motors' RK4 sub-steps (any scope)."""
    return _counting_motor_rk4
