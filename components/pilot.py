"""Pilot: the reference profiles of the thesis models and the stick inputs (the signal builders;
Optimal_PID; RW_Simulink_Controller).

The thesis models take their references from Simulink signal builders. Each profile is four
channels (altitude demand Z_d in m, NED so negative is up; roll angle phi_d in rad; pitch angle
theta_d in rad; yaw rate psi_dot_d in rad/s), each a list of ``(t, value)`` points decoded from the
models' signal builders. They are stored here as data, exactly as saved, including the two
editing slips, kept to reproduce the runs (pitch ``(117, 0.005)`` in X_config "Input Signals" and
vectorized "Square", pitch ``(29, -0.245)`` in vectorized "Input Signals3").

Evaluation (Simulink semantics, "Signal builder")::

    y(t) = y_i + (t - t_i) * (y_{i+1} - y_i) / (t_{i+1} - t_i)     for t_i <= t < t_{i+1}

with ``i`` the *last* point whose time is <= t, so that a repeated time is a jump and the signal is
right-continuous (at the jump time the later value is taken). After the last point the last
segment is extrapolated linearly (all thesis runs end at or before 150 s, the last point); before
the first point the first value is held.

Profiles (parameter ``profile``): 0 "input_signals" (5.2, the X_config reference, default),
1 "circle" (5.4, negative altitude; the discrete and vectorized models), 2 "circle_positive"
(5.1), 3 "input_signals1" (5.3), 4 "back_and_forth" (5.5), 5 "input_signals3" (5.6),
6 "square" (5.7), 7 "constant" (``z_const``, ``phi_const``, ``theta_const``, ``psi_dot_const``;
with the defaults this is the Optimal_PID reference of 4.7: Z_d = -1 m, the rest 0), 8 "step"
(0 for t < ``t_step``, the constants from ``t_step`` on).

The stick outputs (``throttle``, ``stick_roll``, ``stick_pitch``, ``stick_yaw``) are the constant
parameters ``throttle_const``, ``stick_roll_const``, ``stick_pitch_const``, ``stick_yaw_const``
(named apart from the outputs: FMU variable names are distinct) for the real-world controller
(RW_Simulink_Controller; its saved run uses throttle 0.25, every other input 0).

The pilot has no state and no inputs: its outputs depend on time only.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any, Sequence

from .base import Model, Port
from .units import choice, si

__all__ = ["PilotParams", "Pilot", "PROFILES", "PROFILE_NAMES", "profile_names", "reference",
           "evaluate"]

Points = tuple[tuple[float, float], ...]

# ---- profile data (the signal builders), channel order: altitude, roll, pitch, yaw rate ----
_ROLL_CIRCLE: Points = (
    (0, 0), (13, 0), (14, -0.1), (18, -0.1), (20, 0.1), (29, 0.1), (31, -0.1), (40, -0.1),
    (42, 0.1), (51, 0.1), (53, -0.1), (62, -0.1), (64, 0.1), (73, 0.1), (75, -0.1), (84, -0.1),
    (86, 0.1), (95, 0.1), (97, -0.1), (106, -0.1), (108, 0.1), (117, 0.1), (119, -0.1),
    (128, -0.1), (130, 0.1), (139, 0.1), (141, -0.1), (150, -0.1))
_PITCH_CIRCLE: Points = (
    (0, 0), (7, 0), (8, -0.1), (12, -0.1), (14, 0.1), (23, 0.1), (25, -0.1), (34, -0.1),
    (36, 0.1), (45, 0.1), (47, -0.1), (56, -0.1), (58, 0.1), (67, 0.1), (69, -0.1), (78, -0.1),
    (80, 0.1), (89, 0.1), (91, -0.1), (100, -0.1), (102, 0.1), (111, 0.1), (113, -0.1),
    (122, -0.1), (124, 0.1), (133, 0.1), (135, -0.1), (144, -0.1), (146, 0), (150, 0))
_ROLL_INPUT_SIGNALS: Points = (
    (0, 0), (2, 0), (3, 0.2), (5, 0.2), (6, 0), (8, 0), (9, -0.2), (11, -0.2), (12, 0), (30, 0),
    (31, -0.2), (33, -0.2), (34, 0), (36, 0), (37, 0.2), (39, 0.2), (40, 0), (75, 0), (76, 0.2),
    (78, 0.2), (79, 0), (81, 0), (82, -0.2), (84, -0.2), (85, 0), (103, 0), (104, -0.2),
    (106, -0.2), (107, 0), (109, 0), (110, 0.2), (112, 0.2), (113, 0), (150, 0))
# note the editing slip (117, 0) -> (117, 0.005) kept as saved (the signal builders)
_PITCH_INPUT_SIGNALS: Points = (
    (0, 0), (16, 0), (17, 0.2), (19, 0.2), (20, 0), (22, 0), (23, -0.2), (25, -0.2), (26, 0),
    (44, 0), (45, -0.2), (47, -0.2), (48, 0), (50, 0), (51, 0.2), (53, 0.2), (54, 0), (89, 0),
    (90, 0.2), (92, 0.2), (93, 0), (95, 0), (96, -0.2), (98, -0.2), (99, 0), (117, 0),
    (117, 0.005), (118, -0.2), (120, -0.2), (121, 0), (123, 0), (124, 0.2), (126, 0.2), (127, 0),
    (140.4, 0), (150, 0))
_YAW_PULSE: Points = ((0, 0), (65, 0), (66, 0.5), (70, 0.5), (71, 0), (150, 0))
_ZERO: Points = ((0, 0), (150, 0))
_ALT_POSITIVE_CLIMB: Points = ((0, 0), (1, 1), (150, 5))

PROFILES: dict[str, tuple[Points, Points, Points, Points]] = {
    # 5.2 X_config "Input Signals"
    "input_signals": (((0, -1), (60, -1), (60, -2), (150, -2)),
                      _ROLL_INPUT_SIGNALS, _PITCH_INPUT_SIGNALS, _YAW_PULSE),
    # 5.4 "Circle" with negative altitude (discrete and vectorized models)
    "circle": (((0, 0), (1, -1), (150, -5)), _ROLL_CIRCLE, _PITCH_CIRCLE, _ZERO),
    # 5.1 X_config "Circle" (positive altitude, unconnected)
    "circle_positive": (_ALT_POSITIVE_CLIMB, _ROLL_CIRCLE, _PITCH_CIRCLE, _ZERO),
    # 5.3 X_config "Input Signals1"
    "input_signals1": (
        ((0, -1), (150, -10)),
        ((0, 0), (2, 0), (3, 0.2), (5, 0.2), (6, 0), (16, 0), (17, -0.2), (19, -0.2), (20, 0),
         (30, 0), (31, 0.2), (33, 0.2), (34, 0), (44, 0), (45, -0.2), (47, -0.2), (48, 0),
         (103, 0), (104, -0.2), (106, -0.2), (107, 0), (109, 0), (110, 0.2), (112, 0.2),
         (113, 0), (150, 0)),
        ((0, 0), (140.4, 0), (150, 0)),
        _YAW_PULSE),
    # 5.5 vectorized "Back and Forth"
    "back_and_forth": (
        _ALT_POSITIVE_CLIMB,
        ((0, 0), (5, 0), (6, -0.25), (8, -0.25), (9, 0), (18, 0), (19, 0.25), (21, 0.25),
         (22, 0), (31, 0), (32, -0.25), (34, -0.25), (35, 0), (44, 0), (45, 0.25), (47, 0.25),
         (48, 0), (57, 0), (150, 0)),
        ((0, 0), (49, 0), (150, 0)),
        _ZERO),
    # 5.6 vectorized "Input Signals3" (editing slip (29, -0.245) kept as saved)
    "input_signals3": (
        _ALT_POSITIVE_CLIMB,
        ((0, 0), (7, 0), (8, -0.25), (10, -0.25), (12, 0.25), (17, 0.25), (19, -0.25),
         (24, -0.25), (26, 0.25), (31, 0.25), (33, -0.25), (38, -0.25), (40, 0.25), (45, 0.25),
         (47, -0.25), (52, -0.25), (53, 0), (150, 0)),
        ((0, 0), (3, 0), (4, -0.25), (6, -0.25), (8, 0.25), (13, 0.25), (15, -0.25),
         (20, -0.25), (22, 0.25), (27, 0.25), (29, -0.245), (29, -0.25), (34, -0.25),
         (36, 0.25), (41, 0.25), (43, -0.25), (48, -0.25), (49, 0), (150, 0)),
        _ZERO),
    # 5.7 vectorized "Square" (positive altitude)
    "square": (((0, 1), (1.04, 1), (60, 1), (60, 2), (150, 2)),
               _ROLL_INPUT_SIGNALS, _PITCH_INPUT_SIGNALS, _YAW_PULSE),
}

CONSTANT = 7  # profile index: constant references
STEP = 8      # profile index: step from 0 to the constants at t_step
PROFILE_NAMES: dict[int, str] = {
    0: "input_signals", 1: "circle", 2: "circle_positive", 3: "input_signals1",
    4: "back_and_forth", 5: "input_signals3", 6: "square", CONSTANT: "constant", STEP: "step"}


def profile_names() -> tuple[str, ...]:
    """Names of the profiles, in the order of the ``profile`` parameter's values."""
    return tuple(PROFILE_NAMES[k] for k in sorted(PROFILE_NAMES))


