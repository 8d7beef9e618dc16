"""The study spec: a TOML file read into a checked :class:`SweepSpec` (keys in the package
docstring, :mod:`quadsim.orchestrator.studies.sweep`).

Everything a spec says on its own is checked here, before any run is expanded or any worker
started: keys, parameter tables, numbers (finite; stop time and step positive), the exchange
algorithm, metrics and windows. Whether the scenario and the parameter names exist is a question
for the run function (:meth:`quadsim.orchestrator.studies.sweep.execute.SimulateRun.check`).
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from quadsim.orchestrator.base import defaults
from quadsim.orchestrator.base.flavour import Flavour
from quadsim.orchestrator.studies import metrics as _metrics
from quadsim.orchestrator.base.errors import SpecError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["SpecError", "Draw", "Linspace", "SweepSpec", "parse_spec", "load_spec", "PERCENT"]

PERCENT = 100.0             # relative draws are written in percent of the nominal value

#: the values of ``path``: ``auto`` or a :class:`~quadsim.orchestrator.base.flavour.Flavour`
#: (``fmi``, the older word for ``pythonfmu``, is still read)
PATHS = ("auto", *(f.value for f in Flavour))
_TOP_KEYS = {"path", "name", "scenario", "stop_time", "step_size", "algorithm", "in_process", "seed",
             "n_samples", "metrics", "parameters", "windows", "description"}
_DISTS = {"normal": {"mean", "std"}, "uniform": {"low", "high", "percent"},
          "integers": {"low", "high"}, "run_seed": set()}


@dataclass(frozen=True)
class Draw:
    """One random parameter.

    Attributes
    ----------
    dist : str
        ``"normal"``, ``"uniform"``, ``"integers"`` (``low <= k < high``) or ``"run_seed"``
    args : dict
        the distribution's numbers (``mean``, ``std``, ``low``, ``high``), already converted to
        percent bounds when ``percent`` was given
    nominal : float or None
        the value the relative draw scales
    relative : bool
        ``value = nominal * (1 + X/100)`` instead of ``value = X``
    """

    dist: str
    args: Mapping[str, float]
    nominal: float | None = None
    relative: bool = False

    def sample(self, rng: np.random.Generator, run_seed: int) -> Any:
        """One value drawn from ``rng`` (``run_seed`` for ``dist = "run_seed"``)."""
        a = self.args
        if self.dist == "run_seed":
            return int(run_seed)
        if self.dist == "integers":
            return int(rng.integers(int(a["low"]), int(a["high"])))
        if self.dist == "normal":
            x = float(rng.normal(a.get("mean", 0.0), a["std"]))
        else:
            x = float(rng.uniform(a["low"], a["high"]))
        if self.relative:
            return float(self.nominal) * (1.0 + x / PERCENT)
        return x


@dataclass(frozen=True)
class Linspace(Sequence):
    """A grid axis ``numpy.linspace(start, stop, num)`` that never allocates its values.

    ``self[i]`` is the float ``numpy.linspace`` gives at ``i``, bit for bit (the same operations:
    ``i * step + start``, the last value ``stop``), so ``linspace = [2, 10, 100000000]`` costs
    three numbers however long the axis.
    """

    start: float
    stop: float
    num: int

    def __len__(self) -> int:
        return self.num

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(self.num))]
        if i < 0:
            i += self.num
        if not 0 <= i < self.num:
            raise IndexError(f"linspace index {i} out of range ({self.num} values)")
        div = self.num - 1
        if div == 0:
            return float(self.start)
        if i == div:
            return float(self.stop)
        delta = self.stop - self.start
        step = delta / div
        if step == 0:
            return float(i) / div * delta + self.start
        return float(i) * step + self.start


@dataclass(frozen=True)
class SweepSpec:
    """A parsed study (see the package docstring for the TOML keys).

    Attributes
    ----------
    name : str
        study name (default: the file stem); the default output folder
    scenario : str
        scenario name for the run function
    stop_time : float or None
        s; None = the scenario's
    step_size : float or None
        macro step, s; None = the system's own step, else
        :data:`quadsim.orchestrator.base.defaults.STEP_SIZE`
    algorithm : str
        one of :data:`quadsim.orchestrator.base.defaults.ALGORITHMS` (default
        :data:`~quadsim.orchestrator.base.defaults.ALGORITHM`)
    in_process : bool
        in-process fast path (True) or the FMUs through fmpy
    path : str
        what runs the components: ``auto`` (the default: compiled where every component has a
        C twin and a compiler is at hand, else in-process) or a flavour's value
        (:class:`~quadsim.orchestrator.base.flavour.Flavour`): ``compiled`` (the C twins
        linked in), ``in-process`` (the pythonfmu adapters), ``pythonfmu`` (the pythonfmu
        FMUs; ``fmi`` in a file is read as ``pythonfmu``), ``native`` (the native FMUs);
        ``in_process = false`` in the file means ``pythonfmu``
    seed : int
        top-level seed
    n_samples : int
        runs per grid point
    constants, grid, random : dict
        ``"instance.variable"`` -> constant value / grid axis (a sequence) / :class:`Draw`
    order : tuple of str
        every parameter name in the order written (the table's column order)
    metrics : tuple of str or None
        metric columns kept (None: all)
    windows : dict
        loop -> (t_start, t_end), s
    source : str
        the file it came from (error messages)
    """

    name: str
    scenario: str = "closed_loop"
    stop_time: float | None = None
    step_size: float | None = None
    algorithm: str = defaults.ALGORITHM
    in_process: bool = True
    path: str = "auto"
    seed: int = 0
    n_samples: int = 1
    constants: Mapping[str, Any] = field(default_factory=dict)
    grid: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    random: Mapping[str, Draw] = field(default_factory=dict)
    order: tuple[str, ...] = ()
    metrics: tuple[str, ...] | None = None
    windows: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    source: str = field(default="<spec>", compare=False)

    @property
    def varied(self) -> tuple[str, ...]:
        """Names of the grid and random parameters, in the order written."""
        return tuple(n for n in self.order if n in self.grid or n in self.random)

    @property
    def n_runs(self) -> int:
        """Number of runs of the full expansion (counted, not expanded)."""
        return math.prod(len(v) for v in self.grid.values()) * self.n_samples

    def metric_columns(self) -> list[str]:
        """The metric columns of the table."""
        return list(self.metrics) if self.metrics is not None else _metrics.metric_names()


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _python(value: Any, where: str) -> Any:
    """A TOML scalar as a plain Python bool/int/float/str (a float must be finite)."""
    if isinstance(value, float) and not math.isfinite(value):
        raise SpecError(f"{where}: {value!r} is not a finite number")
    if isinstance(value, (bool, int, float, str)):
        return value
    raise SpecError(f"{where}: expected a number, boolean or string, got {value!r}")


def _finite(value: Any, where: str) -> float:
    if not _is_number(value):
        raise SpecError(f"{where}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise SpecError(f"{where}: {value!r} is not a finite number")
    return value


def _number(table: Mapping[str, Any], key: str, where: str) -> float:
    if key not in table:
        raise SpecError(f"{where}: missing '{key}'")
    return _finite(table[key], f"{where}.{key}")


def _seconds(data: Mapping[str, Any], key: str, source: str) -> float | None:
    """``data[key]`` as a positive finite number of seconds, or None when absent."""
    if key not in data:
        return None
    value = _finite(data[key], f"{source}: {key}")
    if value <= 0:
        raise SpecError(f"{source}: {key} must be > 0 s, got {value!r}")
    return value


def _parse_draw(table: Mapping[str, Any], where: str) -> Draw:
    dist = table["dist"]
    if dist not in _DISTS:
        raise SpecError(f"{where}.dist: {dist!r} is not one of {sorted(_DISTS)}")
    relative = table.get("relative", False)
    if not isinstance(relative, bool):
        raise SpecError(f"{where}.relative: expected true or false, got {relative!r}")
    allowed = _DISTS[dist] | {"dist", "relative", "nominal"}
    unknown = set(table) - allowed
    if unknown:
        raise SpecError(f"{where}: unknown key(s) {sorted(unknown)} for dist = {dist!r}")
    args: dict[str, float] = {}
    if dist == "normal":
        args["mean"] = _number(table, "mean", where) if "mean" in table else 0.0
        args["std"] = _number(table, "std", where)
        if args["std"] < 0:
            raise SpecError(f"{where}.std: must be >= 0, got {args['std']}")
    elif dist == "uniform":
        if "percent" in table:
            if not relative:
                raise SpecError(f"{where}: 'percent' needs relative = true")
            p = _number(table, "percent", where)
            args["low"], args["high"] = -p, p
        else:
            args["low"], args["high"] = _number(table, "low", where), _number(table, "high", where)
        if args["high"] < args["low"]:
            raise SpecError(f"{where}: high < low")
    elif dist == "integers":
        args["low"], args["high"] = _number(table, "low", where), _number(table, "high", where)
        if args["high"] <= args["low"]:
            raise SpecError(f"{where}: integers needs high > low")
    nominal = None
    if relative:
        if dist in ("integers", "run_seed"):
            raise SpecError(f"{where}: relative = true applies to normal and uniform draws only")
        nominal = _number(table, "nominal", where)
    return Draw(dist=dist, args=args, nominal=nominal, relative=relative)


def _parse_parameter(name: str, value: Any, where: str):
    """-> ("constant", v) | ("grid", sequence) | ("random", Draw)."""
    if "." not in name:
        raise SpecError(f"{where}: parameter names are 'instance.variable', got {name!r}")
    if isinstance(value, list):
        if not value:
            raise SpecError(f"{where}: empty grid")
        return "grid", tuple(_python(v, where) for v in value)
    if isinstance(value, dict):
        keys = set(value)
        if "dist" in keys:
            return "random", _parse_draw(value, where)
        if keys in ({"grid"}, {"values"}):
            return _parse_parameter(name, value[keys.pop()], where)
        if keys == {"linspace"}:
            lin = value["linspace"]
            if not (isinstance(lin, list) and len(lin) == 3 and isinstance(lin[2], int)
                    and not isinstance(lin[2], bool)):
                raise SpecError(f"{where}.linspace: expected [start, stop, n] with integer n")
            if lin[2] < 1:
                raise SpecError(f"{where}.linspace: n must be >= 1, got {lin[2]}")
            return "grid", Linspace(_finite(lin[0], f"{where}.linspace start"),
                                    _finite(lin[1], f"{where}.linspace stop"), lin[2])
        raise SpecError(f"{where}: a table needs 'dist', 'grid', 'values' or 'linspace', "
                        f"got keys {sorted(keys)}")
    return "constant", _python(value, where)


def _integer(data: Mapping[str, Any], key: str, default: int, low: int, source: str) -> int:
    value = data.get(key, default)
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise SpecError(f"{source}: {key} must be an integer >= {low}, got {value!r}")
    return value


def _string(data: Mapping[str, Any], key: str, default: str, source: str) -> str:
    value = data.get(key, default)
    if not isinstance(value, str) or not value:
        raise SpecError(f"{source}: {key} must be a non-empty string, got {value!r}")
    return value


def parse_spec(data: Mapping[str, Any], source: str = "<spec>",
               name: str | None = None) -> SweepSpec:
    """A :class:`SweepSpec` from the decoded TOML mapping.

    Parameters
    ----------
    data : mapping
        the TOML document
    source : str
        file name used in error messages
    name : str, optional
        study name if the document has no ``name`` (default ``"sweep"``)

    Raises
    ------
    SpecError
        unknown key, bad parameter table, a stop time or step that is not a positive finite
        number of seconds (or a step longer than the stop time), unknown algorithm, metric or
        loop
    """
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise SpecError(f"{source}: unknown key(s) {sorted(unknown)}; allowed {sorted(_TOP_KEYS)}")
    constants: dict[str, Any] = {}
    grid: dict[str, Sequence[Any]] = {}
    random: dict[str, Draw] = {}
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise SpecError(f"{source}: [parameters] must be a table")
    for pname, pvalue in params.items():
        kind, parsed = _parse_parameter(pname, pvalue, f"{source}: parameters.{pname}")
        {"constant": constants, "grid": grid, "random": random}[kind][pname] = parsed
    n_samples = _integer(data, "n_samples", 1, 1, source)
    seed = _integer(data, "seed", 0, 0, source)
    kept = data.get("metrics")
    if kept is not None:
        if not isinstance(kept, list) or not all(isinstance(m, str) for m in kept):
            raise SpecError(f"{source}: metrics must be a list of names, got {kept!r}")
        known = _metrics.metric_names()
        bad = [m for m in kept if m not in known]
        if bad:
            raise SpecError(f"{source}: unknown metric(s) {bad}; known: {known}")
        kept = tuple(kept)
    windows = {}
    table = data.get("windows", {})
    if not isinstance(table, dict):
        raise SpecError(f"{source}: [windows] must be a table")
    for loop, win in table.items():
        if loop not in _metrics.LOOPS:
            raise SpecError(f"{source}: windows.{loop}: unknown loop; known {list(_metrics.LOOPS)}")
        if not (isinstance(win, list) and len(win) == 2 and all(map(_is_number, win))
                and math.isfinite(win[0]) and math.isfinite(win[1]) and win[1] > win[0]):
            raise SpecError(f"{source}: windows.{loop}: expected [t_start, t_end] with t_end > "
                            f"t_start, got {win!r}")
        windows[loop] = (float(win[0]), float(win[1]))
    stop_time = _seconds(data, "stop_time", source)
    step_size = _seconds(data, "step_size", source)
    if stop_time is not None and step_size is not None and step_size > stop_time:
        raise SpecError(f"{source}: step_size {step_size!r} s is longer than stop_time "
                        f"{stop_time!r} s")
    algorithm = _string(data, "algorithm", defaults.ALGORITHM, source)
    if algorithm not in defaults.ALGORITHMS:
        raise SpecError(f"{source}: algorithm {algorithm!r} is not one of "
                        f"{', '.join(defaults.ALGORITHMS)}")
    in_process = data.get("in_process", True)
    if not isinstance(in_process, bool):
        raise SpecError(f"{source}: in_process must be true or false, got {in_process!r}")
    path = _string(data, "path", "auto" if in_process else Flavour.PYTHONFMU.value, source)
    if path != "auto":
        try:
            path = Flavour.parse(path).value
        except ValueError:
            raise SpecError(f"{source}: path {path!r} is not one of {', '.join(PATHS)}") \
                from None
    if "path" in data and "in_process" in data:
        raise SpecError(f"{source}: give path or in_process, not both")
    return SweepSpec(
        name=_string(data, "name", name or "sweep", source),
        scenario=_string(data, "scenario", "closed_loop", source),
        stop_time=stop_time, step_size=step_size, algorithm=algorithm, in_process=in_process,
        path=path,
        seed=seed, n_samples=n_samples, constants=constants, grid=grid, random=random,
        order=tuple(params), metrics=kept, windows=windows, source=source)


def load_spec(path: str | os.PathLike) -> SweepSpec:
    """Read a study TOML file (name defaults to the file stem).

    Raises
    ------
    SpecError
        unreadable TOML or an invalid spec (the message names the file)
    OSError
        the file cannot be read
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SpecError(f"{path}: {exc}") from exc
    return parse_spec(data, source=str(path), name=path.stem)
