"""A run in three steps with plain data between them: assemble -> instantiate -> execute.

:func:`assemble` reads the system and the parameter sets, checks every connection, value and
name against the model descriptions (no FMU is loaded), and returns an :class:`Assembly`: the
connections, the values, the step, the horizon, the exchange order and what to record. It is
named steps, each returning one part of the plan: :func:`read_values` (the system and its
values in precedence order), :func:`plan_timing` (step, horizon, algorithm, coupling),
:func:`load_models` (what runs each component: the adapters, or the FMUs, built if missing,
and their descriptions, the connections checked against them), :func:`check_values` (the value
names and units), :func:`wire` (the connections and the scheduled inputs),
:func:`plan_recording` (the columns, the memory check), :func:`plan_actions` (the changes during
the run) and :func:`exchange_order`.
:func:`instantiate` makes one slave per component (fmpy ``FmuSlave`` of the FMU file, or the
in-process ``LocalSlave`` of the same adapter class) plus the signal source of the scheduled
inputs. :func:`execute` runs the master. :func:`quadsim.orchestrator.application.api.simulate` is the three
in a row, plus the results file and the plots.

Values apply in this order (later wins): the system's own parameter bindings, the scenario's
extra parameter sets, the scenario's overrides, the caller's ``params`` file (``--params``), the
caller's ``overrides`` (``--set``). A system run without a scenario (``quadsim run --ssd FILE``)
takes only its own bindings and the caller's values, its DefaultExperiment (start, stop) and its
step (``--step-size``, else the OSP ``baseStepSize`` annotation, else
:data:`quadsim.orchestrator.base.defaults.STEP_SIZE`).
"""

from __future__ import annotations

import functools
import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from quadsim.orchestrator.base import defaults
from quadsim.orchestrator.application.coupling import fast_loop
from quadsim.orchestrator.cosim.algorithms import FastLoopSpec
from quadsim.orchestrator.cosim.signals import SignalSource
from quadsim.orchestrator.base.errors import SspError
from quadsim.orchestrator.application.scenarios import DEFAULT, SCENARIOS, Scenario
from quadsim.orchestrator.ssp import System, Variable, check, read_ssd
from quadsim.orchestrator.ssp.read import read_ssv_units
from quadsim.orchestrator.ssp.units import check_types, convert_units
from quadsim.ssp import SSP_DIR
from quadsim.orchestrator.base.errors import ScenarioError
from quadsim.orchestrator.base.flavour import Flavour, resolve_flavour

__all__ = ["Assembly", "ScenarioError", "assemble", "instantiate", "execute", "scenario",
           "collect_values", "fmu_paths", "ensure_fmus", "foreign_components", "causal_order",
           "prepare_fmus", "adapter_variables", "check_keys", "Flavour", "Timing", "Models",
           "Wiring", "read_values", "plan_timing", "load_models", "check_values", "wire",
           "plan_recording", "plan_actions", "exchange_order"]

logger = logging.getLogger("quadsim.orchestrator.application.api")


def scenario(name: str | None) -> Scenario:
    """The scenario called ``name`` (None: the default, ``closed_loop``)."""
    name = name or DEFAULT
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ScenarioError(f"unknown scenario {name!r}; `quadsim scenarios` lists them: "
                            + ", ".join(SCENARIOS)) from None


@dataclass
class Assembly:
    """Everything a run needs, checked, before any FMU is loaded.

    Attributes
    ----------
    label : str
        how messages and the progress display name the run (scenario name, or the system's)
    scenario : Scenario or None
        None for a system run as it stands
    system : System
        the parsed system file
    values : dict
        ``"instance.variable" -> value`` applied in initialisation mode
    connections : list of tuple
        ``(src_instance, src_variable, dst_instance, dst_variable)``, the signal source's too
    events : list of tuple
        ``(t, "instance.input", value)`` scheduled inputs
    t0, stop_time, step_size : float
        s
    algorithm : str
        ``jacobi`` or ``gauss-seidel``
    order : list of str or None
        the Gauss-Seidel order (None: the master sorts the connection graph)
    decimation : dict
        instance -> integer factor of the macro step
    record : list of str
        the recorded ``"instance.variable"`` columns
    record_every : int
        keep every n-th macro step
    flavour : Flavour
        what runs each component: ``pythonfmu`` (the FMUs of ``quadsim build``), ``native``
        (the C twins' FMUs of ``quadsim build --native``), ``in-process`` (the pythonfmu
        adapters in this process) or ``compiled`` (the C twins linked in, no FMI)
    fmus : dict
        instance -> FMU file (pythonfmu, native); adapters : instance -> catalogue name
        (in-process, compiled)
    variables : dict
        instance -> {variable name: :class:`~quadsim.orchestrator.ssp.Variable`}
    actions : list of tuple
        ``(t, instance, variable, value)`` set during the run (the scenario's and ``--at``)
    models : dict
        instance -> ``{"file", "model", "guid", "descriptions"}`` from its model
        description (the results files' metadata)
    coupling : str
        ``zoh`` or ``ramp`` (:mod:`quadsim.orchestrator.application.coupling`); fast_loop : its fast loop
        (None: every input held over the step)
    fmi_version : str
        ``2.0`` or ``3.0``: the FMI version of the project's native FMUs a ``native`` run takes
        (``./fmus/native`` or ``./fmus/native3``); a system's own FMU files are run as their
        model descriptions say (FMI 2.0 and 3.0 mixed)
    """

    label: str
    scenario: Scenario | None
    system: System
    values: dict[str, Any]
    connections: list[tuple[str, str, str, str]]
    events: list[tuple[float, str, float]]
    t0: float
    stop_time: float
    step_size: float
    algorithm: str
    order: list[str] | None
    decimation: dict[str, int]
    record: list[str]
    record_every: int
    flavour: Flavour = Flavour.PYTHONFMU
    fmus: dict[str, Path] = field(default_factory=dict)
    adapters: dict[str, str] = field(default_factory=dict)
    variables: dict[str, dict[str, Variable]] = field(default_factory=dict)
    actions: list[tuple[float, str, str, Any]] = field(default_factory=list)
    models: dict[str, dict[str, Any]] = field(default_factory=dict)
    coupling: str = defaults.COUPLING
    fast_loop: FastLoopSpec | None = None
    fmi_version: str = "2.0"

    @property
    def in_process(self) -> bool:
        """The older spelling of ``flavour is Flavour.IN_PROCESS``."""
        return self.flavour is Flavour.IN_PROCESS

    @property
    def n_steps(self) -> int:
        """Macro steps of the run."""
        return int(round((self.stop_time - self.t0) / self.step_size))


