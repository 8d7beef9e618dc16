"""FMU adapter: the rigid-body plant (``components.plant.Plant``) as ``Plant.fmu``.

No arithmetic here: every variable, unit and check comes from ``fmus._interface``.
"""

from components.plant import Plant as _Model
from fmus._interface import ComponentSlave


class Plant(ComponentSlave):
    model_class = _Model
