"""Running a scenario or a system: the entry point of the command line, tuning, sweeps and
benchmarks.

``simulate(scenario, ...)`` is three steps with plain data between them
(:mod:`quadsim.orchestrator.application.assemble`): :func:`assemble` reads the scenario's (or your)
``.ssd`` and ``.ssv`` files and checks every connection and value against the model
descriptions, :func:`instantiate` makes the slaves (fmpy ``FmuSlave`` of the built FMUs, or
with ``flavour="in-process"`` a ``LocalSlave`` of the same pythonfmu adapter class; the four
flavours: :class:`~quadsim.orchestrator.base.flavour.Flavour`), :func:`execute`
runs the master; then the results file and the plots are written. Results are a structured
array: ``time`` then ``instance.variable``.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import math
import re
import signal
import time as _time
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.base import defaults
from quadsim.orchestrator.base.flavour import Flavour
from quadsim.orchestrator.application.assemble import (Assembly, ScenarioError, assemble, causal_order,
                                           check_space, check_writable, collect_values,
                                           ensure_fmus, execute,
                                           foreign_components, fmu_paths, instantiate,
                                           prepare_fmus, scenario)
from quadsim.orchestrator.cosim.observers import ProgressDisplay, rows_recorded
from quadsim.orchestrator.cosim.recorders import (read_array, read_results, recorder_for,
                                                  results_format, run_metadata, sidecar_path)
from quadsim.orchestrator.cosim.signals import SignalSource
from quadsim.orchestrator.base import interrupts
from quadsim.orchestrator.base.errors import RunInterrupted
from quadsim.orchestrator.application.scenarios import Scenario

__all__ = ["simulate", "collect_values", "run_scenario", "ScenarioError", "SignalSource",
           "scenario", "default_output", "fmu_paths", "ensure_fmus", "foreign_components",
           "prepare_fmus", "assemble", "instantiate", "execute", "Assembly", "causal_order",
           "fast_path", "read_results", "Flavour"]

logger = logging.getLogger(__name__)

#: the default exchange (defined in :mod:`quadsim.orchestrator.base.defaults`)
DEFAULT_ALGORITHM = defaults.ALGORITHM

#: where ``quadsim run`` writes by default (relative to the working directory)
RESULTS_DIR = defaults.RESULTS_DIR


def fast_path(scenario_name: str | None = None, ssd: str | Path | None = None) -> dict:
    """The keyword arguments of the fastest way to run a scenario here:
    ``{"flavour": Flavour.COMPILED}`` when every component of its system has a C twin and a C
    compiler is at hand (studies: sweeps, tuning), else ``{"flavour": Flavour.IN_PROCESS}``."""
    from quadsim.components.catalogue import CATALOGUE
    from quadsim.fmus.native import NATIVE_SRC, NativeBuildError, find_compiler
    from quadsim.orchestrator.ssp import read_ssd
    from quadsim.ssp import SSP_DIR

    sc = scenario(scenario_name)
    system = read_ssd(Path(ssd) if ssd is not None else SSP_DIR / f"{sc.system}.ssd")
    fmus = {c.source.stem for c in system.components.values()}
    try:
        find_compiler()
    except NativeBuildError:
        return {"flavour": Flavour.IN_PROCESS}
    if all(f in CATALOGUE and (NATIVE_SRC / f"{CATALOGUE[f].native}.c").is_file() for f in fmus):
        return {"flavour": Flavour.COMPILED}
    return {"flavour": Flavour.IN_PROCESS}


#: longest variant folder name before it is shortened with a hash of the full name
VARIANT_NAME_MAX = 120
_UNSAFE = re.compile(r"[^A-Za-z0-9._=+-]")


def default_output(name: str, ssd: str | Path | None = None,
                   variant: Sequence[str] | None = None, label: str | None = None) -> Path:
    """Where a run writes when no output is given (runs never overwrite each other).

    ``results/<scenario>/<scenario>.csv`` for the scenario's plain run; with a user's system
    file ``ssd``, ``results/<scenario>_<ssd stem>/``; a variant (``variant``: what differs
    from the plain run, e.g. ``["set_controller.Kp_z=4", "step=0.0005"]``) goes to
    ``results/<base>__<part>__<part>/``, or with ``label`` to ``results/<base>__<label>/``.
    Characters other than letters, digits and ``._=+-`` become ``_``; a name longer than
    :data:`VARIANT_NAME_MAX` ends in a hash of the whole."""
    folder = name if ssd is None else f"{name}_{Path(ssd).stem}"
    tail = label if label else "__".join(variant or ())
    if tail:
        tail = _UNSAFE.sub("_", tail)
        full = f"{folder}__{tail}"
        if len(full) > VARIANT_NAME_MAX:
            digest = hashlib.sha1(full.encode()).hexdigest()[:10]
            full = full[:VARIANT_NAME_MAX - 11] + "_" + digest
        folder = full
    return RESULTS_DIR / folder / f"{name}.csv"


def simulate(scenario_name: str | None = None, *, stop_time: float | None = None,
             step_size: float | None = None, algorithm: str | None = None,
             params: str | Path | None = None, overrides: Mapping[str, Any] | None = None,
             flavour: Flavour | str | None = None, fmu_dir: str | Path | None = None,
             output: str | Path | None = None, plots: str | Path | None = None,
             progress: bool | Callable[[float], None] = False,
             record: Sequence[str] | None = None, record_every: int = 1,
             ssd: str | Path | None = None, observers: Sequence[Any] = (),
             actions: Sequence[tuple[float, str, Any]] | None = None,
             coupling: str | None = None, keep_rows: bool = True,
             in_process: bool = False, native: bool = False,
             compiled: bool = False, fmi_version: str | int | None = None) -> np.ndarray:
    """Run one scenario (or one system) and return its results.

    Parameters
    ----------
    scenario_name : str, optional
        a name of ``quadsim.orchestrator.application.scenarios.SCENARIOS``; None with ``ssd``: run that
        system as it stands; both None: the default scenario ``closed_loop``
    stop_time, step_size : float, optional
        s; defaults: the scenario's (else the system's DefaultExperiment) stop time, the SSD's
        base step (else 1 ms)
    algorithm : {"jacobi", "gauss-seidel"}, optional
        default :data:`quadsim.orchestrator.base.defaults.ALGORITHM`
    params : path, optional
        an extra ``.ssv`` parameter set, applied after the scenario's
    overrides : mapping, optional
        ``"instance.variable" -> value``, applied last
    flavour : Flavour or str, optional
        what runs each component (:class:`~quadsim.orchestrator.base.flavour.Flavour`):
        ``"pythonfmu"`` (default: the FMUs of ``quadsim build``, ``./fmus``, built when
        missing), ``"native"`` (the C twins as FMI 2.0 FMUs, ``./fmus/native``, built when
        missing, through the same master), ``"in-process"`` (the pythonfmu adapter classes in
        this process, no FMI layer) or ``"compiled"`` (the C twins linked into this process, no
        FMI layer: the fastest, bit for bit what ``native`` gives)
    in_process, native, compiled : bool
        the older spellings of ``flavour="in-process"``, ``"native"``, ``"compiled"`` (one at
        most, and not contradicting ``flavour``)
    fmi_version : {2, 3}, optional
        with ``flavour="native"``: 3 runs the C twins as FMI 3.0 FMUs (``./fmus/native3``,
        built when missing); default 2
    fmu_dir : path, optional
        folder holding the FMUs (default: ``./fmus`` for the project's systems, the SSD's
        relative paths for yours)
    output : path, optional
        results file; its extension chooses the format (``.csv`` with a ``.json`` sidecar,
        ``.parquet``, ``.mat``: :mod:`quadsim.orchestrator.cosim.recorders`), written while
        the run goes and renamed into place at the end; on failure or interrupt the rows so
        far go to ``<stem>.incomplete.<ext>`` and an earlier file at ``output`` is untouched
    plots : path, optional
        folder for the scenario's plots
    progress : bool or callable
        True: progress on stderr; a callable gets the fraction done
    record : sequence of str, optional
        columns to record (default: every output, and every scheduled or overridden input of a
        component that nothing drives)
    record_every : int
        keep every n-th macro step
    ssd : path, optional
        run this system file instead of the scenario's (``.ssd`` or ``.ssp``)
    observers : sequence, optional
        further observers of the recorded rows (:mod:`quadsim.orchestrator.cosim.observers`)
    actions : sequence of (t, "instance.variable", value), optional
        values changed during the run, after the scenario's own (faults: ``--at``)
    coupling : {"zoh", "ramp"}, optional
        default ``zoh``: every input held over the macro step; ``ramp``: the components faster
        than the step (motors, battery) sub-stepped on ramped inputs
        (:mod:`quadsim.orchestrator.application.coupling`)
    keep_rows : bool
        True (default): every recorded row is kept in memory and returned; False (needs
        ``output``): the rows go to the file only, so memory stays flat whatever the horizon,
        the plots are drawn from the file read back after the run, and the returned array is
        the last row (read the file for the others: :func:`read_results`)

    Returns
    -------
    numpy structured array, ``time`` then ``instance.variable`` columns (one row with
    ``keep_rows=False``)

    Raises
    ------
    ScenarioError, SspError
        bad scenario, override, SSD/SSV or FMU
    SimulationError
        a component failed mid-run (``.results`` holds the rows up to then: the last one
        with ``keep_rows=False``, the file the others)
    """
    if output is not None and not Path(output).is_dir():
        results_format(output)  # an unknown extension is refused before anything runs
    if not keep_rows and output is None:
        raise ValueError("keep_rows=False needs an output file (the rows would go nowhere)")
    plan = assemble(scenario_name, ssd=ssd, stop_time=stop_time, step_size=step_size,
                    algorithm=algorithm, params=params, overrides=overrides,
                    flavour=flavour, in_process=in_process, native=native,
                    compiled=compiled, fmi_version=fmi_version, fmu_dir=fmu_dir, record=record,
                    record_every=record_every, actions=actions, coupling=coupling,
                    rows_in_memory=keep_rows or plots is not None)  # (plots read the file)
    if output is not None:  # an unwritable or too small output is found now, not after the run
        check_writable(output)
        sidecar = sidecar_path(output)
        if Path(output).suffix.lower() == ".csv" and sidecar.is_dir():  # written beside it
            raise ScenarioError(f"--output {output}: its sidecar {sidecar} (the run's "
                                "metadata) is a folder; move it or choose another --output")
        check_space(output, rows_recorded(plan.n_steps, plan.record_every), len(plan.record),
                    plan.record_every)
    if plots is not None and plan.scenario is not None and plan.scenario.plots:
        if Path(plots).exists() and not Path(plots).is_dir():
            raise ScenarioError(f"--plots {plots} is a file; the plots need a folder")
        check_writable(Path(plots) / ".plots", "--plots")
    label = f"{plan.label} ({plan.flavour})"
    reporter = ProgressDisplay(label, span=plan.stop_time - plan.t0, t0=plan.t0) \
        if progress is True else (progress or None)
    if isinstance(reporter, ProgressDisplay) and reporter.span is None:  # the CLI's display
        reporter.span, reporter.t0 = plan.stop_time - plan.t0, plan.t0
    recorder = None
    if output is not None:
        recorder = recorder_for(output, run_metadata(plan, params=params, overrides=overrides))
    watchers = [*observers, *([recorder] if recorder is not None else [])]
    started = _time.perf_counter()
    try:
        with interrupts.deferred():  # a signal inside an FMU call stops the run at the step's end
            slaves = instantiate(plan)
            results = execute(plan, slaves, observers=watchers, progress=reporter,
                              keep_rows=keep_rows)
    except BaseException as exc:
        if recorder is not None:
            recorder.abort()  # temporaries of a run that never reached finish()
            _report_stopped(recorder)
            if isinstance(exc, RunInterrupted) and recorder.written is not None:
                exc.partial_path = recorder.written
        raise
    wall = _time.perf_counter() - started
    span = plan.stop_time - plan.t0
    logger.info("%s: %.3g s simulated in %.3g s wall (%.1fx real time)", label, span, wall,
                span / wall if wall > 0 else math.inf)
    if recorder is not None:
        logger.info("results written to %s (%d rows)", recorder.written, recorder.rows)
    sc = plan.scenario
    if plots is not None and sc is not None and sc.plots:
        from quadsim.orchestrator.application.plots import figure_title, write_plots
        with _interrupt_names(f"drawing the plots in {plots}"):
            data = results.data if keep_rows or recorder is None else \
                read_array(recorder.written)  # the file, after the run
            write_plots(data, sc.plots, Path(plots), figure_title(sc.name, sc.description),
                        scenario=sc,
                        actions=[(t, f"{i}.{v}", x) for t, i, v, x in plan.actions])
    return results.data


@contextlib.contextmanager
def _interrupt_names(during: str) -> Iterator[None]:
    """A SIGINT/SIGTERM in the body is reported with what was being done (the run itself has
    finished; a file being written is not left half-written: :mod:`quadsim.orchestrator.base.atomic`)."""
    try:
        yield
    except RunInterrupted:
        raise
    except KeyboardInterrupt as exc:  # interrupts.Terminated too
        signum = signal.SIGTERM if isinstance(exc, interrupts.Terminated) else signal.SIGINT
        raise RunInterrupted(interrupts.signal_name(signum), interrupts.exit_status(signum),
                             during=during) from None


def _report_stopped(recorder: Any) -> None:
    """Say what a run that stopped early left on disk."""
    status = recorder.final_status
    if recorder.written is not None and status is not None and status.get("complete"):
        logger.error("every row (%d) is in %s; what failed came after them", recorder.rows,
                     recorder.written)  # (the CSV's sidecar)
        return
    if recorder.written is not None and status is not None:
        logger.error("partial results (%d rows, up to t = %.6g s) written to %s", recorder.rows,
                     status["end_time"] if status["end_time"] is not None else math.nan,
                     recorder.written)
    elif recorder.rows:
        logger.error("no results were written: the %d rows so far went with the file",
                     recorder.rows)
    else:
        logger.error("no results were written (the run stopped before its first row)")
    if recorder.path.exists():
        logger.warning("the earlier result %s is left as it was", recorder.path)


# --------------------------------------------------------------------------------------------
# scenarios with a follow-up procedure
# --------------------------------------------------------------------------------------------
BIAS_CHANNELS = {  # IMU output -> the un-biased model's subtraction parameter (Model_W_MD_Sensors.m)
    "imu.gyro_phi_dot": "imu.Phi_dot_bias", "imu.gyro_theta_dot": "imu.Theta_dot_bias",
    "imu.gyro_psi_dot": "imu.Psi_dot_bias", "imu.accel_x": "imu.X_dot_dot_bias",
    "imu.accel_y": "imu.Y_dot_dot_bias", "imu.accel_z": "imu.Z_dot_dot_bias",
}


def run_scenario(name: str | None = None, *, output: str | Path | None = None,
                 plots: str | Path | None = None, **kwargs: Any) -> dict[str, np.ndarray]:
    """Run a scenario with its follow-up procedure, if it has one; returns
    ``{result name: array}``. The CSV of each result is written next to ``output``.
    ``name`` None with ``ssd=`` in ``kwargs`` runs that system as it stands. ``kwargs`` are
    :func:`simulate`'s (``flavour=``, or one of the older ``in_process=``, ``native=``,
    ``compiled=``)."""
    _one_flavour(kwargs)
    if name is None and kwargs.get("ssd") is not None:
        ssd = Path(kwargs["ssd"])
        return {ssd.stem: simulate(None, output=output, plots=plots, **kwargs)}
    sc = scenario(name)
    if sc.post is None:
        return {sc.name: simulate(sc.name, output=output, plots=plots, **kwargs)}
    if sc.post == "bias_procedure":
        return _bias_procedure(sc, output, plots, **kwargs)
    raise ScenarioError(f"scenario {sc.name}: unknown follow-up {sc.post!r}")


def _one_flavour(kwargs: dict[str, Any]) -> None:
    """Fold the older booleans of ``kwargs`` into ``flavour`` (refusing two at once), so the
    follow-up procedure's runs all get the same one."""
    from quadsim.orchestrator.base.flavour import resolve_flavour

    flags = {k: bool(kwargs.pop(k, False)) for k in ("in_process", "native", "compiled")}
    kwargs["flavour"] = resolve_flavour(kwargs.get("flavour"), **flags)


