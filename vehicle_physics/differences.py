"""Finite-difference Jacobians, one function for every user: the equilibrium's Newton solver, the
vehicles' stiff-mode integrators and stability sub-steps, and the linearised analyses."""
from __future__ import annotations

from typing import Any, Callable

import numpy as np


def jacobian(f: Callable[[np.ndarray], Any], x: np.ndarray, rel_step: float = 1e-7, *,
             scale: np.ndarray | None = None, f0: np.ndarray | None = None,
             central: bool = False) -> np.ndarray:
    """df/dx at x, one column per entry of x.

    Column j steps x_j by rel_step * max(|x_j|, scale_j) (scale_j = 1 where no scale is given: an
    absolute floor for states near 0) and divides by the step actually taken, which rounding may
    make differ from the one asked. Forward differences from f0 = f(x) (evaluated where not given:
    a Newton step has it), or central ones (second order, twice the evaluations)."""
    x = np.asarray(x, dtype=float)
    floor = np.ones(x.size) if scale is None else np.asarray(scale, dtype=float)
    if not central:
        f0 = np.asarray(f(x) if f0 is None else f0, dtype=float)
    cols = []
    for j in range(x.size):
        h = rel_step * max(abs(x[j]), floor[j])
        xp = x.copy()
        xp[j] += h
        if central:
            xm = x.copy()
            xm[j] -= h
            cols.append((np.asarray(f(xp), dtype=float) - np.asarray(f(xm), dtype=float)) / (xp[j] - xm[j]))
        else:
            cols.append((np.asarray(f(xp), dtype=float) - f0) / (xp[j] - x[j]))
    return np.column_stack(cols) if cols else np.empty((0 if central else f0.size, 0))