def _split(points: Points) -> tuple[tuple[float, ...], tuple[float, ...]]:
    return tuple(float(p[0]) for p in points), tuple(float(p[1]) for p in points)


# the tables as (times, values) pairs, split once
_TABLES: dict[str, tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]] = {
    name: tuple(_split(ch) for ch in channels) for name, channels in PROFILES.items()}


def evaluate(times: Sequence[float], values: Sequence[float], t: float) -> float:
    """Piecewise-linear signal-builder value at ``t`` (Simulink semantics): jumps at repeated times
    (right-continuous), first value held before the start, last segment extrapolated after the end.

    Parameters
    ----------
    times : sequence of float
        breakpoint times, s, non-decreasing, at least 2
    values : sequence of float
        values at the breakpoints (unit of the channel)
    t : float
        time, s

    Returns
    -------
    float
        the channel value at ``t``
    """
    n = len(times)
    i = bisect.bisect_right(times, t) - 1  # last point with time <= t
    if i < 0:
        return float(values[0])
    if i >= n - 1:
        # after (or at) the last point: extrapolate the last segment; a final jump is held
        t0, t1 = times[n - 2], times[n - 1]
        if t1 == t0:
            return float(values[n - 1])
        return values[n - 1] + (t - t1) * (values[n - 1] - values[n - 2]) / (t1 - t0)
    # times[i] <= t < times[i+1], so the segment has positive length
    t0, t1 = times[i], times[i + 1]
    return values[i] + (t - t0) * (values[i + 1] - values[i]) / (t1 - t0)


