"""Where each vehicle's tow-ball point is, and how fast it moves (hitch_kinematics of the car and of
the caravan, the link's inputs): its velocity is the time derivative of its position along the
vehicle's own motion (the derivative function's travel and angle rates), it starts where the trim
puts it, and it sits at the ball height the data give. Found needed by the sign-flip sweep
(scripts/sign_mutants.py): a flipped sign in either function, or in the caravan's travel rates,
passed every physics test."""
import dataclasses

import numpy as np
import pytest

from vehicle_physics import car as cr
from vehicle_physics import caravan as cv

CAR = cr.CarModel(cr.CarParameters())
CARAVAN = cv.CaravanModel(cv.CaravanParameters())
# the link acting at the coupling head: the head's height above the roll axis enters its motion
HEAD_LINK = cv.CaravanModel(dataclasses.replace(cv.CaravanParameters(), hitch_roll_model="coupling-head"))


def _car_state():
    x, _ = cr.car_initial_state(CAR, 25.0, hitch_fz=545.6, hitch_fx=-120.0, yaw=0.6, hitch_x=3.0, hitch_y=-2.0)
    x = x.copy()
    # moving in every body coordinate the hitch sees
    x[[cr.V, cr.YAW_RATE, cr.PITCH, cr.PITCH_RATE, cr.ROLL, cr.ROLL_RATE, cr.W]] += (
        0.8, 0.25, 0.012, -0.09, 0.04, 0.3, 0.07)
    return x


def _caravan_state(model=CARAVAN):
    x = cv.caravan_initial_state(model, 25.0, hitch_x=3.0, hitch_y=-2.0, yaw=0.55).copy()
    x[[cv.V, cv.YAW_RATE, cv.PITCH, cv.PITCH_RATE, cv.ROLL, cv.ROLL_RATE, cv.W]] += (
        -0.6, -0.2, -0.01, 0.08, 0.05, -0.35, -0.06)
    return x


def _rates(vehicle, model, x):
    if vehicle is cr:
        return cr.car_derivatives(x, cr.CarInputs(0.02, 0.0, 0.0, -120.0, 300.0, 545.6, 0.0, 0.0, 0.0), model)
    return cv.caravan_derivatives(x, cv.CaravanInputs(150.0, -300.0, -545.6, 0.0, 0.0), model)


@pytest.mark.parametrize("vehicle,model,state", [(cr, CAR, _car_state), (cv, CARAVAN, _caravan_state),
                                                 (cv, HEAD_LINK, lambda: _caravan_state(HEAD_LINK))],
                         ids=["car", "caravan", "caravan, link at the coupling head"])
def test_the_hitch_velocity_is_the_rate_of_its_position_along_the_motion(vehicle, model, state):
    x = state()
    dx = _rates(vehicle, model, x)
    eps = 1e-4
    ahead = np.array(vehicle.hitch_kinematics(x + eps * dx, model)[:3])
    behind = np.array(vehicle.hitch_kinematics(x - eps * dx, model)[:3])
    rate = (ahead - behind) / (2.0 * eps)
    velocity = np.array(vehicle.hitch_kinematics(x, model)[3:])
    assert np.linalg.norm(velocity[:2]) > 20.0 and abs(velocity[2]) > 0.01
    assert rate == pytest.approx(velocity, abs=1e-6 * 25.0)


def test_each_vehicle_starts_with_its_hitch_where_it_was_asked_and_at_its_ball_height():
    x, _ = cr.car_initial_state(CAR, 25.0, yaw=0.6, hitch_x=3.0, hitch_y=-2.0)
    hx, hy, hz, *_ = cr.hitch_kinematics(x, CAR)
    assert (hx, hy) == pytest.approx((3.0, -2.0), abs=1e-9)
    # the car alone, standing, is in its design state: the ball at its design height (z down)
    standing, _ = cr.car_initial_state(CAR, 0.0)
    assert cr.hitch_kinematics(standing, CAR)[2] == pytest.approx(-CAR.d.hitch_height, abs=1e-6)
    x = cv.caravan_initial_state(CARAVAN, 25.0, hitch_x=3.0, hitch_y=-2.0, yaw=0.55)
    hx, hy, hz, *_ = cv.hitch_kinematics(x, CARAVAN)
    assert (hx, hy, hz) == pytest.approx((3.0, -2.0, -CARAVAN.p.hitch_height), abs=1e-9)
