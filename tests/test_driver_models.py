"""Driver models DRIV1/DRIV2: open-loop inputs, CSV tables, speed control, steer-pad geometry, state."""
import math

import pytest

from vehicle_physics import driver as dr
from vehicle_physics.parameters import ParameterError


@pytest.fixture(scope="module")
def baseline():
    return dr.DriverParameters.baseline()


def test_baseline_carries_the_appendix_f4_gains(baseline):
    p = baseline
    assert (p.pad_lookahead, p.pad_p_gain, p.pad_i_gain, p.pad_d_gain) == (5.0, 1.0, 0.033, 0.05)
    assert p.pad_output_gain == pytest.approx(math.radians(25.0), rel=1e-15)   # F4: 25 deg/m
    assert (p.speed_gain, p.speed_integral_gain) == (500.0, 0.0)


def test_half_sine_triangular_and_rectangular_impulses(baseline):
    a, t0, T = math.radians(60.0), 1.0, 0.4
    h = baseline.replace(steering_mode="impulse", steer_amplitude=a, steer_start=t0, steer_duration=T)
    assert h.impulse_shape == "half-sine"
    assert dr.steering_open_loop(t0 + T / 2, h) == pytest.approx(a)
    assert dr.steering_open_loop(t0 + T / 6, h) == pytest.approx(a / 2)
    assert dr.steering_open_loop(t0 + T + 1e-9, h) == 0.0
    p = h.replace(impulse_shape="triangle")
    f = lambda t: dr.steering_open_loop(t, p)            # noqa: E731
    assert f(0.99) == 0.0 and f(t0 + T + 1e-9) == 0.0
    assert f(t0 + T / 2) == pytest.approx(a)
    assert f(t0 + T / 4) == pytest.approx(a / 2)
    # area of the triangle a T / 2 (midpoint rule, 4000 points)
    n = 4000
    area = sum(f(t0 + (k + 0.5) * T / n) for k in range(n)) * T / n
    assert area == pytest.approx(a * T / 2, rel=1e-6)
    r = p.replace(impulse_shape="rectangle")
    assert dr.steering_open_loop(t0 + 0.01, r) == a
    assert dr.steering_open_loop(t0 + T - 0.01, r) == a
    assert dr.steering_open_loop(t0 + T + 0.01, r) == 0.0


def test_step_with_ramp_and_one_period_sine(baseline):
    a = 0.5
    p = baseline.replace(steering_mode="step", steer_amplitude=a, steer_start=1.0, steer_duration=0.2)
    assert dr.steering_open_loop(1.0, p) == 0.0
    assert dr.steering_open_loop(1.1, p) == pytest.approx(a / 2)
    assert dr.steering_open_loop(5.0, p) == a
    s = p.replace(steering_mode="sine", steer_duration=2.0)      # 0.5 Hz, as thesis test 21 m/s
    assert dr.steering_open_loop(1.5, s) == pytest.approx(a)
    assert dr.steering_open_loop(2.5, s) == pytest.approx(-a)
    assert dr.steering_open_loop(3.0 + 1e-9, s) == 0.0
    assert dr.steering_open_loop(10.0, p.replace(steering_mode="none")) == 0.0


