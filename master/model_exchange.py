""":class:`ModelExchangeUnit`: an FMI 2.0 model-exchange FMU as a co-simulation unit. The master
steps it like any unit; each step integrates the FMU's continuous states over the step with its
inputs held (scipy's LSODA, which switches to a stiff method where the model needs one), and
handles the events FMI 2.0 defines on the way: state events where an event indicator changes sign
(located by the integrator's root finding), time events at the time the FMU announces, and step
events the FMU asks for after a completed step. Each event is the FMU's event iteration
(fmi2NewDiscreteStates until it needs no more), after which the integration restarts from the
states the FMU then has.

What an SSP from a Modelica tool often holds, and what a master that runs any SSP has to run.
Limits, said where they bite: inputs are held over a step (no input derivatives), and an FMU
without continuous states has its event indicators checked at the step's ends only.
"""
from __future__ import annotations

import math
import time
from ctypes import POINTER, byref, c_double, c_int
from dataclasses import dataclass
from typing import Any

import numpy as np

from .unit_interface import MasterError, StepStatus, UnitFailure
from .units import FmuUnit

#: the relative tolerance of the integration where the experiment states none. The integration
#: restarts at every step (the inputs change there), so its error adds up over the steps: a lag
#: integrated over 400 steps of 10 ms ends about 40 times its tolerance off its closed form, and a
#: step costs hardly more at 1e-8 than at 1e-6 (tests/test_model_exchange.py)
DEFAULT_TOLERANCE = 1e-8


@dataclass
class _SavedState:
    """A saved state of the unit: the FMU's own and the time event it has announced."""
    fmu_state: Any
    next_event: float


class _StepEnded(Exception):
    """The FMU asked to end the simulation (terminateSimulation) or an FMI call failed within a step."""

    def __init__(self, status: StepStatus, message: str):
        super().__init__(message)
        self.status = status


