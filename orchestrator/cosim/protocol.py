"""What the master needs from one component instance: the :class:`Slave` protocol.

Two implementations ship (:mod:`.slaves`): ``FmuSlave`` (any FMI 2.0 co-simulation FMU, through
fmpy) and ``LocalSlave`` (a pythonfmu adapter class in this process); :class:`SignalSource`
(:mod:`.signals`) is a third, for scheduled inputs. A slave of your own subclasses
:class:`SlaveBase` and implements the lifecycle, ``set_inputs``/``get_outputs`` and
``do_step``; the base class provides the rest.

Types. Real values move through float64 buffers (``bind_inputs``/``bind_outputs``, the fast
path); Integer, Boolean and String values through ``set_typed``/``get_typed``. An Enumeration
variable is an Integer here, as FMI 2.0 transports it.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

__all__ = ["Slave", "SlaveBase", "VALUE_TYPES", "exchange_type"]

VALUE_TYPES = ("Real", "Integer", "Boolean", "String")
"""The FMI 2.0 value types the master moves (Enumeration travels as Integer)."""


#: FMI 3.0 variable types exchanged as FMI 2.0's Real and Integer
_FMI3_KINDS = {"Float64": "Real", "Float32": "Real", **{t: "Integer" for t in (
    "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")}}


def exchange_type(fmi_type: str) -> str:
    """The type a variable is exchanged as: ``Enumeration`` -> ``Integer``; FMI 3.0's
    Float64/Float32 -> ``Real`` and its integer types -> ``Integer``; others as given."""
    if fmi_type == "Enumeration":
        return "Integer"
    return _FMI3_KINDS.get(fmi_type, fmi_type)


@runtime_checkable
class Slave(Protocol):
    """One component instance under the master (FMU, in-process adapter or signal source).

    The master calls, in this order: ``setup_experiment``, ``enter_initialization_mode``,
    ``set_values``, ``exit_initialization_mode``; then per step ``set_inputs``/``set_typed``,
    ``do_step``, ``get_outputs``/``get_typed``; finally ``terminate`` and ``free``, whatever
    happened.
    """

    instance_name: str
    output_names: Sequence[str]
    """Every output variable, in declaration order (the default recording)."""

    def variable_type(self, name: str) -> str | None:
        """``Real``, ``Integer``, ``Boolean`` or ``String`` of variable ``name`` (None: no
        such variable)."""

    def input_names(self) -> Sequence[str]:
        """Every input variable."""

    def setup_experiment(self, t0: float) -> None:
        """Set the start time, s."""

    def enter_initialization_mode(self) -> None:
        """Enter FMI initialisation mode."""

    def set_values(self, values: Mapping[str, Any]) -> None:
        """Set parameters and start values by variable name (any type)."""

    def exit_initialization_mode(self) -> None:
        """Leave initialisation mode (parameter checks happen here)."""

    def set_inputs(self, names: Sequence[str], values: Sequence[float]) -> None:
        """Set Real inputs."""

    def get_outputs(self, names: Sequence[str]) -> Sequence[float]:
        """Get Real variables."""

    def set_typed(self, kind: str, names: Sequence[str], values: Sequence[Any]) -> None:
        """Set Integer, Boolean or String inputs (``kind`` names the type)."""

    def get_typed(self, kind: str, names: Sequence[str]) -> list[Any]:
        """Get Integer, Boolean or String variables."""

    def bind_inputs(self, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
        """A callable that sends the float64 buffer ``buf`` to the Real inputs ``names``."""

    def bind_outputs(self, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
        """A callable that reads the Real variables ``names`` into the float64 ``buf``."""

    def do_step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h`` (s); raise on failure."""

    def terminate(self) -> None:
        """End the simulation."""

    def free(self) -> None:
        """Release every resource."""


class SlaveBase:
    """Defaults for the optional parts of :class:`Slave`: buffer binding through
    ``set_inputs``/``get_outputs``, no typed variables, nothing to set up or release.

    Subclasses set ``instance_name`` and ``output_names`` and implement ``set_inputs``,
    ``get_outputs`` and ``do_step``; they override the rest as needed.
    """

    instance_name: str = ""
    output_names: Sequence[str] = ()

    def variable_type(self, name: str) -> str | None:
        return "Real" if name in self.output_names or name in self.input_names() else None

    def input_names(self) -> Sequence[str]:
        return ()

    def setup_experiment(self, t0: float) -> None:
        pass

    def enter_initialization_mode(self) -> None:
        pass

    def set_values(self, values: Mapping[str, Any]) -> None:
        if values:
            raise ValueError(f"{self.instance_name}: takes no parameters or start values "
                             f"({', '.join(values)})")

    def exit_initialization_mode(self) -> None:
        pass

    def set_inputs(self, names: Sequence[str], values: Sequence[float]) -> None:
        if names:
            raise ValueError(f"{self.instance_name}: has no inputs ({', '.join(names)})")

    def get_outputs(self, names: Sequence[str]) -> Sequence[float]:
        raise NotImplementedError

    def set_typed(self, kind: str, names: Sequence[str], values: Sequence[Any]) -> None:
        raise ValueError(f"{self.instance_name}: has no {kind} inputs ({', '.join(names)})")

    def get_typed(self, kind: str, names: Sequence[str]) -> list[Any]:
        raise ValueError(f"{self.instance_name}: has no {kind} variables ({', '.join(names)})")

    def bind_inputs(self, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
        names = list(names)
        set_inputs = self.set_inputs

        def apply() -> None:
            set_inputs(names, buf.tolist())
        return apply

    def bind_outputs(self, names: Sequence[str], buf: np.ndarray) -> Callable[[], None]:
        names = list(names)
        get_outputs = self.get_outputs

        def fetch() -> None:
            buf[:] = get_outputs(names)
        return fetch

    def do_step(self, t: float, h: float) -> None:
        raise NotImplementedError

    def terminate(self) -> None:
        pass

    def free(self) -> None:
        pass
