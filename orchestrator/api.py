"""Running a scenario: the one entry point used by the command line, tuning, sweeps and benchmarks.

``simulate(scenario, ...)`` reads the scenario's ``.ssd`` and ``.ssv`` files, checks every
connection against the FMUs' model descriptions, instantiates one slave per component (an
fmpy ``FmuSlave`` of the built FMU, or with ``in_process=True`` a ``LocalSlave`` of the same
pythonfmu adapter class), applies the parameters in this order (later wins):

1. the system's own parameter binding (``quadcopter_thesis.ssv``: the as-wired thesis set),
2. the scenario's extra parameter sets (e.g. ``quadcopter_si.ssv``),
3. the scenario's overrides,
4. the caller's ``params`` file (``--params``),
5. the caller's ``overrides`` (``--set``),

and runs the :class:`quadsim.orchestrator.master.Master`. Inputs that the thesis models drive from a
signal builder or a From-Workspace block (the motor-loop step, the thrust-stand replay, the
chirp) come from :class:`SignalSource`, an in-process piecewise-constant source connected like a
component. Results are a structured array: ``time`` then ``instance.variable``.
"""

from __future__ import annotations

import bisect
import importlib
import logging
import math
import sys
import time as _time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .errors import SimulationError, SspError
from .scenarios import DEFAULT, SCENARIOS, Scenario
from .sspgen import SSP_DIR
from .system import System, check, read_ssd, read_ssv

__all__ = ["simulate", "collect_values", "run_scenario", "ScenarioError", "SignalSource",
           "scenario", "default_output", "fmu_paths", "ensure_fmus", "foreign_components",
           "prepare_fmus"]

logger = logging.getLogger(__name__)

#: the default exchange: Gauss-Seidel in the system's causal order (sspgen.SystemSpec.order):
#: the thesis's dead-reckoned altitude estimator (spec 3.7) then integrates the plant's
#: acceleration of the same step, with no exchange delay; ten times more accurate in the altitude
#: than Jacobi at 1 ms (README, "How the co-simulation is coupled"; benchmarks/error_study.py).
DEFAULT_ALGORITHM = "gauss-seidel"

#: where ``quadsim run`` writes by default (relative to the working directory)
RESULTS_DIR = Path("results")


class ScenarioError(ValueError):
    """Unknown scenario, or an override that names no instance or variable."""


def scenario(name: str | None) -> Scenario:
    """The scenario called ``name`` (None: the default, ``closed_loop``)."""
    name = name or DEFAULT
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ScenarioError(f"unknown scenario {name!r}; `quadsim scenarios` lists them: "
                            + ", ".join(SCENARIOS)) from None


def default_output(name: str, ssd: str | Path | None = None) -> Path:
    """``results/<scenario>/<scenario>.csv``; with a user's system file ``ssd``,
    ``results/<scenario>_<ssd stem>/<scenario>.csv`` (the thesis flight's results stay)."""
    folder = name if ssd is None else f"{name}_{Path(ssd).stem}"
    return RESULTS_DIR / folder / f"{name}.csv"


# --------------------------------------------------------------------------------------------
# FMUs
# --------------------------------------------------------------------------------------------
def _fmu_dir_default() -> Path:
    from quadsim.fmus.build import FMU_DIR
    return FMU_DIR


def fmu_paths(system: System, fmu_dir: str | Path | None = None) -> dict[str, Path]:
    """Instance -> FMU file: the SSD's relative path, or the same file name in ``fmu_dir``."""
    out = {}
    for name, comp in system.components.items():
        out[name] = Path(fmu_dir) / comp.source.name if fmu_dir is not None else comp.source
    return out


def ensure_fmus(paths: Mapping[str, Path], build_dir: Path | None = None) -> None:
    """Build the project's own FMUs that are missing from ``build_dir`` (default: ``fmus/``),
    so that a first ``quadsim run`` needs no separate ``quadsim build``; any other missing FMU
    file is an error naming the component and the file."""
    from quadsim.fmus.build import FMUS, build_one

    build_dir = Path(build_dir or _fmu_dir_default()).resolve()
    from quadsim.fmus.build import stale_sources

    for path in sorted(set(paths.values())):
        ours = path.stem in FMUS and path.resolve().parent == build_dir
        if not path.is_file():
            if not ours:
                inst = next(i for i, p in paths.items() if p == path)
                raise SspError(f"component {inst}: FMU file {path} not found")
            logger.info("building missing FMU %s", path)
            build_one(path.stem, path.parent)
        elif path.stem in FMUS:
            stale = stale_sources(path)
            if stale and ours:
                logger.info("rebuilding %s: built from other sources (%s)", path,
                            ", ".join(stale[:3]) + (" ..." if len(stale) > 3 else ""))
                build_one(path.stem, path.parent)
            elif stale:
                logger.warning("%s was built from other sources than this checkout (%s): "
                               "rebuild it with `quadsim build --out %s`", path,
                               ", ".join(stale[:3]), path.parent)


