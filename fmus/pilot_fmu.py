"""FMU adapter: the reference and stick pilot (``components.pilot.Pilot``) as ``Pilot.fmu``.

No arithmetic here: every variable, unit and check comes from ``fmus._interface``.
"""

from components.pilot import Pilot as _Model
from fmus._interface import ComponentSlave


class Pilot(ComponentSlave):
    model_class = _Model
