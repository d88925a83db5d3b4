""":class:`ModelExchangeUnit`: an FMI 2.0 model-exchange FMU as a co-simulation unit. The master
steps it like any unit; each step integrates the FMU's continuous states over the step with its
inputs held (scipy's LSODA, stepped one integrator step at a time, which switches to a stiff method
where the model needs one) and handles the events FMI 2.0 defines on the way:

* state events: an event indicator's domain (z > 0 or z <= 0, FMI 2.0 3.1) differs after an
  integrator step from before it; the crossing is bracketed by bisection on the step's interpolant
  and the event is taken at the bracket's far end, so the FMU sees the new domain whatever the
  rounding (as CVODE reports a root);
* time events, at the time the FMU announces, inside a step (a time announced within rounding of the
  step's end is taken at the end);
* step events, which the FMU asks for from fmi2CompletedIntegratorStep, called after every
  integrator step (unless the FMU says it needs none);
* input events: a domain that the inputs the master set at the step's start have changed is taken
  there, and discrete inputs (Integer, Boolean, a discrete Real) are set in event mode, as FMI 2.0
  requires.

Each event is the FMU's event iteration (fmi2NewDiscreteStates until it needs no more), after which
the integration restarts from the states the FMU then has. What an SSP from a Modelica tool often
holds, and what a master that runs any SSP has to run. Inputs are held over a step (no input
derivatives); an FMU without continuous states has its indicators checked at the step's ends.
"""
from __future__ import annotations

import math
import time
from ctypes import POINTER, byref, c_double, c_int
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .unit_interface import MasterError, StepStatus, UnitFailure
from .units import FmuUnit

#: the relative tolerance of the integration where the experiment states none. The integration
#: restarts at every step (the inputs change there), so its error adds up over the steps: a lag
#: integrated over 400 steps of 10 ms ends about 40 times its tolerance off its closed form, and a
#: step costs hardly more at 1e-8 than at 1e-6 (tests/test_model_exchange.py)
DEFAULT_TOLERANCE = 1e-8
#: the most event iterations at one instant, and the most rounds of one iteration, before the unit
#: says its FMU does not settle (an FMU that keeps asking would otherwise hold the run for ever)
MAX_EVENTS_AT_ONE_TIME = 100
MAX_ITERATION_ROUNDS = 1000


@dataclass
class _SavedState:
    """A saved state of the unit: the FMU's own, the time event it has announced, the domains of its
    event indicators the next step compares with, and the time the FMU stands at (an event iteration
    for a discrete input set after a rollback happens there)."""
    fmu_state: Any
    next_event: float
    domains: np.ndarray
    time: float


class _StepEnded(Exception):
    """The FMU asked to end the simulation (terminateSimulation) or cannot go on within a step."""

    def __init__(self, status: StepStatus, message: str):
        super().__init__(message)
        self.status = status


