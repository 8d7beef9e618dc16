"""The one generic FMI 2.0 co-simulation adapter: any ``quadsim.components.base.Model`` as a pythonfmu
slave.

A concrete FMU is a subclass that sets :attr:`ComponentSlave.model_class`
(:func:`quadsim.fmus.adapters.adapter_class` makes one per catalogued component). Everything else is
generated here from the model's class attributes and its ``Params`` field metadata
(``quadsim.components.units.si``, ``switch``, ``choice``):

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

Call sequence (FMI 2.0, section 4.2.4) and what each call does here:

- ``fmi2Instantiate``: the model is created with default parameters;
- ``fmi2Set*`` on parameters: stored, checked at ``fmi2ExitInitializationMode``, which rebuilds
  ``Params`` (:func:`dataclasses.replace`), runs ``units.check_params`` and
  ``Model.validate_params`` (a ``units.ParameterError`` names the variable and the value), and
  re-creates and resets the model at the start time;
- ``fmi2DoStep(t, h)``: ``Model.step(t, h)`` with the inputs held (zero-order hold);
- ``fmi2GetReal`` on outputs: ``Model.output`` at the current time, state and inputs (direct
  feedthrough), cached until an input, a parameter, the state or the time changes;
  :meth:`ComponentSlave.set_real`/:meth:`ComponentSlave.get_real` map a value-reference list to
  buffer indices once (memoised), with the same values and checks as pythonfmu's path;
- ``fmi2Get/SetFMUstate``: the complete ``Model.get_state()``, the input buffer, the parameters
  and the call phase; ``fmi2SerializeFMUstate``/``fmi2DeSerializeFMUstate``: that state in the
  data-only format of :mod:`._state` (GUID, JSON payload, SHA-256). A state of another FMU, a
  corrupt one or one that does not fit the model is refused and changes nothing; since
  pythonfmu reads it on the class, the class returns a marker (:class:`RefusedState`), which
  the FMU's linux64 binary layer (``fmus/pythonfmu_shim.c``) turns into ``fmi2Error`` from
  ``fmi2DeSerializeFMUstate``, with the reason logged for the calling instance, which stays
  usable; without that layer (the win64 binary, FMUs built without a C compiler) the
  ``fmi2SetFMUstate`` that would apply the marker fails, naming the instance and the reason.

Refused (the FMI 2.0 co-simulation state machine; phases *instantiated*, *initialisation*,
*stepping*, *terminated*), with a message naming the instance, the call and what is wrong:

- ``fmi2SetupExperiment``/``fmi2EnterInitializationMode`` other than once, in *instantiated*;
  ``fmi2ExitInitializationMode`` outside *initialisation*;
- ``fmi2DoStep`` outside *stepping*; a step size that is zero, negative or not finite; a
  communication point that is not finite;
- ``fmi2Get*`` in *instantiated*;
- ``fmi2Set*`` in *terminated*; on an output or local variable; on a fixed parameter in
  *stepping*; a NaN or infinite Real input or parameter;
- a value reference the FMU does not have, or of the wrong type.

A refused call changes nothing and the instance stays usable. Through pythonfmu 0.7's C wrapper
every refusal but that of ``fmi2DeSerializeFMUstate`` (above) returns ``fmi2Fatal`` (the
wrapper maps any Python exception to it; no refused call can return ``fmi2Error``), after the message was sent to the FMI logger with status
``fmi2Error``; in-process (:class:`quadsim.orchestrator.cosim.slaves.LocalSlave`) the exception
itself is the error. The native twins return ``fmi2Error`` for the same calls. A step that makes
an output non-finite is not refused here: the master names the component, and the receiving FMU
refuses the non-finite input.

XML: :meth:`ComponentSlave.to_xml` adds what pythonfmu 0.7 leaves out (FMI 2.0 sections 2.2.2
to 2.2.8): units with their ``<BaseUnit>`` exponents and display units (:mod:`._units`),
``min``/``max`` (the ``Params`` bounds that ``units.check_params`` enforces, and
:attr:`ComponentSlave.variable_bounds`), one Enumeration type per ``choice`` parameter, the
``<DefaultExperiment>`` (0 to 150 s, 1 ms), descriptions in plain words (:func:`plain_text`),
output dependencies (the model's ``feedthrough``, else every input) and ``<InitialUnknowns>``.
The GUID is name-based (:meth:`ComponentSlave.fmu_guid`): the same for every instance of the
same code. docs/design-notes.md records the pythonfmu 0.7 behaviour these choices rest on.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import logging
import math
import operator
import re
import sys
import uuid
import weakref
from pathlib import Path
from typing import Any, Callable, ClassVar
from xml.etree.ElementTree import Element, SubElement

from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.fmi2slave import Fmi2Slave
from pythonfmu.variables import Boolean, Integer, Real, ScalarVariable, String

from ..components.base import Model
from ..components.units import ParameterError, check_params, fields_of, is_tunable

from ._carried import check_carried
from ._state import Omitted, StateFormatError, decode_state, encode_state
from ._units import base_unit, display_units

__all__ = ["ComponentSlave", "FmuInputError", "FmuCallError", "GAIN_PREFIXES", "STATE_PREFIX",
           "DISCRETE_PREFIX", "DEFAULT_STEP_SIZE", "DEFAULT_STOP_TIME", "FMI_ENTRY_POINTS",
           "INSTANTIATED", "INITIALIZATION", "STEPPING", "TERMINATED", "plain_text"]

logger = logging.getLogger(__name__)

GAIN_PREFIXES = ("Kp_", "Ki_", "Kd_")
"""Parameters with these name prefixes are controller gains: variability ``tunable``
(a gain is tunable because the tuning tools retune it). A parameter declared
``tunable`` in its field metadata (``units.si(..., tunable=True)``: a fault or a wind that a run
changes mid-flight) is tunable too."""

STATE_PREFIX = "state."
DISCRETE_PREFIX = "discrete."
DIMENSIONLESS = "1"
DEFAULT_STEP_SIZE = 1e-3  # s, the thesis logging and digital-controller period
DEFAULT_STOP_TIME = 150.0  # s, the thesis's closed-loop flight (its reference profiles end there)
GUID_NAMESPACE = uuid.UUID("5d1c2f0e-8a4b-5c3e-9f61-0b7a2e4d9c13")
"""Namespace of the FMUs' name-based GUIDs (:meth:`ComponentSlave.fmu_guid`)."""
PACKED_PACKAGE = re.compile(r"_quadsim_[a-z0-9]+_([0-9a-f]{12})")
# call phases of the FMI 2.0 co-simulation state machine (module docstring)
INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED = range(4)
PHASE_TEXT = ("before fmi2EnterInitializationMode", "in initialisation mode",
              "after initialisation", "after fmi2Terminate")
