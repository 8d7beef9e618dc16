"""The one generic FMI 2.0 co-simulation adapter: any ``quadsim.components.base.Model`` as a pythonfmu
slave.

A concrete FMU is a five-line subclass that sets :attr:`ComponentSlave.model_class`
(``fmus/motor_fmu.py`` and its siblings). Everything else is generated here from the model's
class attributes and its ``Params`` field metadata (``quadsim.components.units.si``, ``switch``,
``choice``):

====================  =========  ==================  =========================================
model item            causality  variability         value lives in
====================  =========  ==================  =========================================
``Params`` field      parameter  fixed (``Kp_*``,    the model's ``Params`` (pending changes
                                 ``Ki_*``, ``Kd_*``: applied at exitInitializationMode)
                                 tunable)
``Model.inputs``      input      continuous          an input buffer (the model's ``u`` at
port                                                 every ``doStep``), start = ``Port.start``
``Model.outputs``     output     continuous          ``Model.output(t, x, d, u)``, cached
port
``state_names``       local      continuous          ``Model.x``
``discrete_names``    local      discrete            ``Model.d``
====================  =========  ==================  =========================================

A state keeps its own name unless a parameter or port has it; it is then ``state.<name>`` (or
``discrete.<name>``). Discrete states take their units from the model's optional
``discrete_units`` (else ``"1"``). Variable names must otherwise be distinct (a parameter named
like an output is an error raised at instantiation).

Call sequence (FMI 2.0 standard, section 4.2.4) and what each call does here:

- ``fmi2Instantiate``: the model is created with default parameters;
- ``fmi2Set*`` on parameters: stored, checked at ``exitInitializationMode``;
- ``fmi2ExitInitializationMode``: ``Params`` rebuilt with :func:`dataclasses.replace`,
  ``units.check_params`` and ``Model.validate_params`` run (a ``units.ParameterError`` is reported
  naming the variable and the value), the model is re-created and reset at the start time;
- ``fmi2DoStep(t, h)``: ``Model.step(t, h)`` with the inputs held (zero-order hold);
- ``fmi2GetReal`` on outputs: ``Model.output`` at the current time, state and inputs, so an
  output read after an input was set reflects the new input (direct feedthrough); the result
  is cached until an input, a parameter, the state or the time changes;
- ``fmi2SetReal`` on inputs / ``fmi2GetReal`` on outputs (the exchange of every macro step)
  take a fast path: :meth:`ComponentSlave.set_real`/:meth:`ComponentSlave.get_real` map the
  value-reference list, memoised per list, to buffer indices once, instead of pythonfmu's
  per-variable lookup, type check and getter call; the values and checks are the same, other
  variables (parameters, states) go through pythonfmu's per-variable path;
- ``fmi2Get/SetFMUstate``: the complete ``Model.get_state()`` (integrator states, held samples,
  random generators, sample counters), the input buffer and the parameters; serialisable
  (pickle).

Errors. pythonfmu 0.7's C wrapper turns *any* Python exception into ``fmi2Fatal`` and releases
the Python instance (``handle_py_exception`` in its ``PySlaveInstance``); the exception text
itself is lost on the way ("unknown error"). The adapter therefore first sends its message
through the FMI logger callback with status ``fmi2Error`` (category ``logStatusError``), then
raises :class:`FmuInputError` or ``units.ParameterError``. The importer sees the message only
if it instantiated with ``loggingOn=True`` and did not restrict the debug-log categories. The
call itself returns ``fmi2Fatal``, not ``fmi2Error``: with this pythonfmu binary, no Python
code can make a ``fmi2Set*``/``fmi2DoStep`` call return ``fmi2Error``.

XML. pythonfmu 0.7 writes neither units nor ``<UnitDefinitions>`` nor ``<InitialUnknowns>``;
:meth:`ComponentSlave.to_xml` adds them (FMI 2.0 sections 2.2.2, 2.2.8): ``unit`` on every
Real, a ``<Unit>`` with ``<BaseUnit>`` exponents per unit used (:mod:`quadsim.fmus._units`), output
dependencies on the inputs (the model's optional ``feedthrough`` mapping, else every input:
a conservative, always-correct declaration), and one ``<InitialUnknowns>`` entry per output.

Several instances. pythonfmu 0.7's C wrapper over-releases the adapter module's dict once per
``fmi2Instantiate`` (a second instance then crashed the process); :func:`_hold_module_dict`
balances it. Each ``fmi2Instantiate`` creates an independent Python object; the packed
``components``/``fmus`` packages are imported once per process (``sys.modules``), so two
different FMUs, or four instances of one, share the same module objects and keep their state
in their own instances only. See ``fmus/build.py`` for the packaging.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import operator
import pickle
import sys
from typing import Any, Callable, ClassVar
from xml.etree.ElementTree import Element, SubElement

from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.fmi2slave import Fmi2Slave
from pythonfmu.variables import Boolean, Integer, Real, ScalarVariable

from ..components.base import Model
from ..components.units import ParameterError, check_params, fields_of, is_tunable

from ._units import base_unit

__all__ = ["ComponentSlave", "FmuInputError", "GAIN_PREFIXES", "STATE_PREFIX",
           "DISCRETE_PREFIX", "DEFAULT_STEP_SIZE", "FMI_ENTRY_POINTS"]

logger = logging.getLogger(__name__)

GAIN_PREFIXES = ("Kp_", "Ki_", "Kd_")
"""Parameters with these name prefixes are controller gains: variability ``tunable``
(STYLE.md section 3: a gain is tunable because the tuning tools retune it). A parameter declared
``tunable`` in its field metadata (``units.si(..., tunable=True)``: a fault or a wind that a run
changes mid-flight) is tunable too."""

STATE_PREFIX = "state."
DISCRETE_PREFIX = "discrete."
DIMENSIONLESS = "1"
DEFAULT_STEP_SIZE = 1e-3  # s, the thesis logging and digital-controller period (DESIGN.md 4)
MAX_VR_PLANS = 64  # memoised value-reference lists per instance (get and set, each)
AUTHOR = "quadsim contributors; models after N. Ferry, RIT MSc thesis (2017)"
LICENSE = "BSD-3-Clause"


class FmuInputError(ValueError):
    """An input value the model cannot use (NaN or infinite); the message names the variable,
    the instance and the value."""


@functools.lru_cache(maxsize=1)
def _project_version() -> str | None:
    try:
        from importlib.metadata import PackageNotFoundError, version
    except ImportError:  # pragma: no cover - Python < 3.8
        return None
    try:
        return version("quadsim")
    except PackageNotFoundError:
        return None


def _first_line(text: str | None) -> str | None:
    """The summary of a docstring: its first paragraph, on one line (a summary that wraps
    over two source lines stays whole)."""
    if not text:
        return None
    summary: list[str] = []
    for line in text.strip().splitlines():
        if not line.strip():
            break
        summary.append(line.strip())
    return " ".join(summary) or None


def _hold_module_dict(module_name: str) -> None:
    """Add one reference to the module dict that pythonfmu 0.7's C wrapper over-releases.

    Its ``findClass`` (run by every ``fmi2Instantiate``) imports the adapter script, executes
    the script's source again in the module's dict, then releases the *borrowed* result of
    ``PyModule_GetDict`` once. An adapter module without functions holds a single reference to
    its dict, so the first instantiation freed it and the second crashed the process
    (segmentation fault). Called from ``__init_subclass__``, that is each time the adapter's
    ``class`` statement runs: at the import and at every re-execution, i.e. once more per
    ``fmi2Instantiate`` than the wrapper releases. The surplus reference is on a module dict
    that lives as long as the process anyway.
    """
    import ctypes

    module = sys.modules.get(module_name)
    if module is not None:
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(module.__dict__))


class ComponentSlave(Fmi2Slave):
    """A :class:`quadsim.components.base.Model` subclass exposed as an FMI 2.0 co-simulation slave.

    Subclasses set :attr:`model_class` (and optionally ``description``). Instantiate in-process
    as pythonfmu's tests do: ``Motor(instance_name="motor1")``.

    Attributes
    ----------
    model_class : type
        the :class:`quadsim.components.base.Model` subclass (class attribute)
    model : components.base.Model
        the live model; parameters, state and time live here
    """

    model_class: ClassVar[type[Model]]
    author = AUTHOR
    license = LICENSE
    default_experiment = DefaultExperiment(start_time=0.0, step_size=DEFAULT_STEP_SIZE)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        _hold_module_dict(cls.__module__)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._wrapped = "logger" in kwargs  # created by pythonfmu's C wrapper (not in-process)
        mc = self.model_class
        if getattr(type(self), "description", None) is None:
            module = sys.modules.get(mc.__module__)
            self.description = _first_line(mc.__doc__) or _first_line(
                getattr(module, "__doc__", None))
        self.version = _project_version()
        self.model: Model = mc(name=self.instance_name)
        self._pending: dict[str, Any] = {}
        self._u: list[float] = [float(port.start) for port in mc.inputs]
        self._y: tuple | None = None
        self._start_time = 0.0
        self._initialized = False
        self._units: dict[str, str] = {}
        self._names: dict[str, str] = {}
        self._input_names = tuple(port.name for port in mc.inputs)
        self._output_names = tuple(port.name for port in mc.outputs)
        self._register_parameters()
        self._register_ports()
        self._register_states()
        # value reference -> index tables of the fast get_real/set_real paths
        names = {v.name: vr for vr, v in self.vars.items()}
        self._output_vr = {names[n]: j for j, n in enumerate(self._output_names)}
        self._input_vr = {names[n]: j for j, n in enumerate(self._input_names)}
        self._pickers: dict[tuple, Callable[[tuple], list[float]] | None] = {}
        self._set_plans: dict[tuple, list[int] | None] = {}

    # ---- registration ------------------------------------------------------------------
    def _add(self, var: ScalarVariable, unit: str | None = None) -> None:
        if var.name in self._names:
            raise ValueError(f"{self.model_class.__name__}: FMU variable name {var.name!r} is "
                             f"used twice ({self._names[var.name]} and {var.causality.name}); "
                             f"parameter, input, output and state names must be distinct")
        self._names[var.name] = var.causality.name
        if unit is not None:
            self._units[var.name] = unit or DIMENSIONLESS
        self.register_variable(var, nested=False)

    def _register_parameters(self) -> None:
        for f in fields_of(self.model_class.Params):
            kind = f.metadata.get("kind", "real")
            tunable = f.name.startswith(GAIN_PREFIXES) or is_tunable(f)
            variability = Fmi2Variability.tunable if tunable else Fmi2Variability.fixed
            text = f.metadata.get("description") or f.name
            source = f.metadata.get("source")
            if source:
                text = f"{text} (spec {source})" if source[0].isdigit() else f"{text} ({source})"
            options = f.metadata.get("options")
            if options:
                text += "; " + ", ".join(f"{k} = {v}" for k, v in options.items())
            common = dict(causality=Fmi2Causality.parameter, variability=variability,
                          description=text, getter=self._param_getter(f.name),
                          setter=self._param_setter(f.name, kind, tunable))
            if kind == "bool":
                self._add(Boolean(f.name, **common))
            elif kind == "int":
                self._add(Integer(f.name, **common))
            else:
                self._add(Real(f.name, **common), f.metadata.get("unit", DIMENSIONLESS))

    def _register_ports(self) -> None:
        for j, port in enumerate(self.model_class.inputs):
            self._add(Real(port.name, causality=Fmi2Causality.input,
                           variability=Fmi2Variability.continuous, description=port.description,
                           getter=self._input_getter(j), setter=self._input_setter(j)),
                      port.unit)
        for j, port in enumerate(self.model_class.outputs):
            self._add(Real(port.name, causality=Fmi2Causality.output,
                           variability=Fmi2Variability.continuous,
                           initial=Fmi2Initial.calculated, description=port.description,
                           getter=self._output_getter(j)),
                      port.unit)

    def _local_name(self, prefix: str, name: str) -> str:
        """A state's FMU variable name: its own name, or ``prefix + name`` if a parameter,
        port or earlier state already uses that name."""
        return prefix + name if name in self._names else name

    def _register_states(self) -> None:
        mc = self.model_class
        for names, units, prefix, attr, variability, kind in (
                (mc.state_names, tuple(mc.state_units), STATE_PREFIX, "x",
                 Fmi2Variability.continuous, "continuous"),
                (mc.discrete_names, tuple(getattr(mc, "discrete_units", ())), DISCRETE_PREFIX,
                 "d", Fmi2Variability.discrete, "discrete")):
            units += (DIMENSIONLESS,) * (len(names) - len(units))
            for j, name in enumerate(names):
                self._add(Real(self._local_name(prefix, name), causality=Fmi2Causality.local,
                               variability=variability, initial=Fmi2Initial.calculated,
                               description=f"{kind} state {name}",
                               getter=self._state_getter(attr, j)),
                          units[j])

    # ---- getters / setters (closures over one index or name) -----------------------------
    def _param_getter(self, name: str) -> Callable[[], Any]:
        def get() -> Any:
            return self._pending.get(name, getattr(self.model.p, name))
        return get

    def _param_setter(self, name: str, kind: str, tunable: bool) -> Callable[[Any], None]:
        convert = {"bool": bool, "int": int}.get(kind, float)

        def set_(value: Any) -> None:
            value = convert(value)
            if self._initialized:
                # only tunable parameters may change after initialisation (FMI 2.0, 2.2.7)
                if not tunable:
                    self._fail(FmuInputError(
                        f"{self.instance_name}: parameter {name} is fixed and cannot be set "
                        f"to {value!r} after initialisation"))
                p = dataclasses.replace(self.model.p, **{name: value})
                self._check(p)
                self.model.p = p
                self._y = None
            else:
                self._pending[name] = value
        return set_

    def _input_getter(self, j: int) -> Callable[[], float]:
        def get() -> float:
            return self._u[j]
        return get

    def _input_setter(self, j: int) -> Callable[[float], None]:
        name = self.model_class.inputs[j].name

        def set_(value: float) -> None:
            value = float(value)
            if not math.isfinite(value):
                self._fail(FmuInputError(
                    f"{self.instance_name}: input {name} = {value!r} is not a finite number"))
            if value != self._u[j]:
                self._u[j] = value
                self._y = None
        return set_

    def _output_getter(self, j: int) -> Callable[[], float]:
        def get() -> float:
            y = self._y
            if y is None:
                y = self._y = self._compute_outputs()
            return y[j]
        return get

    def _state_getter(self, attr: str, j: int) -> Callable[[], float]:
        def get() -> float:
            return getattr(self.model, attr)[j]
        return get

    # ---- fast value access (the exchange calls of every macro step) ----------------------
    # get_real, set_real and do_step run several times per macro step; their FMI entry-point
    # guard (see _entry_point) is written inline, which saves the extra call of the wrapper.
    @staticmethod
    def _plan(cache: dict, vrs: Any, table: dict[int, int]) -> list[int] | None:
        """Indices of ``vrs`` in ``table`` (the inputs), None if one is not there; memoised
        per value-reference tuple (an importer repeats the same lists)."""
        key = tuple(vrs)
        try:
            return cache[key]
        except KeyError:
            pass
        idx = [table.get(vr) for vr in key]
        plan = None if None in idx else idx
        if len(cache) < MAX_VR_PLANS:
            cache[key] = plan
        return plan

    def _output_picker(self, vrs: Any) -> Callable[[tuple], list[float]] | None:
        """``pick(y) -> list``: the outputs ``vrs`` asks for, from the output tuple ``y`` (None
        if ``vrs`` is not all outputs); memoised per value-reference tuple."""
        key = tuple(vrs)
        idx = [self._output_vr.get(vr) for vr in key]
        if None in idx:
            pick = None
        elif idx == list(range(len(self._output_names))):
            pick = list  # every output, in the model's order
        elif len(idx) < 2:  # itemgetter needs two indices to return a tuple

            def pick(y: tuple) -> list[float]:
                return [y[j] for j in idx]
        else:
            getter = operator.itemgetter(*idx)

            def pick(y: tuple) -> list[float]:
                return list(getter(y))
        if len(self._pickers) < MAX_VR_PLANS:
            self._pickers[key] = pick
        return pick

    def get_real(self, vrs: list[int]) -> list[float]:
        """``fmi2GetReal``: outputs from the cached output tuple by precomputed index; any
        other variable through pythonfmu's per-variable getters (same values)."""
        try:
            try:
                pick = self._pickers[tuple(vrs)]
            except KeyError:
                pick = self._output_picker(vrs)
            if pick is None:
                return super().get_real(vrs)
            y = self._y
            if y is None:
                y = self._y = self._compute_outputs()
            return pick(y)
        except BaseException as exc:  # the entry-point guard (_entry_point), inline
            self._before_fatal("get_real", exc)
            raise

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        """``fmi2SetReal``: inputs into the input buffer by precomputed index (the checks of
        the per-variable setter: finite values; outputs recomputed only if a value
        changed); any other variable through pythonfmu's per-variable setters."""
        try:
            try:
                idx = self._set_plans[tuple(vrs)]
            except KeyError:
                idx = self._plan(self._set_plans, vrs, self._input_vr)
            if idx is None:
                super().set_real(vrs, values)
                return
            u = self._u
            changed = False
            for j, value in zip(idx, values):
                value = float(value)
                if value != u[j]:  # NaN always differs, so it is always checked
                    if not math.isfinite(value):
                        self._fail(FmuInputError(
                            f"{self.instance_name}: input {self._input_names[j]} = {value!r} "
                            "is not a finite number"))
                    u[j] = value
                    changed = True
            if changed:
                self._y = None
        except BaseException as exc:  # the entry-point guard (_entry_point), inline
            self._before_fatal("set_real", exc)
            raise

    # ---- model calls -------------------------------------------------------------------
    def _compute_outputs(self) -> tuple:
        m = self.model
        m.set_inputs(self._u)
        return tuple(map(float, m.output(m.t, m.x, m.d, m.u)))

    def _report(self, message: str) -> None:
        """Send ``message`` to the importer's logger callback (status fmi2Error) and to the
        Python log (the in-process path)."""
        self.log(message, Fmi2Status.error)
        logger.error("%s", message)

    def _fail(self, exc: Exception) -> None:
        """Report ``exc`` and raise it (pythonfmu 0.7 returns fmi2Fatal to the importer)."""
        self._report(str(exc))
        exc.fmu_reported = True  # type: ignore[attr-defined]
        raise exc

    def _before_fatal(self, where: str, exc: BaseException) -> None:
        """Called when an exception leaves an FMI entry point: report it (unless done) and,
        under pythonfmu's C wrapper, add the references its error path takes away.

        pythonfmu 0.7's ``handle_py_exception`` releases the instance, its class and its log
        queue, and ``fmi2FreeInstance`` releases them a second time; the process then crashed
        later. One extra reference on each makes both releases balanced, so an importer may
        free the instance after the error (FMI allows no other call after fmi2Fatal).
        """
        if not getattr(exc, "fmu_reported", False):
            self._report(f"{self.instance_name}: {where} failed: {type(exc).__name__}: {exc}")
        if self._wrapped:
            import ctypes

            for obj in (self, type(self), self.log_queue):
                ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))

    def _check(self, p: Any) -> None:
        try:
            check_params(p, self.instance_name)
            self.model.validate_params(p)
        except ParameterError as exc:
            self._fail(exc)

    @property
    def inputs(self) -> tuple[float, ...]:
        """Current input buffer, in the order of ``model_class.inputs``."""
        return tuple(self._u)

    @property
    def outputs(self) -> tuple[float, ...]:
        """Current outputs, in the order of ``model_class.outputs``."""
        if self._y is None:
            self._y = self._compute_outputs()
        return self._y

    # ---- FMI calls ---------------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._start_time = float(start_time)
        self.model.reset(self._start_time)
        self._y = None

    def exit_initialization_mode(self) -> None:
        p = dataclasses.replace(self.model.p, **self._pending)
        self._check(p)
        try:
            self.model = self.model_class(p, name=self.instance_name)
        except ParameterError as exc:  # a check done only in the model's constructor
            self._fail(exc)
        self.model.reset(self._start_time)
        self._pending.clear()
        self._y = None
        self._initialized = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            m = self.model
            m.set_inputs(self._u)
            try:
                m.step(current_time, step_size)
            except Exception as exc:  # report whatever the model raised, then re-raise it
                self._report(f"{self.instance_name}: doStep(t={current_time!r}, "
                             f"h={step_size!r}) failed: {type(exc).__name__}: {exc}")
                exc.fmu_reported = True  # type: ignore[attr-defined]
                raise
            self._y = None
            return True
        except BaseException as exc:  # the entry-point guard (_entry_point), inline
            self._before_fatal("do_step", exc)
            raise

    # ---- FMU state ---------------------------------------------------------------------
    def _get_fmu_state(self) -> dict[str, Any]:
        return {"model": self.model.get_state(), "params": self.model.p,
                "pending": dict(self._pending), "u": list(self._u),
                "start_time": self._start_time, "initialized": self._initialized}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        self.model.set_state(state["model"])
        self.model.p = state["params"]
        self._pending = dict(state["pending"])
        self._u = list(state["u"])
        self._start_time = state["start_time"]
        self._initialized = state["initialized"]
        self._y = None

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        return pickle.loads(state)

    # ---- model description -------------------------------------------------------------
    def to_xml(self, model_options: dict[str, Any] | None = None) -> Element:
        """The model description, completed to pass ``fmpy.validation.validate_fmu``."""
        options = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True,
                   **(model_options or {})}
        root = super().to_xml(options)
        self._add_units(root)
        self._add_model_structure(root)
        return root

    def _add_units(self, root: Element) -> None:
        """``unit`` (and an exactly round-tripping ``start``) on every Real, and the
        ``<UnitDefinitions>`` of the units used."""
        variables = root.find("ModelVariables")
        by_name = {v.name: v for v in self.vars.values()}
        for sv in variables.findall("ScalarVariable"):
            real = sv.find("Real")
            if real is not None:
                real.set("unit", self._units[sv.get("name")])
                if real.get("start") is not None:
                    # pythonfmu writes 16 significant digits; repr round-trips exactly
                    real.set("start", repr(float(by_name[sv.get("name")].start)))
        used = sorted(set(self._units.values()))
        if not used:
            return
        defs = Element("UnitDefinitions")
        for name in used:
            unit = SubElement(defs, "Unit", {"name": name})
            bu = base_unit(name)
            if bu is not None:
                SubElement(unit, "BaseUnit", bu.attributes())
            else:
                logger.warning("unit %r has no base-unit decomposition", name)
        # schema order: ModelExchange?, CoSimulation?, UnitDefinitions?, TypeDefinitions?, ...
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, defs)

    def _add_model_structure(self, root: Element) -> None:
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        index = {v.name: i + 1 for i, v in enumerate(self.vars.values())}  # 1-based
        deps = self.feedthrough()
        outputs = SubElement(structure, "Outputs") if self._output_names else None
        for name in self._output_names:
            SubElement(outputs, "Unknown", {
                "index": str(index[name]),
                "dependencies": " ".join(str(index[i]) for i in deps[name])})
        if self._output_names:
            initial = SubElement(structure, "InitialUnknowns")
            for name in self._output_names:
                SubElement(initial, "Unknown", {"index": str(index[name])})

    @classmethod
    def feedthrough(cls) -> dict[str, tuple[str, ...]]:
        """Inputs each output depends on directly (within the same communication point).

        From the model's optional ``feedthrough`` class attribute (output name -> input
        names); outputs it does not list depend on every input (conservative).
        """
        inputs = tuple(port.name for port in cls.model_class.inputs)
        declared = getattr(cls.model_class, "feedthrough", None) or {}
        result = {}
        for port in cls.model_class.outputs:
            names = tuple(declared.get(port.name, inputs))
            unknown = set(names) - set(inputs)
            if unknown:
                raise ValueError(f"{cls.model_class.__name__}.feedthrough[{port.name!r}] "
                                 f"names unknown inputs {sorted(unknown)}")
            result[port.name] = tuple(n for n in inputs if n in names)
        return result


FMI_ENTRY_POINTS = ("setup_experiment", "enter_initialization_mode", "exit_initialization_mode",
                    "do_step", "terminate", "get_real", "get_integer", "get_boolean",
                    "get_string", "set_real", "set_integer", "set_boolean", "set_string",
                    "_get_fmu_state", "_set_fmu_state")
"""Methods pythonfmu's C wrapper calls on an instance (its ``PySlaveInstance``)."""

GUARDED_INLINE = ("do_step", "get_real", "set_real")
"""Entry points called every macro step: each has the guard of :func:`_entry_point` written in
its own body (one Python call less per call), so they are not wrapped."""


def _entry_point(method: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(method)
    def call(self: ComponentSlave, *args: Any) -> Any:
        try:
            return method(self, *args)
        except BaseException as exc:
            self._before_fatal(method.__name__, exc)
            raise
    return call


for _name in FMI_ENTRY_POINTS:
    if _name not in GUARDED_INLINE:
        setattr(ComponentSlave, _name, _entry_point(getattr(ComponentSlave, _name)))
del _name