class ModelExchangeUnit(FmuUnit):
    """An FMI 2.0 model-exchange FMU, integrated by the unit over each co-simulation step."""

    _interface = "modelExchange"
    _interface_label = "model exchange"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        md = self.model_description
        self._nx = len(md.derivatives)
        self._nz = int(md.numberOfEventIndicators or 0)
        self._x = np.zeros(self._nx)
        self._dx = np.zeros(self._nx)
        self._z = np.zeros(self._nz)
        self._x_ptr = self._x.ctypes.data_as(POINTER(c_double))
        self._dx_ptr = self._dx.ctypes.data_as(POINTER(c_double))
        self._z_ptr = self._z.ctypes.data_as(POINTER(c_double))
        self._rtol = DEFAULT_TOLERANCE
        self._atol = np.full(self._nx, DEFAULT_TOLERANCE)
        self._next_event = math.inf
        self.can_handle_variable_step = True

    # -- the FMI calls this unit makes, each checked ------------------------------------------
    def _me(self, fname: str, *args) -> None:
        mark = self._log_count
        status = self._fmu._functions[fname](self._comp, *args)
        if status > 1:
            self._check(fname, status, mark)

    def _states(self) -> np.ndarray:
        if self._nx:
            self._me("fmi2GetContinuousStates", self._x_ptr, self._nx)
        return self._x.copy()

    def _put(self, t: float, x: np.ndarray) -> None:
        self._me("fmi2SetTime", float(t))
        if self._nx:
            self._x[:] = x
            self._me("fmi2SetContinuousStates", self._x_ptr, self._nx)

    def _derivatives(self, t: float, x: np.ndarray) -> np.ndarray:
        self._put(t, x)
        self._me("fmi2GetDerivatives", self._dx_ptr, self._nx)
        return self._dx.copy()

    def _indicators(self, t: float, x: np.ndarray) -> np.ndarray:
        self._put(t, x)
        self._me("fmi2GetEventIndicators", self._z_ptr, self._nz)
        return self._z.copy()

    def _event_iteration(self) -> None:
        """fmi2NewDiscreteStates until the FMU needs no more, then back to continuous time; the next
        time event is kept. The FMU must be in event mode."""
        for _ in range(1000):
            needed, terminate, _nominals, _values, next_defined, next_time = self._fmu.newDiscreteStates()
            if terminate:
                raise _StepEnded(StepStatus.TERMINATE, f"unit '{self.name}' asks to end the simulation "
                                 "(terminateSimulation in its event iteration)")
            if not needed:
                break
        else:
            raise _StepEnded(StepStatus.ERROR, f"unit '{self.name}': its event iteration did not end in "
                             "1000 rounds of fmi2NewDiscreteStates")
        self._next_event = float(next_time) if next_defined else math.inf
        self._me("fmi2EnterContinuousTimeMode")
        self._set_tolerances()

    def _set_tolerances(self) -> None:
        if self._nx:
            nominal = np.ones(self._nx)
            status = self._fmu._functions["fmi2GetNominalsOfContinuousStates"](
                self._comp, nominal.ctypes.data_as(POINTER(c_double)), self._nx)
            if status > 1 or not np.all(np.isfinite(nominal)) or np.any(nominal <= 0):
                nominal = np.ones(self._nx)
            self._atol = self._rtol * nominal

    def _event_at(self, t: float, x: np.ndarray) -> None:
        self._put(t, x)
        self._me("fmi2EnterEventMode")
        self._event_iteration()

    # -- life cycle ---------------------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        super().setup_experiment(start_time, stop_time, tolerance)
        if tolerance is not None and tolerance > 0:
            self._rtol = float(tolerance)

    def exit_initialization_mode(self) -> None:
        super().exit_initialization_mode()      # the FMU is in event mode now (FMI 2.0 3.2.2)
        try:
            self._event_iteration()
        except _StepEnded as stop:
            raise MasterError(str(stop)) from None

    def do_step(self, t: float, h: float, no_set_state_prior: bool = True) -> StepStatus:
        mark = self._log_count
        t0 = time.perf_counter()
        try:
            self._integrate(t, t + h)
            status = StepStatus.OK
        except _StepEnded as stop:
            self._last_step_message = str(stop)
            status = stop.status
        except UnitFailure as exc:
            if exc.status >= 4:
                self._fatal = True
            self._last_step_message = str(exc)
            status = StepStatus.FATAL if exc.status >= 4 else StepStatus.ERROR
        except Exception as exc:            # the integrator's own (a derivative that is not finite...)
            self._last_step_message = f"unit '{self.name}': integrating its model failed: {exc}" + (
                f" ({self._recent_messages(mark)})" if self._recent_messages(mark) else "")
            status = StepStatus.ERROR
        self.step_time += time.perf_counter() - t0
        self.step_calls += 1
        return status

    def _integrate(self, t: float, t_end: float) -> None:
        """The FMU's states from t to t_end, its inputs as the master set them, events on the way."""
        from scipy.integrate import solve_ivp
        x = self._states()
        now = t
        close = 1e-12 * max(1.0, abs(t_end))
        while t_end - now > close:
            until = min(t_end, self._next_event)
            stopped = None
            if self._nx and until > now:
                events = [self._indicator_event(i) for i in range(self._nz)]
                sol = solve_ivp(self._derivatives, (now, until), x, method="LSODA", rtol=self._rtol,
                                atol=self._atol, events=events or None)
                if sol.status < 0:
                    raise _StepEnded(StepStatus.ERROR, f"unit '{self.name}': integrating its model from "
                                     f"t = {now:g} s failed: {sol.message}")
                if sol.status == 1:          # an indicator changed sign: the first one
                    first = min((te[0], i) for i, te in enumerate(sol.t_events) if len(te))
                    stopped = (first[0], sol.y_events[first[1]][0])
                x = sol.y[:, -1]
            if stopped is not None:
                now, x = stopped
                self._event_at(now, x)
            else:
                z_before = self._indicators(now, x) if (self._nz and not self._nx) else None
                now = until
                self._put(now, x)
                if now >= self._next_event:
                    self._event_at(now, x)
                elif z_before is not None and np.any(np.sign(self._indicators(now, x)) != np.sign(z_before)):
                    self._event_at(now, x)
            x = self._states()
            enter = c_int(0)
            terminate = c_int(0)
            self._me("fmi2CompletedIntegratorStep", 1, byref(enter), byref(terminate))
            if terminate.value:
                raise _StepEnded(StepStatus.TERMINATE, f"unit '{self.name}' asks to end the simulation "
                                 f"(terminateSimulation at t = {now:g} s)")
            if enter.value:
                self._event_at(now, x)
                x = self._states()
        self._put(t_end, x)     # the outputs the master reads next are those at the step's end

    def _indicator_event(self, i: int):
        def indicator(t, x):
            return self._indicators(t, x)[i]
        indicator.terminal = True
        return indicator

    # -- rollback: the FMU's state and the time event it announced ----------------------------
    def get_state(self) -> _SavedState:
        return _SavedState(super().get_state(), self._next_event)

    def set_state(self, state: _SavedState) -> None:
        super().set_state(state.fmu_state)
        self._next_event = state.next_event

    def free_state(self, state: _SavedState | None) -> None:
        if state is not None:
            super().free_state(state.fmu_state)

    def __repr__(self) -> str:
        return f"ModelExchangeUnit({self.name!r})"