def write(tmp_path, text, name="table.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_csv_table_interpolates_linearly_and_holds_the_ends(tmp_path, baseline):
    path = write(tmp_path, "# recorded input\ntime_s,steering_wheel_angle_rad,drive_torque_Nm,brake_torque_Nm\n"
                           "0.0, 0.05, 100, 0\n1.0, 0.25, 100, 0\n\n2.0, -0.2, 0, 500\n")
    table = dr.read_driver_table(path)
    p = baseline.replace(steering_mode="table", steer_table_file=str(path))
    assert dr.steering_open_loop(-1.0, p, table) == pytest.approx(0.05)   # held, not zero
    assert dr.steering_open_loop(0.5, p, table) == pytest.approx(0.15)
    assert dr.steering_open_loop(1.75, p, table) == pytest.approx(-0.0875)
    assert dr.steering_open_loop(9.0, p, table) == pytest.approx(-0.2)
    out = dr.driver_outputs(1.5, dr.DriverInputs(speed=20.0), dr.DriverState(), p, table)
    assert out["drive_torque"] == pytest.approx(50.0)
    assert out["brake_torque"] == pytest.approx(250.0)
    two = dr.read_driver_table(write(tmp_path, "time_s,steering_wheel_angle_rad\n0,0\n1,1\n", "two.csv"))
    assert two.drive is None and two.brake is None
    # a spreadsheet's "CSV UTF-8" starts with a byte-order mark: the same table
    bom = dr.read_driver_table(write(tmp_path, "\ufefftime_s,steering_wheel_angle_rad\n0,0\n1,1\n", "bom.csv"))
    assert bom.time == two.time and bom.steering == two.steering


@pytest.mark.parametrize("body, line", [
    ("time_s,steering_wheel_angle_rad\n0,0\n0.5,abc\n", 3),            # not a number
    ("time_s,steering_wheel_angle_rad\n0,0\n0.5\n", 3),                # missing value
    ("time_s,steering_wheel_angle_rad\n0,0\n1,0.1\n1,0.2\n", 4),       # time does not increase
    ("# comment\ntime,angle\n0,0\n", 2),                               # bad header
    ("time_s,steering_wheel_angle_rad\n0,0\n1,0,5\n", 3),              # extra value
    ("time_s,steering_wheel_angle_rad\n0,nan\n", 2),                   # not finite
])
def test_malformed_csv_names_the_file_and_the_line(tmp_path, body, line):
    path = write(tmp_path, body, "bad.csv")
    with pytest.raises(ParameterError, match=rf"bad\.csv:{line}:"):
        dr.read_driver_table(path)


def test_missing_or_empty_table_is_an_error(tmp_path):
    with pytest.raises(ParameterError, match="not found"):
        dr.read_driver_table(tmp_path / "nope.csv")
    with pytest.raises(ParameterError, match="no data rows"):
        dr.read_driver_table(write(tmp_path, "time_s,steering_wheel_angle_rad\n", "empty.csv"))


def test_speed_controller_and_set_speed_ramp(baseline):
    p = baseline.replace(set_speed=2.0, final_set_speed=15.0, speed_ramp_start=0.0, speed_ramp_duration=50.0,
                         feedforward_torque=40.0, speed_integral_gain=20.0)
    assert dr.set_speed(25.0, p) == pytest.approx(8.5)
    assert dr.set_speed(80.0, p) == 15.0
    late = p.replace(speed_ramp_start=10.0)           # the ramp from t = 10 s: halfway at 35 s
    assert dr.set_speed(9.0, late) == 2.0 and dr.set_speed(35.0, late) == pytest.approx(8.5)
    state = dr.DriverState(speed_integral=0.3)
    # force = 500 N s/m * (8.5 - 8.0) + 20 N/m * 0.3; torque = ff + R * force
    torque = dr.speed_control_torque(25.0, 8.0, state, p)
    assert torque == pytest.approx(40.0 + p.wheel_radius * (500.0 * 0.5 + 20.0 * 0.3))
    assert dr.driver_derivatives(25.0, dr.DriverInputs(speed=8.0), state, p)[0] == pytest.approx(0.5)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_steer_pad_centre_makes_the_car_start_tangent(baseline, direction):
    p = baseline.replace(steering_mode="steer-pad", pad_direction=direction, pad_lookahead=0.0,
                         pad_feedforward_wheelbase=0.0)
    car = dr.DriverInputs(x=3.0, y=-2.0, yaw=0.4, speed=10.0)
    state = dr.driver_initial_state(p, car)
    dx, dy = state.centre_x - car.x, state.centre_y - car.y
    assert math.hypot(dx, dy) == pytest.approx(p.pad_radius)
    assert dx * math.cos(car.yaw) + dy * math.sin(car.yaw) == pytest.approx(0.0, abs=1e-12)   # perpendicular
    # the centre lies to the right (direction +1) of the heading: cross product sign
    assert math.copysign(1.0, math.cos(car.yaw) * dy - math.sin(car.yaw) * dx) == direction
    e, de = dr.steerpad_error(car, state, p)
    assert e == pytest.approx(0.0, abs=1e-12) and de == pytest.approx(0.0, abs=1e-12)
    # outside the circle -> steer towards the centre
    out = dr.DriverInputs(x=car.x - 1.0 * dx / p.pad_radius, y=car.y - 1.0 * dy / p.pad_radius, yaw=0.4)
    swa = dr.steerpad_steering(out, state, p)
    assert swa == pytest.approx(direction * math.radians(25.0) * 1.0, rel=1e-9)


def test_steer_pad_integral_starts_at_the_kinematic_steer(baseline):
    p = baseline.replace(steering_mode="steer-pad")
    car = dr.DriverInputs(x=0.0, y=0.0, yaw=0.0, speed=10.0)
    state = dr.driver_initial_state(p, car)
    swa = dr.driver_outputs(0.0, car, state, p)["steering_wheel_angle"]
    assert swa == pytest.approx(p.pad_feedforward_ratio * p.pad_feedforward_wheelbase / p.pad_radius, rel=1e-12)


def test_state_round_trip_reproduces_the_run(baseline):
    p = baseline.replace(steering_mode="steer-pad", speed_integral_gain=10.0)
    car = dr.DriverInputs(x=1.0, y=0.5, yaw=0.1, speed=9.0, yaw_rate=0.3)
    s = dr.driver_initial_state(p, car)
    for k in range(10):
        s = dr.driver_step(0.1 * k, 0.1, car, s, p)
    saved = s.as_dict()
    restored = dr.DriverState(**saved)
    a = dr.driver_step(1.0, 0.1, car, s, p)
    b = dr.driver_step(1.0, 0.1, car, restored, p)
    assert a == b
    assert all(type(v) is float for v in saved.values())          # JSON-serialisable
    assert dr.driver_outputs(1.1, car, a, p) == dr.driver_outputs(1.1, car, b, p)


@pytest.mark.parametrize("change, name", [({"steering_mode": "wobble"}, "steering_mode"),
                                          ({"impulse_shape": "sawtooth"}, "impulse_shape"),
                                          ({"pad_direction": 0.5}, "pad_direction"),
                                          ({"pad_radius": 0.0}, "pad_radius"),
                                          ({"steer_duration": -1.0}, "steer_duration"),
                                          ({"steering_mode": "table"}, "steer_table_file")])
def test_bad_driver_parameters_are_named(baseline, change, name):
    with pytest.raises(ParameterError, match=name):
        baseline.replace(**change)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_steer_pad_error_rate_is_the_rate_of_the_radial_error_along_the_motion(baseline, direction):
    """The radial error of the look-ahead point and its rate: the rate is the error's time derivative
    as the car moves (u, v along its heading, r turning the look-ahead arm); at the centre the
    point is a radius inside the circle."""
    p = baseline.replace(steering_mode="steer-pad", pad_direction=direction)
    start = dr.DriverInputs(x=3.0, y=-2.0, yaw=0.4, speed=8.0)
    state = dr.driver_initial_state(p, start)
    here = dr.DriverInputs(x=5.0, y=-1.0, yaw=0.5, speed=8.0, yaw_rate=0.3 * direction, lateral_velocity=-0.4)

    def moved(h):
        c, s = math.cos(here.yaw), math.sin(here.yaw)
        u, v = here.speed, here.lateral_velocity
        return here._replace(x=here.x + h * (u * c - v * s), y=here.y + h * (u * s + v * c),
                             yaw=here.yaw + h * here.yaw_rate)
    error, rate = dr.steerpad_error(here, state, p)
    h = 1e-5
    numeric = (dr.steerpad_error(moved(h), state, p)[0] - dr.steerpad_error(moved(-h), state, p)[0]) / (2 * h)
    assert abs(rate) > 0.05 and rate == pytest.approx(numeric, rel=1e-6)
    # the look-ahead point on the centre itself: a radius inside, no rate
    at_centre = dr.DriverInputs(x=state.centre_x - p.pad_lookahead, y=state.centre_y, yaw=0.0, speed=8.0)
    assert dr.steerpad_error(at_centre, state, p) == (-p.pad_radius, 0.0)


def test_a_step_integrates_the_speed_error_over_the_ramp_exactly(baseline):
    """With the speed held over a step, the speed error is linear in time on the set-speed ramp, which
    the trapezoidal step integrates exactly: the integral gains the mean error times the step."""
    p = baseline.replace(set_speed=2.0, final_set_speed=15.0, speed_ramp_start=0.0, speed_ramp_duration=50.0)
    state = dr.DriverState(speed_integral=0.3, radial_integral=0.0)
    after = dr.driver_step(20.0, 2.0, dr.DriverInputs(speed=6.0), state, p)
    mean_error = 0.5 * ((dr.set_speed(20.0, p) - 6.0) + (dr.set_speed(22.0, p) - 6.0))
    assert mean_error == pytest.approx(1.46)           # (7.2 - 6 + 7.72 - 6) / 2
    assert after.speed_integral == pytest.approx(0.3 + 2.0 * mean_error, rel=1e-12)
    # on the steer pad, the radial error (the inputs held: constant over the step) integrates alike
    pad = p.replace(steering_mode="steer-pad")
    car = dr.DriverInputs(x=1.0, y=2.0, yaw=0.3, speed=6.0)
    state = dr.driver_initial_state(pad, dr.DriverInputs(yaw=0.3, speed=6.0))
    error = dr.steerpad_error(car, state, pad)[0]
    assert abs(error) > 0.1
    after = dr.driver_step(20.0, 0.5, car, state, pad)
    assert after.radial_integral == pytest.approx(state.radial_integral + 0.5 * error, rel=1e-12)
