"""The classic linear car-trailer model, from Newton's laws: a reference the full model must meet.

A bicycle-model car (lateral velocity v1, yaw rate r) towing a rigid
single-axle trailer on a hitch (articulation angle theta = car yaw -
trailer yaw), linear tyres without lag, no roll, constant speed U. Car
CoG: a to the front axle, b to the rear axle, c to the hitch; trailer:
hitch d ahead of its CoG, axle e behind. SAE signs: an axle force is
-C * (lateral velocity of the axle) / U. The trailer turns at
r2 = r - theta_dot; its CoG's lateral velocity in its own axes is
v2 = v1 - c r + U theta - d r2.

`tests/test_stability_eigen.py` checks that the 24-DOF combination made
stiff in roll, link and tyre lag collapses onto it; `analysis.fidelity`
uses it to show what sets the snaking speed of the thesis' combination, and the levers
(`analysis.levers`) set each lever's effect in it beside the full model's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class CarTrailer:
    m1: float      # car mass [kg]
    i1: float      # car yaw inertia [kg m2]
    a: float       # car CoG to front axle [m]
    b: float       # car CoG to rear axle [m]
    c: float       # car CoG to hitch [m]
    cf: float      # front axle cornering stiffness [N/rad]
    cr: float      # rear axle cornering stiffness [N/rad]
    m2: float      # trailer mass [kg]
    i2: float      # trailer yaw inertia about its CoG [kg m2]
    d: float       # hitch to trailer CoG [m]
    e: float       # trailer CoG to axle [m]
    ct: float      # trailer axle cornering stiffness [N/rad]

    def replace(self, **changes) -> "CarTrailer":
        return replace(self, **changes)

    @property
    def understeer_gradient(self) -> float:
        """The car's own K = m1/l (b/C_f - a/C_r) [rad per m/s2]; > 0 understeer."""
        return self.m1 / (self.a + self.b) * (self.b / self.cf - self.a / self.cr)


def state_matrix(p: CarTrailer, speed: float) -> np.ndarray:
    """A of d/dt (v1, r, theta, theta_dot) = A (v1, r, theta, theta_dot)."""
    U = speed
    mass = np.zeros((4, 4))      # unknowns (dv1, dr, dtheta_dot, F_hitch)
    force = np.zeros((4, 4))     # in the states
    # car lateral: m1 (dv1 + U r) = F_f + F_r - F
    mass[0] = [p.m1, 0.0, 0.0, 1.0]
    force[0] = [-(p.cf + p.cr) / U, -(p.cf * p.a - p.cr * p.b) / U - p.m1 * U, 0.0, 0.0]
    # car yaw: I1 dr = a F_f - b F_r + c F
    mass[1] = [0.0, p.i1, 0.0, -p.c]
    force[1] = [-(p.a * p.cf - p.b * p.cr) / U, -(p.a * p.a * p.cf + p.b * p.b * p.cr) / U, 0.0, 0.0]
    # trailer lateral: m2 (dv2 + U r2) = F_t + F, F_t = -C_t (v2 - e r2) / U;
    # the U theta_dot of dv2 and the U r2 go to the right as state terms
    axle = np.array([1.0, -(p.c + p.d + p.e), U, p.d + p.e])      # v2 - e r2
    mass[2] = [p.m2, -p.m2 * (p.c + p.d), p.m2 * p.d, -1.0]
    force[2] = -p.ct / U * axle - p.m2 * U * np.array([0.0, 0.0, 0.0, 1.0]) \
        - p.m2 * U * np.array([0.0, 1.0, 0.0, -1.0])
    # trailer yaw: I2 (dr - dtheta_dot) = -e F_t + d F
    mass[3] = [0.0, p.i2, -p.i2, -p.d]
    force[3] = p.e * p.ct / U * axle
    y = np.linalg.solve(mass, force)
    return np.array([y[0], y[1], [0.0, 0.0, 0.0, 1.0], y[2]])


def eigenvalues(p: CarTrailer, speed: float) -> np.ndarray:
    return np.linalg.eigvals(state_matrix(p, speed))


def least_damped_ratio(p: CarTrailer, speed: float) -> float:
    """Damping ratio of the least damped oscillatory mode at `speed` (NaN where none oscillates)."""
    ev = [e for e in eigenvalues(p, speed) if abs(e.imag) > 1e-9]
    if not ev:
        return math.nan
    e = max(ev, key=lambda e: e.real)
    return float(-e.real / abs(e))


def critical_speed(p: CarTrailer, v_max: float = 150.0, dv: float = 0.25) -> float | None:
    """Lowest speed [m/s] where an eigenvalue's real part turns positive (scan), or None."""
    for v in np.arange(1.0, v_max + dv, dv):
        if np.max(eigenvalues(p, float(v)).real) > 0.0:
            return float(v)
    return None