def _table_values(tables: tuple, t: float) -> tuple[float, float, float, float]:
    """The four channels of a signal-builder profile (an entry of ``_TABLES``) at ``t``."""
    (t0, v0), (t1, v1), (t2, v2), (t3, v3) = tables
    return (evaluate(t0, v0, t), evaluate(t1, v1, t), evaluate(t2, v2, t), evaluate(t3, v3, t))


@dataclass(frozen=True)
class PilotParams:
    """Pilot parameters: profile choice, constant/step references, stick constants."""

    profile: int = choice(0, "reference profile: the thesis flights' demand profiles, or "
                          "constant or step demands",
                          {0: "the demands of the thesis's closed-loop flight (its signal "
                              "builder 'Input Signals', 150 s)",
                           1: "a circle at negative (NED: upward) altitude, as in the "
                              "thesis's digital and vectorized models",
                           2: "the same circle at positive altitude (the closed-loop model's "
                              "unconnected 'Circle')",
                           3: "the closed-loop model's unconnected 'Input Signals1' demands",
                           4: "the vectorized model's 'Back and Forth' demands",
                           5: "the vectorized model's 'Input Signals3' demands",
                           6: "the vectorized model's 'Square' demands (positive altitude)",
                           CONSTANT: "constant demands z_const, phi_const, theta_const and "
                                     "psi_dot_const",
                           STEP: "a step from 0 to the constant demands at t_step"},
                          source="the signal builders", labels=PROFILE_NAMES)
    z_const: float = si(-1.0, "m", "altitude demand of the constant and step profiles (NED: "
                        "negative is up)", min=-1e4, max=1e4, source="Optimal_PID")
    phi_const: float = si(0.0, "rad", "roll demand of the constant and step profiles",
                          min=-math.pi, max=math.pi)
    theta_const: float = si(0.0, "rad", "pitch demand of the constant and step profiles",
                            min=-math.pi, max=math.pi)
    psi_dot_const: float = si(0.0, "rad/s", "yaw-rate demand of the constant and step "
                              "profiles", min=-100.0, max=100.0)
    t_step: float = si(0.0, "s", "time of the step profile's jump (the new value holds from "
                       "then on)", nonnegative=True)
    throttle_const: float = si(0.0, "1", "throttle stick, 0 (idle) to 1 (full); 0.25 in the "
                               "thesis's real-world controller run", min=0.0, max=1.0,
                               source="RW_Simulink_Controller")
    stick_roll_const: float = si(0.0, "1", "roll stick, -1 to 1", min=-1.0, max=1.0,
                                 source="RW_Simulink_Controller")
    stick_pitch_const: float = si(0.0, "1", "pitch stick, -1 to 1", min=-1.0, max=1.0,
                                  source="RW_Simulink_Controller")
    stick_yaw_const: float = si(0.0, "1", "yaw stick, -1 to 1", min=-1.0, max=1.0,
                                source="RW_Simulink_Controller")