# --------------------------------------------------------------------------------------------
# FMUs and model descriptions
# --------------------------------------------------------------------------------------------
def _is_project_system(ssd: Path) -> bool:
    try:
        return Path(ssd).resolve().parent == SSP_DIR.resolve()
    except OSError:
        return False


def fmu_paths(system: System, fmu_dir: str | Path | None = None) -> dict[str, Path]:
    """Instance -> FMU file: the same file name in ``fmu_dir`` when given; for the project's own
    system files (installed with the package), ``./fmus/<name>.fmu``; otherwise the SSD's
    relative path."""
    if fmu_dir is None and _is_project_system(system.path):
        fmu_dir = Path.cwd() / defaults.FMU_DIR
    out = {}
    for name, comp in system.components.items():
        out[name] = Path(fmu_dir) / comp.source.name if fmu_dir is not None else comp.source
    return out


def _project_fmus(paths: Mapping[str, Path], build_dir: Path) -> list[tuple[Path, bool]]:
    """Each FMU file once, with whether it is one of the project's in ``build_dir`` (which a
    run builds when missing); a missing file that is not is an error naming the component."""
    from quadsim.components.catalogue import CATALOGUE

    out = []
    for path in sorted(set(paths.values())):
        ours = path.stem in CATALOGUE and path.resolve().parent == build_dir
        if not path.is_file() and not ours:
            inst = next(i for i, p in paths.items() if p == path)
            raise SspError(f"component {inst}: FMU file {path} not found")
        out.append((path, ours))
    return out


def ensure_fmus(paths: Mapping[str, Path], build_dir: Path | None = None) -> None:
    """Build the project's own FMUs that are missing from ``build_dir`` (default: ``./fmus``)
    or built from other sources, so that a first ``quadsim run`` needs no separate
    ``quadsim build``; any other missing FMU file is an error naming the component and file."""
    from quadsim.components.catalogue import CATALOGUE
    from quadsim.fmus.build import build_one, stale_sources

    build_dir = Path(build_dir or Path.cwd() / defaults.FMU_DIR).resolve()
    for path, ours in _project_fmus(paths, build_dir):
        if not path.is_file():
            logger.info("building missing FMU %s", path)
            build_one(path.stem, path.parent)
        elif path.stem in CATALOGUE and _is_pythonfmu(path):
            stale = stale_sources(path)
            if stale and ours:
                logger.info("rebuilding %s: built from other sources (%s)", path,
                            ", ".join(stale[:3]) + (" ..." if len(stale) > 3 else ""))
                build_one(path.stem, path.parent)
            elif stale:
                logger.warning("%s was built from other sources than this version (%s): "
                               "rebuild it with `quadsim build --out %s`", path,
                               ", ".join(stale[:3]), path.parent)


def ensure_native_fmus(paths: Mapping[str, Path], build_dir: Path | None = None,
                       fmi_version: str = "2.0") -> None:
    """Build the project's native FMUs that are missing from ``build_dir`` (default
    ``./fmus/native``, for ``fmi_version`` 3.0 ``./fmus/native3``) or whose C sources differ
    from this version's. A missing FMU is built for ``fmi_version``; a stale one again for the
    FMI version it has (an FMI 3.0 FMU placed among FMI 2.0 ones stays FMI 3.0)."""
    default = defaults.NATIVE3_FMU_DIR if fmi_version == "3.0" else defaults.NATIVE_FMU_DIR
    build_dir = Path(build_dir or Path.cwd() / default).resolve()
    missing: dict[str, list[str]] = {"2.0": [], "3.0": []}
    for path, ours in _project_fmus(paths, build_dir):
        if not path.is_file():
            missing[fmi_version].append(path.stem)
        elif ours:
            version, stale = _native_state(path)
            if stale:
                missing[version].append(path.stem)
    if missing["2.0"]:
        from quadsim.fmus import native

        logger.info("building native FMU(s) %s into %s", ", ".join(missing["2.0"]), build_dir)
        native.build_native(build_dir, missing["2.0"])
    if missing["3.0"]:
        from quadsim.fmus import native3

        logger.info("building FMI 3.0 native FMU(s) %s into %s", ", ".join(missing["3.0"]),
                    build_dir)
        native3.build_native3(build_dir, missing["3.0"])


def ensure_native3_fmus(paths: Mapping[str, Path], build_dir: Path | None = None) -> None:
    """:func:`ensure_native_fmus` for the FMI 3.0 native FMUs (default ``./fmus/native3``)."""
    ensure_native_fmus(paths, build_dir, "3.0")


