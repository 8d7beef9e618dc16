"""What the browser app does, without the browser: the scenarios, the parameter forms, a run,
the runs of a session, their metrics, downloads and the command line that reproduces one.

Everything here reuses the project's own pieces: the scenarios
(:mod:`quadsim.orchestrator.application.scenarios`), the model descriptions
(:func:`quadsim.fmus.adapters.scalar_variables`: unit, range, description, default), the
command line's ``--set``/``--at`` parsers (:mod:`quadsim.orchestrator.cli.options`, so a bad
field gets the same one-line refusal), the assembly's checks, ``simulate``, the flight metrics
of ``quadsim compare`` (:func:`quadsim.orchestrator.studies.compare.metrics_table`) and the
results writers (:func:`quadsim.orchestrator.cosim.recorders.write_results`).

Files: only under the app's folder (:data:`APP_DIR`, ``results/app/``): the compiled twins'
library cache and the downloads.
"""

from __future__ import annotations

import functools
import itertools
import os
import shlex
import threading
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadsim.orchestrator.base import defaults
from quadsim.orchestrator.base.flavour import Flavour

__all__ = [
    "APP_DIR",
    "DOWNLOAD_FORMATS",
    "SEED_NAME",
    "FieldErrors",
    "Group",
    "Param",
    "RunRecord",
    "RunRequest",
    "Session",
    "check_request",
    "command_line",
    "flavour_for",
    "metrics_rows",
    "parameter_groups",
    "scenario_list",
]

#: the app's own folder: the compiled twins' cache and the downloads (relative to the cwd)
APP_DIR = defaults.RESULTS_DIR / "app"
#: the formats a run can be downloaded in (the extensions of ``quadsim run --output``)
DOWNLOAD_FORMATS = ("csv", "parquet", "mat")
#: the variable name of the random seeds (the IMU's noise, the wind's turbulence)
SEED_NAME = "seed"


@dataclass(frozen=True)
class Param:
    """One settable parameter of the system, from its component's model description.

    ``name`` is ``instance.variable``; ``value`` the value the scenario runs with (its
    parameter sets and overrides applied), as text; ``unit``, ``low``/``high`` (the range,
    None: open), ``description``, ``tunable`` (may change during a run: ``--at``), ``kind``
    (``Real``, ``Integer``, ``Boolean``)."""

    name: str
    value: str
    unit: str
    low: float | None
    high: float | None
    description: str
    tunable: bool
    kind: str

    @property
    def range_text(self) -> str:
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        return "" if self.low is None and self.high is None else f"[{lo}, {hi}]"


@dataclass(frozen=True)
class Group:
    """The parameters of one component instance."""

    instance: str
    component: str
    params: tuple[Param, ...]


def scenario_list() -> list[dict[str, Any]]:
    """Every scenario: ``{"name", "description", "figures", "stop_time"}``."""
    from quadsim.orchestrator.application.scenarios import SCENARIOS

    return [{"name": s.name, "description": s.description, "figures": s.figures,
             "stop_time": s.stop_time} for s in SCENARIOS.values()]


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if value != int(value) or abs(value) >= 1e16 else f"{value:.1f}"
    return str(value)


@functools.lru_cache(maxsize=64)
def parameter_groups(scenario_name: str) -> tuple[Group, ...]:
    """The settable parameters of a scenario's system, grouped by component instance, in the
    system's order, each with the value the scenario runs with."""
    from quadsim.fmus.adapters import scalar_variables
    from quadsim.orchestrator.application.assemble import assemble

    plan = assemble(scenario_name, flavour=Flavour.IN_PROCESS)  # reads; loads no FMU
    groups = []
    for inst in plan.system.components:
        fmu = plan.adapters.get(inst)
        if fmu is None:
            continue
        params = []
        for v in scalar_variables(fmu):
            if v.causality != "parameter":
                continue
            name = f"{inst}.{v.name}"
            value = plan.values.get(name, v.start)
            params.append(Param(name, _text(value) if value is not None else "", v.unit or "",
                                v.min, v.max, v.description or "", v.variability == "tunable",
                                v.type))
        groups.append(Group(inst, fmu, tuple(params)))
    return tuple(groups)


def seed_names(scenario_name: str) -> list[str]:
    """The seed parameters of a scenario's system (``imu.seed``, ``wind.seed``)."""
    return [p.name for g in parameter_groups(scenario_name) for p in g.params
            if p.name.endswith("." + SEED_NAME)]


