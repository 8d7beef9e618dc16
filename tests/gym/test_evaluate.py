"""The reward, the ends and the observations of the environments (quadsim/gym/evaluate.c)
against their definitions (docs/gym.md, the docstring of quadsim.gym.envs), term by term, on
states written into an engine's read: each condition on its own, on both sides of its limit.

The reward is compared with the same formula in Python floats to 1e-15 relative: the same
IEEE operations in the same order (and the same libm exp), so equal to the last bit or
within one rounding where a compiler keeps a product in a register."""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from quadsim.gym import core
from quadsim.gym.core import (AIRBORNE, CRASH_PENALTY, FLY_AWAY, POS_SCALE, TILT_LIMIT,
                              WAYPOINT_RADIUS, YAW_SCALE, Engine, GymArgs)
from quadsim.orchestrator.base.errors import CompileError
from quadsim.orchestrator.cosim.compiled import check_layout

pytestmark = pytest.mark.native
N = 4


def _engine(task: str = "hover", action_mode: str = "motors") -> Engine:
    e = Engine(task, N, action_mode, "state", frame_skip=1)
    e.reset(list(range(N)), list(range(N)))
    return e


def _state(e: Engine, i: int, x=0.0, y=0.0, z=-1.0, psi=0.0, phi=0.0, theta=0.0,
           soc=0.5) -> None:
    """Vehicle i's reward channels (core.EVAL) in the engine's read."""
    e._raw[i, len(e.obs_names):] = (x, y, z, psi, phi, theta, soc)


def _reward(dt: float, err: float, yaw_err: float) -> float:
    return dt * (math.exp(err * (-1.0 / POS_SCALE)) + 0.1 * math.exp(yaw_err * (-1.0 / YAW_SCALE)))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def test_reward_terms() -> None:
    """Distance and yaw terms: each on its own and together, the yaw wrapped (a target yaw of
    3 rad and a heading of -3 rad are 0.28 rad apart, not 6)."""
    e = _engine()
    e.target[:] = (0.2, -0.1, -1.0, 3.0)
    cases = [dict(x=0.2, y=-0.1, z=-1.0, psi=3.0),           # on target: dt * 1.1
             dict(x=0.2 + 0.3, y=-0.1, z=-1.0, psi=3.0),     # distance only, in x
             dict(x=0.2, y=-0.1 - 0.4, z=-1.0 + 0.2, psi=3.0),  # in y and z
             dict(x=0.2, y=-0.1, z=-1.0, psi=-3.0)]          # yaw only, across +-pi
    for i, c in enumerate(cases):
        _state(e, i, **c)
    _, reward, terminated, truncated, info = e.evaluate()
    assert reward[0] == pytest.approx(e.dt * 1.1, rel=1e-15)
    for i, c in enumerate(cases):
        d = (c["x"] - 0.2, c["y"] + 0.1, c["z"] + 1.0)
        err = math.sqrt((d[0] * d[0] + d[1] * d[1]) + d[2] * d[2])
        yaw = abs(_wrap(c["psi"] - 3.0))
        assert info["position_error"][i] == pytest.approx(err, rel=1e-15, abs=0.0)
        assert info["yaw_error"][i] == pytest.approx(yaw, rel=1e-15, abs=0.0)
        assert reward[i] == pytest.approx(_reward(e.dt, err, yaw), rel=1e-15)
    assert info["yaw_error"][3] == pytest.approx(2.0 * math.pi - 6.0, rel=1e-12)
    assert not terminated.any() and not truncated.any()


def test_each_failure_ends_the_episode_with_the_penalty() -> None:
    """Tilt (roll or pitch beyond 1 rad), fly-away (beyond 10 m), an empty battery, a failed
    vehicle: each terminates and costs 1; just inside each limit does not."""
    e = _engine()
    e.target[:] = (0.0, 0.0, -1.0, 0.0)
    for i, c in enumerate([dict(phi=TILT_LIMIT + 1e-3), dict(theta=-(TILT_LIMIT + 1e-3)),
                           dict(x=FLY_AWAY + 1e-3), dict(soc=0.0)]):
        _state(e, i, **c)
    _, reward, terminated, _, info = e.evaluate()
    assert terminated.all()
    assert list(info["tilted"]) == [True, True, False, False]
    assert list(info["flew_away"]) == [False, False, True, False]
    assert list(info["battery_empty"]) == [False, False, False, True]
    for i in range(N):
        err = info["position_error"][i]
        assert reward[i] == pytest.approx(_reward(e.dt, err, 0.0) - CRASH_PENALTY, rel=1e-15)
    for i, c in enumerate([dict(phi=TILT_LIMIT), dict(theta=-TILT_LIMIT),
                           dict(x=FLY_AWAY), dict(soc=1e-12)]):
        _state(e, i, **c)
    _, reward, terminated, _, info = e.evaluate()
    assert not terminated.any() and (reward > 0).all()
    e.fleet.vehicles.failed[2] = 0  # the plant (unit 0) failed on vehicle 2
    _, reward, terminated, _, info = e.evaluate()
    assert list(terminated) == [False, False, True, False]
    assert list(info["failed"]) == [False, False, True, False]
    e.fleet.vehicles.failed[2] = -1


def test_crash_is_touching_the_ground_after_take_off() -> None:
    """On the ground before take-off: no crash; above 0.1 m once, then z >= 0: a crash."""
    e = _engine()
    e.target[:] = (0.0, 0.0, -1.0, 0.0)
    _state(e, 0, z=0.0)
    _state(e, 1, z=-(AIRBORNE + 1e-3))
    _state(e, 2, z=-AIRBORNE)  # at 0.1 m: not yet airborne
    _state(e, 3, z=-0.5)
    _, _, terminated, _, info = e.evaluate()
    assert not terminated.any()
    assert list(e.airborne) == [False, True, False, True]
    for i in range(N):
        _state(e, i, z=0.0)
    _, reward, terminated, _, info = e.evaluate()
    assert list(info["crashed"]) == [False, True, False, True]
    assert list(terminated) == [False, True, False, True]
    assert reward[1] == pytest.approx(_reward(e.dt, 1.0, 0.0) - CRASH_PENALTY, rel=1e-15)


