"""Fixed-step integrators shared by every FMU and by the monolithic reference.

The FMUs advance over a communication step H in n = ceil(H / h_max) equal
RK4 sub-steps: deterministic (a restored state reproduces a run bit for bit)
and accurate at any H the master asks for.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

Derivative = Callable[[float, np.ndarray], np.ndarray]


def rk4_step(f: Derivative, t: float, x: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge-Kutta step of size h."""
    k1 = f(t, x)
    k2 = f(t + 0.5 * h, x + (0.5 * h) * k1)
    k3 = f(t + 0.5 * h, x + (0.5 * h) * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def substep_count(h: float, h_max: float) -> int:
    """Number of equal sub-steps so that none exceeds h_max (at least one)."""
    return max(1, math.ceil(h / h_max - 1e-9))


def integrate_rk4(f: Derivative, t: float, x: np.ndarray, h: float, h_max: float) -> np.ndarray:
    """Advance x from t to t + h in equal RK4 sub-steps no longer than h_max."""
    n = substep_count(h, h_max)
    dt = h / n
    for i in range(n):
        x = rk4_step(f, t + i * dt, x, dt)
    return x


def rk4_stability_factor(z: complex) -> float:
    """|R(z)| of classical RK4, R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24."""
    return abs(1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0))))


def rk4_stable_step(eigenvalues) -> float:
    """Longest h with |R(h lambda)| <= 1 for every eigenvalue (inf if none limits it).

    Growing modes (real part > 0, beyond round-off of an undamped one) are the
    model's own behaviour and zero eigenvalues its rigid-body motion: neither
    sets a step limit. Undamped and damped modes do: the boundary is found by
    bisection on the ray h*lambda, which leaves the stability region once, at
    |h lambda| between 2.6 and 2.9 (2.785 on the negative real axis, 2 sqrt(2)
    on the imaginary one)."""
    limit = math.inf
    for lam in np.asarray(eigenvalues, dtype=complex).ravel():
        size = abs(lam)
        if size == 0.0 or lam.real > 1e-6 * size:
            continue
        lam = complex(min(lam.real, 0.0), lam.imag)
        lo, hi = 0.0, 3.0 / size
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if rk4_stability_factor(mid * lam) <= 1.0:
                lo = mid
            else:
                hi = mid
        limit = min(limit, lo)
    return limit


def jacobian(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, rel_step: float = 1e-7) -> np.ndarray:
    """Forward-difference Jacobian df/dx at x (columns scaled to each state's size)."""
    x = np.asarray(x, dtype=float)
    f0 = np.asarray(f(x), dtype=float)
    jac = np.empty((f0.size, x.size))
    for j in range(x.size):
        dx = rel_step * max(1.0, abs(x[j]))
        xp = x.copy()
        xp[j] += dx
        jac[:, j] = (np.asarray(f(xp), dtype=float) - f0) / dx
    return jac


def stable_substep(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, fraction: float,
                   h_max: float) -> float:
    """Sub-step for RK4: `fraction` of its stability limit at x, at most h_max.

    The limit comes from the eigenvalues of the Jacobian at x (for the
    vehicles: steady straight running, where the stiffest modes, wheel spin
    against the longitudinal tyre lag and wheel hop, are stiffest); the
    fraction leaves room for the stiffening a manoeuvre brings (wheel loads
    rise, tyre lag rates follow speed)."""
    limit = rk4_stable_step(np.linalg.eigvals(jacobian(f, x)))
    return min(h_max, fraction * limit)
