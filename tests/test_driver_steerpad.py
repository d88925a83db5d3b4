"""Steer-pad driver DRIV2 in closed loop with the car core (RK4 over car + driver states)."""
import math

import numpy as np
import pytest

from vehicle_physics import car as c
from vehicle_physics import driver as dr
from vehicle_physics.integrators import integrate_rk4


def run_steer_pad(speed, t_end, h_max=2e-3, dt=0.1):
    """Car from trim at `speed`, steer-pad driver with the F4 gains on the thesis' 32.2 m circle.

    The driver's two integrators ride along in the RK4 state; returns times,
    CoG radii about the circle centre, and the final outputs."""
    p = c.CarParameters.baseline()
    m = c.CarModel(p)
    x0, torque = c.car_initial_state(m, speed)
    dp = dr.DriverParameters.baseline().replace(steering_mode="steer-pad", set_speed=speed,
                                                 final_set_speed=speed, feedforward_torque=torque)

    def sees(x):
        return dr.DriverInputs(x[c.X], x[c.Y], x[c.YAW], x[c.U], x[c.YAW_RATE], x[c.V])

    s0 = dr.driver_initial_state(dp, sees(x0))

    def f(t, z):
        x = z[:-2]
        s = dr.DriverState(z[-2], z[-1], s0.centre_x, s0.centre_y)
        seen = sees(x)
        o = dr.driver_outputs(t, seen, s, dp)
        dx = m.derivatives(t, x, c.CarInputs(o["steering_wheel_angle"], o["drive_torque"], o["brake_torque"]))
        return np.append(dx, dr.driver_derivatives(t, seen, s, dp))

    z = np.append(x0, [s0.speed_integral, s0.radial_integral])
    times, radii = [], []
    for k in range(int(round(t_end / dt))):
        z = integrate_rk4(f, k * dt, z, dt, h_max)
        times.append((k + 1) * dt)
        radii.append(math.hypot(z[c.X] - s0.centre_x, z[c.Y] - s0.centre_y))
    x = z[:-2]
    s = dr.DriverState(z[-2], z[-1], s0.centre_x, s0.centre_y)
    return np.array(times), np.array(radii), m.outputs(x, c.CarInputs()), dr.driver_outputs(t_end, sees(x), s, dp), dp


def test_steer_pad_holds_the_circle_at_10_m_s():
    """32.2 m at 10 m/s (0.31 g): the CoG stays within 1 m of the circle throughout (after the entry).

    RK4 sub-step 2 ms: the stiffest mode (wheel spin with the lagged
    longitudinal force, ~500 rad/s) is at h|lambda| ~ 1, inside RK4's region."""
    times, radii, car_out, drv_out, dp = run_steer_pad(10.0, 20.0)
    err = radii - dp.pad_radius
    assert np.max(np.abs(err)) < 1.0
    assert np.max(np.abs(err[times > 10.0])) < 0.5
    assert car_out["lateral_acceleration"] == pytest.approx(car_out["speed"] ** 2 / dp.pad_radius, rel=0.05)
    # the controlled look-ahead point sits on the circle; the CoG runs slightly inside it
    assert abs(drv_out["radial_error"]) < 0.6
    assert car_out["speed"] == pytest.approx(10.0, abs=0.5)      # P speed control, no integral (F4)