def _native_state(path: Path) -> tuple[str, bool]:
    """The FMI version of a project's native FMU (its packed wrapper: the FMI 3.0 one, else
    FMI 2.0) and whether its packed C sources differ from this version's."""
    import zipfile

    from quadsim.fmus import native, native3

    try:
        with zipfile.ZipFile(path) as z:
            packed = {n.split("/", 1)[1]: z.read(n) for n in z.namelist()
                      if n.startswith("sources/") and n.count("/") == 1}
    except (OSError, zipfile.BadZipFile):
        packed = {}
    version = "3.0" if "fmi3_wrapper.c" in packed else "2.0"
    files = native3.source_files3(path.stem) if version == "3.0" \
        else native.source_files(path.stem)
    return version, any(packed.get(f.name) != f.read_bytes() for f in files)


def _is_pythonfmu(path: Path) -> bool:
    import zipfile

    from quadsim.orchestrator.base.errors import ArchiveError
    from quadsim.orchestrator.ssp.extraction import check_archive

    try:
        check_archive(path)  # a broken FMU is reported when its description is read
    except ArchiveError:
        return False
    try:
        with zipfile.ZipFile(path) as z:
            return "resources/slavemodule.txt" in z.namelist()
    except (OSError, zipfile.BadZipFile):
        return False


@functools.lru_cache(maxsize=None)
def adapter_variables(fmu: str) -> dict[str, Variable]:
    """The variables of catalogue entry ``fmu``'s adapter (its model description, in process,
    read once: :func:`quadsim.fmus.adapters.scalar_variables`)."""
    from quadsim.fmus.adapters import scalar_variables

    return {v.name: Variable(v.name, v.causality, v.type, v.unit, v.variability)
            for v in scalar_variables(fmu)}


@functools.lru_cache(maxsize=None)
def adapter_model(fmu: str) -> dict[str, Any]:
    """Model name, GUID and variable descriptions of catalogue entry ``fmu``'s adapter."""
    from quadsim.fmus.adapters import model_identity, scalar_variables

    model, guid = model_identity(fmu)
    return {"file": f"{fmu}.fmu", "model": model, "guid": guid,
            "descriptions": {v.name: v.description for v in scalar_variables(fmu)}}


def description_model(path: Path, md: Any) -> dict[str, Any]:
    """Model name, GUID (FMI 3.0: instantiation token), FMI version and variable
    descriptions of an fmpy model description."""
    return {"file": Path(path).name, "model": getattr(md, "modelName", None),
            "guid": getattr(md, "guid", None),
            "fmi_version": str(getattr(md, "fmiVersion", None) or "2.0"),
            "descriptions": {v.name: v.description or "" for v in md.modelVariables}}


def foreign_components(descriptions: Mapping[str, Any]) -> set[str]:
    """Components whose FMU is not one of the project's (``modelName`` not in the catalogue):
    a user's replacement."""
    from quadsim.components.catalogue import CATALOGUE

    return {inst for inst, md in descriptions.items()
            if getattr(md, "modelName", None) not in CATALOGUE}


def causal_order(system_name: str | None, system: System) -> list[str] | None:
    """The Gauss-Seidel order of a project system (the thesis's causal signal flow) for
    ``system``, when ``system`` has exactly its instances: the scenario's own SSD, a user's copy
    of it with a component swapped, or its ``.ssp`` archive all run in the same order, hence to
    the same results (and the learning systems of
    :data:`~.systems.LEARNING_SYSTEMS`). None for any other system (the master then sorts its
    connections)."""
    from quadsim.orchestrator.application.systems import LEARNING_SYSTEMS, SYSTEMS

    candidates = [SYSTEMS[system_name]] if system_name in SYSTEMS else []
    candidates += [spec for name, spec in SYSTEMS.items() if name != system_name]
    candidates += list(LEARNING_SYSTEMS.values())
    names = set(system.components)
    for spec in candidates:
        if spec.order and set(spec.instances) == names and set(spec.order) == names:
            return list(spec.order)
    return None


def prepare_fmus(scenario_name: str | None = None, fmu_dir: str | Path | None = None,
                 ssd: str | Path | None = None) -> dict[str, Path]:
    """Build the project FMUs a scenario needs that are missing or stale, now; returns
    instance -> FMU file. A sweep calls it once before its workers start."""
    sc = scenario(scenario_name)
    system = read_ssd(Path(ssd) if ssd is not None else SSP_DIR / f"{sc.system}.ssd")
    paths = fmu_paths(system, fmu_dir)
    ensure_fmus(paths, Path(fmu_dir) if fmu_dir is not None else None)
    return paths


# --------------------------------------------------------------------------------------------
# values
# --------------------------------------------------------------------------------------------
def collect_values(sc: Scenario | None, params: str | Path | None = None,
                   overrides: Mapping[str, Any] | None = None,
                   ssd: str | Path | None = None, *,
                   units: dict[str, tuple[str, str]] | None = None,
                   origins: dict[str, str] | None = None
                   ) -> tuple[System, dict[str, Any]]:
    """The system and its parameter/start values, in the order of the module docstring
    (later wins). ``sc`` None: the system ``ssd`` as it stands (its bindings, then ``params``,
    then ``overrides``). Shared by :func:`assemble` and the ground truth.

    ``units``, when given, receives ``"instance.variable" -> (unit, file)`` for the values
    (as they stand after precedence) that a parameter set wrote with a unit; pass it to
    :func:`quadsim.orchestrator.ssp.units.convert_units` once the variables are known.
    ``origins``, when given, receives ``"instance.variable" -> the file (or option) that wrote
    the value``, for the messages of :func:`quadsim.orchestrator.ssp.units.check_types`."""
    if sc is None and ssd is None:
        raise ScenarioError("a run needs a scenario or a system file (--ssd)")
    ssd_path = Path(ssd) if ssd is not None else SSP_DIR / f"{sc.system}.ssd"
    system = read_ssd(ssd_path)
    values: dict[str, Any] = dict(system.parameters)
    found: dict[str, tuple[str, str]] = dict(system.parameter_units)
    wrote = {key: system.parameter_units.get(key, ("", system.filename))[1] for key in values}

    def apply(path: Path) -> None:
        for key, (value, unit) in read_ssv_units(path).items():
            values[key] = value
            wrote[key] = Path(path).name
            if unit is not None:
                found[key] = (unit, Path(path).name)
            else:
                found.pop(key, None)

    def plain(items: Mapping[str, Any], label: str) -> None:  # values without a unit
        values.update(items)
        for key in items:
            found.pop(key, None)
            wrote[key] = label

    if sc is not None:
        for name in sc.parameter_sets:
            apply(SSP_DIR / name)
        plain(sc.overrides, f"scenario {sc.name}")
    if params is not None:
        apply(Path(params))
    plain(overrides or {}, "--set")
    if units is not None:
        units.update(found)
    if origins is not None:
        origins.update(wrote)
    return system, values