def causal_order(system_name: str, system: System) -> list[str] | None:
    """The Gauss-Seidel order of a project system (``quadsim.orchestrator.sspgen.SYSTEMS``: the
    thesis's causal signal flow) for ``system``, when ``system`` has exactly its instances:
    the scenario's own SSD, a user's copy of it with a component swapped, or its ``.ssp``
    archive all run in the same order, hence to the same results. None for any other system
    (the master then sorts its connection graph)."""
    from .sspgen import SYSTEMS

    candidates = [SYSTEMS[system_name]] if system_name in SYSTEMS else []
    candidates += [spec for name, spec in SYSTEMS.items() if name != system_name]
    names = set(system.components)
    for spec in candidates:
        if spec.order and set(spec.instances) == names and set(spec.order) == names:
            return list(spec.order)
    return None


def prepare_fmus(scenario_name: str | None = None, fmu_dir: str | Path | None = None,
                 ssd: str | Path | None = None) -> dict[str, Path]:
    """Build the project FMUs a scenario needs that are missing or stale, now; returns
    instance -> FMU file. A sweep calls it once before its workers start, so that they do not
    each rebuild the same files."""
    sc = scenario(scenario_name)
    system = read_ssd(Path(ssd) if ssd is not None else SSP_DIR / f"{sc.system}.ssd")
    paths = fmu_paths(system, fmu_dir)
    ensure_fmus(paths, Path(fmu_dir) if fmu_dir is not None else None)
    return paths


def _adapter_class(fmu_name: str) -> type:
    from quadsim.components.catalogue import CATALOGUE
    from quadsim.fmus.adapters import adapter_class

    if fmu_name not in CATALOGUE:
        raise SspError(f"no in-process adapter for FMU {fmu_name!r} (in-process runs need the "
                       f"project's own FMUs: {', '.join(CATALOGUE)})")
    return adapter_class(fmu_name)


# --------------------------------------------------------------------------------------------
# scheduled inputs
# --------------------------------------------------------------------------------------------
class SignalSource:
    """An in-process slave whose outputs are piecewise-constant signals (the thesis's
    signal-builder / From-Workspace inputs that are not subsystems).

    ``events`` are ``(t, "instance.input", value)``; the output for that input takes ``value``
    at the first communication point ``>= t`` (to 1e-9 s) and holds it. Before the first event
    it holds ``initial[target]``. Outputs are named ``instance__input``.
    """

    instance_name = "signals"

    def __init__(self, events: Sequence[tuple[float, str, float]],
                 initial: Mapping[str, float]) -> None:
        by_target: dict[str, list[tuple[float, float]]] = {}
        for t, target, value in events:
            by_target.setdefault(target, []).append((float(t), float(value)))
        self.targets = list(by_target)
        self.output_names = [self.output_name(t) for t in self.targets]
        self._times = [[t for t, _ in sorted(v, key=lambda e: e[0])] for v in by_target.values()]
        self._values = [[x for _, x in sorted(v, key=lambda e: e[0])]
                        for v in by_target.values()]
        self._initial = [float(initial.get(t, 0.0)) for t in self.targets]
        self._index = {n: i for i, n in enumerate(self.output_names)}
        self._now = self._initial[:]
        self.t = 0.0

    @staticmethod
    def output_name(target: str) -> str:
        return target.replace(".", "__")

    def _at(self, t: float) -> None:
        for j, times in enumerate(self._times):
            i = bisect.bisect_right(times, t + 1e-9) - 1
            self._now[j] = self._values[j][i] if i >= 0 else self._initial[j]

    def setup_experiment(self, t0: float) -> None:
        self.t = t0

    def enter_initialization_mode(self) -> None:
        pass

    def set_values(self, values: Mapping[str, Any]) -> None:
        pass

    def exit_initialization_mode(self) -> None:
        self._at(self.t)

    def set_inputs(self, names: Sequence[str], values: Sequence[float]) -> None:
        pass

    def get_outputs(self, names: Sequence[str]) -> list[float]:
        index = self._index
        return [self._now[index[n]] for n in names]

    def do_step(self, t: float, h: float) -> None:
        self.t = t + h
        self._at(self.t)

    def terminate(self) -> None:
        pass

    def free(self) -> None:
        pass


