"""Shared pythonfmu wrapper for the project's physics cores.

Two bases: `PhysicsSlave` for units with continuous states (car, caravan)
and `FeedthroughSlave` for units whose outputs follow their inputs (tow-ball
link, driver). A concrete FMU names its parameter record, its inputs and
outputs, and its hooks (build the model, the initial state, the derivative,
the outputs). The base publishes every parameter-record field as an FMI
parameter, integrates over each communication step in sub-steps (parameter
`integrator`: by default ROS34PW2 on the stiff modes of the trim's Jacobian at
`max_substep`, with RK4 on unloaded tyres and short steps; or RK4 at a fraction
of its stability limit at the initial state; or a Rosenbrock-W method with the
whole trim Jacobian), saves and
restores its state in time linear in the state size, and never lets a
Python exception reach pythonfmu (which would turn it into fmi2Fatal and can
crash the host): errors are logged with the offending parameter or input
named, and the step is discarded (fmi2Discard).

Outputs are computed once per step: the state-only ones (the coupling
signals) at the end of every step, the rest (accelerations, tyre forces,
which need the derivative) only when one of them is read.

Beside it: `stepping` (a communication step in sub-steps, a long one watched
and a too long one refused), `unit_state` (the FMU state), `model_description`
(what the model description says beyond pythonfmu's), `vehicle_checks` (the
car's and caravan's start and angle checks), `errors` (ModelError).
"""
from __future__ import annotations

import dataclasses
import math
import traceback
import warnings
from typing import Any, Sequence

import numpy as np
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from pathlib import Path

from vehicle_physics.differences import jacobian
from vehicle_physics.integrators import FrozenJacobianRosenbrock, StiffModes, integrate_rk4, stable_substep

from vehicle_physics.equilibrium import EquilibriumError
from vehicle_physics.tyre import TableFormatError, TirFormatError
from vehicle_physics.parameters import DATA_DIR, ParameterError, record_from_toml

from . import experiment
from .errors import ModelError, printable as _printable
from .model_description import HOST_REQUIREMENT, Real, complete_model_description
from .stepping import integrate_over_step
from .unit_state import UnitState
# Every module of the packed package is loaded with the first FMU a process loads, whichever it is:
# the FMUs of one build share that first copy, whose extraction its host may have deleted since, so a
# module imported later (the car's checks, after the link's FMU) would not be found there.
from . import vehicle_checks  # noqa: F401


Signal = tuple[str, str, str]   # name, unit, description

# The log category of the model's warnings about its settings (a tyre file that disagrees with the
# vehicle's tyre parameters), logged once as initialisation ends; declared in the model description.
MODEL_WARNING = "logModelWarning"


