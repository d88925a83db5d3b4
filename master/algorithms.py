"""Master algorithms: one macro-step loop, four ways to take a step.

Algorithms (``AlgorithmSettings.name``):

``fixed`` (alias ``jacobi``)
    Fixed step, Jacobi: every unit steps from t to t+h with the inputs held at
    their values at t (zero-order hold); then the outputs are propagated.
``gauss-seidel`` (alias ``gs``)
    Fixed step; units stepped in ``System.step_order``, each one getting the
    freshest outputs of the units stepped before it.
``adaptive``
    Variable step with rollback (in the manner of OMSimulator's ``oms_mav``):
    save every unit's state, step all units (Jacobi), estimate the error from
    the coupling signals, reject (restore states, retry smaller) or accept and
    pick the next step with a PI controller.  Error estimators
    (``error_estimator``):

    * ``"zoh"`` (default): zero-order-hold defect per connection,
      ``e_i = |u_held_i - u_new_i| / (atol + rtol*|u_new_i|)`` with ``u`` the
      value the target input receives (after factor/offset): how far the
      held input is from the source's new output.  It scales like h (order
      q = 1).
    * ``"richardson"``: step doubling, one step of H against two of H/2 from
      the same saved state, ``e_i = |u_H - u_H/2| / (atol + rtol*|u_H/2|)``;
      the two half steps are kept.  Local error of the first-order coupling
      scales like H**2 (q = 2).  Costs three unit steps per macro step.
    * ``"extrapolated"``: for units that extrapolate their inputs linearly
      from the last two communication points (this project's vehicles,
      parameter ``input_extrapolation``): ``e_i = |u_pred_i - u_new_i| /
      (atol + rtol*|u_new_i|)`` with ``u_pred = u_held + (u_held - u_prev)
      h / (t - t_prev)``, the value the receiver assumed at the step's end.
      It scales like h**2 (q = 2); the first step (no history) uses "zoh".

    ``error_norm``: ``"max"`` (default, max_i e_i, as OMSimulator) or ``"rms"``
    (sqrt(mean e_i**2)).  A step is accepted when the norm is <= 1.  At
    ``h_min`` a step is accepted anyway and counted in ``forced_accepts``.
    A unit that discards a step (fmi2Discard without asking to terminate) is
    treated as a rejection (restore, retry with h/4).
``ecco``
    Energy-conservation-based co-simulation (libcosim ECCO, Sadjina et al.
    2017): Jacobi steps, no rollback; for every power bond the power residual
    ``dP = |P_a - P_b|`` with ``P_a = F_a . v_a`` (each side's input held over
    the step times its new output); ``eps = sqrt(mean_b (dP_b*h / (atol +
    rtol*max(|P_a|,|P_b|)*h))**2)`` (RMS over bonds); PI control of the next
    step (k_I = 0.15, k_P = 0.2, safety 0.99, rates [0.2, 1.5] by default).
    Use atol > 0: with a purely relative tolerance the step collapses to
    h_min wherever the bond power crosses zero.

Outputs at a communication point are propagated unit by unit in
``step_order``: a unit with direct feedthrough gets its inputs set before its
outputs are read, so with the feedthrough unit last (the tow-ball link, or
mass 2 of the oscillator) one pass gives consistent signals.

Output grid: ``start_time + k*output_interval`` (k = 0, 1, ...) up to
``stop_time``; ``stop_time`` is appended when it is not on the grid.  Every
algorithm shortens the step that would pass an output time so that it lands
on it exactly (variable-step algorithms split the last two steps evenly to
avoid a sliver).  For fixed-step runs whose output interval is a multiple of
the step this changes nothing.

A unit that asks to terminate, discards (except in ``adaptive``) or fails
ends the run cleanly: the result holds the rows up to the last accepted time
(plus one row at that time if it is not an output time; recorded variables
that are neither outputs nor connected inputs are NaN in that row),
``completed`` is False and ``end_reason`` says who stopped when and why.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Callable, Iterable, Sequence

import numpy as np

from .stepsize import PIController
from .system import Connection, PowerBond, System
from .units import MasterError, StepStatus, Unit, UnitFailure

log = logging.getLogger("caravan_cosim.master")

__all__ = ["AlgorithmSettings", "CosimResult", "run_cosimulation", "output_grid", "ALGORITHMS"]

ALGORITHMS = ("fixed", "gauss-seidel", "adaptive", "ecco")
_ALIASES = {
    "fixed": "fixed", "jacobi": "fixed", "fixed-jacobi": "fixed", "fixed_jacobi": "fixed",
    "gauss-seidel": "gauss-seidel", "gauss_seidel": "gauss-seidel", "gaussseidel": "gauss-seidel",
    "gs": "gauss-seidel", "seidel": "gauss-seidel",
    "adaptive": "adaptive", "variable": "adaptive", "mav": "adaptive",
    "ecco": "ecco",
}


# error estimators of the adaptive algorithm and the order q of err ~ h**q
ERROR_ESTIMATORS = {"zoh": 1.0, "extrapolated": 2.0, "richardson": 2.0}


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
    safety: float | None = None     # adaptive 0.9, ecco 0.99
    k_i: float | None = None        # adaptive 0.3/q, ecco 0.15
    k_p: float | None = None        # adaptive 0.4/q, ecco 0.2
    r_min: float | None = None      # smallest step ratio on accept (0.2)
    r_max: float | None = None      # largest step ratio on accept (1.5)
    error_norm: str | None = None   # "max" (adaptive default) or "rms" (ecco default)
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
        name = _ALIASES.get(str(self.name).strip().lower())
        if name is None:
            raise ValueError(f"AlgorithmSettings.name: unknown algorithm {self.name!r} "
                             f"(choose from {', '.join(ALGORITHMS)})")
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
        variable = name in ("adaptive", "ecco")
        est = str(s.error_estimator).strip().lower()
        if est not in ERROR_ESTIMATORS:
            raise ValueError(f"AlgorithmSettings.error_estimator must be one of "
                             f"{', '.join(ERROR_ESTIMATORS)} (got {s.error_estimator!r})")
        s.error_estimator = est
        q = ERROR_ESTIMATORS[est] if name == "adaptive" else 1.0
        if s.h_min is None:
            s.h_min = s.step * 1e-6 if s.h_max is None else min(s.step, s.h_max) * 1e-6
        if s.h_max is None:
            s.h_max = math.inf
        if variable and not (s.h_min <= s.step <= s.h_max):
            raise ValueError(f"AlgorithmSettings.step (initial step {s.step}) must lie in "
                             f"[h_min, h_max] = [{s.h_min}, {s.h_max}]")
        if s.safety is None:
            s.safety = 0.99 if name == "ecco" else 0.9
        if not (0 < s.safety <= 1):
            raise ValueError(f"AlgorithmSettings.safety must be in (0, 1] (got {s.safety!r})")
        if s.k_i is None:
            s.k_i = 0.15 if name == "ecco" else 0.3 / q
        if s.k_p is None:
            s.k_p = 0.2 if name == "ecco" else 0.4 / q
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
            s.error_norm = "rms" if name == "ecco" else "max"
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
        return ERROR_ESTIMATORS.get(self.error_estimator, 1.0) if _ALIASES.get(self.name) == "adaptive" else 1.0


@dataclass
class CosimResult:
    """Results on the output grid.

    ``values[i, j]`` is variable ``names[j]`` ("unit.variable") at ``time[i]``.
    """

    time: np.ndarray
    values: np.ndarray
    names: list[str]
    stats: dict
    end_reason: str
    completed: bool
    step_sizes: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.values[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"'{name}' was not recorded (recorded: {', '.join(self.names)})") from None

    def column(self, name: str) -> np.ndarray:
        return self[name]


def output_grid(start_time: float, stop_time: float, output_interval: float) -> np.ndarray:
    """start + k*interval for k = 0.. while <= stop (within 1e-9 intervals), plus stop."""
    span = stop_time - start_time
    n = int(math.floor(span / output_interval + 1e-9))
    times = start_time + output_interval * np.arange(n + 1, dtype=float)
    if stop_time - times[-1] > 1e-9 * output_interval:
        times = np.append(times, stop_time)
    else:
        times[-1] = stop_time
    return times


# ---------------------------------------------------------------------------
# The signal bus and data exchange
# ---------------------------------------------------------------------------

_SCALAR_SCATTER_MAX = 8   # up to this many connections per source: Python loop
_SCALAR_NORM_MAX = 64     # up to this many connections: error norm in a Python loop

class _Bus:
    """All signals of a run in one float64 array B = [outputs | inputs | extras].

    Units get contiguous views (``bind_io``).  ``B2`` stacks B with a saved
    copy (row 1) so that "held" (start-of-step) and "new" values can be
    gathered with one ``np.take``.
    """

    def __init__(self, system: System, recorded: Sequence[tuple[str, str]], bonds: Sequence[PowerBond]):
        order = list(system.step_order)
        units = system.units
        self.order = order
        self.units = [units[n] for n in order]
        pos = {n: i for i, n in enumerate(order)}

        inputs: dict[str, list[str]] = {n: [] for n in order}
        outputs: dict[str, list[str]] = {n: [] for n in order}
        extras: dict[str, list[str]] = {n: [] for n in order}
        for c in system.connections:
            inputs[c.target_unit].append(c.target_variable)
            if c.source_variable not in outputs[c.source_unit]:
                outputs[c.source_unit].append(c.source_variable)
        for b in bonds:
            for un, forces, vels in b.sides():
                for v in (*forces, *vels):
                    if units[un].variable(v).causality == "output" and v not in outputs[un]:
                        outputs[un].append(v)
        for un, var in recorded:
            info = units[un].variable(var)
            if info.type not in ("Real", "Integer", "Boolean", "Enumeration"):
                raise MasterError(f"cannot record '{un}.{var}': type {info.type} is not numeric")
            if info.causality == "output":
                if var not in outputs[un]:
                    outputs[un].append(var)
            elif var not in inputs[un] and var not in extras[un]:
                extras[un].append(var)

        ny = sum(len(outputs[n]) for n in order)
        nu = sum(len(inputs[n]) for n in order)
        nx = sum(len(extras[n]) for n in order)
        self.N = N = ny + nu + nx
        self.B2 = np.zeros((2, max(N, 1)))
        self.B = self.B2[0]
        self.Bs = self.B2[1]
        self.B2flat = self.B2.reshape(-1)
        self.y_slice = slice(0, ny)
        self.u_slice = slice(ny, ny + nu)
        self.index: dict[tuple[str, str, str], int] = {}  # (kind, unit, var) -> index in B
        oy, ou, ox = 0, ny, ny + nu
        for n in order:
            u = units[n]
            yo, uo, xo = oy, ou, ox
            for v in outputs[n]:
                self.index[("y", n, v)] = oy; oy += 1
            for v in inputs[n]:
                self.index[("u", n, v)] = ou; ou += 1
            for v in extras[n]:
                self.index[("x", n, v)] = ox; ox += 1
            u.bind_io(inputs[n], outputs[n], extras[n],
                      self.B[uo:ou], self.B[yo:oy], self.B[xo:ox])
        self.n_inputs = {n: len(inputs[n]) for n in order}
        self.n_outputs = {n: len(outputs[n]) for n in order}
        self.units_with_extras = [units[n] for n in order if extras[n]]
        self.units_with_inputs = [units[n] for n in order if inputs[n]]

        # connections grouped by source unit, in step order
        by_src: dict[str, list[Connection]] = {n: [] for n in order}
        for c in system.connections:
            by_src[c.source_unit].append(c)
        sources_of: dict[str, set[str]] = {n: set() for n in order}
        for c in system.connections:
            sources_of[c.target_unit].add(c.source_unit)
        # Scatter of one source unit's outputs into the target inputs.  Few
        # connections: a Python loop over (source index, target index[, factor,
        # offset]) is faster than numpy fancy indexing (0.13 us vs ~1 us per call);
        # many: np.take/np.put into a preallocated buffer.
        self.scatter: dict[str, tuple | None] = {}
        for n in order:
            cs = by_src[n]
            if not cs:
                self.scatter[n] = None
                continue
            sidx = [self.index[("y", n, c.source_variable)] for c in cs]
            tidx = [self.index[("u", c.target_unit, c.target_variable)] for c in cs]
            if len(cs) <= _SCALAR_SCATTER_MAX:
                copies = tuple((a, b) for a, b, c in zip(sidx, tidx, cs) if c.is_identity)
                lins = tuple((a, b, c.factor, c.offset) for a, b, c in zip(sidx, tidx, cs)
                             if not c.is_identity)
                self.scatter[n] = (copies, lins, None)
            else:
                vec = (np.array(sidx, dtype=np.intp), np.array(tidx, dtype=np.intp),
                       np.array([c.factor for c in cs]), np.array([c.offset for c in cs]),
                       np.empty(len(cs)), all(c.is_identity for c in cs))
                self.scatter[n] = ((), (), vec)

        # exchange plan: for each unit in order (pre_set, get, scatter); then post-set list
        plan = []
        post = []
        for n in order:
            u = units[n]
            has_in = bool(inputs[n])
            srcs = sources_of[n]
            all_before = all(pos[s] < pos[n] for s in srcs)
            # set the inputs before reading the outputs only if they can matter:
            # feedthrough and at least one source already updated in this pass
            pre = has_in and u.feedthrough and any(pos[s] < pos[n] for s in srcs)
            if has_in and (not u.feedthrough or not all_before):
                post.append(u)
            has_out = bool(outputs[n])
            if pre or has_out:
                plan.append((u, pre, has_out, self.scatter[n]))
        self.exchange_plan = plan
        self.post_set = post
        # Gauss-Seidel: feedthrough units that read from units stepped after them
        self.gs_plan = [(units[n], bool(inputs[n]), bool(outputs[n]), self.scatter[n], n) for n in order]
        self.gs_fixup = [(units[n], self.scatter[n]) for n in order
                         if units[n].feedthrough and inputs[n] and outputs[n]
                         and any(pos[s] >= pos[n] for s in sources_of[n])]

        # recorded variables -> index in B
        rec = []
        for un, var in recorded:
            info = units[un].variable(var)
            if info.causality == "output":
                rec.append(self.index[("y", un, var)])
            elif ("u", un, var) in self.index:
                rec.append(self.index[("u", un, var)])
            else:
                rec.append(self.index[("x", un, var)])
        self.rec_idx = np.array(rec, dtype=np.intp)
        self.rec_is_extra = np.array([i >= ny + nu for i in rec], dtype=bool)

    # -- the hot path ----------------------------------------------------
    def exchange(self) -> None:
        """Propagate outputs to inputs at a communication point (one pass in step order)."""
        for unit, pre, has_out, sc in self.exchange_plan:
            if pre:
                unit.set_inputs()
            if has_out:
                unit.get_outputs()
                self.scatter_from(sc)
        for unit in self.post_set:
            unit.set_inputs()

    def _scatter_vec(self, vec) -> None:
        sidx, tidx, f, o, tmp, identity = vec
        B = self.B
        B.take(sidx, out=tmp)
        if not identity:
            tmp *= f
            tmp += o
        B.put(tidx, tmp)

    def scatter_from(self, sc) -> None:
        if sc is not None:
            B = self.B
            copies, lins, vec = sc
            for a, b in copies:
                B[b] = B[a]
            for a, b, f, o in lins:
                B[b] = B[a] * f + o
            if vec is not None:
                self._scatter_vec(vec)

    def push_all_inputs(self) -> None:
        for u in self.units_with_inputs:
            u.set_inputs()


class _Failure(Exception):
    """Internal: a unit ended the run during a step."""

    def __init__(self, unit: str, status: StepStatus, message: str, t: float, h: float):
        self.unit, self.status, self.message, self.t, self.h = unit, status, message, t, h

    def reason(self) -> str:
        text = " ".join(self.message.split())  # one line
        msg = f": {text}" if text else ""
        t = f"{self.t:.6g}"
        if self.status == StepStatus.TERMINATE:
            return f"unit '{self.unit}' asked to terminate at t={t} s{msg}"
        if self.status == StepStatus.DISCARD:
            return f"unit '{self.unit}' discarded the step at t={t} s (h={self.h:.3g} s){msg}"
        if self.status == StepStatus.FATAL:
            return f"unit '{self.unit}' failed (fmi2Fatal) at t={t} s{msg}"
        return f"unit '{self.unit}' failed (fmi2Error) at t={t} s{msg}"


# ---------------------------------------------------------------------------
# Step strategies
# ---------------------------------------------------------------------------

_ACCEPT, _REJECT = 0, 1


class _Strategy:
    variable_step = False

    def __init__(self, bus: _Bus, s: AlgorithmSettings, t0: float):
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
                raise _Failure(name, StepStatus(st), unit.last_step_message, t, h)
        self.bus.exchange()

    def finish(self) -> None:
        pass


class _Fixed(_Strategy):
    def __init__(self, bus, s, t0):
        super().__init__(bus, s, t0)
        self.h0 = s.step
        self.n = 0            # index of the last fixed grid point t0 + n*h0 reached
        self.on_grid = True

    def proposal(self, t: float) -> tuple[float, float]:
        """(step, end time) of the next nominal step: to the next grid point t0 + (n+1)*h0.

        On the grid the step is exactly h0 (not a difference of two times, which
        would vary in the last bits); the end time is computed from n, without drift.
        """
        t_end = self.t0 + (self.n + 1) * self.h0
        return (self.h0 if self.on_grid else t_end - t), t_end

    def reached(self, t_new: float, eps: float) -> None:
        if abs(self.t0 + (self.n + 1) * self.h0 - t_new) <= eps:
            self.n += 1
            self.on_grid = True
        else:
            self.on_grid = False

    def step(self, t: float, h: float, truncated: bool) -> int:
        np.copyto(self.bus.Bs, self.bus.B)
        self.step_jacobi(t, h)
        return _ACCEPT


class _GaussSeidel(_Fixed):
    def step(self, t: float, h: float, truncated: bool) -> int:
        bus = self.bus
        np.copyto(bus.Bs, bus.B)
        for unit, has_in, has_out, sc, name in bus.gs_plan:
            if has_in:
                unit.set_inputs()
            st = unit.do_step(t, h, True)
            if st:
                raise _Failure(name, StepStatus(st), unit.last_step_message, t, h)
            if has_out:
                unit.get_outputs()
                bus.scatter_from(sc)
        for unit, sc in bus.gs_fixup:
            unit.set_inputs()
            unit.get_outputs()
            bus.scatter_from(sc)
        return _ACCEPT


class _Variable(_Strategy):
    variable_step = True

    def __init__(self, bus, s, t0):
        super().__init__(bus, s, t0)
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


class _Adaptive(_Variable):
    def __init__(self, bus, s, t0):
        super().__init__(bus, s, t0)
        self.states: list | None = None
        nu = bus.u_slice.stop - bus.u_slice.start
        self.d = np.empty(nu)
        self.sc = np.empty(nu)
        self.uh = np.empty(nu)
        self.richardson = s.error_estimator == "richardson"
        self.extrapolated = s.error_estimator == "extrapolated"
        self.u_prev: np.ndarray | None = None     # coupling inputs at the previous communication point
        self.t_prev = t0
        self.u_pred = np.empty(nu)
        # per-input absolute tolerance and the subset of inputs the error is measured on
        ny = bus.u_slice.start
        self.atol_vec = np.full(nu, float(s.atol))
        names = {f"{un}.{var}": i - ny for (kind, un, var), i in bus.index.items() if kind == "u"}
        for key, value in (s.nominal or {}).items():
            if key not in names:
                raise MasterError(f"AlgorithmSettings.nominal: '{key}' is not a connected input")
            self.atol_vec[names[key]] = float(s.atol) * float(value)
        if s.error_signals is None:
            self.err_idx = None
        else:
            missing = [k for k in s.error_signals if k not in names]
            if missing:
                raise MasterError(f"AlgorithmSettings.error_signals: not connected inputs: {', '.join(missing)}")
            self.err_idx = np.array(sorted(names[k] for k in s.error_signals), dtype=int)

    def _save(self) -> None:
        np.copyto(self.bus.Bs, self.bus.B)
        if self.states is None:
            self.states = [u.get_state() for u in self.bus.units]

    def _restore(self) -> None:
        for u, st in zip(self.bus.units, self.states):
            u.set_state(st)
        np.copyto(self.bus.B, self.bus.Bs)
        self.bus.push_all_inputs()

    def _free(self) -> None:
        if self.states is not None:
            for u, st in zip(self.bus.units, self.states):
                try:
                    u.free_state(st)
                except Exception:
                    pass
            self.states = None

    def _norm(self, ref: np.ndarray, other: np.ndarray) -> float:
        """norm_i(|other_i - ref_i| / (atol_i + rtol*|ref_i|)), max or RMS, over the error signals."""
        atol = self.atol_vec
        if self.err_idx is not None:
            ref, other, atol = ref[self.err_idx], other[self.err_idx], atol[self.err_idx]
        n = ref.size
        if n == 0:
            return 0.0
        d = np.abs(other - ref)
        sc = np.maximum(atol + self.rtol * np.abs(ref), 1e-300)
        d /= sc
        e = float(d.max()) if self.use_max else math.sqrt(float(np.dot(d, d)) / n)
        return e if math.isfinite(e) else math.inf

    def step(self, t: float, h: float, truncated: bool) -> int:
        bus = self.bus
        us = bus.u_slice
        self._save()
        try:
            if self.richardson:
                self.step_jacobi(t, h, False)
                np.copyto(self.uh, bus.B[us])
                self._restore()
                h2 = 0.5 * h
                self.step_jacobi(t, h2, False)
                self.step_jacobi(t + h2, h2, False)
                err = self._norm(bus.B[us], self.uh)
            elif self.extrapolated and self.u_prev is not None and t > self.t_prev:
                self.step_jacobi(t, h, False)
                held = bus.Bs[us]
                np.subtract(held, self.u_prev, out=self.u_pred)
                self.u_pred *= h / (t - self.t_prev)
                self.u_pred += held
                err = self._norm(bus.B[us], self.u_pred)
            else:
                self.step_jacobi(t, h, False)
                err = self._norm(bus.B[us], bus.Bs[us])
        except _Failure as f:
            if f.status == StepStatus.DISCARD and h > self.s.h_min * (1 + 1e-9):
                # retry a discarded step with a smaller one (FMI semantics of discard)
                self._restore()
                self.discard_retries += 1
                self.rejected += 1
                self.h = max(self.s.h_min, 0.25 * h)
                log.debug("t=%.6g s: unit %s discarded the step h=%.4g s, retry with %.4g s", t, f.unit, h, self.h)
                return _REJECT
            self._free()
            raise
        self.err = err
        if err <= 1.0 or h <= self.s.h_min * (1 + 1e-9):
            if err > 1.0:
                self.forced += 1
            self._free()
            if self.extrapolated:
                if self.u_prev is None:
                    self.u_prev = np.empty_like(self.u_pred)
                np.copyto(self.u_prev, bus.Bs[us])
                self.t_prev = t
            if err > self.err_max:
                self.err_max = err
            self._next_after_accept(h, err, truncated)
            if self.debug:
                log.debug("t=%.6g s: step h=%.4g s accepted (error %.3g)%s", t, h, err,
                          " at h_min" if err > 1.0 else "")
            return _ACCEPT
        self._restore()
        self.rejected += 1
        self.h = self.ctrl.reject(h, err)
        if self.debug:
            log.debug("t=%.6g s: step h=%.4g s rejected (error %.3g), retry with %.4g s", t, h, err, self.h)
        return _REJECT

    def finish(self) -> None:
        self._free()


class _Ecco(_Variable):
    def __init__(self, bus, s, t0, bonds: Sequence[PowerBond], units: dict[str, Unit]):
        super().__init__(bus, s, t0)
        N = bus.N
        ia_f, ia_v, ib_f, ib_v, owner = [], [], [], [], []

        def where(un: str, var: str) -> int:
            info = units[un].variable(var)
            if info.causality == "output":
                return bus.index[("y", un, var)]          # new value (row 0)
            return N + bus.index[("u", un, var)]          # held value (row 1, saved)

        for k, b in enumerate(bonds):
            (ua, fa, va), (ub, fb, vb) = b.sides()
            for i in range(len(fa)):
                ia_f.append(where(ua, fa[i])); ia_v.append(where(ua, va[i]))
                ib_f.append(where(ub, fb[i])); ib_v.append(where(ub, vb[i]))
                owner.append(k)
        self.nb = len(bonds)
        m = len(owner)
        self.m = m
        # one gather of [F_a..., v_a..., F_b..., v_b...] from B2 (new | saved rows)
        self.gather = np.array(ia_f + ia_v + ib_f + ib_v, dtype=np.intp)
        self.vals = np.empty(4 * m)
        self.owner = owner

    def _error(self, h: float) -> float:
        """RMS (or max) over bonds of |dP|*h / (atol + rtol*max(|P_a|,|P_b|)*h)."""
        if self.nb == 0:
            return 0.0
        self.bus.B2flat.take(self.gather, out=self.vals)
        v = self.vals.tolist()
        m = self.m
        if m == self.nb:  # one component per bond
            pairs = [(v[i] * v[m + i], v[2 * m + i] * v[3 * m + i]) for i in range(m)]
        else:
            pa = [0.0] * self.nb
            pb = [0.0] * self.nb
            for i, k in enumerate(self.owner):
                pa[k] += v[i] * v[m + i]
                pb[k] += v[2 * m + i] * v[3 * m + i]
            pairs = list(zip(pa, pb))
        atol, rtol = self.atol, self.rtol
        acc = 0.0
        use_max = self.use_max
        for a, b in pairs:
            de = abs(a - b) * h
            den = atol + rtol * max(abs(a), abs(b)) * h
            e = de / den if den > 0.0 else (0.0 if de == 0.0 else math.inf)
            if use_max:
                if e > acc:
                    acc = e
            else:
                acc += e * e
        err = acc if self.use_max else math.sqrt(acc / self.nb)
        return err if math.isfinite(err) else 1e300

    def step(self, t: float, h: float, truncated: bool) -> int:
        np.copyto(self.bus.Bs, self.bus.B)
        self.step_jacobi(t, h)
        err = self._error(h)
        self.err = err
        if err > self.err_max:
            self.err_max = err
        if err == 0.0 or self.ctrl.err_prev == 0.0:
            self.ctrl.keep(err)  # libcosim keeps the step when there is no information
        else:
            self._next_after_accept(h, err, truncated)
        return _ACCEPT


# ---------------------------------------------------------------------------
# The run
# ---------------------------------------------------------------------------

def _check_time_args(start_time, stop_time, output_interval):
    for name, v in (("start_time", start_time), ("stop_time", stop_time),
                    ("output_interval", output_interval)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{name} must be a finite number (got {v!r})")
    if stop_time <= start_time:
        raise ValueError(f"stop_time (={stop_time}) must be greater than start_time (={start_time})")
    if output_interval <= 0:
        raise ValueError(f"output_interval must be > 0 (got {output_interval})")


def _normalise_recorded(system: System, recorded) -> list[tuple[str, str]]:
    if recorded is None:
        out = []
        for n in system.step_order:
            for v in system.units[n].variables.values():
                if v.causality == "output" and v.type in ("Real", "Integer", "Boolean", "Enumeration"):
                    out.append((n, v.name))
        return out
    out = []
    for item in recorded:
        if isinstance(item, str):
            if "." not in item:
                raise MasterError(f"recorded variable {item!r}: expected 'unit.variable' or (unit, variable)")
            un, var = item.split(".", 1)
        else:
            un, var = item
        if un not in system.units:
            raise MasterError(f"recorded variable '{un}.{var}': no unit named '{un}' in the system "
                              f"(units: {', '.join(system.units)})")
        system.units[un].variable(var)  # raises UnknownVariableError naming unit and variable
        out.append((un, var))
    return out


def run_cosimulation(system: System, algorithm: AlgorithmSettings | str | None = None,
                     start_time: float = 0.0, stop_time: float = 1.0,
                     output_interval: float = 0.01,
                     recorded: Iterable[tuple[str, str] | str] | None = None,
                     progress: Callable[[float, float], object] | None = None, *,
                     init_hook: Callable[[System], None] | None = None,
                     tolerance: float | None = None) -> CosimResult:
    """Initialise the units of ``system`` and run them from start to stop time.

    ``recorded``: (unit, variable) pairs or "unit.variable" strings (default:
    every numeric output).  ``progress(t, stop_time)`` is called at every
    output time; returning ``False`` stops the run cleanly.  ``init_hook(system)``
    runs in initialization mode, before initial values are propagated along
    the connections (set initial inputs / start values there).
    ``tolerance`` is passed to fmi2SetupExperiment.

    The units are terminated at the end (also on errors) but not freed; call
    ``system.close()`` for that.  Units must be fresh (instantiated, never
    initialised).
    """
    if algorithm is None:
        algorithm = AlgorithmSettings()
    elif isinstance(algorithm, str):
        algorithm = AlgorithmSettings(name=algorithm)
    s = algorithm.resolved()
    _check_time_args(start_time, stop_time, output_interval)
    system.validate()
    rec = _normalise_recorded(system, recorded)
    if s.name == "ecco" and not system.power_bonds:
        raise MasterError("the 'ecco' algorithm needs at least one PowerBond in the system")
    if s.name in ("adaptive",):
        for n in system.step_order:
            if not system.units[n].can_get_set_state:
                raise MasterError(f"the 'adaptive' algorithm needs rollback, but unit '{n}' cannot "
                                  f"get/set its state (build pythonfmu FMUs with --handle-state)")
    if s.name in ("adaptive", "ecco"):
        for n in system.step_order:
            if getattr(system.units[n], "can_handle_variable_step", True) is False:
                raise MasterError(f"the '{s.name}' algorithm varies the step, but unit '{n}' has "
                                  f"canHandleVariableCommunicationStepSize=false")
    bonds = system.power_bonds if s.name == "ecco" else []

    wall0 = time.perf_counter()
    bus = _Bus(system, rec, bonds)
    t0 = float(start_time)
    t_stop = float(stop_time)
    grid = output_grid(t0, t_stop, float(output_interval))
    n_out = len(grid)
    names = [f"{u}.{v}" for u, v in rec]
    values = np.full((n_out + 1, len(rec)), np.nan)
    times = np.full(n_out + 1, np.nan)
    rec_idx = bus.rec_idx
    B = bus.B
    step0 = {n: (system.units[n].step_time, system.units[n].step_calls) for n in bus.order}

    if s.name == "fixed":
        strat: _Strategy = _Fixed(bus, s, t0)
    elif s.name == "gauss-seidel":
        strat = _GaussSeidel(bus, s, t0)
    elif s.name == "adaptive":
        strat = _Adaptive(bus, s, t0)
    else:
        strat = _Ecco(bus, s, t0, bonds, system.units)

    n_rows = 0
    hist: list[float] = []
    end_reason = "stop time reached"
    completed = True
    t = t0
    attempts = 0
    eps = 1e-9 * min(float(output_interval), s.step)
    max_steps = s.max_steps
    try:
        # ---- initialisation ------------------------------------------------
        for n in bus.order:
            u = system.units[n]
            u.setup_experiment(t0, t_stop, tolerance)
        for n in bus.order:
            system.units[n].enter_initialization_mode()
        if init_hook is not None:
            init_hook(system)
        passes = s.init_passes or max(1, len(bus.order))
        for _ in range(passes):
            bus.exchange()
        for n in bus.order:
            system.units[n].exit_initialization_mode()
        bus.exchange()
        # ---- first row -------------------------------------------------------
        for u in bus.units_with_extras:
            u.get_extras()
        np.take(B, rec_idx, out=values[0])
        times[0] = t0
        n_rows = 1
        if progress is not None and progress(t0, t_stop) is False:
            raise _Stop(f"stopped by the progress callback at t={t0:.6g} s")

        # ---- macro-step loop -----------------------------------------------
        k = 1
        variable = strat.variable_step
        while k < n_out:
            t_out = grid[k]
            h_nom, t_nom = strat.proposal(t)
            r = t_out - t
            if t_nom >= t_out - eps:
                # land exactly on the output time (keep the nominal step if it already does)
                h = h_nom if abs(t_nom - t_out) <= eps else r
                t_new = t_out
                lands = True
            elif variable and h_nom > 0.5 * r:
                h = 0.5 * r            # split the rest evenly rather than leave a sliver
                t_new = t + h
                lands = False
            else:
                h = h_nom
                t_new = t_nom
                lands = False
            attempts += 1
            if max_steps is not None and attempts > max_steps:
                raise _Stop(f"step limit (max_steps={max_steps}) reached at t={t:.6g} s")
            if strat.step(t, h, h < h_nom) == _REJECT:
                continue
            strat.reached(t_new, eps)
            hist.append(h)
            t = t_new
            if lands:
                for u in bus.units_with_extras:
                    u.get_extras()
                np.take(B, rec_idx, out=values[n_rows])
                times[n_rows] = t
                n_rows += 1
                k += 1
                if progress is not None and progress(t, t_stop) is False:
                    raise _Stop(f"stopped by the progress callback at t={t:.6g} s")
    except _Failure as f:
        end_reason = f.reason()
        completed = False
        n_rows += _final_row(bus, values, times, n_rows, t, from_saved=True)
    except UnitFailure as f:
        if n_rows == 0:
            raise
        end_reason = f"{f} (at t={t:.6g} s)"
        completed = False
        n_rows += _final_row(bus, values, times, n_rows, t, from_saved=True)
    except _Stop as stop:
        end_reason = str(stop)
        completed = False
        n_rows += _final_row(bus, values, times, n_rows, t, from_saved=False)
    finally:
        try:
            strat.finish()
        finally:
            for n in bus.order:
                try:
                    system.units[n].terminate()
                except Exception:
                    pass
    wall = time.perf_counter() - wall0

    steps = np.array(hist)
    n_acc = len(hist)
    dostep_time = {n: system.units[n].step_time - step0[n][0] for n in bus.order}
    dostep_calls = {n: system.units[n].step_calls - step0[n][1] for n in bus.order}
    stats = {
        "algorithm": s.name,
        "settings": asdict(s),
        "macro_steps": n_acc,
        "rejected_steps": strat.rejected,
        "forced_accepts": strat.forced,
        "discard_retries": strat.discard_retries,
        "h_min": float(steps.min()) if n_acc else math.nan,
        "h_max": float(steps.max()) if n_acc else math.nan,
        "h_last": float(steps[-1]) if n_acc else math.nan,
        "error_max": float(strat.err_max),
        "error_last": float(strat.err),
        "t_end": float(t),
        "output_rows": int(n_rows),
        "wall_time_total": wall,
        "wall_time_per_step": wall / n_acc if n_acc else math.nan,
        "dostep_time": dostep_time,
        "dostep_calls": dostep_calls,
        "dostep_time_total": float(sum(dostep_time.values())),
    }
    return CosimResult(time=times[:n_rows].copy(), values=values[:n_rows].copy(), names=names,
                       stats=stats, end_reason=end_reason, completed=completed, step_sizes=steps)


class _Stop(Exception):
    pass


def _final_row(bus: _Bus, values, times, n_rows: int, t: float, from_saved: bool) -> int:
    """Add a row at the last accepted time t if the last row is earlier; return rows added."""
    if n_rows == 0 or n_rows >= len(times) or not (t > times[n_rows - 1]):
        return 0
    src = bus.Bs if from_saved else bus.B
    row = np.take(src, bus.rec_idx)
    row[bus.rec_is_extra] = np.nan
    values[n_rows] = row
    times[n_rows] = t
    return 1
