"""The caravan towed by a prescribed ball motion (an infinitely heavy car), monolithically.

Used to check the caravan against the classic single-trailer model and by
users who want the trailer's own stability without a car. Link and caravan
are the same pure functions the FMUs run.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from . import caravan as cv
from .integrators import integrate_rk4, stable_substep
from .towball import LinkKinematics, TowballParameters, link_forces, relative_position

# A ball motion: t -> (x, y, z, vx, vy, vz, yaw, yaw_rate), inertial.
BallMotion = Callable[[float], tuple]


def straight_ball_motion(speed: float, height_z: float) -> BallMotion:
    """The ball moving along X at constant speed and height (z down)."""
    return lambda t: (speed * t, 0.0, height_z, speed, 0.0, 0.0, 0.0, 0.0)


class TowedCaravan:
    def __init__(self, model: cv.CaravanModel, link: TowballParameters, ball: BallMotion):
        self.model, self.link, self.ball = model, link, ball
        self.rest = (0.0, 0.0, 0.0)

    def kinematics(self, t: float, x: np.ndarray) -> LinkKinematics:
        hx, hy, hz, hvx, hvy, hvz = cv.hitch_kinematics(x, self.model)
        return LinkKinematics(*self.ball(t), hx, hy, hz, hvx, hvy, hvz, *cv.drawbar_yaw(x, self.model))

    def start(self, x0: np.ndarray) -> None:
        """Take the link's rest offset from the initial relative position."""
        self.rest = relative_position(self.kinematics(0.0, x0))

    def derivatives(self, t: float, x: np.ndarray) -> np.ndarray:
        f = link_forces(self.kinematics(t, x), self.link, self.rest, self.model.s.nose_load)
        return cv.caravan_derivatives(x, cv.CaravanInputs(f.caravan_fx, f.caravan_fy, f.caravan_fz,
                                                          f.caravan_mz, 0.0), self.model)

    def simulate(self, x0: np.ndarray, t_end: float, dt: float, h_max: float | None = None):
        """Integrate with RK4; return times and states sampled every dt."""
        if h_max is None:   # the caravan's own rule, with the link's stiffness in the Jacobian
            p = self.model.p
            h_max = stable_substep(lambda x: self.derivatives(0.0, x), x0,
                                   p.substep_stability_fraction, p.max_substep)
        n = int(round(t_end / dt))
        xs = np.empty((n + 1, x0.size))
        xs[0] = x0
        x = x0
        for i in range(n):
            x = integrate_rk4(self.derivatives, i * dt, x, dt, h_max)
            xs[i + 1] = x
        return np.arange(n + 1) * dt, xs


def classic_trailer_mode(model: cv.CaravanModel, speed: float) -> tuple[float, float]:
    """Natural frequency [rad/s] and damping ratio of the single-trailer model with a fixed-path hitch.

    I_h psi'' + (C L^2 / V) psi' + C L psi = 0, with I_h the yaw inertia about
    the hitch and C the axle cornering stiffness at the static tyre load.
    """
    p, s = model.p, model.s
    c_axle = 2.0 * model.tyre.cornering_stiffness(s.tyre_load)
    L = p.hitch_to_axle
    i_h = p.yaw_inertia + s.total_mass * p.hitch_to_cog ** 2
    omega_n = math.sqrt(c_axle * L / i_h)
    zeta = c_axle * L * L / (speed * i_h) / (2.0 * omega_n)
    return omega_n, zeta
