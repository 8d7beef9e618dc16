"""FMU adapter: the IMU (``components.sensor.Sensor``) as ``Sensor.fmu``.

No arithmetic here: every variable, unit and check comes from ``fmus._interface``.
"""

from components.sensor import Sensor as _Model
from fmus._interface import ComponentSlave


class Sensor(ComponentSlave):
    model_class = _Model
