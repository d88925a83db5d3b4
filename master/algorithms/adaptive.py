"""``adaptive``: variable step with rollback (in the manner of OMSimulator's ``oms_mav``).

Save every unit's state, step all units (Jacobi), estimate the error from the
coupling signals (``error_estimator``, see the package docstring), reject
(restore, retry smaller) or accept and let the PI controller pick the next step.
"""
from __future__ import annotations

import math

import numpy as np

from ..units import MasterError, StepStatus
from .base import ACCEPT, REJECT, VariableStep, log
from .bus import StepFailure

# error estimators and the order q of err ~ h**q
ERROR_ESTIMATORS = {"zoh": 1.0, "extrapolated": 2.0, "richardson": 2.0}

class Adaptive(VariableStep):
    """Variable step with rollback: save, step all units, estimate the coupling error, accept or retry."""

    name = "adaptive"
    aliases = ("variable", "mav")
    needs_state = True

    @classmethod
    def error_order(cls, estimator: str) -> float:
        return ERROR_ESTIMATORS[estimator]

    @classmethod
    def settings_for(cls, step, tolerance, h_max, nominal, inputs_extrapolated):
        # the error is the coupling defect the receivers actually make: against the linear
        # extrapolation when they all extrapolate their inputs, against the held value otherwise
        from .settings import AlgorithmSettings
        return AlgorithmSettings(name=cls.name, step=step, rtol=tolerance, atol=tolerance, h_max=h_max,
                                 error_signals=tuple(nominal), nominal=dict(nominal),
                                 error_estimator="extrapolated" if inputs_extrapolated else "zoh")

    def __init__(self, bus, s, t0, system):
        super().__init__(bus, s, t0, system)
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
        except StepFailure as f:
            if f.status == StepStatus.DISCARD and h > self.s.h_min * (1 + 1e-9):
                # retry a discarded step with a smaller one (FMI semantics of discard)
                self._restore()
                self.discard_retries += 1
                self.rejected += 1
                self.h = max(self.s.h_min, 0.25 * h)
                log.debug("t=%.6g s: unit %s discarded the step h=%.4g s, retry with %.4g s", t, f.unit, h, self.h)
                return REJECT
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
            return ACCEPT
        self._restore()
        self.rejected += 1
        self.h = self.ctrl.reject(h, err)
        if self.debug:
            log.debug("t=%.6g s: step h=%.4g s rejected (error %.3g), retry with %.4g s", t, h, err, self.h)
        return REJECT

    def finish(self) -> None:
        self._free()
