"""The tow-ball link's forces against their definition (vehicle_physics.towball.link_forces): a
spring-damper per caravan axis about its rest offset, holding the static nose load, equal and
opposite on the two vehicles, and a stabiliser moment that only dissipates. Found needed by the
sign-flip sweep (scripts/sign_mutants.py): a flipped sign in the deflection, the relative velocity
or the rotation into the car's axes passed every physics test."""
import math

import numpy as np
import pytest

from vehicle_physics.towball import LinkKinematics, TowballParameters, link_forces


def _rot(yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def _kinematics(caravan_yaw, car_yaw, offset, velocity, caravan_rate=0.1, car_rate=-0.2):
    """The ball displaced from the coupling head by `offset` (caravan x, y, z) moving at `velocity`
    relative to it (caravan axes), the coupling head somewhere on the road."""
    head, head_v = np.array([12.0, -3.0, -0.4]), np.array([24.0, 1.5, 0.3])
    ball = head.copy()
    ball[:2] += _rot(caravan_yaw) @ np.asarray(offset[:2])
    ball[2] += offset[2]
    ball_v = head_v.copy()
    ball_v[:2] += _rot(caravan_yaw) @ np.asarray(velocity[:2])
    ball_v[2] += velocity[2]
    return LinkKinematics(*ball, *ball_v, car_yaw, car_rate, *head, *head_v, caravan_yaw, caravan_rate)


PARAMS = TowballParameters(stiffness_x=1.0e5, stiffness_y=2.0e5, stiffness_z=3.0e5, damping_x=400.0,
                           damping_y=500.0, damping_z=600.0, stabiliser_moment=350.0,
                           stabiliser_smoothing_rate=0.005)


@pytest.mark.parametrize("caravan_yaw,car_yaw", [(0.0, 0.0), (0.7, 0.95), (-2.5, -2.2), (3.0, -3.1)])
def test_each_axis_is_a_spring_damper_about_its_rest_offset_holding_the_nose_load(caravan_yaw, car_yaw):
    rest, offset, velocity, nose = (0.01, -0.02, 0.03), (0.013, -0.011, 0.037), (0.2, -0.3, 0.4), 545.6
    f = link_forces(_kinematics(caravan_yaw, car_yaw, offset, velocity), PARAMS, rest, nose)
    d = [o - r for o, r in zip(offset, rest)]
    assert (f.dx, f.dy, f.dz) == pytest.approx(d, abs=1e-12)
    assert f.caravan_fx == pytest.approx(1.0e5 * d[0] + 400.0 * 0.2, rel=1e-9)
    assert f.caravan_fy == pytest.approx(2.0e5 * d[1] + 500.0 * -0.3, rel=1e-9)
    assert f.caravan_fz == pytest.approx(3.0e5 * d[2] + 600.0 * 0.4 - nose, rel=1e-9)
    at_rest = link_forces(_kinematics(caravan_yaw, car_yaw, rest, (0.0, 0.0, 0.0)), PARAMS, rest, nose)
    assert (at_rest.caravan_fx, at_rest.caravan_fy) == pytest.approx((0.0, 0.0), abs=1e-6)
    assert at_rest.caravan_fz == pytest.approx(-nose) and at_rest.car_fz == pytest.approx(nose)   # z down


@pytest.mark.parametrize("caravan_yaw,car_yaw", [(0.0, 0.3), (0.7, 0.45), (-2.5, -2.9), (3.0, -3.1)])
def test_the_forces_on_the_two_vehicles_are_equal_and_opposite_in_the_road_s_axes(caravan_yaw, car_yaw):
    f = link_forces(_kinematics(caravan_yaw, car_yaw, (0.02, -0.03, 0.01), (0.5, 0.2, -0.1)), PARAMS,
                    (0.0, 0.0, 0.0), 500.0)
    on_car = _rot(car_yaw) @ np.array([f.car_fx, f.car_fy])
    on_caravan = _rot(caravan_yaw) @ np.array([f.caravan_fx, f.caravan_fy])
    assert np.linalg.norm(on_caravan) > 1000.0
    assert on_car == pytest.approx(-on_caravan, abs=1e-9 * np.linalg.norm(on_caravan))
    assert f.car_fz == pytest.approx(-f.caravan_fz)
    gamma = math.atan2(math.sin(car_yaw - caravan_yaw), math.cos(car_yaw - caravan_yaw))
    assert f.articulation_angle == pytest.approx(gamma, abs=1e-12)          # wrapped to (-pi, pi]


@pytest.mark.parametrize("car_rate,caravan_rate", [(0.3, -0.2), (-0.4, 0.1), (0.05, 0.049), (0.0, 0.2)])
def test_the_stabiliser_moment_opposes_the_articulation_and_only_dissipates(car_rate, caravan_rate):
    k = _kinematics(0.2, 0.25, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), caravan_rate=caravan_rate, car_rate=car_rate)
    f = link_forces(k, PARAMS, (0.0, 0.0, 0.0), 0.0)
    rate = car_rate - caravan_rate
    assert f.articulation_rate == pytest.approx(rate)
    assert f.car_mz == pytest.approx(-f.caravan_mz)
    assert f.car_mz == pytest.approx(-350.0 * math.tanh(rate / 0.005))
    assert f.car_mz * car_rate + f.caravan_mz * caravan_rate < 0.0          # power into the vehicles


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_vehicles_started_apart_along_any_axis_or_at_different_speeds_are_refused(axis):
    """The start check measures the ball's distance from the coupling head and their velocity
    difference in all three axes: 0.8 of a limit along any one is absorbed, 1.2 of it refused."""
    from vehicle_physics.towball import START_OFFSET_LIMIT, START_SPEED_LIMIT, start_mismatch
    for share, refused in ((0.8, False), (1.2, True)):
        offset, velocity = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        offset[axis], velocity[axis] = share * START_OFFSET_LIMIT, share * START_SPEED_LIMIT
        said = start_mismatch(_kinematics(0.3, 0.3, offset, (0.0, 0.0, 0.0)))
        assert (said is not None) == refused and (not refused or "apart (caravan axes" in said)
        said = start_mismatch(_kinematics(0.3, 0.3, (0.0, 0.0, 0.0), velocity))
        assert (said is not None) == refused and (not refused or "m/s apart in velocity" in said)


def test_vehicles_started_on_different_headings_are_told_so_with_the_angle():
    from vehicle_physics.towball import start_mismatch
    car_yaw, caravan_yaw = 0.3, 0.3 - math.radians(20.0)
    k = _kinematics(caravan_yaw, car_yaw, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    # both moving at 25 m/s along their own headings, 20 deg apart
    said = start_mismatch(k._replace(car_vx=25.0 * math.cos(car_yaw), car_vy=25.0 * math.sin(car_yaw),
                                     caravan_vx=25.0 * math.cos(caravan_yaw), caravan_vy=25.0 * math.sin(caravan_yaw)))
    assert said is not None and "their headings differ by 20 deg" in said