def check_keys(values: Mapping[str, Any], variables: Mapping[str, Mapping[str, Variable]],
               where: str, settable: bool = True) -> None:
    """Every key of ``values`` an ``"instance.variable"`` of ``variables`` (and, with
    ``settable``, a parameter or an input); else a :class:`ScenarioError` naming the key (and,
    for one that cannot be set, the variables that can)."""
    for key in values:
        inst, _, var = key.partition(".")
        if inst not in variables or not var:
            raise ScenarioError(f"{where}: {key!r} names no instance of the system (instances: "
                                f"{', '.join(variables)})")
        v = variables[inst].get(var)
        if v is None:
            raise ScenarioError(f"{where}: {key!r}: instance {inst!r} has no variable {var!r}")
        if settable and v.causality not in ("parameter", "input"):
            can = sorted(n for n, x in variables[inst].items()
                         if x.causality in ("parameter", "input"))
            raise ScenarioError(f"{where}: {key!r} is {'an' if v.causality[0] in 'aeiou' else 'a'}"
                                f" {v.causality} of {inst}, it cannot be set; settable: "
                                f"{', '.join(can)}")


_check_keys = check_keys  # the former private name (batch imports it)


def _check_actions(actions: Sequence[tuple[float, str, Any]],
                   variables: Mapping[str, Mapping[str, Variable]], driven: set[str],
                   t0: float, t_stop: float, where: str) -> list[tuple[float, str, str, Any]]:
    """``(t, "instance.variable", value)`` -> ``(t, instance, variable, value)``, each a
    tunable parameter or an input no connection drives, at a time of the run."""
    out = []
    for t, key, value in actions:
        check_keys({key: None}, variables, f"{where}: --at {t:g}:{key}")
        inst, _, var = key.partition(".")
        v = variables[inst][var]
        if v.causality == "parameter" and v.variability != "tunable":
            raise ScenarioError(f"{where}: --at {t:g}:{key}: {var} is a fixed parameter of "
                                f"{inst}; only tunable parameters and inputs change mid-run")
        if key in driven:
            raise ScenarioError(f"{where}: --at {t:g}:{key}: the input is driven by a "
                                "connection (set the source, or disconnect it)")
        t = float(t)
        if not (math.isfinite(t) and t0 <= t <= t_stop):
            raise ScenarioError(f"{where}: --at {t!r}:{key}: the time is outside the run "
                                f"({t0:g} .. {t_stop:g} s)")
        out.append((t, inst, var, value))
    return sorted(out, key=lambda a: a[0])


def _drop_foreign_set_values(values: Mapping[str, Any], descriptions: Mapping[str, Any],
                             explicit: set[str], paths: Mapping[str, Path]) -> dict[str, Any]:
    """``values`` without the parameter-set values meant for a project FMU that a swapped-in
    FMU does not have (one warning per component naming them); an explicit override
    (``--set``) of a variable the FMU lacks stays an error."""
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


def _positive_finite(value: float, what: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ScenarioError(f"{what} must be a positive number of seconds, got {value!r}")
    return value


def _size(n: float) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} bytes"


