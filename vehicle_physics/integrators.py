"""Fixed-step integrators shared by every FMU and by the monolithic reference.

The FMUs advance over a communication step H in n = ceil(H / h_max) equal
sub-steps: deterministic (a restored state reproduces a run bit for bit) and
accurate at any H the master asks for. Two schemes (`INTEGRATORS`):

- ``rk4``: classical Runge-Kutta, explicit; its sub-step must stay inside the
  stability limit of the stiffest mode (for the vehicles: wheel spin against
  the longitudinal tyre lag, ~74-92 Hz, a limit of ~6.5 ms);
- ``ros2`` and ``ros34pw2``: Rosenbrock-W methods (Verwer et al. 1999: two
  stages, order 2; Rang and Angermann 2005: four stages, order 3), linearly
  implicit with a Jacobian frozen at the start (the trim). As W-methods
  they keep their classical order whatever the matrix, and with the trim's
  Jacobian they are stable on the stiff modes, so their sub-step is set by
  accuracy alone (two and four derivative calls per sub-step, against RK4's
  four at a sub-step a third as long). On the stiff wheel modes ros34pw2's
  error falls only about as h^2 below 10 ms (the stiff order reduction of
  Rosenbrock methods with an inexact Jacobian). Refreshing the Jacobian in
  the manoeuvre recovers rk4's accuracy at 5 ms but is worse at 10 ms
  (1-1.6 % of the peak articulation against 0.11 %): the baseline impulse
  lifts a caravan wheel for 0.3 s, and a Jacobian taken then has no stiff
  spin-slip coupling for that wheel when it lands. The trim's has all of it,
  but the contact itself is not smooth: at 30 m/s, where the wheel lifts
  for longer, ros34pw2 at 5 ms is 27 times less accurate than rk4 (0.73 %
  against 0.027 % of the peak articulation, 7.7 % against 0.3 % of the
  caravan's lateral acceleration), so rk4 is the default.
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


INTEGRATORS = ("rk4", "ros2", "ros34pw2")


def check_integrator(name: str) -> None:
    if name not in INTEGRATORS:
        from .parameters import ParameterError
        raise ParameterError(f"parameter 'integrator' must be one of {', '.join(INTEGRATORS)}, got {name!r}")


ROS2_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)


def ros2_step(f: Derivative, t: float, x: np.ndarray, h: float, w_inv: np.ndarray) -> np.ndarray:
    """One ROS2 step, w_inv = (I - gamma h J)^-1: second order for any J (a W-method); time enters
    as an autonomous state would (f at t and t + h), which keeps the order for time-varying inputs."""
    k1 = w_inv @ f(t, x)
    k2 = w_inv @ (f(t + h, x + h * k1) - 2.0 * k1)
    return x + (1.5 * h) * k1 + (0.5 * h) * k2


# ROS34PW2 (Rang and Angermann 2005): 4 stages, order 3 for any J (a W-method), L-stable,
# stiffly accurate. Stage i: (I - gamma h J) k_i = f(t + c_i h, x + h sum_j a_ij k_j) + h J sum_j g_ij k_j.
ROS34PW2_GAMMA = 0.435866521508459
_ROS34PW2_A = ((), (0.87173304301691801,), (0.84457060015369423, -0.11299064236484185), (0.0, 0.0, 1.0))
_ROS34PW2_G = ((), (-0.87173304301691801,), (-0.90338057013044082, 0.054180672388095326),
               (0.24212380706095346, -1.2232505839045147, 0.54526025533510214))
_ROS34PW2_B = (0.24212380706095346, -1.2232505839045147, 1.5452602553351020, 0.435866521508459)
_ROS34PW2_C = tuple(sum(row) for row in _ROS34PW2_A)


def ros34pw2_step(f: Derivative, t: float, x: np.ndarray, h: float, w_inv: np.ndarray,
                  jac: np.ndarray) -> np.ndarray:
    """One ROS34PW2 step, w_inv = (I - gamma h J)^-1."""
    ks: list[np.ndarray] = []
    for a, g, c in zip(_ROS34PW2_A, _ROS34PW2_G, _ROS34PW2_C):
        xi = x
        rhs_extra = None
        for aj, gj, kj in zip(a, g, ks):
            if aj:
                xi = xi + (h * aj) * kj
            rhs_extra = (h * gj) * kj if rhs_extra is None else rhs_extra + (h * gj) * kj
        rhs = f(t + c * h, xi)
        if rhs_extra is not None:
            rhs = rhs + jac @ rhs_extra
        ks.append(w_inv @ rhs)
    out = x
    for b, k in zip(_ROS34PW2_B, ks):
        out = out + (h * b) * k
    return out


class FrozenJacobianRosenbrock:
    """Rosenbrock-W sub-stepping ('ros2' or 'ros34pw2') with one Jacobian (of the unit at its trim);
    (I - gamma dt J)^-1 is kept for the last sub-step size, which a fixed communication step never changes."""

    def __init__(self, jac: np.ndarray, method: str = "ros34pw2"):
        if method not in ("ros2", "ros34pw2"):
            raise ValueError(f"unknown Rosenbrock-W method {method!r}")
        self.jac = np.asarray(jac, dtype=float)
        self.method = method
        self.gamma = ROS2_GAMMA if method == "ros2" else ROS34PW2_GAMMA
        self._dt = None
        self._w_inv = None

    def w_inv(self, dt: float) -> np.ndarray:
        if dt != self._dt:
            n = self.jac.shape[0]
            self._w_inv = np.linalg.inv(np.eye(n) - (self.gamma * dt) * self.jac)
            self._dt = dt
        return self._w_inv

    def integrate(self, f: Derivative, t: float, x: np.ndarray, h: float, h_max: float) -> np.ndarray:
        """Advance x from t to t + h in equal sub-steps no longer than h_max."""
        n = substep_count(h, h_max)
        dt = h / n
        w_inv = self.w_inv(dt)
        for i in range(n):
            if self.method == "ros2":
                x = ros2_step(f, t + i * dt, x, dt, w_inv)
            else:
                x = ros34pw2_step(f, t + i * dt, x, dt, w_inv, self.jac)
        return x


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
