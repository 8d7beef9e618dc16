"""``quadsim.orchestrator.batch``: the public name of
:mod:`quadsim.orchestrator.application.batch` (:class:`Fleet`, :func:`run_batch`)."""

from quadsim.orchestrator.application.batch import *  # noqa: F401,F403
from quadsim.orchestrator.application.batch import __all__  # noqa: F401