def check_horizon(t0: float, stop_time: float, step: float, *, columns: int,
                  record_every: int = 1, stop_option: str = "--stop-time",
                  step_option: str = "--step-size", steps_name: str = "macro steps",
                  record_step: float | None = None, in_memory: bool = True) -> int:
    """Check a run's horizon before anything runs; returns its number of steps.

    Parameters
    ----------
    t0, stop_time, step : float
        start, stop, s; the step, s (> 0, checked by the caller)
    columns : int
        recorded columns besides ``time``
    record_every : int
        a row every this many steps (and at t0 and the stop time)
    stop_option, step_option, steps_name : str
        how messages name the options and the steps (``--stop-time``, ``--step-size``)
    record_step : float, optional
        s, the recording period when it is not ``record_every`` steps (the ground truth)
    in_memory : bool
        the rows will be held in memory (during the run, or read back for plots); False: they
        go to a file only, and the memory limit does not apply (:func:`check_space` checks
        the disk)

    Raises
    ------
    ScenarioError
        a stop time that is not finite or before the start time, not a whole number of
        steps, more than :data:`quadsim.orchestrator.base.defaults.MAX_STEPS` steps, or rows that
        need more than :data:`quadsim.orchestrator.base.defaults.MAX_RECORD_BYTES` of memory (the
        message says how much and the ``--record-every`` that fits)
    """
    from quadsim.orchestrator.cosim.master import STEP_COUNT_TOLERANCE

    stop_time = float(stop_time)
    if not math.isfinite(stop_time):
        raise ScenarioError(f"the stop time ({stop_option}) must be a finite number of "
                            f"seconds, got {stop_time!r}")
    if not stop_time >= t0:
        raise ScenarioError(f"stop time {stop_time!r} s ({stop_option}) is before the start "
                            f"time {t0!r} s")
    ratio = (stop_time - t0) / step
    if ratio > defaults.MAX_STEPS:
        raise ScenarioError(f"{stop_option} {stop_time:g} s at {step_option} {step:g} s is "
                            f"{ratio:.3g} {steps_name}, more than the limit of "
                            f"{defaults.MAX_STEPS:.0e}: shorten the run or lengthen the step")
    n = int(round(ratio))
    period = record_step if record_step is not None else step
    if record_step is None and abs(ratio - n) > STEP_COUNT_TOLERANCE * max(1.0, ratio):
        raise ScenarioError(f"stop time {stop_time!r} s ({stop_option}) is not t0 + an integer "
                            f"number of {step!r} s steps ({step_option})")
    if int(record_every) != record_every or record_every < 1:
        raise ScenarioError(f"--record-every must be a positive integer, got {record_every!r}")
    span_rows = (stop_time - t0) / period
    rows = 1 + math.ceil(span_rows / record_every - STEP_COUNT_TOLERANCE)
    need = rows * (columns + 1) * 8
    if in_memory and need > defaults.MAX_RECORD_BYTES:
        fit = math.ceil(record_every * need / defaults.MAX_RECORD_BYTES)
        raise ScenarioError(f"recording {rows:.4g} rows x {columns + 1} columns needs "
                            f"{_size(need)} of memory, more than the limit of "
                            f"{_size(defaults.MAX_RECORD_BYTES)}: keep fewer rows with "
                            f"--record-every {fit} or more, or shorten the run")
    return n


def check_writable(path: str | Path, what: str = "--output") -> Path:
    """Make sure a results file can be written at ``path`` before the run starts: not an
    existing folder, its folder creatable and writable (a file is created and removed there;
    the folder is created if missing). Raises :class:`ScenarioError` naming the option."""
    import tempfile

    path = Path(path)
    if path.is_dir():
        raise ScenarioError(f"{what} {path} is a folder; give a file name "
                            f"(e.g. {path / 'results.csv'})")
    folder = path.parent
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ScenarioError(f"{what} {path}: cannot write in {folder}: {existing} is a file, "
                            "not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ScenarioError(f"{what} {path}: cannot write in {folder}: "
                            f"{exc.strerror or exc}") from exc
    return path


#: bytes per recorded value a results file takes at the least (a CSV value is 1 to 24
#: characters and a comma; Parquet and MAT-files compress): the disk check's low estimate
MIN_BYTES_PER_VALUE = {"csv": 8, "parquet": 2, "mat": 2}


def check_space(path: str | Path, rows: int, columns: int, record_every: int = 1,
                what: str = "--output") -> None:
    """Refuse a results file that cannot fit on its disk before the run starts: ``rows`` x
    ``columns`` values at the format's least bytes per value (:data:`MIN_BYTES_PER_VALUE`)
    against the free space of the folder (checked by :func:`check_writable` first). Raises
    :class:`ScenarioError` with the estimate, the free space and the ``--record-every``
    that fits."""
    import shutil

    from quadsim.orchestrator.cosim.recorders import results_format

    path = Path(path)
    per_value = MIN_BYTES_PER_VALUE[results_format(path)]
    need = rows * (columns + 1) * per_value
    free = shutil.disk_usage(path.parent).free
    if need > free:
        fit = math.ceil(record_every * need / max(free, 1))
        raise ScenarioError(f"{what} {path}: {rows:.4g} rows x {columns + 1} columns take at "
                            f"least {_size(need)}, more than the {_size(free)} free in "
                            f"{path.parent}: keep fewer rows with --record-every {fit} or "
                            "more, or shorten the run")


# --------------------------------------------------------------------------------------------
# the three steps
# --------------------------------------------------------------------------------------------
@dataclass
class Timing:
    """The timing part of a plan: start, stop and macro step (s), exchange scheme, coupling."""

    t0: float
    stop_time: float
    step_size: float
    algorithm: str
    coupling: str


@dataclass
class Models:
    """The models part of a plan: what runs each component and what it declares.

    ``fmus``: instance -> FMU file (the FMI flavours); ``adapters``: instance -> catalogue
    name (the in-process and compiled flavours); ``variables``: instance -> {name:
    :class:`~quadsim.orchestrator.ssp.Variable`}; ``models``: instance -> the results'
    metadata of its model; ``model_names``: instance -> ``modelName`` of the project's FMUs
    (the ramp coupling's fast loop); ``foreign``: the components whose FMU is not one of the
    project's (a user's replacement)."""

    fmus: dict[str, Path]
    adapters: dict[str, str]
    variables: dict[str, dict[str, Variable]]
    models: dict[str, dict[str, Any]]
    model_names: dict[str, str]
    descriptions: dict[str, Any] = field(default_factory=dict)
    foreign: set[str] = field(default_factory=set)


@dataclass
class Wiring:
    """The connections part of a plan: the system's connections plus the signal source's,
    the scheduled events, the connected inputs (``driven``) and the scheduled ones."""

    connections: list[tuple[str, str, str, str]]
    events: list[tuple[float, str, float]]
    driven: set[str]
    scheduled: list[str]


def read_values(sc: Scenario | None, ssd: str | Path | None, params: str | Path | None,
                overrides: Mapping[str, Any] | None
                ) -> tuple[System, dict[str, Any], dict[str, tuple[str, str]], dict[str, str]]:
    """The system and its files: the parsed system, its values in precedence order (module
    docstring), the units the parameter sets wrote them in (converted once the variables
    are known: :func:`check_values`) and the file or option that wrote each value."""
    ssd_path = Path(ssd) if ssd is not None else SSP_DIR / f"{sc.system}.ssd"
    units: dict[str, tuple[str, str]] = {}
    origins: dict[str, str] = {}
    system, values = collect_values(sc, params, overrides, ssd_path, units=units,
                                    origins=origins)
    return system, values, units, origins