class ModelExchangeUnit(FmuUnit):
    """An FMI 2.0 model-exchange FMU, integrated by the unit over each co-simulation step."""

    _interface = "modelExchange"
    _interface_label = "model exchange"
    _fmpy_class = "FMU2Model"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        md = self.model_description
        # (fmpy counts an FMI 3.0 array state's elements there; FMI 2.0's states are one a derivative)
        self._nx = int(getattr(md, "numberOfContinuousStates", 0) or len(md.derivatives))
        self._nz = int(md.numberOfEventIndicators or 0)
        # (fmpy reads FMI 2.0's completedIntegratorStepNotNeeded and FMI 3.0's own attribute into this)
        self._step_events = bool(getattr(md.modelExchange, "needsCompletedIntegratorStep", True))
        self._x = np.zeros(self._nx)
        self._dx = np.zeros(self._nx)
        self._z = np.zeros(self._nz)
        self._x_ptr = self._x.ctypes.data_as(POINTER(c_double))
        self._dx_ptr = self._dx.ctypes.data_as(POINTER(c_double))
        self._z_ptr = self._z.ctypes.data_as(POINTER(c_double))
        self._rtol = DEFAULT_TOLERANCE
        self._atol = np.full(self._nx, DEFAULT_TOLERANCE)
        self._next_event = math.inf
        self._domains = np.zeros(self._nz, dtype=bool)   # each indicator's z > 0 where the unit stands
        self._t = 0.0                                    # the time the FMU was last set to
        self._no_prior = True
        self._initialised = False            # (before it, discrete inputs are set as any other)

    # -- the FMI calls this unit makes, each checked ------------------------------------------
    #: the C type of the flags fmi2CompletedIntegratorStep sets (FMI 3.0's is a bool)
    _flag_type = c_int

    def _me_name(self, fname: str) -> str:
        """The name of the FMI function this unit calls for FMI 2.0's `fname` (master.fmi3: FMI 3.0's)."""
        return fname

    def _me(self, fname: str, *args) -> None:
        fname = self._me_name(fname)
        mark = self._log_count
        status = self._traced[fname](self._comp, *args)
        if status > 1:
            self._check(fname, status, mark)

    def _states(self) -> np.ndarray:
        if self._nx:
            self._me("fmi2GetContinuousStates", self._x_ptr, self._nx)
        return self._x.copy()

    def _put(self, t: float, x: np.ndarray) -> None:
        self._me("fmi2SetTime", float(t))
        self._t = float(t)
        if self._nx:
            self._x[:] = x
            self._me("fmi2SetContinuousStates", self._x_ptr, self._nx)

    def _derivatives(self, t: float, x: np.ndarray) -> np.ndarray:
        self._put(t, x)
        self._me("fmi2GetDerivatives", self._dx_ptr, self._nx)
        return self._dx.copy()

    def _domains_here(self) -> np.ndarray:
        """Each indicator's domain (z > 0) at the time and states the FMU stands at."""
        if self._nz:
            self._me("fmi2GetEventIndicators", self._z_ptr, self._nz)
        return self._z > 0.0

    def _domains_at(self, t: float, x: np.ndarray) -> np.ndarray:
        self._put(t, x)
        return self._domains_here()

    def _new_discrete_states(self):
        from fmpy.fmi2 import fmi2EventInfo
        info = fmi2EventInfo()
        self._me("fmi2NewDiscreteStates", byref(info))
        return info

    def _event_iteration(self) -> None:
        """fmi2NewDiscreteStates until the FMU needs no more, then back to continuous time, with the
        next time event, the tolerances and the indicators' domains read afresh. In event mode."""
        for _ in range(MAX_ITERATION_ROUNDS):
            info = self._new_discrete_states()
            if info.terminateSimulation:
                raise _StepEnded(StepStatus.TERMINATE, f"unit '{self.name}' asks to end the simulation "
                                 f"(terminateSimulation at t = {self._t:g} s)")
            if not info.newDiscreteStatesNeeded:
                break
        else:
            raise _StepEnded(StepStatus.ERROR, f"unit '{self.name}': its event iteration at t = {self._t:g} s "
                             f"did not settle in {MAX_ITERATION_ROUNDS} rounds of "
                             f"{self._me_name('fmi2NewDiscreteStates')}")
        # a time announced at or before now is no event to come (an FMU may repeat the one it took)
        self._next_event = (float(info.nextEventTime) if info.nextEventTimeDefined
                            and info.nextEventTime > self._t + self._close(self._t) else math.inf)
        self._me("fmi2EnterContinuousTimeMode")
        self._set_tolerances()
        self._domains = self._domains_here()

    def _set_tolerances(self) -> None:
        if self._nx:
            nominal = np.ones(self._nx)
            status = self._traced[self._me_name("fmi2GetNominalsOfContinuousStates")](
                self._comp, nominal.ctypes.data_as(POINTER(c_double)), self._nx)
            if status > 1 or not np.all(np.isfinite(nominal)) or np.any(nominal <= 0):
                nominal = np.ones(self._nx)
            self._atol = self._rtol * nominal

    def _event_at(self, t: float, x: np.ndarray) -> np.ndarray:
        """The event iteration at t from states x; the states after it."""
        self._put(t, x)
        self._me("fmi2EnterEventMode")
        self._event_iteration()
        return self._states()

    @staticmethod
    def _close(t: float) -> float:
        """Times this close to t are t (a rounding error of the master's or the FMU's clock)."""
        return 1e-12 * max(1.0, abs(t))

    # -- life cycle ---------------------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        super().setup_experiment(start_time, stop_time, tolerance)
        self._t = float(start_time)
        if tolerance is not None and tolerance > 0:
            self._rtol = float(tolerance)

    def exit_initialization_mode(self) -> None:
        super().exit_initialization_mode()      # the FMU is in event mode now (FMI 2.0 3.2.2)
        try:
            self._event_iteration()
        except _StepEnded as stop:
            raise MasterError(str(stop)) from None
        self._initialised = True

    def bind_io(self, inputs: Sequence[str], outputs: Sequence[str], extras: Sequence[str],
                u: np.ndarray, y: np.ndarray, x: np.ndarray) -> None:
        super().bind_io(inputs, outputs, extras, u, y, x)
        discrete = [n for n in inputs if self.variable(n).type != "Real" or self.variable(n).variability != "continuous"]
        if discrete:
            # FMI 2.0 3.2.3: a discrete input is set in event mode; the iteration takes its change
            set_values = self.set_inputs

            def set_inputs_in_event_mode():
                if self._initialised:
                    self._me("fmi2EnterEventMode")
                    set_values()
                    try:
                        self._event_iteration()
                    except _StepEnded as stop:
                        raise UnitFailure(self.name, self._me_name("fmi2NewDiscreteStates"), 3, str(stop)) from None
                else:
                    set_values()
            self.set_inputs = set_inputs_in_event_mode

    def do_step(self, t: float, h: float, no_set_state_prior: bool = True) -> StepStatus:
        mark = self._log_count
        t0 = time.perf_counter()
        self._no_prior = bool(no_set_state_prior)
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
            said = self._recent_messages(mark)
            self._last_step_message = (f"unit '{self.name}': integrating its model from t = {t:g} s failed: "
                                       f"{exc}" + (f" ({said})" if said else ""))
            status = StepStatus.ERROR
        self.step_time += time.perf_counter() - t0
        self.step_calls += 1
        return status

    def _integrate(self, t: float, t_end: float) -> None:
        """The FMU's states from t to t_end, its inputs as the master set them, events on the way;
        the FMU is left at t_end, so the outputs the master reads next are the step end's."""
        close = self._close(t_end)
        x = self._states()
        now, events_here = t, 0
        if self._nz and np.any(self._domains_at(now, x) != self._domains):     # an input event
            x = self._event_at(now, x)
        while True:
            if events_here > MAX_EVENTS_AT_ONE_TIME:
                raise _StepEnded(StepStatus.ERROR, f"unit '{self.name}': more than {MAX_EVENTS_AT_ONE_TIME} "
                                 f"events at t = {now:g} s")
            if self._next_event <= now + close or (self._next_event <= t_end + close and t_end - now <= close):
                # a time event due now: taken at its own time, which a rounding may put after now
                events_here += 1
                now = max(now, self._next_event)
                x = self._event_at(now, x)
                continue
            if t_end - now <= close:
                break
            until = min(t_end, self._next_event)
            if t_end - until <= close:
                until = t_end
            reached, x = self._segment(now, until, x)
            events_here = events_here + 1 if reached == now else 0
            now = reached
        self._put(max(now, t_end), x)

    def _segment(self, now: float, until: float, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Integrate from now towards until, one integrator step at a time, up to the first state or
        step event (taken); returns where it stopped and the states there."""
        if not self._nx:       # time passes; indicators of time and inputs are checked at its end
            self._put(until, x)
            if self._nz and np.any(self._domains_here() != self._domains):
                return until, self._event_at(until, x)
            return until, self._completed_step(until, x)
        from scipy.integrate import LSODA
        solver = LSODA(self._derivatives, now, x, until, rtol=self._rtol, atol=self._atol)
        while solver.status == "running":
            t_before = solver.t
            message = solver.step()
            if solver.status == "failed":
                raise _StepEnded(StepStatus.ERROR, f"unit '{self.name}': integrating its model from t = "
                                 f"{solver.t:g} s failed: {message}")
            t_new, x_new = solver.t, np.array(solver.y)
            # a derivative that is not finite leaves LSODA "running" where it stands, for ever
            if not np.all(np.isfinite(x_new)) or t_new <= t_before:
                raise _StepEnded(StepStatus.ERROR, f"unit '{self.name}': its states are not finite or do not "
                                 f"advance at t = {t_before:g} s (a derivative that is not a number?)")
            self._put(t_new, x_new)         # (once: the indicators and the completed step read it)
            if self._nz:
                domains = self._domains_here()
                if np.any(domains != self._domains):
                    dense = solver.dense_output()
                    te = self._first_crossing(solver.t_old, t_new, dense)
                    return te, self._event_at(te, dense(te))
                self._domains = domains
            after = self._completed_step(t_new, x_new)
            if after is not x_new:          # a step event: the integration restarts from it
                return t_new, after
        return until, np.array(solver.y)

    def _completed_step(self, t: float, x: np.ndarray) -> np.ndarray:
        """fmi2CompletedIntegratorStep at (t, x), where the FMU stands: x, or the states after the
        step event it asks for."""
        if not self._step_events:
            return x
        enter, terminate = self._flag_type(0), self._flag_type(0)
        self._me("fmi2CompletedIntegratorStep", bool(self._no_prior), byref(enter), byref(terminate))
        if terminate.value:
            raise _StepEnded(StepStatus.TERMINATE, f"unit '{self.name}' asks to end the simulation "
                             f"(terminateSimulation at t = {t:g} s)")
        return self._event_at(t, x) if enter.value else x

    def _first_crossing(self, a: float, b: float, dense) -> float:
        """The earliest time in (a, b] where some indicator's domain differs from the one at a,
        bracketed by bisection to rounding; the bracket's far end, where the FMU sees the new domain."""
        for _ in range(200):
            if b - a <= self._close(b):
                break
            m = 0.5 * (a + b)
            if np.any(self._domains_at(m, dense(m)) != self._domains):
                b = m
            else:
                a = m
        return b

    # -- rollback: the FMU's state, its announced time event, its indicators' domains, its clock ---
    def get_state(self) -> _SavedState:
        return _SavedState(super().get_state(), self._next_event, self._domains.copy(), self._t)

    def set_state(self, state: _SavedState) -> None:
        super().set_state(state.fmu_state)
        self._next_event = state.next_event
        self._domains = state.domains.copy()
        self._t = state.time

    def free_state(self, state: _SavedState | None) -> None:
        if state is not None:
            super().free_state(state.fmu_state)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"