MAX_VR_PLANS = 64  # memoised value-reference lists per instance (get and set, each)
AUTHOR = "quadsim contributors; models after N. Ferry, RIT MSc thesis (2017)"
LICENSE = "BSD-3-Clause"


class FmuInputError(ValueError):
    """An input value the model cannot use (NaN or infinite); the message names the variable,
    the instance and the value."""

    def __repr__(self) -> str:  # pythonfmu's C wrapper logs repr(exception): the plain message
        return str(self)


class FmuCallError(FmuInputError):
    """A call the FMI 2.0 state machine does not allow here (wrong phase, bad step size,
    unknown value reference, wrong type, a variable that cannot be set); the message names the
    instance, the call and what is wrong."""


def plain_text(text: str | None) -> str | None:
    """``text`` without references to sections of a document users do not have: ``(Q8)``,
    ``(spec 3.7)``, ``, Q13`` and the like are removed, the rest kept."""
    if not text:
        return text
    # Q-numbers, "spec 3", and dotted section numbers (3.7, 3.6(b)); not plain numbers
    # ("(0,0,g)", "min(u, 0)") nor years ("(2017)")
    ref = (r"(?:Q\d+|spec\s+\d{1,2}(?:\.\d+)*(?:\([a-z]\))?"
           r"|\d{1,2}\.\d+(?:\.\d+)*(?:\([a-z]\))?)")
    out = re.sub(rf"\s*\((?:{ref}(?:\s*(?:,|;|and|to)\s*{ref})*)\)", "", text)
    out = re.sub(rf"[,;]\s*{ref}(?=[),;]|$)", "", out)
    return re.sub(r"\s{2,}", " ", out).strip()


@functools.lru_cache(maxsize=None)
def _code_digest() -> str:
    """12 hex digits naming the code of this copy of the adapter: the digest in the packed
    package's name inside a built FMU (``_quadsim_motor_<digest>``, see fmus/build.py), else a
    SHA-256 over this copy's ``components/`` and ``fmus/`` sources."""
    top = __name__.split(".")[0]
    m = PACKED_PACKAGE.fullmatch(top)
    if m:
        return m.group(1)
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256((_project_version() or "").encode())
    for d in ("components", "fmus"):
        for f in sorted((root / d).rglob("*.py")):
            if "__pycache__" in f.parts:
                continue
            h.update(f.relative_to(root).as_posix().encode() + b"\0")
            h.update(f.read_bytes())
    return h.hexdigest()[:12]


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