def plan_timing(sc: Scenario | None, system: System, *, stop_time: float | None,
                step_size: float | None, algorithm: str | None, coupling: str | None,
                record_every: int, rows_in_memory: bool) -> Timing:
    """The step (``step_size``, else the SSD's ``baseStepSize``, else the default), the
    horizon (``stop_time``, else the scenario's, else the DefaultExperiment's, else the
    default), the exchange scheme and the coupling, checked before anything is built."""
    if step_size is not None:
        h = _positive_finite(step_size, "the step size (--step-size)")
    elif system.step_size is not None:
        h = _positive_finite(system.step_size, f"{system.filename}: baseStepSize")
    else:
        h = defaults.STEP_SIZE
    t0 = float(system.start_time) if system.start_time is not None else defaults.START_TIME
    if stop_time is not None:
        t_stop = float(stop_time)
    elif sc is not None:
        t_stop = float(sc.stop_time)
    elif system.stop_time is not None:
        t_stop = float(system.stop_time)
    else:
        t_stop = defaults.STOP_TIME
        logger.info("%s has no stopTime in its DefaultExperiment: running to %g s",
                    system.filename, t_stop)
    check_horizon(t0, t_stop, h, columns=0, record_every=record_every,  # before any build
                  in_memory=rows_in_memory)
    algorithm = algorithm or defaults.ALGORITHM
    if algorithm not in defaults.ALGORITHMS:
        raise ScenarioError(f"unknown algorithm {algorithm!r}; one of "
                            f"{', '.join(defaults.ALGORITHMS)}")
    coupling = coupling or defaults.COUPLING
    if coupling not in defaults.COUPLINGS:
        raise ScenarioError(f"unknown coupling {coupling!r}; one of "
                            f"{', '.join(defaults.COUPLINGS)}")
    return Timing(t0, t_stop, h, algorithm, coupling)


def load_models(system: System, flavour: Flavour, fmu_dir: str | Path | None,
                fmi_version: str = "2.0") -> Models:
    """What runs each component and what it declares: the catalogue's adapters (in-process,
    compiled), or the FMU files (pythonfmu, native: the project's built when missing or stale;
    ``fmi_version`` 3.0: the FMI 3.0 native FMUs, ``./fmus/native3``) and their model
    descriptions, every connection checked against them; no FMU is loaded."""
    native3 = flavour is Flavour.NATIVE and fmi_version == "3.0"
    if flavour is Flavour.NATIVE and fmu_dir is None and _is_project_system(system.path):
        fmu_dir = Path.cwd() / (defaults.NATIVE3_FMU_DIR if native3 else defaults.NATIVE_FMU_DIR)
    paths = fmu_paths(system, fmu_dir)
    if not flavour.uses_fmus:
        return _adapter_models(system, flavour)
    from quadsim.orchestrator.cosim.slaves import read_description
    from quadsim.orchestrator.ssp import variables_of

    build = (ensure_native3_fmus if native3 else
             ensure_native_fmus if flavour is Flavour.NATIVE else ensure_fmus)
    build(paths, Path(fmu_dir) if fmu_dir is not None else None)
    # every connection checked against the model descriptions before any FMU is loaded
    descriptions = {name: read_description(paths[name], name) for name in system.components}
    foreign = foreign_components(descriptions)
    check(system, descriptions, check_files=False, foreign=foreign)
    return Models(fmus=paths, adapters={},
                  variables={name: variables_of(md) for name, md in descriptions.items()},
                  models={name: description_model(paths[name], md)
                          for name, md in descriptions.items()},
                  model_names={n: md.modelName for n, md in descriptions.items()
                               if n not in foreign},
                  descriptions=descriptions, foreign=foreign)


def _adapter_models(system: System, flavour: Flavour) -> Models:
    """The catalogue's adapters of the system's components (in-process and compiled runs)."""
    from quadsim.components.catalogue import CATALOGUE

    adapters: dict[str, str] = {}
    for name, comp in system.components.items():
        fmu = comp.source.stem
        if fmu not in CATALOGUE:
            raise SspError(f"{system.filename}: component {name}: no {flavour} model for "
                           f"FMU {fmu!r} ({flavour} runs need the project's own FMUs: "
                           f"{', '.join(CATALOGUE)})")
        adapters[name] = fmu
    variables = {name: adapter_variables(fmu) for name, fmu in adapters.items()}
    check(system, variables, check_files=False)
    return Models(fmus={}, adapters=adapters, variables=variables,
                  models={name: adapter_model(fmu) for name, fmu in adapters.items()},
                  model_names={})


