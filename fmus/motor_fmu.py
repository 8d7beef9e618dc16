"""FMU adapter: the brushless motor (``components.motor.Motor``) as ``Motor.fmu``.

No arithmetic here: every variable, unit and check comes from ``fmus._interface``.
"""

from components.motor import Motor as _Model
from fmus._interface import ComponentSlave


class Motor(ComponentSlave):
    model_class = _Model