# --------------------------------------------------------------------------------------------
# progress
# --------------------------------------------------------------------------------------------
class _Progress:
    """Progress on stderr: an in-place percentage on a terminal, else a line every 10 %."""

    def __init__(self, label: str, sim_span: float) -> None:
        self.label = label
        self.span = sim_span
        self.start = _time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.last_decile = -1

    def __call__(self, fraction: float) -> None:
        elapsed = _time.perf_counter() - self.start
        rtf = fraction * self.span / elapsed if elapsed > 0 else float("inf")
        text = (f"{self.label}: {100 * fraction:5.1f} %  t = {fraction * self.span:7.2f} s  "
                f"{rtf:6.1f}x real time")
        if self.tty:
            sys.stderr.write("\r" + text + ("\n" if fraction >= 1.0 else ""))
            sys.stderr.flush()
        else:
            decile = int(fraction * 10 + 1e-9)
            if decile != self.last_decile:
                self.last_decile = decile
                sys.stderr.write(text + "\n")


# --------------------------------------------------------------------------------------------
# the run
# --------------------------------------------------------------------------------------------
def _check_override_keys(values: Mapping[str, Any], known: Mapping[str, set[str]],
                         where: str) -> None:
    for key in values:
        inst, _, var = key.partition(".")
        if inst not in known or not var:
            raise ScenarioError(f"{where}: {key!r} names no instance of the system (instances: "
                                f"{', '.join(known)})")
        if var not in known[inst]:
            raise ScenarioError(f"{where}: {key!r}: instance {inst!r} has no variable {var!r}")


def foreign_components(descriptions: Mapping[str, Any]) -> set[str]:
    """Components whose FMU is not one of the project's (``modelName`` not in
    :data:`quadsim.fmus.build.FMUS`): a user's replacement."""
    from quadsim.fmus.build import FMUS

    return {inst for inst, md in descriptions.items() if md.modelName not in FMUS}


def _drop_foreign_set_values(values: Mapping[str, Any], descriptions: Mapping[str, Any],
                             explicit: set[str], paths: Mapping[str, Path]) -> dict[str, Any]:
    """``values`` without the parameter-set values meant for a project FMU that a swapped-in
    FMU does not have.

    A component whose FMU is not one of the project's (its ``modelName`` is not a name of
    :data:`quadsim.fmus.build.FMUS`) is a user's replacement: the thesis parameter set still binds
    ``battery.Q`` and the like to it. Those values (from the SSD's bindings, the scenario and
    ``params``) are skipped with one warning per component naming them; an explicit override
    (``--set``) of a variable the FMU lacks stays an error, as does any unknown name on the
    project's own FMUs."""
    out = dict(values)
    for inst in sorted(foreign_components(descriptions)):
        md = descriptions[inst]
        have = {v.name for v in md.modelVariables}
        foreign = sorted(k for k in values if k.partition(".")[0] == inst and k not in explicit
                         and k.partition(".")[2] not in have)
        for key in foreign:
            del out[key]
        if foreign:
            logger.warning("%s (%s, model %s): %d parameter-set value(s) for variables it does "
                           "not have were skipped: %s", inst, paths[inst].name, md.modelName,
                           len(foreign), ", ".join(k.partition(".")[2] for k in foreign))
    return out


def collect_values(sc: Scenario, params: str | Path | None = None,
                   overrides: Mapping[str, Any] | None = None,
                   ssd: str | Path | None = None) -> tuple[System, dict[str, Any]]:
    """The scenario's system and its parameter/start values, in the order of the module
    docstring (later wins): SSD binding, scenario sets, scenario overrides, ``params``,
    ``overrides``. Shared by :func:`simulate` and :mod:`quadsim.orchestrator.truth`.

    Returns
    -------
    system : System
        the parsed ``.ssd`` (``ssd``, else the scenario's ``ssp/<system>.ssd``)
    values : dict
        ``"instance.variable" -> value``
    """
    ssd_path = Path(ssd) if ssd is not None else SSP_DIR / f"{sc.system}.ssd"
    system = read_ssd(ssd_path)
    values: dict[str, Any] = dict(system.parameters)
    for name in sc.parameter_sets:
        values.update(read_ssv(SSP_DIR / name))
    values.update(sc.overrides)
    if params is not None:
        values.update(read_ssv(params))
    values.update(overrides or {})
    return system, values