def check_values(values: Mapping[str, Any], units: Mapping[str, tuple[str, str]],
                 models: Models, overrides: Mapping[str, Any] | None,
                 where: str, origins: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The values checked against the models' variables and in their units: a swapped-in FMU's
    missing parameter-set values dropped (with a warning), every name a settable variable,
    every value of a type its variable takes (``origins``: who wrote it, for the message),
    the values a parameter set wrote with a unit converted."""
    if models.descriptions:
        values = _drop_foreign_set_values(values, models.descriptions, set(overrides or {}),
                                          models.fmus)
    check_keys(values, models.variables, where)
    check_types(values, models.variables, origins or {}, where)
    return convert_units(values, dict(units), models.variables)


def check_steps(system: System, models: Models, values: Mapping[str, Any], step_size: float,
                where: str) -> None:
    """Each project component's step (the macro step times its decimation) within the inner
    intervals one step may take (``components.base.MAX_INNER_STEPS``: sub-steps or samples),
    checked with the run's parameter values before any FMU loads; the refusal names the
    component, the bound and the largest step that fits. Swapped-in FMUs are not checked."""
    from quadsim.components.catalogue import CATALOGUE

    names = models.adapters or models.model_names
    decimation = system.decimation(step_size)
    for inst, fmu in names.items():
        if fmu not in CATALOGUE:
            continue
        factor = decimation.get(inst, 1)
        refusal = _step_refusal(CATALOGUE[fmu].model_class(), inst, values, step_size * factor)
        if refusal is not None:
            every = f" (every {factor} macro steps)" if factor != 1 else ""
            raise ScenarioError(f"{where}: component {inst} ({fmu}){every}: {refusal}; "
                                "shorten the step (--step-size)")


def _step_refusal(cls: Any, inst: str, values: Mapping[str, Any], h: float) -> str | None:
    """The model's refusal of a step of ``h`` with ``inst``'s parameter values, or None (also
    when the values are refused: the FMU then refuses them itself, in its own words)."""
    import dataclasses

    from quadsim.components.units import ParameterError

    default = cls.Params()
    fields = {f.name for f in dataclasses.fields(default)}
    changes = {}
    try:
        for key, value in values.items():
            owner, _, var = key.partition(".")
            if owner == inst and var in fields:
                changes[var] = type(getattr(default, var))(value)
        model = cls(dataclasses.replace(default, **changes), name=inst)
    except (ParameterError, TypeError, ValueError):
        return None
    return model.step_refusal(h)


def wire(sc: Scenario | None, system: System, variables: Mapping[str, Mapping[str, Variable]],
         label: str) -> Wiring:
    """The system's connections, plus one from the signal source to each scheduled input of
    the scenario (an input both scheduled and connected is refused)."""
    connections = [(c.start_element, c.start_connector, c.end_element, c.end_connector)
                   for c in system.connections]
    driven = {f"{c.end_element}.{c.end_connector}" for c in system.connections}
    events = sc.events() if sc is not None and sc.events is not None else []
    scheduled: list[str] = []
    if events:
        check_keys({e[1]: None for e in events}, variables, f"scenario {label} events")
        targets = list(dict.fromkeys(e[1] for e in events))
        for target in targets:
            if target in driven:
                raise ScenarioError(f"scenario {label}: input {target} is scheduled but "
                                    f"also connected in {system.filename}")
            inst, _, var = target.partition(".")
            connections.append((SignalSource.instance_name, SignalSource.output_name(target),
                                inst, var))
        scheduled = targets
    return Wiring(connections, events, driven, scheduled)


def plan_recording(record: Sequence[str] | None, variables: Mapping[str, Mapping[str, Variable]],
                   wiring: Wiring, values: Mapping[str, Any], timing: Timing,
                   record_every: int, rows_in_memory: bool) -> list[str]:
    """The recorded columns (default: every output, and every scheduled or set input that no
    connection drives), checked against the memory limit."""
    if record is None:
        record = [f"{inst}.{v.name}" for inst, vs in variables.items() for v in vs.values()
                  if v.causality == "output"]
        unconnected = {f"{inst}.{v.name}" for inst, vs in variables.items()
                       for v in vs.values() if v.causality == "input"} - wiring.driven
        extra = set(wiring.scheduled) | {k for k in values if k in unconnected}
        record += [k for k in sorted(extra) if k not in record]
    check_horizon(timing.t0, timing.stop_time, timing.step_size, columns=len(record),
                  record_every=record_every, in_memory=rows_in_memory)
    return list(record)


def plan_actions(sc: Scenario | None, actions: Sequence[tuple[float, str, Any]] | None,
                 variables: Mapping[str, Mapping[str, Variable]], wiring: Wiring,
                 timing: Timing, where: str) -> list[tuple[float, str, str, Any]]:
    """The scenario's actions within the run (those after its end are dropped, with a
    warning) and the caller's, checked and in time order."""
    t_stop = timing.stop_time
    planned = list(sc.actions if sc is not None else ())
    late = [a for a in planned if float(a[0]) > t_stop]
    if late:  # a run cut short ends before the scenario's fault: it runs without it
        logger.warning("%s: the run ends at %g s, before the scenario's action%s %s", where,
                       t_stop, "s" if len(late) > 1 else "",
                       ", ".join(f"{t:g}:{k}={v!r}" for t, k, v in late))
        planned = [a for a in planned if float(a[0]) <= t_stop]
    return _check_actions([*planned, *(actions or ())], variables,
                          wiring.driven | set(wiring.scheduled), timing.t0, t_stop, where)


def exchange_order(sc: Scenario | None, system: System, wiring: Wiring) -> list[str] | None:
    """The Gauss-Seidel order: the signal source first, then the system's causal order (None:
    the master sorts the connection graph)."""
    causal = causal_order(sc.system if sc is not None else None, system)
    if not causal:
        return None
    return ([SignalSource.instance_name] if wiring.events else []) + causal


