"""The pythonfmu adapter class of every catalogued component.

``adapter_class("Plant")`` is a :class:`~._interface.ComponentSlave` subclass named ``Plant``
whose ``model_class`` is the catalogue's model: no arithmetic and no variable list here, all of
it comes from :mod:`._interface` and the model. The FMU build writes a two-line script that
calls this function (:mod:`.build`); the in-process path calls it directly.

The adapter's model description is made once per process and name (:func:`model_description`
gives a fresh tree of it, :func:`scalar_variables` its variables as :class:`~.variables.Variable`,
:func:`model_identity` its model name and GUID): the assembly's unit checks, the native headers
and the compiled twins' value references all read that one copy.
"""

from __future__ import annotations

from functools import lru_cache
from xml.etree.ElementTree import Element, fromstring, tostring

from ..components.catalogue import CATALOGUE, model_class
from ._interface import ComponentSlave
from .variables import Variable, read_model_identity, read_variables

__all__ = ["adapter_class", "DESCRIPTIONS", "VARIABLE_BOUNDS", "VARIABLE_DESCRIPTIONS",
           "ScalarVariable", "Variable", "model_description", "scalar_variables", "model_identity"]

DESCRIPTIONS: dict[str, str] = {
    "Plant": "Quadcopter rigid body in a north-east-down frame: rotor speeds to thrust and "
             "torques (x configuration), translational and rotational dynamics, after "
             "N. Ferry's RIT thesis (2017), chapter 2",
    "Motor": "Brushless rotor motor modelled as a DC motor (winding current and rotor speed) "
             "in a unity speed loop, fed by the battery, after N. Ferry's RIT thesis (2017), "
             "section 2.4",
    "Battery": "Three-cell lithium-polymer battery: coulomb counter summed every 1 ms, "
               "Shepherd/Tremblay terminal voltage and the current it allows, after "
               "N. Ferry's RIT thesis (2017), section 2.5",
    "Sensor": "Inertial measurement unit: accelerometer and gyro channels in the body frame "
              "with optional bias, noise and lag, and a complementary filter for roll and "
              "pitch, after N. Ferry's RIT thesis (2017), chapter 3",
    "Controller": "Flight controller: altitude, roll, pitch and yaw-rate PID loops and the "
                  "inverse mixer to four rotor-speed commands (continuous, 1 ms discrete, or "
                  "stick mode), after N. Ferry's RIT thesis (2017), chapter 4",
    "Pilot": "Reference generator: the altitude, attitude and yaw-rate demand profiles of the "
             "thesis flights, constant or step demands, or constant stick positions",
}
"""FMU name -> the model description's ``description``: what the FMU is, in plain words."""

VARIABLE_BOUNDS: dict[str, dict[str, tuple[float | None, float | None]]] = {
    # the motor's current and speed integrators are limited at 0 (they cannot run backwards:
    # the drive cannot brake) and the reported current is clamped at 0
    "Motor": {"omega": (0.0, None), "current": (0.0, None), "i": (0.0, None),
              "w": (0.0, None)},
    # stick positions: throttle from idle (0) to full (1), the other sticks centred at 0
    "Pilot": {"throttle": (0.0, 1.0), "stick_roll": (-1.0, 1.0), "stick_pitch": (-1.0, 1.0),
              "stick_yaw": (-1.0, 1.0)},
    # a fraction (Battery.validate_params refuses others, with the message the C twin has)
    "Battery": {"soc0": (0.0, 1.0)},
    "Controller": {"throttle": (0.0, 1.0), "stick_roll": (-1.0, 1.0),
                   "stick_pitch": (-1.0, 1.0), "stick_yaw": (-1.0, 1.0)},
}
"""FMU name -> input, output or state -> (min, max) its model description declares, where the
physics bounds the variable whatever the parameters. Parameters take their bounds from the
``Params`` field metadata (:func:`quadsim.components.units.si`); the one exception is the
battery's ``soc0``, which its model checks itself."""

VARIABLE_DESCRIPTIONS: dict[str, dict[str, str]] = {
    "Plant": {
        "U1": "total thrust b*(w1^2 + w2^2 + w3^2 + w4^2), in kgf as the thesis scripts "
              "compute it (b was identified from thrust in grams-force)",
        "U2": "roll input of the mixer (the roll torque is l*U2)",
        "U3": "pitch input of the mixer (the pitch torque is l*U3)",
    },
    "Sensor": {
        "z_ddot_ned": "vertical acceleration passed to the altitude loop: the plant's NED "
                      "z_ddot as the thesis model wires it, or the accel_z channel",
    },
    "Controller": {
        "thrust_cmd": "saturated altitude thrust term min(u_z, 0), at most 0 (the quantity "
                      "the optimal-PID cost integrates)",
    },
}
"""FMU name -> variable -> description replacing the model's short text."""


@lru_cache(maxsize=None)
def adapter_class(fmu: str) -> type[ComponentSlave]:
    """The adapter of catalogue entry ``fmu`` (one class per name and process)."""
    model = model_class(fmu)
    doc = (f"FMU adapter: {model.__module__}.{model.__name__} as ``{fmu}.fmu``. Every variable, "
           "unit and check comes from the model and ``ComponentSlave``.")
    cls = type(fmu, (ComponentSlave,), {
        "model_class": model, "__doc__": doc, "__module__": __name__,
        "fmu_description": DESCRIPTIONS.get(fmu),
        "variable_bounds": VARIABLE_BOUNDS.get(fmu, {}),
        "variable_descriptions": VARIABLE_DESCRIPTIONS.get(fmu, {})})
    cls.__qualname__ = fmu
    return cls


#: the variable model of :mod:`.variables` under the name this module has always given it
ScalarVariable = Variable


@lru_cache(maxsize=None)
def _description_text(fmu: str) -> bytes:
    """The adapter's ``to_xml()`` of catalogue entry ``fmu``, serialized (made once)."""
    return tostring(adapter_class(fmu)(instance_name=fmu.lower()).to_xml())


def model_description(fmu: str) -> Element:
    """The model description of catalogue entry ``fmu``'s adapter: a fresh tree of the one
    made in this process (the caller may change it)."""
    return fromstring(_description_text(fmu))


@lru_cache(maxsize=None)
def _read(fmu: str) -> tuple[tuple[str | None, str | None], tuple[Variable, ...]]:
    root = model_description(fmu)
    return read_model_identity(root), read_variables(root)


def scalar_variables(fmu: str) -> tuple[Variable, ...]:
    """Every variable of catalogue entry ``fmu``'s adapter, in document order (read once)."""
    return _read(fmu)[1]


def model_identity(fmu: str) -> tuple[str | None, str | None]:
    """``(modelName, guid)`` of catalogue entry ``fmu``'s adapter."""
    return _read(fmu)[0]


for _name in CATALOGUE:  # importable as attributes too: quadsim.fmus.adapters.Plant
    globals()[_name] = adapter_class(_name)