@dataclass
class RunRequest:
    """A run as the page asks for it: the scenario, the fields that differ from its values
    (``sets``: ``instance.variable -> text``), the ``--at`` lines, a seed, a stop time."""

    scenario: str
    sets: dict[str, str] = field(default_factory=dict)
    at: list[str] = field(default_factory=list)
    seed: str = ""
    stop_time: str = ""


class FieldErrors(ValueError):
    """The refusals of a request: ``fields`` maps a field (``instance.variable``, ``at``,
    ``seed``, ``stop_time`` or ``""`` for the run as a whole) to its one-line message."""

    def __init__(self, fields: dict[str, str]) -> None:
        super().__init__("; ".join(fields.values()))
        self.fields = fields


def _set_items(req: RunRequest) -> list[str]:
    items = [f"{k}={v.strip()}" for k, v in req.sets.items()]
    if req.seed.strip():
        items += [f"{name}={req.seed.strip()}" for name in seed_names(req.scenario)]
    return items


def check_request(req: RunRequest) -> dict[str, Any]:
    """The keyword arguments of :func:`simulate` for ``req``, or :class:`FieldErrors` with
    the command line's refusal of each bad field (``--set``/``--at`` parsing, then the
    assembly's checks of names, kinds and times)."""
    from quadsim.orchestrator.cli.options import UsageError, parse_at, parse_set

    errors: dict[str, str] = {}
    overrides: dict[str, Any] = {}
    for name, text in req.sets.items():
        try:
            overrides.update(parse_set([f"{name}={text.strip()}"]))
        except UsageError as exc:
            errors[name] = str(exc)
    if req.seed.strip():
        try:
            seed = int(req.seed.strip())
            overrides.update({n: seed for n in seed_names(req.scenario)})
        except ValueError:
            errors["seed"] = f"seed {req.seed.strip()!r}: expected an integer"
    actions: list[tuple[float, str, Any]] = []
    for line in req.at:
        try:
            actions += parse_at([line])
        except UsageError as exc:
            errors["at"] = str(exc)
    stop = None
    if req.stop_time.strip():
        try:
            stop = float(req.stop_time)
        except ValueError:
            errors["stop_time"] = f"--stop-time {req.stop_time.strip()!r}: not a number of s"
    if errors:
        raise FieldErrors(errors)
    kwargs = {"stop_time": stop, "overrides": overrides or None, "actions": actions or None,
              "flavour": flavour_for(req.scenario)}
    _assemble_check(req, kwargs)
    return kwargs


def _assemble_check(req: RunRequest, kwargs: dict[str, Any]) -> None:
    """The assembly's checks (no FMU is loaded): a refusal goes to the field it names."""
    from quadsim.components.units import ParameterError
    from quadsim.orchestrator.application.assemble import assemble
    from quadsim.orchestrator.base.errors import SspError

    try:
        assemble(req.scenario, stop_time=kwargs["stop_time"], overrides=kwargs["overrides"],
                 actions=kwargs["actions"], flavour=Flavour.IN_PROCESS)
    except (SspError, ParameterError, ValueError, KeyError) as exc:
        text = " ".join(str(exc.args[0] if isinstance(exc, KeyError) and exc.args
                            else exc).split())
        raise FieldErrors({_field_of(text, req): text}) from None


def _field_of(text: str, req: RunRequest) -> str:
    if "--at" in text:
        return "at"
    for name in req.sets:
        if f"'{name}'" in text or f"{name}=" in text or f" {name} " in f" {text} ":
            return name
    if "stop" in text.lower() and req.stop_time.strip():
        return "stop_time"
    return ""


@functools.lru_cache(maxsize=64)
def flavour_for(scenario_name: str) -> Flavour:
    """The fastest flavour here: compiled when every component has a C twin and a compiler
    is at hand, else the adapters in-process."""
    from quadsim.orchestrator.application.api import fast_path

    return fast_path(scenario_name)["flavour"]


def command_line(req: RunRequest, flavour: Flavour | None = None,
                 output: str | None = None) -> str:
    """The ``quadsim run`` command that reproduces the run of ``req``."""
    words = ["quadsim", "run", req.scenario]
    flavour = flavour if flavour is not None else flavour_for(req.scenario)
    if flavour is not Flavour.PYTHONFMU:
        words.append(f"--{flavour.value}")
    if req.stop_time.strip():
        words += ["--stop-time", req.stop_time.strip()]
    for item in _set_items(req):
        words += ["--set", item]
    for line in req.at:
        words += ["--at", line.strip()]
    if output:
        words += ["--output", output]
    return " ".join(shlex.quote(w) for w in words)


