"""The orchestrator's defaults, each in one place.

Every command, the API, the sweeps and the ground truth read them from here; an SSD's own
``baseStepSize`` (OSP ``FixedStepAlgorithm`` annotation) and its DefaultExperiment take
precedence over these where a system states them.
"""

from __future__ import annotations

from pathlib import Path

from quadsim.components.catalogue import FMU_DIR as _FMU_DIR
from quadsim.components.catalogue import NATIVE_FMU_DIR as _NATIVE_FMU_DIR
from quadsim.components.parameters import MACRO_STEP

__all__ = ["STEP_SIZE", "ALGORITHM", "ALGORITHMS", "COUPLING", "COUPLINGS", "RAMP_SUBSTEPS",
           "RESULTS_DIR", "FMU_DIR", "NATIVE_FMU_DIR", "NATIVE3_FMU_DIR", "START_TIME", "STOP_TIME", "SWEEP_DIR",
           "MAX_STEPS", "MAX_RECORD_BYTES"]

STEP_SIZE = MACRO_STEP
"""s, the macro step when neither the command line nor the system gives one (1 ms, the thesis's
logging and digital-controller period)."""

ALGORITHMS = ("jacobi", "gauss-seidel")
"""The exchange algorithms of the master (:mod:`quadsim.orchestrator.cosim.algorithms`)."""

ALGORITHM = "gauss-seidel"
"""The default exchange: Gauss-Seidel in the system's causal order. The thesis's dead-reckoned
altitude estimator then integrates the plant's acceleration of the same step, with no exchange
delay: ten times more accurate in the altitude than Jacobi at 1 ms (docs/coupling.md,
"How the co-simulation is coupled")."""

COUPLINGS = ("zoh", "ramp")
"""How inputs behave over a macro step (:mod:`quadsim.orchestrator.application.coupling`): held (``zoh``),
or, for the components faster than the step, ramps inside a sub-stepped fast loop (``ramp``)."""

COUPLING = "zoh"
"""The default coupling: a zero-order hold of every input over the step."""

RAMP_SUBSTEPS = 4
"""Sub-steps of the ``ramp`` coupling's fast loop per macro step (0.25 ms at 1 ms): the
smallest number that keeps the default flight's V_batt and charge within 0.5 % of the ground
truth over 30 s (2 leaves the charge 4.2 % off at 1 s; 8 costs 1.6 times as much and is closer
in V_batt, 0.15 %, and after 5 s, but 0.8 % off in the charge at 1 s, where the controller's
1 ms timing of the spin-up's current burst dominates: docs/coupling.md, "How the
co-simulation is coupled")."""

START_TIME = 0.0
"""s, when a system's DefaultExperiment has no startTime."""

STOP_TIME = 1.0
"""s, when a system run without a scenario has no DefaultExperiment stopTime (the FMI
standard's own default)."""

RESULTS_DIR = Path("results")
"""Where runs write by default, relative to the working directory."""

SWEEP_DIR = Path("sweep_results")
"""Where ``quadsim sweep`` writes by default (one folder per study), relative to the working
directory."""

FMU_DIR = _FMU_DIR
"""Where ``quadsim build`` writes the pythonfmu FMUs, relative to the working directory
(defined with the catalogue of components, :data:`quadsim.components.catalogue.FMU_DIR`)."""

NATIVE_FMU_DIR = _NATIVE_FMU_DIR
"""Where ``quadsim build --native`` writes the native FMUs, relative to the working directory."""

NATIVE3_FMU_DIR = _FMU_DIR / "native3"
"""Where ``quadsim build --native --fmi-version 3`` writes the FMI 3.0 native FMUs, relative to
the working directory."""

MAX_STEPS = 10**9
"""The most macro steps (or ground-truth RK4 steps) a run may have: a billion, 11.6 simulated
days at 1 ms, at least a day of wall time at the fastest measured speed. A longer horizon is
refused before anything runs (``--stop-time 1e12``, ``--step-size 1e-9``)."""

MAX_RECORD_BYTES = 4 * 2**30
"""bytes, the most memory the recorded rows of one run may take (rows x (columns + 1) x 8,
preallocated when the run starts): 4 GiB. The 150 s thesis flight needs 72 MiB at every step;
a run that needs more is refused before it starts, with the ``--record-every`` that fits."""

TRUTH_STEP = 1e-5
"""s, the default RK4 step of the ground truth (``quadsim truth``): the motor rings at
5798 rad/s, h*wn = 0.058."""

TRUTH_WALL_PER_STEP = 1.6e-4
"""s of wall time per RK4 step of the closed loop's ground truth (measured: 1 s simulated at
1e-5 s in 15.8 s, 2 cores)."""