def reference(profile: int | str, t: float, params: PilotParams | None = None
              ) -> tuple[float, float, float, float]:
    """The four references of a profile at time ``t`` (no Model instance needed).

    Parameters
    ----------
    profile : int or str
        profile index (the ``profile`` parameter) or name (:data:`PROFILE_NAMES`)
    t : float
        time, s
    params : PilotParams, optional
        constants of the "constant" and "step" profiles (defaults: :class:`PilotParams`)

    Returns
    -------
    tuple of 4 float
        z_ref (m), phi_ref (rad), theta_ref (rad), psi_dot_ref (rad/s)

    Raises
    ------
    KeyError
        for an unknown profile
    """
    name = PROFILE_NAMES[profile] if isinstance(profile, int) else profile
    if name in _TABLES:
        return _table_values(_TABLES[name], t)
    if name not in ("constant", "step"):
        raise KeyError(f"unknown pilot profile {profile!r}; expected one of {PROFILE_NAMES}")
    p = params if params is not None else PilotParams()
    if name == "step" and t < p.t_step:
        return (0.0, 0.0, 0.0, 0.0)
    return (p.z_const, p.phi_const, p.theta_const, p.psi_dot_const)


class Pilot(Model):
    """Reference and stick generator (instance ``pilot``; the signal builders; Optimal_PID;
    RW_Simulink_Controller)."""

    Params = PilotParams
    inputs = ()
    outputs = (
        Port("z_ref", "m", "altitude demand Z_d (NED, negative is up)"),
        Port("phi_ref", "rad", "roll angle demand phi_d"),
        Port("theta_ref", "rad", "pitch angle demand theta_d"),
        Port("psi_dot_ref", "rad/s", "yaw rate demand psi_dot_d"),
        Port("throttle", "1", "throttle stick, 0..1"),
        Port("stick_roll", "1", "roll stick, -1..1"),
        Port("stick_pitch", "1", "pitch stick, -1..1"),
        Port("stick_yaw", "1", "yaw stick, -1..1"),
    )
    feedthrough: dict = {}  # no inputs
    state_names = ()
    state_units = ()
    sample_period = None

    def __init__(self, params: Any = None, name: str = "pilot") -> None:
        super().__init__(params, name)

    _c_p: PilotParams | None = None  # the parameter set the constants _c belong to

    def _constants(self, p: PilotParams) -> tuple:
        """(the profile's tables or None for "constant"/"step", the stick outputs), looked up
        once per parameter set."""
        self._c = (_TABLES.get(PROFILE_NAMES.get(p.profile, "")),
                   (p.throttle_const, p.stick_roll_const, p.stick_pitch_const,
                    p.stick_yaw_const))
        self._c_p = p
        return self._c

    def output(self, t: float, x: list, d: list, u: Sequence[float]) -> tuple:
        """References of the chosen profile at ``t``, then the stick constants."""
        p = self.p
        tables, sticks = self._c if self._c_p is p else self._constants(p)
        if tables is not None:  # a signal-builder profile: reference() without the look-ups
            return _table_values(tables, t) + sticks
        return reference(p.profile, t, p) + sticks
