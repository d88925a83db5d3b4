"""What every co-simulation algorithm shares: the strategy interface, and the variable step's controller."""
from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from ..stepsize import PIController
from ..system import System
from ..units import StepStatus
from .bus import SignalBus, StepFailure

if TYPE_CHECKING:
    from .settings import AlgorithmSettings

log = logging.getLogger("caravan_cosim.master")

ACCEPT, REJECT = 0, 1


class Strategy:
    """One way to take a macro step. A strategy declares what it needs and its defaults; the run
    loop (`run.py`) asks it for the next step (`proposal`), takes it (`step`: ACCEPT or REJECT)
    and tells it where it landed (`reached`)."""

    name = ""
    aliases: tuple[str, ...] = ()
    variable_step = False          # the step changes during the run (the units must allow it)
    needs_state = False            # rolls back: every unit must get/set its FMU state
    needs_power_bonds = False      # reads the system's power bonds
    default_safety = 0.9           # step-size controller defaults (variable-step strategies)
    default_error_norm = "max"

    @classmethod
    def error_order(cls, estimator: str) -> float:
        """Exponent q of err ~ h**q of this strategy's error estimate."""
        return 1.0

    @classmethod
    def default_gains(cls, q: float) -> tuple[float, float]:
        """(k_i, k_p) of the PI step-size controller for an error of order q."""
        return 0.3 / q, 0.4 / q

    @classmethod
    def settings_for(cls, step: float, tolerance: float, h_max: float | None, nominal: dict[str, float],
                     inputs_extrapolated: bool) -> AlgorithmSettings:
        """Settings for a system whose connected inputs have these error nominals ("unit.variable"),
        at a user's tolerance; `inputs_extrapolated`: every receiving unit extrapolates its inputs.
        A fixed step uses only the step."""
        from .settings import AlgorithmSettings
        return AlgorithmSettings(name=cls.name, step=step)

    def __init__(self, bus: SignalBus, s: AlgorithmSettings, t0: float, system: System):
        self.bus = bus
        self.s = s
        self.t0 = t0
        self.units = list(zip(bus.units, bus.order))
        self.err = 0.0          # error estimate of the last attempt
        self.err_max = 0.0      # largest error estimate of an accepted step
        self.rejected = 0
        self.debug = log.isEnabledFor(logging.DEBUG)   # read once: the step loop is hot
        self.forced = 0
        self.discard_retries = 0

    def step_jacobi(self, t: float, h: float, no_set_prior: bool = True) -> None:
        for unit, name in self.units:
            st = unit.do_step(t, h, no_set_prior)
            if st:
                raise StepFailure(name, StepStatus(st), unit.last_step_message, t, h)
        self.bus.exchange()

    def finish(self) -> None:
        pass


class VariableStep(Strategy):
    """A strategy whose step follows a PI controller of its error estimate."""

    variable_step = True

    def __init__(self, bus, s, t0, system):
        super().__init__(bus, s, t0, system)
        self.h = s.step
        self.ctrl = PIController(k_i=s.k_i, k_p=s.k_p, safety=s.safety, r_min=s.r_min,
                                 r_max=s.r_max, h_min=s.h_min, h_max=s.h_max, order=s.error_order)
        self.rtol = s.rtol
        self.atol = s.atol
        self.use_max = s.error_norm == "max"

    def proposal(self, t: float) -> tuple[float, float]:
        return self.h, t + self.h

    def reached(self, t_new: float, eps: float) -> None:
        pass

    def _next_after_accept(self, h: float, err: float, truncated: bool) -> None:
        if truncated and h < self.h:
            # the step was cut to land on an output time: judge the proposed step,
            # scaling the estimate by (h_prop/h)**q
            err = err * (self.h / h) ** self.s.error_order
            h = self.h
        self.h = self.ctrl.accept(h, err)
