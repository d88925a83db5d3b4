"""A co-simulation unit as the master algorithms drive it (:class:`Unit`), its step outcomes and
variables, and the master's errors; :class:`master.units.FmuUnit` is the FMI 2.0 FMU behind it.

The algorithms talk to a unit through a small, allocation-free interface:

* ``bind_io(inputs, outputs, extras, u, y, x)`` once per run: the unit is
  given three float64 buffers (views into the master's signal bus) and the
  variable names whose values live there.  ``u`` holds the inputs the master
  writes, ``y`` the outputs it reads after every step, ``x`` further variables
  read only when a result row is recorded.
* ``set_inputs()`` / ``get_outputs()`` / ``get_extras()`` move the whole buffer
  with one FMI call per variable type (one ``fmi2SetReal`` / ``fmi2GetReal``
  for all-Real buffers, which is the common case) using value-reference arrays
  and ctypes views built by ``bind_io``; nothing is allocated per call.
* ``do_step(t, h)`` returns a :class:`StepStatus`; the FMU's log messages
  are collected through the logger callback, so the reason for a discard /
  termination / error can be reported (``last_step_message``).
* ``get_state()`` / ``set_state()`` / ``free_state()`` for rollback.
"""
from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .interrupts import fmu_calls


class MasterError(Exception):
    """Error raised by the co-simulation master (bad system, failing FMU call...)."""


class UnknownVariableError(MasterError, LookupError):
    """A variable name that the unit does not have."""

    def __init__(self, unit: str, variable: str, hint: str = ""):
        self.unit = unit
        self.variable = variable
        msg = f"unit '{unit}' has no variable '{variable}'"
        if hint:
            msg += f" ({hint})"
        super().__init__(msg)

    def __str__(self) -> str:  # LookupError/KeyError would quote the message
        return self.args[0]


class UnitFailure(MasterError):
    """An FMI call of a unit failed (status error/fatal) outside ``do_step``."""

    def __init__(self, unit: str, function: str, status: int, message: str = ""):
        self.unit = unit
        self.function = function
        self.status = status
        self.log = message
        label = STATUS_LABEL.get(status, f"status {status}")
        if function.startswith("fmi3"):           # (the same codes, FMI 3.0's names)
            label = label.replace("fmi2", "fmi3")
        text = f"unit '{unit}': {function} returned {label}"
        if message:
            text += f": {message}"
        super().__init__(text)


STATUS_LABEL = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error",
                 4: "fmi2Fatal", 5: "fmi2Pending"}


class StepStatus(enum.IntEnum):
    """Outcome of :meth:`Unit.do_step` (0 = accepted, anything else ends the run)."""

    OK = 0          #: fmi2OK or fmi2Warning
    DISCARD = 1     #: fmi2Discard, unit did not ask to terminate
    TERMINATE = 2   #: the unit asks to end the simulation (fmi2Discard + fmi2Terminated, ...)
    ERROR = 3       #: fmi2Error (or fmi2Pending: asynchronous steps are not supported)
    FATAL = 4       #: fmi2Fatal: the instance may only be freed


@dataclass(frozen=True)
class VariableInfo:
    """What the master needs to know about one model variable."""

    name: str
    value_reference: int
    type: str                 # "Real", "Integer", "Boolean", "String", "Enumeration"
    causality: str            # "parameter", "input", "output", "local", ...
    variability: str          # "constant", "fixed", "tunable", "discrete", "continuous"
    initial: str | None = None
    start: Any = None
    unit: str | None = None
    description: str | None = None
    nominal: float | None = None   # the FMU's declared magnitude of a Real (FMI 2.0 `nominal`)


@dataclass(frozen=True)
class LogMessage:
    """One message of the FMU's logger callback."""

    status: int
    category: str
    message: str

    @property
    def label(self) -> str:
        return STATUS_LABEL.get(self.status, str(self.status))

    def __str__(self) -> str:
        return self.message




class Unit(ABC):
    """Interface of one co-simulation unit as the master algorithms see it.

    Subclasses implement the FMI-like life cycle.  The I/O buffers are owned
    by the master: ``bind_io`` gives the unit float64 arrays ``u``, ``y``, ``x``
    (contiguous, possibly views into a larger bus array) which it must keep
    and use in ``set_inputs`` / ``get_outputs`` / ``get_extras``.
    """

    name: str
    #: True if some output may depend directly on an input at the same time
    #: instant; the master then sets this unit's inputs before reading its
    #: outputs at a communication point.  Be conservative.
    feedthrough: bool = True
    #: Accumulated wall time [s] inside do_step and the number of calls.
    step_time: float = 0.0
    step_calls: int = 0

    # -- introspection -----------------------------------------------------
    @property
    @abstractmethod
    def variables(self) -> Mapping[str, VariableInfo]:
        """All variables by name."""

    def variable(self, name: str) -> VariableInfo:
        try:
            return self.variables[name]
        except KeyError:
            raise UnknownVariableError(self.name, name, _close_matches(name, self.variables)) from None

    @property
    def can_get_set_state(self) -> bool:
        return False

    # -- values by name (slow path, for parameters and tests) ---------------
    @abstractmethod
    def set(self, name: str, value: Any) -> None:
        """Set one variable (parameter or input) by name."""

    @abstractmethod
    def get(self, name: str) -> Any:
        """Read one variable by name."""

    def set_parameters(self, values: Mapping[str, Any]) -> None:
        for name, value in values.items():
            self.set(name, value)

    # -- life cycle ---------------------------------------------------------
    @abstractmethod
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None: ...

    @abstractmethod
    def enter_initialization_mode(self) -> None: ...

    @abstractmethod
    def exit_initialization_mode(self) -> None: ...

    @abstractmethod
    def do_step(self, t: float, h: float, no_set_state_prior: bool = True) -> StepStatus: ...

    @property
    def last_step_message(self) -> str:
        """Log text the unit produced during the last non-OK step ('' if none)."""
        return ""

    def get_state(self) -> Any:
        raise MasterError(f"unit '{self.name}' cannot save its state")

    def set_state(self, state: Any) -> None:
        raise MasterError(f"unit '{self.name}' cannot restore a state")

    def free_state(self, state: Any) -> None:
        pass

    def terminate(self) -> None:
        pass

    def free(self) -> None:
        pass

    def close(self) -> None:
        """terminate() (if needed) and free(); safe to call more than once. A Ctrl-C meanwhile waits
        until both are done (master.interrupts.fmu_calls)."""
        with fmu_calls():
            try:
                self.terminate()
            finally:
                self.free()

    # -- fast I/O -----------------------------------------------------------
    @abstractmethod
    def bind_io(self, inputs: Sequence[str], outputs: Sequence[str], extras: Sequence[str],
                u: np.ndarray, y: np.ndarray, x: np.ndarray) -> None: ...

    @abstractmethod
    def set_inputs(self) -> None: ...

    @abstractmethod
    def get_outputs(self) -> None: ...

    @abstractmethod
    def get_extras(self) -> None: ...

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _close_matches(name: str, names: Iterable[str]) -> str:
    from .suggest import close_names
    m = close_names(name, names)
    return ("did you mean " + ", ".join(repr(x) for x in m) + "?") if m else ""
