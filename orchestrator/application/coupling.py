"""How the components of a run are coupled over a macro step: ``zoh`` (default) or ``ramp``.

zoh
    every input is held constant over the macro step (a zero-order hold). It is
    exact for sampled signals (the 1 ms coulomb counter, the digital controller, scheduled
    steps) and accurate when every component is slow compared with the macro step.
ramp
    the components whose dynamics are faster than the macro step step N times per macro step
    (h/N, :data:`quadsim.orchestrator.base.defaults.RAMP_SUBSTEPS`), exchanging among themselves at
    every sub-step, and see their inputs from the rest of the system as ramps (first-order
    holds) over the macro step instead of constants; a component that steps before the loop
    (the plant, on the motor speeds) gets the loop's outputs extrapolated to the middle of its
    step instead of their value at its start
    (:class:`quadsim.orchestrator.cosim.algorithms.FastLoop`). The exchange with the other
    components, the results grid and the faults (``--at``) stay at the macro step.

The fast loop is decided here, from the models: a project component whose model integrates
with internal steps shorter than the loop's sub-step (``Model.max_substep < h/N``: the motor's
50 us for its 920 Hz speed loop, thesis section 2.4; every other model steps at up to 1 ms, so
at a 4 ms macro step the plant is not sub-stepped either) is fast, and so is every component
that exchanges with a fast one in both directions (the battery: the motors' currents in, the
voltage and the current limit out). In the quadcopter the loop is the four motors and the battery, and the
ramps are the controller's speed commands. A component that is not one of the project's
(a user's FMU) is never fast: the master cannot know its dynamics. The scheduled inputs'
signal source is piecewise constant: it is held, never ramped.

docs/design-notes.md gives the accuracy measured against the ground truth.

When each is right
------------------
``ramp`` for currents, charge and battery voltage with the continuous controller (the thesis's
X_config wiring, the default flight). ``zoh`` where the thesis itself samples and holds: the
digital controller (``controller.mode = 1``, whose attitude commands are held over its 1 ms
period), the stick inputs, scheduled steps; and for systems of other FMUs (never sub-stepped:
their dynamics are unknown here). Neither coupling changes the controller's own exchange at the
macro step (under Gauss-Seidel it reads the pilot's reference of ``t_{k+1}`` over the step).
"""

from __future__ import annotations

import logging
from typing import Mapping

from quadsim.orchestrator.base import defaults
from quadsim.orchestrator.cosim.algorithms import FastLoopSpec
from quadsim.orchestrator.cosim.signals import SignalSource
from quadsim.orchestrator.ssp import System

__all__ = ["COUPLINGS", "fast_loop", "fast_components"]

logger = logging.getLogger(__name__)

COUPLINGS = defaults.COUPLINGS


def fast_components(models: Mapping[str, str], step_size: float) -> set[str]:
    """Instances whose model integrates with internal steps shorter than ``step_size`` (s).

    ``models`` maps instance -> catalogue name (the project's components only)."""
    from quadsim.components.catalogue import model_class

    return {inst for inst, fmu in models.items()
            if float(model_class(fmu).max_substep) < step_size}


def fast_loop(coupling: str, system: System, models: Mapping[str, str],
              step_size: float, substeps: int | None = None) -> FastLoopSpec | None:
    """The fast loop of ``coupling`` for ``system`` at macro step ``step_size`` (s).

    Parameters
    ----------
    coupling : {"zoh", "ramp"}
    system : System
        the run's system (its connections)
    models : mapping of str to str
        instance -> catalogue name, for the project's components (others are never fast)
    step_size : float
        macro step, s
    substeps : int, optional
        sub-steps per macro step (default :data:`quadsim.orchestrator.base.defaults.RAMP_SUBSTEPS`)

    Returns
    -------
    FastLoopSpec or None
        None for ``zoh``, and for ``ramp`` when no component integrates with steps shorter
        than h/N (the coupling is then the zero-order hold; logged)

    Raises
    ------
    ValueError
        an unknown coupling
    """
    if coupling not in COUPLINGS:
        raise ValueError(f"unknown coupling {coupling!r}; one of {', '.join(COUPLINGS)}")
    if coupling == "zoh":
        return None
    n = int(substeps or defaults.RAMP_SUBSTEPS)
    fast = fast_components(models, step_size / n)
    edges = {(c.start_element, c.end_element) for c in system.connections}
    partners = {b for a, b in edges if a in fast and (b, a) in edges}
    loop = [name for name in system.components if name in fast | partners]
    if not loop:
        logger.info("%s: no component integrates with steps shorter than %g s; the ramp "
                    "coupling is the zero-order hold here", system.filename, step_size / n)
        return None
    return FastLoopSpec(tuple(loop), n, hold=(SignalSource.instance_name,))