def assemble(scenario_name: str | None = None, *, ssd: str | Path | None = None,
             stop_time: float | None = None, step_size: float | None = None,
             algorithm: str | None = None, params: str | Path | None = None,
             overrides: Mapping[str, Any] | None = None,
             flavour: Flavour | str | None = None,
             fmu_dir: str | Path | None = None, record: Sequence[str] | None = None,
             record_every: int = 1,
             actions: Sequence[tuple[float, str, Any]] | None = None,
             coupling: str | None = None, rows_in_memory: bool = True,
             in_process: bool = False, native: bool = False,
             compiled: bool = False, fmi_version: str | int | None = None) -> Assembly:
    """Step 1: read, check and plan a run (see the module docstring); nothing is loaded.

    ``scenario_name`` None with ``ssd`` runs that system as it stands; both None runs the
    default scenario (``closed_loop``). ``flavour``: a :class:`Flavour` or its value (default
    pythonfmu); ``in_process``, ``native``, ``compiled`` are the older spellings of it (one at
    most). ``rows_in_memory`` False: the recorded rows go to a file only (the memory limit on
    them does not apply). ``fmi_version`` ``3`` (or ``"3.0"``) with the native flavour runs the
    FMI 3.0 native FMUs (default ``2``)."""
    sc = None if (scenario_name is None and ssd is not None) else scenario(scenario_name)
    system, values, units, origins = read_values(sc, ssd, params, overrides)
    label = sc.name if sc is not None else system.name
    where = f"{system.filename} (scenario {sc.name})" if sc is not None else system.filename
    timing = plan_timing(sc, system, stop_time=stop_time, step_size=step_size,
                         algorithm=algorithm, coupling=coupling, record_every=record_every,
                         rows_in_memory=rows_in_memory)
    flavour = resolve_flavour(flavour, in_process=in_process, native=native, compiled=compiled)
    version = check_fmi_version(fmi_version, flavour)
    models = load_models(system, flavour, fmu_dir, version)
    values = check_values(values, units, models, overrides, where, origins)
    check_steps(system, models, values, timing.step_size, where)
    wiring = wire(sc, system, models.variables, label)
    columns = plan_recording(record, models.variables, wiring, values, timing, record_every,
                             rows_in_memory)
    timed = plan_actions(sc, actions, models.variables, wiring, timing, where)
    h = timing.step_size
    return Assembly(label=label, scenario=sc, system=system, values=values,
                    connections=wiring.connections, events=wiring.events, t0=timing.t0,
                    stop_time=timing.stop_time, step_size=h, algorithm=timing.algorithm,
                    order=exchange_order(sc, system, wiring), decimation=system.decimation(h),
                    record=columns, record_every=record_every, flavour=flavour,
                    fmus=models.fmus, adapters=models.adapters, variables=models.variables,
                    actions=timed, models=models.models, coupling=timing.coupling,
                    fast_loop=fast_loop(timing.coupling, system,
                                        models.adapters if not flavour.uses_fmus
                                        else models.model_names, h), fmi_version=version)


def check_fmi_version(fmi_version: str | int | None, flavour: Flavour) -> str:
    """``2.0`` or ``3.0`` from ``2``, ``3``, ``"2.0"``, ``"3.0"`` (None: ``2.0``); FMI 3.0
    is for the native flavour only (the pythonfmu FMUs are FMI 2.0)."""
    if fmi_version is None:
        return "2.0"
    word = str(fmi_version).strip()
    version = {"2": "2.0", "2.0": "2.0", "3": "3.0", "3.0": "3.0"}.get(word)
    if version is None:
        raise ScenarioError(f"unknown FMI version {fmi_version!r}; one of 2, 3")
    if version == "3.0" and flavour is not Flavour.NATIVE:
        raise ScenarioError(f"FMI version 3 is for the native FMUs (--native); the {flavour} "
                            f"flavour has no FMI 3.0 form")
    return version


def instantiate(assembly: Assembly) -> list[Any]:
    """Step 2: one slave per component (and the signal source); on failure every slave made
    so far is freed."""
    from quadsim.orchestrator.cosim.slaves import LocalSlave, fmu_slave

    from quadsim.orchestrator.base.interrupts import check_pending

    slaves: list[Any] = []
    try:
        for name in assembly.system.components:
            if assembly.flavour is Flavour.IN_PROCESS:
                from quadsim.fmus.adapters import adapter_class

                slaves.append(LocalSlave(adapter_class(assembly.adapters[name]), name))
            elif assembly.flavour is Flavour.COMPILED:
                from quadsim.orchestrator.cosim.compiled import CompiledSlave

                slaves.append(CompiledSlave(assembly.adapters[name], name))
            else:
                slaves.append(fmu_slave(assembly.fmus[name], name))
            check_pending()  # a signal during fmi2Instantiate stops here
        if assembly.events:
            source = SignalSource(assembly.events, {k: float(v) for k, v in
                                                    assembly.values.items()
                                                    if isinstance(v, (int, float))})
            slaves.append(source)
    except BaseException:
        release(slaves)
        raise
    return slaves


def release(slaves: Sequence[Any]) -> None:
    """``terminate`` and ``free`` every slave, ignoring what fails (not yet initialised)."""
    for s in slaves:
        for method in ("terminate", "free"):
            try:
                getattr(s, method)()
            except Exception:
                pass


def execute(assembly: Assembly, slaves: Sequence[Any], *, observers: Sequence[Any] = (),
            progress: Any = None, keep_rows: bool = True) -> Any:
    """Step 3: run the master over ``slaves``; returns its :class:`Results` (raises
    :class:`~quadsim.orchestrator.base.errors.SimulationError` carrying the partial results).
    ``keep_rows=False``: only the last row is kept in memory (the observers get them all)."""
    from quadsim.orchestrator.cosim.master import Master

    try:
        master = Master(slaves, assembly.connections, assembly.step_size,
                        algorithm=assembly.algorithm, decimation=assembly.decimation,
                        t0=assembly.t0, order=assembly.order, start_values=assembly.values,
                        record=assembly.record, record_every=assembly.record_every,
                        progress=progress, actions=assembly.actions,
                        fast_loop=assembly.fast_loop)
    except BaseException:
        release(slaves)
        raise
    return master.run(assembly.stop_time, observers, keep_rows=keep_rows)