def simulate(scenario_name: str | None = None, *, stop_time: float | None = None,
             step_size: float | None = None, algorithm: str = DEFAULT_ALGORITHM,
             params: str | Path | None = None, overrides: Mapping[str, Any] | None = None,
             in_process: bool = False, fmu_dir: str | Path | None = None,
             output: str | Path | None = None, plots: str | Path | None = None,
             progress: bool | Callable[[float], None] = False,
             record: Sequence[str] | None = None, record_every: int = 1,
             ssd: str | Path | None = None) -> np.ndarray:
    """Run one scenario and return its results.

    Parameters
    ----------
    scenario_name : str, optional
        a name of ``quadsim.orchestrator.scenarios.SCENARIOS`` (default ``closed_loop``)
    stop_time, step_size : float, optional
        s; defaults: the scenario's stop time, the SSD's base step (1 ms)
    algorithm : {"jacobi", "gauss-seidel"}
    params : path, optional
        an extra ``.ssv`` parameter set, applied after the scenario's
    overrides : mapping, optional
        ``"instance.variable" -> value``, applied last
    in_process : bool
        run the adapter classes in this process instead of the FMUs (the fast path)
    fmu_dir : path, optional
        folder holding the FMUs (default: the SSD's relative paths, i.e. ``fmus/``)
    output : path, optional
        CSV file to write; on failure ``<stem>.incomplete.csv`` is written instead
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
        run this system file instead of the scenario's (a user's own SSD with swapped FMUs)

    Returns
    -------
    numpy structured array, ``time`` then ``instance.variable`` columns

    Raises
    ------
    ScenarioError, SspError
        bad scenario, override, SSD/SSV or FMU
    SimulationError
        a component failed mid-run (``.results`` holds the rows up to then)
    """
    from .master import Master
    from .slaves import FmuSlave, LocalSlave, read_description

    sc = scenario(scenario_name)
    ssd_path = Path(ssd) if ssd is not None else SSP_DIR / f"{sc.system}.ssd"
    system, values = collect_values(sc, params, overrides, ssd_path)
    h = float(step_size or system.step_size or 1e-3)
    t_stop = float(stop_time if stop_time is not None else sc.stop_time)

    paths = fmu_paths(system, fmu_dir)
    if not in_process:
        ensure_fmus(paths, Path(fmu_dir) if fmu_dir is not None else None)
        # every connection checked against the model descriptions before any FMU is loaded
        descriptions = {name: read_description(paths[name], name) for name in system.components}
        check(system, descriptions, check_files=False, foreign=foreign_components(descriptions))
        values = _drop_foreign_set_values(values, descriptions, set(overrides or {}), paths)
    slaves: list[Any] = []
    try:
        for name, comp in system.components.items():
            if in_process:
                slaves.append(LocalSlave(_adapter_class(comp.source.stem), name))
            else:
                slaves.append(FmuSlave(paths[name], name))
        known = {s.instance_name: set(s._vars) for s in slaves}
        _check_override_keys(values, known, f"{ssd_path.name} (scenario {sc.name})")

        connections = [(c.start_element, c.start_connector, c.end_element, c.end_connector)
                       for c in system.connections]
        driven = {f"{c.end_element}.{c.end_connector}" for c in system.connections}
        events = sc.events() if sc.events is not None else []
        scheduled: list[str] = []
        if events:
            _check_override_keys({e[1]: None for e in events}, known, f"scenario {sc.name} events")
            source = SignalSource(events, {k: float(v) for k, v in values.items()
                                           if isinstance(v, (int, float))})
            for target in source.targets:
                if target in driven:
                    raise ScenarioError(f"scenario {sc.name}: input {target} is scheduled but "
                                        f"also connected in {ssd_path.name}")
                inst, _, var = target.partition(".")
                connections.append((source.instance_name, source.output_name(target), inst, var))
            scheduled = source.targets
            slaves.append(source)
        if record is None:
            record = [f"{s.instance_name}.{v}" for s in slaves if s.instance_name != "signals"
                      for v in s.output_names]
            unconnected = _unconnected_inputs(slaves, driven)
            extra = set(scheduled) | {k for k in values if k in unconnected}
            record += [k for k in sorted(extra) if k not in record]
        decimation = system.decimation(h)
        label = f"{sc.name} ({'in-process' if in_process else 'FMI'})"
        reporter = _Progress(label, t_stop) if progress is True else (progress or None)
        causal = causal_order(sc.system, system)
        order = None
        if causal:
            # the scheduled-input source first, then the causal order
            order = ["signals"] if any(s.instance_name == "signals" for s in slaves) else []
            order += causal
        master = Master(slaves, connections, h, algorithm=algorithm, decimation=decimation,
                        order=order,
                        start_values={k: v for k, v in values.items()}, record=record,
                        record_every=record_every, progress=reporter)
    except BaseException:
        for s in slaves:
            for method in ("terminate", "free"):
                try:
                    getattr(s, method)()
                except Exception:  # not yet initialised: nothing to release beyond free
                    pass
        raise
    started = _time.perf_counter()
    try:
        results = master.run(t_stop)
    except SimulationError as exc:
        if output is not None and exc.results is not None:
            path = exc.results.write_incomplete(output, str(exc))
            logger.error("partial results up to t = %.6g s written to %s",
                         exc.results.last_time if len(exc.results) else 0.0, path)
        raise
    wall = _time.perf_counter() - started
    logger.info("%s: %.3g s simulated in %.3g s wall (%.1fx real time)", label, t_stop, wall,
                t_stop / wall if wall > 0 else math.inf)
    if output is not None:
        path = results.write_csv(output)
        logger.info("results written to %s", path)
    if plots is not None and sc.plots:
        from .plots import write_plots
        write_plots(results.data, sc.plots, Path(plots), sc.description.split(":")[0])
    return results.data