@dataclass
class RunRecord:
    """One run of the session: its number, request, flavour, results (a structured array,
    ``time`` then ``instance.variable``), metadata (as ``quadsim run`` writes it), wall time,
    and the error that stopped it early (None: complete)."""

    number: int
    request: RunRequest
    flavour: Flavour
    data: np.ndarray | None
    metadata: dict[str, Any]
    wall: float
    error: str | None = None

    @property
    def label(self) -> str:
        changed = ", ".join(f"{k}={v}" for k, v in self.request.sets.items())
        extra = "; ".join(x for x in (changed, ", ".join(self.request.at)) if x)
        return f"#{self.number} {self.request.scenario}" + (f" ({extra})" if extra else "")

    @property
    def command(self) -> str:
        return command_line(self.request, self.flavour)


def _cache_under(app_dir: Path) -> None:
    """The compiled twins' library is built once and cached in the app's folder (unless the
    user chose a cache with ``QUADSIM_CACHE``)."""
    if not os.environ.get("QUADSIM_CACHE"):
        os.environ["QUADSIM_CACHE"] = str((app_dir / "cache").resolve())


class Session:
    """The runs made since the app started, one at a time.

    ``run(req, observers=..., progress=...)`` checks and runs ``req`` and keeps the result
    (a failed run is kept with its message; the runs before it stay as they were)."""

    def __init__(self, app_dir: str | Path = APP_DIR) -> None:
        self.app_dir = Path(app_dir)
        self.runs: dict[int, RunRecord] = {}
        self._numbers = itertools.count(1)
        self.lock = threading.Lock()  # one run at a time
        _cache_under(self.app_dir)

    def run(self, req: RunRequest, observers: Sequence[Any] = (),
            progress: Callable[[float], None] | None = None) -> RunRecord:
        """Check (:func:`check_request`: :class:`FieldErrors`) and run ``req``."""
        import quadsim
        from quadsim.orchestrator.application.assemble import assemble
        from quadsim.orchestrator.cosim.recorders import run_metadata

        kwargs = check_request(req)
        with self.lock:
            number = next(self._numbers)
            plan = assemble(req.scenario, **kwargs)
            meta = run_metadata(plan, overrides=kwargs["overrides"])
            started = _time.perf_counter()
            try:
                data = quadsim.simulate(req.scenario, observers=observers,
                                        progress=progress or False, **kwargs)
                error = None
            except Exception as exc:  # noqa: BLE001 (a run, a check or a build: shown)
                data, error = getattr(getattr(exc, "results", None), "data", None), \
                    " ".join(str(exc).split()) or type(exc).__name__
            record = RunRecord(number, req, kwargs["flavour"], data, meta,
                               _time.perf_counter() - started, error)
            self.runs[number] = record
            return record

    def download(self, number: int, fmt: str) -> Path:
        """Write run ``number`` as ``fmt`` (:data:`DOWNLOAD_FORMATS`) with its metadata under
        the app's folder (``runs/<n>/``); returns the file (a CSV's ``.json`` sidecar beside
        it)."""
        from quadsim.orchestrator.cosim.recorders import write_results

        if fmt not in DOWNLOAD_FORMATS:
            raise ValueError(f"format {fmt!r}: one of {', '.join(DOWNLOAD_FORMATS)}")
        rec = self.runs[number]
        if rec.data is None:
            raise ValueError(f"run #{number} recorded no rows: {rec.error}")
        folder = self.app_dir / "runs" / str(number)
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{rec.request.scenario}.{fmt}"
        if not path.exists():
            meta = dict(rec.metadata, command=rec.command)
            write_results(rec.data, path, meta)
        return path


def metrics_rows(a: np.ndarray, b: np.ndarray) -> list[dict[str, str]]:
    """The flight metrics of two runs side by side, as ``quadsim compare`` prints them:
    ``{"metric", "unit", "a", "b"}`` (empty for runs without ``plant.z``)."""
    from quadsim.orchestrator.studies.compare import metric_unit, metrics_table

    return [{"metric": name, "unit": metric_unit(name), "a": str(va), "b": str(vb)}
            for name, va, vb in metrics_table(a, b)]
