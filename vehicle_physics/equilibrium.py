"""A small damped Newton solver for f(y) = 0 (numpy only).

Generic: the vehicle cores use it for their trim (steady straight running,
`vehicle_physics.car.car_initial_state`). Forward-difference Jacobian,
`numpy.linalg.solve` (least squares if the Jacobian is singular), and a
backtracking line search on the sum of squared scaled residuals.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .differences import jacobian

__all__ = ["EquilibriumError", "NewtonResult", "newton_solve"]


class EquilibriumError(RuntimeError):
    """The solver did not reach the tolerance; the message says how far it got."""


@dataclass(frozen=True)
class NewtonResult:
    x: np.ndarray
    residual: np.ndarray         # f(x), unscaled
    norm: float                  # max |f_i / f_scale_i|
    iterations: int


def newton_solve(f: Callable[[np.ndarray], np.ndarray], y0, *, x_scale=None, f_scale=None,
                 tol: float = 1e-10, max_iter: int = 50, rel_step: float = 1e-7,
                 min_damping: float = 1.0 / 1024.0) -> NewtonResult:
    """Solve f(y) = 0 from y0; converged when max |f_i / f_scale_i| <= tol.

    x_scale: typical magnitude of each unknown (finite-difference steps);
    f_scale: typical magnitude of each residual (convergence test and line
    search). Raises EquilibriumError if the tolerance is not reached."""
    y = np.array(y0, dtype=float)
    n = y.size
    xs = np.ones(n) if x_scale is None else np.asarray(x_scale, dtype=float)
    fy = np.asarray(f(y), dtype=float)
    fs = np.ones(fy.size) if f_scale is None else np.asarray(f_scale, dtype=float)
    if xs.shape != (n,) or fs.shape != fy.shape:
        raise ValueError("x_scale / f_scale do not match the problem size")

    def norm(r: np.ndarray) -> float:
        return float(np.max(np.abs(r / fs))) if r.size else 0.0

    def merit(r: np.ndarray) -> float:
        # smooth merit function of the line search: sum of squared scaled residuals
        return float(np.sum((r / fs) ** 2))

    nrm = norm(fy)
    mer = merit(fy)
    for it in range(max_iter):
        if not math.isfinite(nrm):
            raise EquilibriumError(f"residual not finite at iteration {it}")
        if nrm <= tol:
            return NewtonResult(y, fy, nrm, it)
        jac = jacobian(f, y, rel_step, scale=xs, f0=fy)
        try:
            step = np.linalg.solve(jac, -fy)
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(jac, -fy, rcond=None)[0]
        lam = 1.0
        while True:
            y_new = y + lam * step
            f_new = np.asarray(f(y_new), dtype=float)
            m_new = merit(f_new)
            if math.isfinite(m_new) and m_new < mer:
                break
            lam *= 0.5
            if lam < min_damping:
                # accept the smallest step anyway if it is finite: Newton may need to climb out
                if not math.isfinite(m_new):
                    raise EquilibriumError(f"no finite step from residual {nrm:.3g} at iteration {it}")
                break
        y, fy, nrm, mer = y_new, f_new, norm(f_new), m_new
    if nrm <= tol:
        return NewtonResult(y, fy, nrm, max_iter)
    raise EquilibriumError(f"not converged after {max_iter} iterations: scaled residual {nrm:.3g} > {tol:g}")
