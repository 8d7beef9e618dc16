"""FMU adapter: the flight controller (``components.controller.Controller``) as ``Controller.fmu``.

No arithmetic here: every variable, unit and check comes from ``fmus._interface``.
"""

from components.controller import Controller as _Model
from fmus._interface import ComponentSlave


class Controller(ComponentSlave):
    model_class = _Model