def test_not_finite_state_ends_the_episode_and_reads_zero() -> None:
    """A NaN position terminates with the penalty as the reward; the observation reads 0 where
    the state is not finite; a NaN in roll alone is not a tilt."""
    e = _engine()
    e.target[:] = (0.0, 0.0, -1.0, 0.0)
    _state(e, 0, x=math.nan)
    _state(e, 1, phi=math.nan, theta=2.0)
    e._raw[2, 0] = math.inf  # an observed channel (plant.x in the state mode)
    obs, reward, terminated, _, info = e.evaluate()
    assert terminated[0] and reward[0] == -CRASH_PENALTY and not info["flew_away"][0]
    assert not info["tilted"][1]
    assert obs[2, 0] == 0.0 and np.isfinite(obs).all()


def test_truncation_at_the_episode_time() -> None:
    """Truncated at the episode time (5 s of Hover: step 5000 of 1 ms), not one step before,
    and not when terminated in the same step; the time is t0 + k*h."""
    e = _engine()
    e.target[:] = (0.0, 0.0, -1.0, 0.0)
    for i in range(N):
        _state(e, i)
    e.fleet.vehicles.k[:] = (4999, 5000, 5001, 5000)
    _state(e, 3, soc=0.0)
    _, _, terminated, truncated, info = e.evaluate()
    assert list(truncated) == [False, True, True, False]
    assert list(terminated) == [False, False, False, True]
    np.testing.assert_array_equal(info["time"], np.array([4999, 5000, 5001, 5000]) * 1e-3)


def test_waypoints_bonus_and_advance() -> None:
    """Within 0.5 m of its waypoint a vehicle earns 1, flies to the next; after the last the
    episode ends (terminated, no penalty)."""
    e = _engine("waypoints")
    wp = e.waypoints
    np.testing.assert_array_equal(e.target[:, :3], np.repeat(wp[:1], N, axis=0))
    k = 5  # a waypoint on the lap, whose next one differs in x, y and z
    assert (wp[k] != wp[k + 1]).all()
    e.wp_index[0] = k
    e.target[0, :3] = wp[k]
    _state(e, 0, x=wp[k, 0], y=wp[k, 1], z=wp[k, 2])
    _state(e, 1, x=wp[0, 0] + WAYPOINT_RADIUS, y=wp[0, 1], z=wp[0, 2])  # at 0.5 m: not within
    _state(e, 2, x=wp[0, 0] + 1.0, y=wp[0, 1], z=wp[0, 2])
    e.wp_index[3] = len(wp) - 1
    e.target[3, :3] = wp[-1]
    _state(e, 3, x=wp[-1, 0], y=wp[-1, 1], z=wp[-1, 2])
    _, reward, terminated, _, info = e.evaluate()
    assert list(info["waypoint"]) == [k + 1, 0, 0, len(wp)]
    np.testing.assert_array_equal(e.target[0, :3], wp[k + 1])
    np.testing.assert_array_equal(e.target[3, :3], wp[-1])  # stays at the last
    assert reward[0] == pytest.approx(_reward(e.dt, 0.0, 0.0) + 1.0, rel=1e-15)
    assert reward[1] == pytest.approx(_reward(e.dt, WAYPOINT_RADIUS, 0.0), rel=1e-15)
    assert list(terminated) == [False, False, False, True]
    assert reward[3] > 1.0  # reached, not a failure


def test_observation_layout_and_the_last_action() -> None:
    """The observation: the observed channels, the target, then in attitude mode the last
    (clipped) action; a reset clears that vehicle's last action only."""
    e = _engine(action_mode="attitude")
    e.apply(np.array([[2.0, -0.5, 0.25, -3.0]] * N))
    obs = e.observe()
    m = len(e.obs_names)
    np.testing.assert_array_equal(obs[:, :m], e._raw[:, :m])
    np.testing.assert_array_equal(obs[:, m:m + 4], e.target)
    np.testing.assert_array_equal(obs[:, m + 4:], [[1.0, -0.5, 0.25, -1.0]] * N)
    e.reset([1], [None])
    np.testing.assert_array_equal(e.observe()[1, m + 4:], np.zeros(4))
    np.testing.assert_array_equal(e.observe()[0, m + 4:], [1.0, -0.5, 0.25, -1.0])


def test_a_mirror_that_disagrees_with_the_c_struct_is_refused() -> None:
    """The ctypes mirror is checked against evaluate.c's layout: two fields swapped, or one
    missing, is refused naming the field."""
    lib = core._library()
    fields = list(GymArgs._fields_)
    i, j = fields.index(("reward", ctypes.c_void_p)), fields.index(("obs", ctypes.c_void_p))
    swapped = fields.copy()
    swapped[i], swapped[j] = swapped[j], swapped[i]
    Swapped = type("Swapped", (ctypes.Structure,), {"_fields_": swapped})
    with pytest.raises(CompileError, match="evaluate.c on field (obs|reward)"):
        check_layout(lib, {"qs_gym": Swapped}, source="evaluate.c")
    Short = type("Short", (ctypes.Structure,), {"_fields_": fields[:-1]})
    with pytest.raises(CompileError, match="failed_flag"):
        check_layout(lib, {"qs_gym": Short}, source="evaluate.c")
