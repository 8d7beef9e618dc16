"""FMU adapter: the battery (``components.battery.Battery``) as ``Battery.fmu``.

No arithmetic here: every variable, unit and check comes from ``fmus._interface``.
"""

from components.battery import Battery as _Model
from fmus._interface import ComponentSlave


class Battery(ComponentSlave):
    model_class = _Model