def _sibling(path: str | Path | None, suffix: str) -> Path | None:
    if path is None:
        return None
    p = Path(path)
    return p.with_name(f"{p.stem}_{suffix}{p.suffix}")


def _bias_procedure(sc: Scenario, output, plots, **kwargs: Any) -> dict[str, np.ndarray]:
    """The Sensors script's two runs (Model_W_MD_Sensors.m): the biased model, then the un-biased model
    with each subtraction term set to the mean of all logged samples of its channel."""
    user = dict(kwargs.pop("overrides", None) or {})
    biased = simulate(sc.name, output=_sibling(output, "biased"),
                      plots=None if plots is None else Path(plots) / "biased",
                      overrides=user, **kwargs)
    if not kwargs.get("keep_rows", True):  # the means need every row: from the file
        biased_rows = read_array(_sibling(output, "biased"))
    else:
        biased_rows = biased
    means = {param: float(np.mean(biased_rows[col])) for col, param in BIAS_CHANNELS.items()}
    for param, value in means.items():
        logger.info("bias estimate %s = %.6f", param, value)
    unbiased_overrides = {**means, "imu.subtract": True, "imu.rotation": 1, **user}
    unbiased = simulate(sc.name, output=_sibling(output, "unbiased"),
                        plots=None if plots is None else Path(plots) / "unbiased",
                        overrides=unbiased_overrides, **kwargs)
    return {f"{sc.name}_biased": biased, f"{sc.name}_unbiased": unbiased}