def _unconnected_inputs(slaves: Sequence[Any], driven: set[str]) -> set[str]:
    out = set()
    for s in slaves:
        md = getattr(s, "model_description", None)
        if md is not None:
            names = [v.name for v in md.modelVariables if v.causality == "input"]
        else:
            slave = getattr(s, "slave", None)
            names = [v.name for v in getattr(slave, "vars", {}).values()
                     if getattr(v.causality, "name", v.causality) == "input"] if slave else []
        out |= {f"{s.instance_name}.{n}" for n in names} - driven
    return out


# --------------------------------------------------------------------------------------------
# scenarios with a follow-up procedure
# --------------------------------------------------------------------------------------------
BIAS_CHANNELS = {  # IMU output -> the un-biased model's subtraction parameter (spec 4.5)
    "imu.gyro_phi_dot": "imu.Phi_dot_bias", "imu.gyro_theta_dot": "imu.Theta_dot_bias",
    "imu.gyro_psi_dot": "imu.Psi_dot_bias", "imu.accel_x": "imu.X_dot_dot_bias",
    "imu.accel_y": "imu.Y_dot_dot_bias", "imu.accel_z": "imu.Z_dot_dot_bias",
}


def run_scenario(name: str | None = None, *, output: str | Path | None = None,
                 plots: str | Path | None = None, **kwargs: Any) -> dict[str, np.ndarray]:
    """Run a scenario with its follow-up procedure, if it has one; returns
    ``{result name: array}``. The CSV of each result is written next to ``output``."""
    sc = scenario(name)
    if sc.post is None:
        return {sc.name: simulate(sc.name, output=output, plots=plots, **kwargs)}
    if sc.post == "bias_procedure":
        return _bias_procedure(sc, output, plots, **kwargs)
    raise ScenarioError(f"scenario {sc.name}: unknown follow-up {sc.post!r}")


def _sibling(path: str | Path | None, suffix: str) -> Path | None:
    if path is None:
        return None
    p = Path(path)
    return p.with_name(f"{p.stem}_{suffix}{p.suffix}")


def _bias_procedure(sc: Scenario, output, plots, **kwargs: Any) -> dict[str, np.ndarray]:
    """The Sensors script's two runs (spec 4.5): the biased model, then the un-biased model
    with each subtraction term set to the mean of all logged samples of its channel."""
    user = dict(kwargs.pop("overrides", None) or {})
    biased = simulate(sc.name, output=_sibling(output, "biased"),
                      plots=None if plots is None else Path(plots) / "biased",
                      overrides=user, **kwargs)
    means = {param: float(np.mean(biased[col])) for col, param in BIAS_CHANNELS.items()}
    for param, value in means.items():
        logger.info("bias estimate %s = %.6f", param, value)
    unbiased_overrides = {**means, "imu.subtract": True, "imu.rotation": 1, **user}
    unbiased = simulate(sc.name, output=_sibling(output, "unbiased"),
                        plots=None if plots is None else Path(plots) / "unbiased",
                        overrides=unbiased_overrides, **kwargs)
    return {f"{sc.name}_biased": biased, f"{sc.name}_unbiased": unbiased}