ROTOR_SPEED = re.compile(r"omega(_cmd)?(_\d)?$|w$")
"""Names of the rotor-speed variables (shown in rpm): ``omega``, ``omega_1``..``omega_4``,
``omega_cmd``, ``omega_cmd_1``.., and the motor's speed state ``w``."""


def _item_name(text: str, value: int) -> str:
    """An Enumeration item name from an option's description: its words before any
    parenthesis, lower case, joined by underscores (``"speed loop"`` -> ``speed_loop``)."""
    words = re.findall(r"[A-Za-z0-9]+", text.split("(")[0])
    return "_".join(w.lower() for w in words) or f"value_{value}"


class RefusedState:
    """What ``fmi2DeSerializeFMUstate`` returns for bytes it refused when it cannot tell which
    instance asked (see :meth:`ComponentSlave._fmu_state_from_bytes`). The FMU's linux64
    binary layer (``fmus/pythonfmu_shim.c``, which reads ``reason``) frees it and returns
    ``fmi2Error``; where there is no such layer, ``fmi2SetFMUstate`` with it is refused with
    ``reason``. Either way nothing is applied."""

    __slots__ = ("reason",)

    def __init__(self, reason: str) -> None:
        self.reason = reason


def _conforms(live: Any, saved: Any, depth: int = 0) -> str:
    """Why ``saved`` (a value read back from a serialized state) cannot stand for ``live`` (the
    model's value of the same attribute now), or "" if it can: the same container types and
    lengths, numbers for numbers, generators of the same kind. ``None`` and parameter sets
    (caches keyed by the parameters) may stand for each other; omitted caches stand for any."""
    if isinstance(saved, Omitted) or live is saved:
        return ""
    if depth > 8:
        return ""
    if live is None or saved is None or dataclasses.is_dataclass(live):
        ok = saved is None or live is None or type(saved) is type(live)
        return "" if ok else f"{type(saved).__name__} where the model has {type(live).__name__}"
    if type(live) is not type(saved):
        return f"{type(saved).__name__} where the model has {type(live).__name__}"
    if isinstance(live, (list, tuple)):
        if len(live) != len(saved):
            return f"{len(saved)} entries where the model has {len(live)}"
        for a, b in zip(live, saved):
            problem = _conforms(a, b, depth + 1)
            if problem:
                return problem
    elif isinstance(live, dict):
        if set(live) != set(saved):
            return "its keys differ from the model's"
    elif type(live).__name__ == "Generator":
        if type(live.bit_generator) is not type(saved.bit_generator):
            return "a random generator of another kind"
    return ""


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
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=DEFAULT_STOP_TIME,
                                           step_size=DEFAULT_STEP_SIZE)
    fmu_description: ClassVar[str | None] = None
    """The model description's ``description`` (default: the model docstring's summary)."""
    variable_bounds: ClassVar[dict[str, tuple[float | None, float | None]]] = {}
    """Inputs, outputs and states -> (min, max) declared in the model description (None: no
    bound); parameters take theirs from the ``Params`` field metadata. The model class may add
    to them with its own ``bounds`` attribute."""
    variable_descriptions: ClassVar[dict[str, str]] = {}
    """Variable name -> description replacing the model's (for text that needs a rewording)."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        _hold_module_dict(cls.__module__)
        cls._wrapped_instances = weakref.WeakSet()  # this class's instances under the C wrapper

    @classmethod
    def fmu_guid(cls) -> str:
        """The FMU's GUID: a name-based UUID (RFC 4122 version 5) of the model identifier and
        the digest of the code it runs, so the model description and the running code agree on
        it (a serialized state records it) and every change of the code changes it."""
        return str(uuid.uuid5(GUID_NAMESPACE, f"{cls.__name__}/{_code_digest()}"))

    def __init__(self, **kwargs: Any) -> None:
        if "logger" in kwargs:  # under pythonfmu's C wrapper: is this the FMU's own code?
            check_carried(kwargs.get("resources"), kwargs.get("instance_name", "?"))
        super().__init__(**kwargs)
        self._wrapped = "logger" in kwargs  # created by pythonfmu's C wrapper (not in-process)
        if self._wrapped:
            type(self)._wrapped_instances.add(self)
        mc = self.model_class
        self.guid = self.fmu_guid()
        if getattr(type(self), "description", None) is None:
            module = sys.modules.get(mc.__module__)
            self.description = plain_text(
                self.fmu_description or _first_line(mc.__doc__)
                or _first_line(getattr(module, "__doc__", None)))
        self.version = _project_version()
        self.model: Model = mc(name=self.instance_name)
        self._pending: dict[str, Any] = {}
        self._u: list[float] = [float(port.start) for port in mc.inputs]
        self._y: tuple | None = None
        self._start_time = 0.0
        self._phase = INSTANTIATED
        self._describing = False  # to_xml reads start values before initialisation
        self._experiment_set = False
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
            # the description in plain words (the sources are sections of the project's
            # engineering notes, which users do not have: they are not appended)
            text = self._description(f.name, f.metadata.get("description") or f.name)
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
                           variability=Fmi2Variability.continuous,
                           description=self._description(port.name, port.description),
                           getter=self._input_getter(j), setter=self._input_setter(j)),
                      port.unit)
        for j, port in enumerate(self.model_class.outputs):
            self._add(Real(port.name, causality=Fmi2Causality.output,
                           variability=Fmi2Variability.continuous,
                           initial=Fmi2Initial.calculated,
                           description=self._description(port.name, port.description),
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
                local = self._local_name(prefix, name)
                self._add(Real(local, causality=Fmi2Causality.local,
                               variability=variability, initial=Fmi2Initial.calculated,
                               description=self._description(local, f"{kind} state {name}"),
                               getter=self._state_getter(attr, j)),
                          units[j])

    def _description(self, name: str, text: str) -> str:
        """The description of variable ``name``: the adapter's rewording if it has one, else
        ``text`` without references to documents users do not have."""
        return self.variable_descriptions.get(name) or plain_text(text) or name

    # ---- getters / setters (closures over one index or name) -----------------------------
    def _param_getter(self, name: str) -> Callable[[], Any]:
        def get() -> Any:
            return self._pending.get(name, getattr(self.model.p, name))
        return get

    def _param_setter(self, name: str, kind: str, tunable: bool) -> Callable[[Any], None]:
        convert = {"bool": bool, "int": int}.get(kind, float)

        def set_(value: Any) -> None:
            value = convert(value)
            if kind == "real" and not math.isfinite(value):
                self._fail(FmuInputError(f"{self.instance_name}: parameter {name} = {value!r} "
                                         "is not a finite number"))
            if self._phase >= STEPPING:
                # only tunable parameters may change after initialisation (FMI 2.0, 2.2.7)
                if not tunable:
                    self._fail(FmuCallError(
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
        other variable through the per-variable getters (same values)."""
        try:
            if self._phase == INSTANTIATED and not self._describing:
                self._refuse_get("fmi2GetReal")
            try:
                pick = self._pickers[tuple(vrs)]
            except KeyError:
                pick = self._output_picker(vrs)
            if pick is None:
                return [float(v.getter()) for v in self._lookup("fmi2GetReal", vrs, Real)]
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
        changed); any other variable through the per-variable setters. A refused call
        changes nothing."""
        try:
            if self._phase == TERMINATED:
                self._refuse_set("fmi2SetReal")
            try:
                idx = self._set_plans[tuple(vrs)]
            except KeyError:
                idx = self._plan(self._set_plans, vrs, self._input_vr)
            if idx is None:
                self._set_each("fmi2SetReal", vrs, values, Real)
                return
            u = self._u
            undo: list[tuple[int, float]] = []
            for j, value in zip(idx, values):
                value = float(value)
                if value != u[j]:  # NaN always differs, so it is always checked
                    if not math.isfinite(value):
                        for k, old in undo:  # a refused call changes nothing
                            u[k] = old
                        self._fail(FmuInputError(
                            f"{self.instance_name}: input {self._input_names[j]} = {value!r} "
                            "is not a finite number"))
                    undo.append((j, u[j]))
                    u[j] = value
            if undo:
                self._y = None
        except BaseException as exc:  # the entry-point guard (_entry_point), inline
            self._before_fatal("set_real", exc)
            raise

    # ---- the other value calls (parameters, states; pythonfmu's per-variable path) ---------
    _KIND_NAMES = {Real: "Real", Integer: "Integer", Boolean: "Boolean", String: "String"}

    def _lookup(self, call: str, vrs: Any, kind: type) -> list[ScalarVariable]:
        """The variables of ``vrs``; :class:`FmuCallError` for a value reference the FMU does
        not have or a variable of another type than ``kind``."""
        out = []
        for vr in vrs:
            var = self.vars.get(vr)
            if var is None:
                self._fail(FmuCallError(
                    f"{self.instance_name}: {call}: no variable has value reference {vr!r} "
                    f"(this FMU's value references are 0 to {len(self.vars) - 1})"))
            if not isinstance(var, kind):
                have = next((n for t, n in self._KIND_NAMES.items() if isinstance(var, t)), "?")
                self._fail(FmuCallError(
                    f"{self.instance_name}: {call}: variable {var.name} (value reference {vr}) "
                    f"is {'an' if have[0] in 'AEIOU' else 'a'} {have}, not "
                    f"{'an' if self._KIND_NAMES[kind][0] in 'AEIOU' else 'a'} "
                    f"{self._KIND_NAMES[kind]}"))
            out.append(var)
        return out

    def _refuse_get(self, call: str) -> None:
        self._fail(FmuCallError(
            f"{self.instance_name}: {call} called {PHASE_TEXT[self._phase]}: values exist from "
            "initialisation mode on (call fmi2EnterInitializationMode first)"))

    def _refuse_set(self, call: str) -> None:
        self._fail(FmuCallError(f"{self.instance_name}: {call} called after fmi2Terminate: no "
                                "variable can be set any more"))

    def _set_each(self, call: str, vrs: Any, values: Any, kind: type) -> None:
        """Set ``vrs`` one by one after checking them all (a refused call changes nothing,
        except a parameter check that only the setter can make)."""
        if self._phase == TERMINATED:
            self._refuse_set(call)
        variables = self._lookup(call, vrs, kind)
        for var in variables:
            causality = var.causality
            if causality in (Fmi2Causality.output, Fmi2Causality.local) or var.setter is None:
                what = "an output" if causality == Fmi2Causality.output else "a state"
                settable = ", ".join(v.name for v in self.vars.values()
                                     if v.causality in (Fmi2Causality.parameter,
                                                        Fmi2Causality.input)
                                     and isinstance(v, kind))
                self._fail(FmuCallError(
                    f"{self.instance_name}: {call}: {var.name} is {what} and cannot be set; "
                    f"the {self._KIND_NAMES[kind]} variables that can be set are: "
                    f"{settable or 'none'}"))
            if (self._phase >= STEPPING and causality == Fmi2Causality.parameter
                    and var.variability != Fmi2Variability.tunable):
                self._fail(FmuCallError(
                    f"{self.instance_name}: parameter {var.name} is fixed and cannot be set "
                    "after initialisation (only the tunable gains can)"))
        if kind is Real:
            for var, value in zip(variables, values):
                if not math.isfinite(float(value)):
                    what = "input" if var.causality == Fmi2Causality.input else "parameter"
                    self._fail(FmuInputError(f"{self.instance_name}: {what} {var.name} = "
                                             f"{float(value)!r} is not a finite number"))
        for var, value in zip(variables, values):
            var.setter(value)

    def _get_each(self, call: str, vrs: Any, kind: type, convert: Callable) -> list:
        if self._phase == INSTANTIATED and not self._describing:
            self._refuse_get(call)
        return [convert(v.getter()) for v in self._lookup(call, vrs, kind)]

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get_each("fmi2GetInteger", vrs, Integer, int)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get_each("fmi2GetBoolean", vrs, Boolean, bool)

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._get_each("fmi2GetString", vrs, String, str)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set_each("fmi2SetInteger", vrs, values, Integer)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set_each("fmi2SetBoolean", vrs, values, Boolean)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._set_each("fmi2SetString", vrs, values, String)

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
    def _require(self, call: str, *phases: int) -> None:
        """:class:`FmuCallError` unless the instance is in one of ``phases``."""
        if self._phase not in phases:
            hint = {INSTANTIATED: "", TERMINATED: " (the instance has terminated: free it or "
                                                  "reset it)"}.get(self._phase, "")
            if self._phase == INSTANTIATED and STEPPING in phases:
                hint = (" (call fmi2EnterInitializationMode and fmi2ExitInitializationMode "
                        "first)")
            elif self._phase == INITIALIZATION and STEPPING in phases:
                hint = " (call fmi2ExitInitializationMode first)"
            self._fail(FmuCallError(f"{self.instance_name}: {call} called "
                                    f"{PHASE_TEXT[self._phase]}: not allowed{hint}"))

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._require("fmi2SetupExperiment", INSTANTIATED)
        if self._experiment_set:
            self._fail(FmuCallError(f"{self.instance_name}: fmi2SetupExperiment called twice"))
        if not math.isfinite(float(start_time)):
            self._fail(FmuCallError(f"{self.instance_name}: fmi2SetupExperiment: the start "
                                    f"time {start_time!r} is not a finite number"))
        self._start_time = float(start_time)
        self._experiment_set = True
        self.model.reset(self._start_time)
        self._y = None

    def enter_initialization_mode(self) -> None:
        self._require("fmi2EnterInitializationMode", INSTANTIATED)
        self._phase = INITIALIZATION

    def exit_initialization_mode(self) -> None:
        self._require("fmi2ExitInitializationMode", INITIALIZATION)
        p = dataclasses.replace(self.model.p, **self._pending)
        self._check(p)
        try:
            self.model = self.model_class(p, name=self.instance_name)
        except ParameterError as exc:  # a check done only in the model's constructor
            self._fail(exc)
        self.model.reset(self._start_time)
        self._pending.clear()
        self._y = None
        self._phase = STEPPING

    def terminate(self) -> None:
        self._require("fmi2Terminate", STEPPING)
        self._phase = TERMINATED

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            if self._phase != STEPPING:
                self._require("fmi2DoStep", STEPPING)
            if not (step_size > 0.0 and step_size < math.inf) or current_time - current_time:
                self._refuse_step(current_time, step_size)
            m = self.model
            if self._step_checked != (step_size, m.p) and self._too_long(current_time, step_size):
                return False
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

    _step_checked: tuple[float, Any] | None = None  # (h, parameters) last found short enough

    def _too_long(self, t: float, h: float) -> bool:
        """A step of more inner intervals than the model allows (base.MAX_INNER_STEPS) is
        refused with fmi2Error and logged, the instance staying usable; else remembered."""
        refusal = self.model.step_refusal(h)
        if refusal is None:
            self._step_checked = (h, self.model.p)
            return False
        self._report(f"{self.instance_name}: fmi2DoStep(t={t!r}, h={h!r}) refused: {refusal}")
        return True

    def _refuse_step(self, t: float, h: float) -> None:
        if not math.isfinite(t):
            what = f"the communication point t = {t!r} is not a finite number"
        else:
            what = (f"the step size h = {h!r} s is not positive" if not h > 0.0
                    else f"the step size h = {h!r} s is not finite")
        self._fail(FmuCallError(f"{self.instance_name}: fmi2DoStep(t={t!r}, h={h!r}) refused: "
                                f"{what}; the communication step must be a positive, finite "
                                "number of seconds"))

    # ---- FMU state ---------------------------------------------------------------------
    def _get_fmu_state(self) -> dict[str, Any]:
        return {"model": self.model.get_state(), "params": self.model.p,
                "pending": dict(self._pending), "u": list(self._u),
                "start_time": self._start_time, "phase": self._phase,
                "experiment_set": self._experiment_set}

    def _set_fmu_state(self, state: Any) -> None:
        """Restore a state of :meth:`_get_fmu_state` (or one read back by
        :meth:`_fmu_state_from_bytes`), after checking it fits this model: nothing is changed
        if it does not."""
        self._check_state(state)
        model_state = {k: v for k, v in state["model"].items() if not isinstance(v, Omitted)}
        p = state["params"]
        if p is not self.model.p:  # a state of other parameters: the model's caches go
            self.model = self.model_class(p, name=self.instance_name)
        self.model.set_state(model_state)
        self.model.p = p
        self._pending = dict(state["pending"])
        self._u = list(state["u"])
        self._start_time = state["start_time"]
        self._phase = state["phase"]
        self._experiment_set = state["experiment_set"]
        self._y = None

    STATE_KEYS = ("model", "params", "pending", "u", "start_time", "phase", "experiment_set")

    def _check_state(self, state: Any) -> None:
        """:class:`quadsim.fmus._state.StateFormatError` unless ``state`` has this model's shape:
        the keys of :meth:`_get_fmu_state`, this model's attributes with values of the types
        and lengths they have now, valid parameters, finite inputs."""
        name = self.instance_name

        def bad(what: str) -> None:
            self._fail(StateFormatError(f"{name}: the FMU state does not fit this "
                                        f"{self.model_class.__name__} model: {what}"))

        if isinstance(state, RefusedState):
            self._fail(StateFormatError(f"{name}: fmi2SetFMUstate refused the state: "
                                        f"{state.reason}"))
        if not isinstance(state, dict) or set(state) != set(self.STATE_KEYS):
            bad("not a state of this adapter (its entries differ)")
        if not isinstance(state["params"], self.model_class.Params):
            bad("no parameter set of this model")
        try:
            check_params(state["params"], name)
            self.model.validate_params(state["params"])
        except ParameterError as exc:
            bad(str(exc))
        if state["phase"] not in (INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED) \
                or type(state["phase"]) is not int:
            bad(f"an unknown call phase {state['phase']!r}")
        if type(state["experiment_set"]) is not bool:
            bad("a malformed experiment flag")
        if type(state["start_time"]) is not float or not math.isfinite(state["start_time"]):
            bad("a start time that is not a finite number")
        u = state["u"]
        if (not isinstance(u, list) or len(u) != len(self._u)
                or not all(type(v) is float and math.isfinite(v) for v in u)):
            bad(f"the inputs are not {len(self._u)} finite numbers")
        pending = state["pending"]
        fields = {f.name for f in fields_of(self.model_class.Params)}
        if not isinstance(pending, dict) or not set(pending) <= fields:
            bad("pending values of unknown parameters")
        live = self.model.get_state()
        saved = state["model"]
        # the public attributes (time, states, inputs, generators, ...) must match; private
        # ones are caches a model may create on first use, so either side may lack them
        public = {k for k in live if not k.startswith("_")}
        if not isinstance(saved, dict) or not all(isinstance(k, str) for k in saved) \
                or {k for k in saved if not k.startswith("_")} != public:
            bad("its model attributes differ from this model's")
        for key, value in saved.items():
            problem = _conforms(live[key], value) if key in live else ""
            if problem:
                bad(f"attribute {key}: {problem}")

    @classmethod
    def _fmu_state_to_bytes(cls, state: dict[str, Any]) -> bytes:
        """``fmi2SerializeFMUstate``: the data-only format of :mod:`._state`."""
        if isinstance(state, RefusedState):
            return b""  # (no exception here: see _fmu_state_from_bytes) read back: refused
        return encode_state(state, cls.fmu_guid(), cls.model_class.Params)

    @classmethod
    def _fmu_state_from_bytes(cls, data: bytes) -> dict[str, Any]:
        """``fmi2DeSerializeFMUstate``: the state in ``data``, or
        :class:`quadsim.fmus._state.StateFormatError` (reported through the FMI logger of the
        instance this call came through) for a state of another FMU, a truncated, corrupt or
        modified one, or one this format cannot hold. Nothing but plain data is created."""
        try:
            return decode_state(data, cls.fmu_guid(), cls.model_class.Params)
        except Exception as exc:
            reason = str(exc)
        # pythonfmu calls this on the class, not on the instance the call came through, and
        # which instance that was cannot be told from here (measured with pythonfmu 0.7: the
        # class's instances, and the log queue the wrapper flushes, need not be the caller's).
        # A message queued on the wrong instance would reach another importer's log, and the
        # wrapper's error path would release another instance's references. So under the C
        # wrapper the refusal is returned as a marker: the FMU's binary layer, which knows the
        # calling instance, refuses it with fmi2Error and logs this reason for that instance;
        # without the layer, fmi2SetFMUstate, which comes through the instance, refuses it
        # (:meth:`_check_state`). In-process there is no wrapper: the call raises.
        if cls.__dict__.get("_wrapped_instances"):
            logger.error("fmi2DeSerializeFMUstate: refused state: %s", reason)
            return RefusedState(reason)
        message = f"fmi2DeSerializeFMUstate refused the state: {reason}"
        logger.error("%s", message)
        raise StateFormatError(message)

    # ---- model description -------------------------------------------------------------
    def to_xml(self, model_options: dict[str, Any] | None = None) -> Element:
        """The model description, completed to pass ``fmpy.validation.validate_fmu``."""
        options = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True,
                   **(model_options or {})}
        self._describing = True  # pythonfmu reads the start values through get_*
        try:
            root = super().to_xml(options)
        finally:
            self._describing = False
        self._complete_variables(root)
        self._add_model_structure(root)
        return root

    def _bounds(self) -> dict[str, tuple[float | None, float | None]]:
        """Variable name -> (min, max): parameters from their field metadata, the other
        variables from :attr:`variable_bounds` and the model's optional ``bounds``."""
        out = {**self.variable_bounds, **getattr(self.model_class, "bounds", {})}
        for f in fields_of(self.model_class.Params):
            lo, hi = f.metadata.get("min"), f.metadata.get("max")
            if lo is None and hi is None and f.name in out:
                continue  # declared by the adapter (a bound the model checks itself)
            if lo is None and f.metadata.get("nonnegative"):
                lo = 0.0
            if lo is not None or hi is not None:
                out[f.name] = (lo, hi)
        return out

    @staticmethod
    def display_unit(name: str, unit: str) -> str | None:
        """The display unit of variable ``name`` in ``unit``: rotor speeds (``omega*``, the
        motor's state ``w``) in rpm, other angular rates in deg/s, angles in deg, charges in
        mA.h; None for the other units."""
        choices = dict(display_units(unit))
        if not choices:
            return None
        if unit == "rad/s":
            return "rpm" if ROTOR_SPEED.match(name) else "deg/s"
        return next(iter(choices))

    def _enumerations(self) -> dict[str, tuple[str, str, list[tuple[str, int, str]]]]:
        """Integer parameter -> (type name, description, items (name, value, description)) for
        every ``choice`` field with named options."""
        out = {}
        model = self.model_class.__name__
        for f in fields_of(self.model_class.Params):
            options = f.metadata.get("options")
            if f.metadata.get("kind") != "int" or not options:
                continue
            labels = f.metadata.get("labels") or {}
            items = [(labels.get(k) or _item_name(v, k), int(k), plain_text(v) or str(v))
                     for k, v in sorted(options.items())]
            text = self._description(f.name, f.metadata.get("description") or f.name)
            out[f.name] = (f"{model}.{f.name}", text, items)
        return out

    def _complete_variables(self, root: Element) -> None:
        """``unit``, ``displayUnit``, ``min``/``max`` (and an exactly round-tripping
        ``start``) on every Real; Enumeration types for the choice parameters; and the
        ``<UnitDefinitions>`` (with display units) and ``<TypeDefinitions>`` they use."""
        variables = root.find("ModelVariables")
        by_name = {v.name: v for v in self.vars.values()}
        bounds = self._bounds()
        enums = self._enumerations()
        for sv in variables.findall("ScalarVariable"):
            name = sv.get("name")
            real = sv.find("Real")
            if real is not None:
                unit = self._units[name]
                real.set("unit", unit)
                shown = self.display_unit(name, unit)
                if shown is not None:
                    real.set("displayUnit", shown)
                if real.get("start") is not None:
                    # pythonfmu writes 16 significant digits; repr round-trips exactly
                    real.set("start", repr(float(by_name[name].start)))
            integer = sv.find("Integer")
            if integer is not None and name in enums:
                # an Enumeration is set and read with fmi2SetInteger/fmi2GetInteger
                sv.remove(integer)
                attrib = {"declaredType": enums[name][0]}
                if integer.get("start") is not None:
                    attrib["start"] = integer.get("start")
                SubElement(sv, "Enumeration", attrib)
            typed = real if real is not None else (
                integer if integer is not None and name not in enums else None)
            lo, hi = bounds.get(name, (None, None))
            if typed is not None:
                fmt = repr if real is not None else (lambda v: str(int(v)))
                if lo is not None:
                    typed.set("min", fmt(float(lo) if real is not None else lo))
                if hi is not None:
                    typed.set("max", fmt(float(hi) if real is not None else hi))
        # schema order: ModelExchange?, CoSimulation?, UnitDefinitions?, TypeDefinitions?, ...
        position = list(root).index(root.find("CoSimulation")) + 1
        used = sorted(set(self._units.values()))
        if used:
            defs = Element("UnitDefinitions")
            for name in used:
                unit = SubElement(defs, "Unit", {"name": name})
                bu = base_unit(name)
                if bu is not None:
                    SubElement(unit, "BaseUnit", bu.attributes())
                else:
                    logger.warning("unit %r has no base-unit decomposition", name)
                for shown, factor in display_units(name):
                    SubElement(unit, "DisplayUnit", {"name": shown, "factor": repr(factor)})
            root.insert(position, defs)
            position += 1
        if enums:
            types = Element("TypeDefinitions")
            for type_name, text, items in enums.values():
                simple = SubElement(types, "SimpleType", {"name": type_name,
                                                          "description": text})
                enum = SubElement(simple, "Enumeration")
                for item, value, about in items:
                    SubElement(enum, "Item", {"name": item, "value": str(value),
                                              "description": about})
            root.insert(position, types)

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
