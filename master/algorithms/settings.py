"""The settings of a co-simulation run: which algorithm, its step and tolerances, resolved against
the algorithm's own declared defaults (`registry.py`)."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .adaptive import ERROR_ESTIMATORS
from .registry import STRATEGIES, canonical_name, strategy_class

# The tolerance `run` gives the variable-step algorithms where the user asks for none (master.ssp_system
# .algorithm_settings; relative to each coupling signal's size; README, Speed, measures what each gives against the
# monolithic reference). AlgorithmSettings' own rtol below is the library's default, for callers
# that state no tolerance through the commands.
COMMAND_TOLERANCE = 1e-2

@dataclass
class AlgorithmSettings:
    """Which algorithm and its parameters.  ``None`` means "algorithm default".

    ``step`` is the fixed step of ``fixed``/``gauss-seidel`` and the initial
    step of ``adaptive``/``ecco`` (``h_initial`` is an alias that wins if set).
    """

    name: str = "fixed"
    step: float = 1e-3
    rtol: float = 1e-4
    atol: float = 1e-6
    h_initial: float | None = None
    h_min: float | None = None      # default step*1e-6 (variable-step algorithms)
    h_max: float | None = None      # default: unlimited (bounded by the output interval)
    safety: float | None = None     # the strategy's default_safety (adaptive 0.9, ecco 0.99)
    k_i: float | None = None        # the strategy's default_gains (adaptive 0.3/q, ecco 0.15)
    k_p: float | None = None        # (adaptive 0.4/q, ecco 0.2)
    r_min: float | None = None      # smallest step ratio on accept (0.2)
    r_max: float | None = None      # largest step ratio on accept (1.5)
    error_norm: str | None = None   # "max" or "rms" (the strategy's default_error_norm)
    error_estimator: str = "zoh"    # adaptive: "zoh", "extrapolated" or "richardson"
    # adaptive (ZOH and Richardson): which inputs ("unit.variable") the error is measured on
    # (None: all), and a nominal magnitude per input so that atol is atol * nominal
    # (signals that cross zero need an absolute scale of their own: a force in N, an angle in rad).
    error_signals: tuple | None = None
    nominal: dict | None = None
    init_passes: int | None = None  # output->input propagation passes in initialization mode
    max_steps: int | None = None    # safety limit on macro-step attempts (None: unlimited)

    def resolved(self) -> "AlgorithmSettings":
        """A copy with defaults filled in; raises ValueError naming a bad setting."""
        strategy = strategy_class(self.name)
        name = strategy.name
        s = replace(self, name=name)

        def positive(attr, value, allow_none=False):
            if value is None and allow_none:
                return
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise ValueError(f"AlgorithmSettings.{attr} must be a finite number > 0 (got {value!r})")

        positive("step", s.step)
        positive("h_initial", s.h_initial, allow_none=True)
        if s.h_initial is not None:
            s.step = float(s.h_initial)
        positive("rtol", s.rtol)
        if isinstance(s.atol, bool) or not isinstance(s.atol, (int, float)) \
                or not math.isfinite(s.atol) or s.atol < 0:
            raise ValueError(f"AlgorithmSettings.atol must be a finite number >= 0 (got {s.atol!r})")
        positive("h_min", s.h_min, allow_none=True)
        if s.h_max is not None and not (isinstance(s.h_max, (int, float)) and s.h_max > 0):
            raise ValueError(f"AlgorithmSettings.h_max must be > 0 (got {s.h_max!r})")
        if s.h_min is not None and s.h_max is not None and s.h_min > s.h_max:
            raise ValueError(f"AlgorithmSettings.h_min (={s.h_min}) must not exceed "
                             f"h_max (={s.h_max})")
        variable = strategy.variable_step
        est = str(s.error_estimator).strip().lower()
        if est not in ERROR_ESTIMATORS:
            raise ValueError(f"AlgorithmSettings.error_estimator must be one of "
                             f"{', '.join(ERROR_ESTIMATORS)} (got {s.error_estimator!r})")
        s.error_estimator = est
        q = strategy.error_order(est)
        if s.h_min is None:
            s.h_min = s.step * 1e-6 if s.h_max is None else min(s.step, s.h_max) * 1e-6
        if s.h_max is None:
            s.h_max = math.inf
        if variable and not (s.h_min <= s.step <= s.h_max):
            raise ValueError(f"AlgorithmSettings.step (initial step {s.step}) must lie in "
                             f"[h_min, h_max] = [{s.h_min}, {s.h_max}]")
        if s.safety is None:
            s.safety = strategy.default_safety
        if not (0 < s.safety <= 1):
            raise ValueError(f"AlgorithmSettings.safety must be in (0, 1] (got {s.safety!r})")
        k_i, k_p = strategy.default_gains(q)
        if s.k_i is None:
            s.k_i = k_i
        if s.k_p is None:
            s.k_p = k_p
        for attr in ("k_i", "k_p"):
            v = getattr(s, attr)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"AlgorithmSettings.{attr} must be a finite number >= 0 (got {v!r})")
        if s.k_i + s.k_p <= 0:
            raise ValueError("AlgorithmSettings.k_i + k_p must be > 0")
        if s.r_min is None:
            s.r_min = 0.2
        if s.r_max is None:
            s.r_max = 1.5
        if not (0 < s.r_min < 1):
            raise ValueError(f"AlgorithmSettings.r_min must be in (0, 1) (got {s.r_min!r})")
        if not (s.r_max > 1 and math.isfinite(s.r_max)):
            raise ValueError(f"AlgorithmSettings.r_max must be a finite number > 1 (got {s.r_max!r})")
        if s.error_norm is None:
            s.error_norm = strategy.default_error_norm
        s.error_norm = str(s.error_norm).strip().lower()
        if s.error_norm not in ("max", "rms"):
            raise ValueError(f"AlgorithmSettings.error_norm must be 'max' or 'rms' "
                             f"(got {s.error_norm!r})")
        if s.init_passes is not None and (not isinstance(s.init_passes, int) or s.init_passes < 1):
            raise ValueError(f"AlgorithmSettings.init_passes must be an integer >= 1 "
                             f"(got {s.init_passes!r})")
        if s.max_steps is not None and (not isinstance(s.max_steps, int) or s.max_steps < 1):
            raise ValueError(f"AlgorithmSettings.max_steps must be an integer >= 1 "
                             f"(got {s.max_steps!r})")
        return s

    @property
    def error_order(self) -> float:
        """Exponent q with err ~ h**q of the error estimate."""
        name = canonical_name(self.name)
        if name is None or self.error_estimator not in ERROR_ESTIMATORS:
            return 1.0
        return STRATEGIES[name].error_order(self.error_estimator)


