"""Fixed-step integrators shared by every FMU and by the monolithic reference.

The FMUs advance over a communication step H in n = ceil(H / h_max) equal
sub-steps: deterministic (a restored state reproduces a run bit for bit) and
accurate at any H the master asks for. The schemes (`INTEGRATORS`):

- ``rk4``: classical Runge-Kutta, explicit; its sub-step must stay inside the
  stability limit of the stiffest mode (for the vehicles: wheel spin against
  the lagged longitudinal tyre force, ~74 Hz, a limit of ~6.3 ms; the
  sub-step is 0.6 of it, 3.8 ms);
- ``ros2`` and ``ros34pw2``: Rosenbrock-W methods (Verwer et al. 1999: two
  stages, order 2; Rang and Angermann 2005: four stages, order 3), linearly
  implicit with a Jacobian frozen at the start (the trim). As W-methods
  they keep their classical order whatever the matrix, and with the trim's
  Jacobian they are stable on the stiff modes, so their sub-step is set by
  accuracy alone. With the whole trim Jacobian they mis-state the modes a
  manoeuvre changes: at 30 m/s, where the baseline impulse lifts a caravan
  wheel for 1.2 s, ros34pw2 at 5 ms is 27 times less accurate than rk4
  (0.73 % against 0.027 % of the peak articulation), and refreshing the
  Jacobian in the manoeuvre is worse (a Jacobian taken while a wheel is off
  the road has no stiff spin-slip coupling for it when it lands);
- ``ros34pw2-stiff`` (the default): ROS34PW2 given only the stiff modes of
  the trim Jacobian (`StiffModes`: |lambda| max_substep > 1; with 20 ms, for
  the vehicles the spin-slip pairs, the longitudinal lag decays, the car's
  wheel hop and the faster lateral lag decays: 12-17 modes of the car's 36,
  8 of the caravan's 24), so it is linearly implicit on those and explicit
  on the body and handling modes (|lambda| max_substep at most 1, inside the
  explicit scheme's stability region, which reaches about 1.5 along the
  imaginary axis and 2.0 along the real one). While a tyre carries less than 0.6 of
  the least static load (a wheel lifting or landing), the unit steps with
  RK4 at its stable sub-step instead: there the spin-slip stiffness is far
  from the trim's and the contact has its kink. A communication step that one
  stable RK4 sub-step covers (up to 3.8 ms for the car) is RK4's too: the
  same four derivative calls, one order more. It matches rk4's error
  against the monolithic reference (5 ms: 0.027 % of the peak articulation
  at 25 and 30 m/s, rk4 0.028/0.027 %; 10 ms: 0.108/0.130 %, rk4
  0.110/0.118 %) with one sub-step of four derivative calls per 10 ms
  where rk4 takes three, and one per 20 ms where rk4 takes six (a fixed 20 ms
  step, the coupling's limit: 0.43 % either way) (README "Speed").
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .differences import jacobian

Derivative = Callable[[float, np.ndarray], np.ndarray]


def rk4_step(f: Derivative, t: float, x: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge-Kutta step of size h."""
    k1 = f(t, x)
    k2 = f(t + 0.5 * h, x + (0.5 * h) * k1)
    k3 = f(t + 0.5 * h, x + (0.5 * h) * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


INTEGRATORS = ("rk4", "ros2", "ros34pw2", "ros34pw2-stiff")


def integration_fields() -> dict:
    """The integration settings both vehicles' parameter records carry, as dataclass fields
    (values in their data files): one description for the car and the caravan."""
    from .parameters import quantity, text
    return {
        "max_substep": quantity("s", "longest internal sub-step (rk4: upper bound, see substep_stability_fraction; "
                                     "ros2, ros34pw2, ros34pw2-stiff: the sub-step)", positive=True),
        "substep_stability_fraction": quantity(
            "1", "rk4 (and ros34pw2-stiff on an unloaded tyre): internal sub-step as a fraction of its "
            "stability limit at the initial state", positive=True, maximum=1.0),
        "unloaded_tyre_fraction": quantity(
            "1", "ros34pw2-stiff: a step is taken with rk4 while a tyre carries less than this fraction of the "
            "least static tyre load (a wheel lifting or landing)", nonnegative=True, maximum=1.0),
        "integrator": text("internal integrator: 'ros34pw2-stiff' (Rosenbrock-W, linearly implicit on the stiff "
                           "modes of the trim's Jacobian, explicit on the rest, sub-step max_substep; RK4 while a "
                           "tyre is unloaded and where one RK4 sub-step covers the step), 'rk4' (explicit, sub-step from its stability limit), 'ros2' or "
                           "'ros34pw2' (Rosenbrock-W with the whole trim Jacobian, sub-step max_substep)"),
    }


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
    return _ros34pw2(f, t, x, h, w_inv.__matmul__, jac.__matmul__)


def _ros34pw2(f: Derivative, t: float, x: np.ndarray, h: float, solve: Callable, times: Callable) -> np.ndarray:
    """One ROS34PW2 step with v -> (I - gamma h J)^-1 v and v -> J v as functions."""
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
            rhs = rhs + times(rhs_extra)
        ks.append(solve(rhs))
    out = x
    for b, k in zip(_ROS34PW2_B, ks):
        out = out + (h * b) * k
    return out


class StiffModes:
    """The stiff modes of a Jacobian, J_s = V diag(lambda) L: V its right eigenvectors for the
    modes with |lambda| h > threshold (n x k, complex), L = (W^T V)^-1 W^T from the left ones,
    so that L V = I and V L is the spectral projector onto those modes.

    A W-method given J_s is linearly implicit on the stiff modes alone and explicit (its J = 0
    scheme) on the rest. For the vehicles the stiff modes are wheel spin against the lagged
    longitudinal tyre force (~74 Hz) and the fast decays of the tyre lags and the wheel hop;
    the body and handling modes stay explicit and are followed as they change in a manoeuvre,
    where a full Jacobian frozen at the trim mis-states them. Being of rank k, J_s gives
    (I - c J_s)^-1 = I + V diag(c lambda / (1 - c lambda)) L for any c without a new
    factorisation: a variable communication step costs nothing extra."""

    def __init__(self, vec: np.ndarray, lam: np.ndarray, left: np.ndarray):
        # C order always: BLAS may round a product differently for another memory layout, and a
        # state restored from JSON must step bit for bit as the instance it was saved from
        self.vec = np.ascontiguousarray(vec, dtype=complex)
        self.lam = np.ascontiguousarray(lam, dtype=complex)
        self.left = np.ascontiguousarray(left, dtype=complex)

    @classmethod
    def of(cls, jac: np.ndarray, h: float, threshold: float = 1.0) -> "StiffModes | None":
        """The modes of jac stiff at step h; None if they do not separate from the others
        (the projector would not commute with J: a defective or clustered spectrum)."""
        jac = np.asarray(jac, dtype=float)
        lam, right = np.linalg.eig(jac)
        lam_left, left = np.linalg.eig(jac.T)
        order, order_left = np.argsort(-np.abs(lam)), np.argsort(-np.abs(lam_left))
        size = np.abs(lam)[order]
        k = int(np.count_nonzero(size * h > threshold))
        # the same k modes on both sides, and never half of a cluster (a conjugate pair, or an
        # eigenvalue within round-off of the threshold, which J and J^T may put on either side)
        while 0 < k < size.size and size[k] >= size[k - 1] * (1.0 - 1e-6):
            k += 1
        keep, keep_left = order[:k], order_left[:k]
        v, w = right[:, keep], left[:, keep_left]
        try:
            ell = np.linalg.solve(w.T @ v, w.T)
        except np.linalg.LinAlgError:
            return None
        modes = cls(v, lam[keep], ell)
        part = (v * lam[keep]) @ ell
        projector = v @ ell
        scale = float(np.max(np.abs(jac))) if jac.size else 0.0
        if k and (np.max(np.abs(part.imag)) > 1e-8 * scale
                           or np.max(np.abs(part - jac @ projector)) > 1e-8 * scale
                           or np.max(np.abs(part - projector @ jac)) > 1e-8 * scale):
            return None
        return modes

    def matrix(self) -> np.ndarray:
        """J_s as a real n x n matrix."""
        return ((self.vec * self.lam) @ self.left).real

    def times(self, v: np.ndarray) -> np.ndarray:
        return (self.vec @ (self.lam * (self.left @ v))).real

    def solver(self, c: float) -> Callable[[np.ndarray], np.ndarray]:
        """v -> (I - c J_s)^-1 v, with the modal factors c lambda / (1 - c lambda) computed once."""
        cl = c * self.lam
        factor, vec, left = cl / (1.0 - cl), self.vec, self.left
        return lambda v: v + (vec @ (factor * (left @ v))).real

    def to_plain(self) -> dict:
        """Exact in JSON (floats by repr)."""
        plain = {key: [z.real.tolist(), z.imag.tolist()] for key, z in
                 (("vec", self.vec), ("lam", self.lam), ("left", self.left))}
        plain["n"] = self.vec.shape[0]   # the empty arrays of k = 0 keep no shape in JSON
        return plain

    @classmethod
    def from_plain(cls, plain: dict) -> "StiffModes":
        vec, lam, left = (np.asarray(plain[k][0], dtype=float) + 1j * np.asarray(plain[k][1], dtype=float)
                          for k in ("vec", "lam", "left"))
        n, k = int(plain["n"]), lam.size
        return cls(vec.reshape(n, k), lam, left.reshape(k, n))


class FrozenJacobianRosenbrock:
    """Rosenbrock-W sub-stepping with one Jacobian (of the unit at its trim): 'ros2' or 'ros34pw2'
    with the whole matrix, (I - gamma dt J)^-1 kept for the last sub-step size (a fixed
    communication step never changes it); 'ros34pw2-stiff' with its stiff modes only
    (`StiffModes`, the caller passes them)."""

    def __init__(self, jac: "np.ndarray | StiffModes", method: str = "ros34pw2"):
        if method not in ("ros2", "ros34pw2", "ros34pw2-stiff"):
            raise ValueError(f"unknown Rosenbrock-W method {method!r}")
        if (method == "ros34pw2-stiff") != isinstance(jac, StiffModes):
            raise ValueError("'ros34pw2-stiff' takes StiffModes, the others a matrix")
        self.jac = jac if isinstance(jac, StiffModes) else np.asarray(jac, dtype=float)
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
        if self.method == "ros34pw2-stiff":
            modes = self.jac
            solve = modes.solver(self.gamma * dt)
            for i in range(n):
                x = _ros34pw2(f, t + i * dt, x, dt, solve, modes.times)
            return x
        w_inv = self.w_inv(dt)
        for i in range(n):
            if self.method == "ros2":
                x = ros2_step(f, t + i * dt, x, dt, w_inv)
            else:
                x = ros34pw2_step(f, t + i * dt, x, dt, w_inv, self.jac)
        return x

    def to_plain(self) -> dict:
        jac = self.jac.to_plain() if isinstance(self.jac, StiffModes) else self.jac.tolist()
        return {"jac": jac, "method": self.method}

    @classmethod
    def from_plain(cls, plain: dict) -> "FrozenJacobianRosenbrock":
        if plain["method"] == "ros34pw2-stiff":
            return cls(StiffModes.from_plain(plain["jac"]), plain["method"])
        return cls(np.asarray(plain["jac"], dtype=float), plain["method"])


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


def stable_substep(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, fraction: float,
                   h_max: float, jac: np.ndarray | None = None) -> float:
    """Sub-step for RK4: `fraction` of its stability limit at x, at most h_max.

    The limit comes from the eigenvalues of the Jacobian at x (for the
    vehicles: steady straight running, where the stiffest modes, wheel spin
    against the longitudinal tyre lag and wheel hop, are stiffest); the
    fraction leaves room for the stiffening a manoeuvre brings (wheel loads
    rise, tyre lag rates follow speed). `jac`: that Jacobian, if the caller
    has it already."""
    limit = rk4_stable_step(np.linalg.eigvals(jacobian(f, x) if jac is None else jac))
    return min(h_max, fraction * limit)