class PhysicsSlave(UnitState, Fmi2Slave):
    """Base of the car, caravan, tow-ball and driver FMUs."""

    log_categories = {**Fmi2Slave.log_categories,
                      MODEL_WARNING: "warnings of the model about its settings, once when initialisation ends"}

    default_experiment = DefaultExperiment(start_time=experiment.START_TIME, stop_time=experiment.STOP_TIME,
                                           step_size=experiment.STEP_SIZE)
    parameter_record: type = None          # frozen dataclass of the physics core
    inputs: Sequence[Signal] = ()
    outputs: Sequence[Signal] = ()
    # name, default, unit, description of the FMU's parameters beyond the record (fmus.fmu_settings)
    own_parameters: Sequence[tuple[str, float, str, str]] = ()
    # outputs follow the state only (the inputs act through the derivative): no direct feedthrough
    direct_feedthrough = False
    # typical magnitude of an input (FMI `nominal`): a master scales its coupling error by it
    input_nominals: dict[str, float] = {}

    def __init__(self, **kwargs: Any):
        super().__init__(**kwargs)
        self._error: str | None = None
        # a host's mistake (an unknown value reference, an output set): unlike a rebuild's error in
        # initialisation mode it is not provisional, and no later change of settings clears it
        self._host_error: str | None = None
        self._time = 0.0
        self._x: np.ndarray | None = None
        self._model: Any = None
        self._values: dict[str, float] = {}
        self._initialised = False
        self._leaving = False     # in fmi2ExitInitializationMode: what fails now stands (an error)
        self._model_warnings: list[str] = []    # the physics' warnings about the model as built
        # Data files from this instance's own resources: identical code of the same build may have
        # been imported from another instance's extraction, which its host may have deleted since.
        # All of the record's files (a vehicle's own and the shared numerics) are read from there.
        own = Path(self.resources) / DATA_DIR.parent.name / "data" if self.resources else None
        self.data_dir = own if own is not None and own.is_dir() else DATA_DIR
        defaults = record_from_toml(self.parameter_record,
                                    *(self.data_dir / name for name in self.parameter_record.data_files))
        self._units: dict[str, str] = {}      # variable -> unit, for the model description
        self._bounds: dict[str, tuple[float | None, float | None]] = {}   # physical min, max
        for f in dataclasses.fields(self.parameter_record):
            self._units[f.name] = f.metadata.get("unit", "")
            # FMI 2.0's min is inclusive: declared only where 0 itself is allowed (a 'positive'
            # quantity must be > 0, which no min can state; the FMU refuses 0 with its reason)
            low = 0.0 if f.metadata.get("nonnegative") else None
            if low is not None or f.metadata.get("maximum") is not None:
                self._bounds[f.name] = (low, f.metadata.get("maximum"))
            value = getattr(defaults, f.name)
            setattr(self, f.name, value)
            description = f"{f.metadata.get('description', '')} [{f.metadata.get('unit', '')}]"
            if isinstance(value, str):
                self.register_variable(String(f.name, causality=Fmi2Causality.parameter,
                                              variability=Fmi2Variability.fixed, description=description))
            else:
                self.register_variable(Real(f.name, causality=Fmi2Causality.parameter,
                                            variability=Fmi2Variability.fixed, description=description))
        for name, default, unit, description in self.own_parameters:
            self._units[name] = unit
            setattr(self, name, default)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed,
                                        description=f"{description} [{unit}]"))
        starts = self.input_start_values(defaults)
        for name, unit, description in self.inputs:
            self._units[name] = unit
            setattr(self, name, float(starts.get(name, 0.0)))
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous,
                                        description=f"{description} [{unit}]",
                                        getter=self._attribute_getter(name),
                                        setter=self._input_setter(name)))
        for name, unit, description in self.outputs:
            self._units[name] = unit
            self._values[name] = 0.0
            # calculated: an output at t = 0 follows the parameters and inputs (the trim), so no
            # start value can say what it will be
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.calculated,
                                        description=f"{description} [{unit}]",
                                        getter=self._output_getter(name)))
        # value reference -> output name, for get_real's bulk path (pythonfmu numbers the
        # variables in the order they are registered)
        self._output_by_vr = {vr: v.name for vr, v in self.vars.items() if v.causality == Fmi2Causality.output}
        self._input_by_vr = {vr: v.name for vr, v in self.vars.items() if v.causality == Fmi2Causality.input}
        self._input_names = [s[0] for s in self.inputs]
        self._parameter_names = ([f.name for f in dataclasses.fields(self.parameter_record)]
                                 + [e[0] for e in self.own_parameters])
        self._setting_names = self._parameter_names + self._input_names
        self._built_for = None
        self._inputs: tuple | None = None      # validated input values; None after any change
        self._step_inputs: tuple = ()          # the inputs the last step (or the start) used
        self._h_sub: float | None = None       # internal sub-step, fixed at the initial state
        self._implicit = None                  # the Rosenbrock-W integrator (its frozen Jacobian), or None: rk4
        self._h_explicit: float | None = None  # RK4's stable sub-step (rk4, and ros34pw2-stiff's fallback)
        self._unloaded_below: float | None = None  # ros34pw2-stiff: tyre load [N] below which RK4 steps
        self._last_inputs: tuple | None = None # (time, inputs) of the last step, for extrapolation

    def to_xml(self, model_options=None):
        """pythonfmu's model description, completed (fmus/model_description.py)."""
        if HOST_REQUIREMENT not in (self.description or ""):
            self.description = f"{self.description or self.__class__.__name__}. {HOST_REQUIREMENT}"
        return complete_model_description(super().to_xml(model_options or {}), self._units, self._bounds,
                                          self.input_nominals, self._input_names, self.direct_feedthrough)

    # ----- hooks for the concrete FMU -------------------------------------------------
    def input_start_values(self, defaults: Any) -> dict[str, float]:
        """Start values of inputs that are not 0: those of the unit's static equilibrium, so
        that the FMU alone with its defaults stays in its valid range."""
        return {}

    def build_model(self, params: Any) -> Any:
        raise NotImplementedError

    def initial_state(self, model: Any, inputs: tuple) -> np.ndarray:
        raise NotImplementedError

    def derivatives(self, x: np.ndarray, inputs: tuple, model: Any) -> np.ndarray:
        raise NotImplementedError

    def output_values(self, x: np.ndarray, inputs: tuple, model: Any) -> dict[str, float]:
        raise NotImplementedError

    def state_output_values(self, x: np.ndarray, model: Any) -> dict[str, float] | None:
        """The outputs that need the state only (computed every step); None: all need the inputs."""
        return None

    def substep(self, model: Any, x: np.ndarray, inputs: tuple, jac: np.ndarray | None = None) -> float:
        """Internal RK4 sub-step: `substep_stability_fraction` of the stability limit at x, at
        most `max_substep` (both fields of the unit's parameter record, model.p); `jac` the
        Jacobian at x if the caller has it."""
        p = model.p
        return stable_substep(lambda xx: self.derivatives(xx, inputs, model), x,
                              p.substep_stability_fraction, p.max_substep, jac)

    def tyre_loads(self, x: np.ndarray, model: Any) -> Sequence[float]:
        """Vertical tyre loads at state x (for 'ros34pw2-stiff': RK4 takes over on an unloaded wheel)."""
        raise NotImplementedError

    def check_state(self, x: np.ndarray, model: Any) -> str | None:
        """Return a reason to stop (e.g. roll-over), or None."""
        return None

    # ----- helpers ----------------------------------------------------------------------
    def _attribute_getter(self, name: str):
        return lambda: getattr(self, name)

    def _input_setter(self, name: str):
        def set_input(value) -> None:
            setattr(self, name, value)
            self._inputs = None
            self._inputs_changed()
        return set_input

    def _inputs_changed(self) -> None:
        """Hook: an input was set."""

    # ----- fmi2Get*/fmi2Set*: pythonfmu turns any exception here into fmi2Fatal (and an unusable
    # instance), so a host's mistake (an unknown value reference, a wrong type) is logged as the
    # unit's error instead: the values read are NaN/0/false/"", the next fmi2DoStep discards.
    def _guarded(self, what: str, vrs, call, fallback):
        try:
            return call()
        except Exception as exc:
            try:
                unknown = [vr for vr in vrs if vr not in self.vars]
            except Exception:                 # vrs not even a list of value references
                unknown = ["?"]
            wanted = what[len("fmi2Get"):]    # Real, Integer, Boolean, String
            other = [] if unknown else [vr for vr in vrs if type(self.vars[vr]).__name__ != wanted]
            if unknown:
                self._fail(f"{self.instance_name}: {what}: unknown value reference {unknown[0]!r}", host=True)
            elif other:                       # the host's mistake, said in a line
                v = self.vars[other[0]]
                a = lambda kind: f"{'an' if kind[0] in 'AEIOU' else 'a'} {kind}"
                self._fail(f"{self.instance_name}: {what}: value reference {other[0]} is '{v.name}', "
                           f"{a(type(v).__name__)}, not {a(wanted)}", host=True)
            else:                             # a bug in a getter or setter: with its traceback
                self._fail(f"{self.instance_name}: {what}: {type(exc).__name__}: {exc}\n"
                           + traceback.format_exc(limit=4), host=True)
        return fallback

    def get_real(self, vrs):
        return self._guarded("fmi2GetReal", vrs, lambda: self._get_real(vrs), [math.nan] * len(vrs))

    def get_integer(self, vrs):
        return self._guarded("fmi2GetInteger", vrs, lambda: super(PhysicsSlave, self).get_integer(vrs), [0] * len(vrs))

    def get_boolean(self, vrs):
        return self._guarded("fmi2GetBoolean", vrs, lambda: super(PhysicsSlave, self).get_boolean(vrs), [False] * len(vrs))

    def get_string(self, vrs):
        return self._guarded("fmi2GetString", vrs, lambda: super(PhysicsSlave, self).get_string(vrs), [""] * len(vrs))

    def _settable(self, what: str, vrs) -> bool:
        """Whether every variable of a set call takes a value; an output (no setter) is the host's
        mistake, said as such (pythonfmu would call the missing setter: a TypeError)."""
        unsettable = self.__dict__.get("_unsettable_vrs")
        if unsettable is None:                # once: the set is fixed when the variables are registered
            unsettable = self._unsettable_vrs = frozenset(vr for vr, v in self.vars.items() if v.setter is None)
        try:
            if self._initialised:
                # every parameter is fixed: constant after initialisation (FMI 2.0 2.2.7; in step mode a
                # host sets inputs and tunable parameters only, 4.2.4), so a set is refused, not ignored
                params = self.__dict__.get("_parameter_vrs")
                if params is None:
                    params = self._parameter_vrs = frozenset(
                        vr for vr, v in self.vars.items() if v.causality == Fmi2Causality.parameter)
                late = [self.vars[vr] for vr in vrs if vr in params] if not params.isdisjoint(vrs) else []
                if late:
                    self._fail(f"{self.instance_name}: {what}: '{late[0].name}' is a fixed parameter: it takes "
                               "a value before fmi2ExitInitializationMode only (or after fmi2Reset)", host=True)
                    return False
            if unsettable.isdisjoint(vrs):    # the every-step path: one C-level check
                return True
            fixed = [self.vars[vr] for vr in vrs if vr in unsettable]
        except Exception:
            return True                       # _guarded says what is wrong with vrs
        if fixed:
            v = fixed[0]
            causality = getattr(getattr(v, "causality", None), "name", "output")
            self._fail(f"{self.instance_name}: {what}: '{v.name}' is a variable of causality {causality}, "
                       f"which a host cannot set", host=True)
        return not fixed

    def set_real(self, vrs, values):
        if self._settable("fmi2SetReal", vrs):
            self._guarded("fmi2SetReal", vrs, lambda: self._set_real(vrs, values), None)

    def set_integer(self, vrs, values):
        if self._settable("fmi2SetInteger", vrs):
            self._guarded("fmi2SetInteger", vrs, lambda: super(PhysicsSlave, self).set_integer(vrs, values), None)

    def set_boolean(self, vrs, values):
        if self._settable("fmi2SetBoolean", vrs):
            self._guarded("fmi2SetBoolean", vrs, lambda: super(PhysicsSlave, self).set_boolean(vrs, values), None)

    def set_string(self, vrs, values):
        if self._settable("fmi2SetString", vrs):
            self._guarded("fmi2SetString", vrs, lambda: super(PhysicsSlave, self).set_string(vrs, values), None)

    def _get_real(self, vrs):
        """fmi2GetReal: outputs straight from the last step's values, in one pass.

        pythonfmu's own get_real calls one getter per variable (three Python calls each:
        24 against 16 us for the car's 53 outputs); anything else (a parameter, an input,
        an output not computed yet, a unit that has failed) takes that path, unchanged."""
        if self._initialised and self._error is None:
            names = self._output_by_vr
            try:
                keys = [names[vr] for vr in vrs]
            except (KeyError, TypeError):
                keys = None                  # a parameter or an input among them
            if keys is not None:
                self._refresh_outputs()
                values = self._values
                if self._x is not None and any(k not in values for k in keys):
                    self._try(self._complete_outputs)    # the outputs a step leaves to the first read
                    values = self._values
                out = [values.get(k) for k in keys]
                if None not in out:
                    return out
        return super().get_real(vrs)

    def _set_real(self, vrs, values):
        """fmi2SetReal: inputs set in one pass, the unit told once (pythonfmu's own calls one setter
        per variable); anything but inputs takes that path, unchanged."""
        names = self._input_by_vr
        try:
            keys = [names[vr] for vr in vrs]
        except (KeyError, TypeError):
            return super().set_real(vrs, values)
        for name, value in zip(keys, values):
            setattr(self, name, value)
        self._inputs = None
        self._inputs_changed()

    def _refresh_outputs(self) -> None:
        """Hook: bring the outputs up to date before they are read (a unit with feedthrough)."""

    def _output_getter(self, name: str):
        return lambda: self._output(name)

    def _output(self, name: str) -> float:
        if not self._initialised:
            self._try(self._rebuild_if_changed)
        value = self._values.get(name)
        if value is None and self._x is not None and self._error is None:
            self._try(self._complete_outputs)
            value = self._values.get(name)
        return self._missing_output(name) if value is None else value

    def _missing_output(self, name: str) -> float:
        """An output the unit did not compute: an error (logged once as the unit's error), NaN."""
        if self._error is None:
            self._fail(f"{self.instance_name}: output '{name}' was not computed")
        return math.nan

    def _complete_outputs(self) -> None:
        # a new dict, never an update in place: a saved FMU state may hold the old one
        self._values = {**self._values, **self.output_values(self._x, self._step_inputs, self._model)}

    def _end_of_step_outputs(self, x: np.ndarray, inputs: tuple) -> dict[str, float]:
        values = self.state_output_values(x, self._model)
        return self.output_values(x, inputs, self._model) if values is None else values

    def _rebuild_if_changed(self) -> None:
        # In initialization mode outputs follow parameters and inputs; rebuild only on a change.
        # An error there is provisional (an input may still be on its way from another unit):
        # the next change of settings tries again, and a success clears it.
        key = tuple(getattr(self, n) for n in self._setting_names)
        if key != self._built_for:
            self._built_for = key
            self._rebuild()
            self._error = None

    def _fail(self, message: str, host: bool = False) -> None:
        message = _printable(message)
        if self._error is None or not self._initialised:
            self._error = message
        if host and self._host_error is None:
            self._host_error = message
        if not self._initialised and not host and not self._leaving:
            # provisional until initialisation ends (an input may still be on its way from another
            # unit): a warning now, an error from fmi2ExitInitializationMode if it still stands; so the
            # host's binary (fmus/host_shim) fails a call for its errors alone, in every mode
            self.log(message, Fmi2Status.warning, "logStatusWarning")
        else:
            self.log(message, Fmi2Status.error, "logStatusError")

    def _standing_error(self) -> str | None:
        return self._error or self._host_error

    def _try(self, fn, *args) -> bool:
        try:
            fn(*args)
            return True
        except (ModelError, ParameterError, EquilibriumError, TirFormatError, TableFormatError) as exc:
            self._fail(f"{self.instance_name}: {exc}")
        except Exception as exc:   # a bug: report it, never let it escape into pythonfmu
            self._fail(f"{self.instance_name}: internal error {type(exc).__name__}: {exc}\n"
                       + traceback.format_exc(limit=4))
        return False

    def current_parameters(self) -> Any:
        values = {}
        for f in dataclasses.fields(self.parameter_record):
            value = getattr(self, f.name)
            if not isinstance(f.default, str):
                try:
                    value = float(value)
                except (TypeError, ValueError):
                    raise ParameterError(f"parameter '{f.name}' must be a number, got {value!r}")
            values[f.name] = value
        return self.parameter_record(**values)

    def current_inputs(self) -> tuple:
        """The inputs as floats, checked once after each change."""
        values = self._inputs
        if values is None:
            values = tuple(float(getattr(self, n)) for n in self._input_names)
            for name, value in zip(self._input_names, values):
                if not math.isfinite(value):
                    raise ModelError(f"input '{name}' is not finite ({value})")
            self._inputs = values
        return values

    def _built_model(self) -> Any:
        """build_model of the current parameters, its Python warnings kept (in `_model_warnings`, logged
        when initialisation ends: the settings' last word, where a rebuild on the way there may see half
        of a host's changes), never written to a host's stderr."""
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter("always")
            model = self.build_model(self.current_parameters())
        self._model_warnings = list(dict.fromkeys(_printable(f"{self.instance_name}: {w.message}") for w in said))
        return model

    def _rebuild(self) -> None:
        self._model = self._built_model()
        inputs = self.current_inputs()
        self._x = self.initial_state(self._model, inputs)
        self._implicit = None
        self._unloaded_below = None
        model = self._model
        method = getattr(model.p, "integrator", "rk4")
        # the trim's Jacobian, once: RK4's stable sub-step and the Rosenbrock-W methods both need it
        jac = jacobian(lambda xx: self.derivatives(xx, inputs, model), self._x)
        self._h_explicit = self._h_sub = (self.substep(model, self._x, inputs, jac)
                                          if method in ("rk4", "ros34pw2-stiff") else None)
        if method != "rk4":
            # linearly implicit with the trim's Jacobian (or its stiff modes): stable on the stiff
            # modes, so the sub-step is set by accuracy (max_substep) alone
            if method == "ros34pw2-stiff":
                jac = StiffModes.of(jac, model.p.max_substep)
                if jac is None:
                    raise ModelError("integrator 'ros34pw2-stiff': the stiff modes of the trim Jacobian do not "
                                     "separate from the others; use 'ros34pw2' or 'rk4'")
                self._unloaded_below = model.p.unloaded_tyre_fraction * min(self.tyre_loads(self._x, model))
            self._implicit = FrozenJacobianRosenbrock(jac, method)
            self._h_sub = model.p.max_substep
        self._step_inputs = inputs
        self._last_inputs = None
        self._values = self.output_values(self._x, inputs, self._model)

    # ----- FMI callbacks -----------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._time = float(start_time)

    def enter_initialization_mode(self):
        self._try(self._rebuild_if_changed)

    def exit_initialization_mode(self):
        self._leaving = True       # a rebuild that fails here is no longer provisional
        try:
            rebuilt = self._try(self._rebuild_if_changed)
        finally:
            self._leaving = False
        if rebuilt:
            standing = self._standing_error()
            if standing is None:
                self._initialised = True
                for message in self._model_warnings:
                    self.log(message, Fmi2Status.warning, MODEL_WARNING)
            else:
                # an earlier error still stands and nothing changed since: said again in this call, so
                # that the host's binary can return fmi2Error from it (fmus/host_shim)
                name = _printable(self.instance_name)
                self.log(f"{name}: cannot leave initialisation mode: {standing.removeprefix(name + ': ')}",
                         Fmi2Status.error, "logStatusError")

    def do_step(self, current_time: float, step_size: float) -> bool:
        standing = self._standing_error()
        if standing is not None:
            self.log(_printable(f"{self.instance_name}: cannot step: {standing}"),
                     Fmi2Status.discard,
                     "logStatusDiscard")
            return False
        return self._try(self._step, current_time, step_size) and self._error is None   # a step's own error

    def _step(self, t: float, h: float) -> None:
        if not (h > 0.0 and math.isfinite(h)):
            raise ModelError(f"step size must be positive and finite, got {h}")
        inputs = self.current_inputs()
        model = self._model
        deriv = self.derivatives
        slope = self._input_slope(t, inputs)
        if slope is None:
            f = lambda _t, x: deriv(x, inputs, model)
            end_inputs = inputs
        else:
            def f(tt, x):
                tau = tt - t
                return deriv(x, [a + b * tau for a, b in zip(inputs, slope)], model)
            end_inputs = tuple(a + b * h for a, b in zip(inputs, slope))
        if self._implicit is None:
            integrate, h_max = integrate_rk4, self._h_sub
        elif self._unloaded_below is not None and (
                h <= self._h_explicit * (1.0 + 1e-9)
                or min(self.tyre_loads(self._x, model)) < self._unloaded_below):
            # ros34pw2-stiff: RK4 where one stable RK4 sub-step covers the step (the same four
            # derivative calls, one order more), and while a wheel lifts or lands: there its
            # spin-slip stiffness is far from the trim's and the contact has its kink (README "Speed")
            integrate, h_max = integrate_rk4, self._h_explicit
        else:
            integrate, h_max = self._implicit.integrate, self._h_sub

        def watch(t_k: float, x_k: np.ndarray) -> None:     # within a long step (fmus/stepping.py)
            if not np.all(np.isfinite(x_k)):
                raise ModelError(diverged(f" at t={t_k:.6g} s"))
            reason_k = self.check_state(x_k, model)
            if reason_k:
                raise ModelError(f"{reason_k} (t={t_k:.4f} s, within the step from t={t:.6g} s, h={h:.3g} s)")

        def diverged(where: str = "") -> str:
            return (f"state diverged in the step from t={t:.6g} s (h={h:.3g} s){where}: the communication "
                    f"step may be too long for the host's coupling (the stiff tow-ball link), or the "
                    f"inputs beyond what the model takes")
        try:
            x_new = integrate_over_step(integrate, f, t, self._x, h, h_max, watch)
        except (OverflowError, FloatingPointError):
            x_new = None
        if x_new is None or not np.all(np.isfinite(x_new)):
            raise ModelError(diverged())
        reason = self.check_state(x_new, model)
        if reason:      # the step is discarded: state and outputs stay those of t, the last successful time
            raise ModelError(f"{reason} (t={t + h:.4f} s)")
        self._x = x_new
        self._time = t + h
        self._last_inputs = (t, inputs)
        self._step_inputs = end_inputs
        self._values = self._end_of_step_outputs(x_new, end_inputs)

    def _input_slope(self, t: float, inputs: tuple) -> tuple | None:
        """d(input)/dt from the last two communication points, or None (hold)."""
        last = self._last_inputs
        if last is None or float(getattr(self, "input_extrapolation", 0.0)) == 0.0:
            return None
        t_prev, u_prev = last
        dt = t - t_prev
        if not dt > 0.0:
            return None
        return tuple((a - b) / dt for a, b in zip(inputs, u_prev))

class FeedthroughSlave(PhysicsSlave):
    """Base of units without continuous states whose outputs follow the inputs (link, driver).

    `update_outputs()` recomputes every output from the inputs and the unit's
    discrete state; it runs on the first read after an input, a step or a
    restore changed something, never once per read."""

    direct_feedthrough = True

    def __init__(self, **kwargs: Any):
        super().__init__(**kwargs)
        self._outputs_fresh = False

    def update_outputs(self) -> None:
        raise NotImplementedError

    def _inputs_changed(self) -> None:
        self._outputs_fresh = False

    def _refresh_outputs(self) -> None:
        if not self._outputs_fresh and self._error is None and self._model is not None:
            if self._try(self.update_outputs):
                self._outputs_fresh = True

    def _output(self, name: str) -> float:
        if not self._initialised:
            self._try(self._rebuild_if_changed)
        self._refresh_outputs()
        value = self._values.get(name)
        return self._missing_output(name) if value is None else value
