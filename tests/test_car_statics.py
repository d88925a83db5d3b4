"""Car physics core: statics, trim, derived quantities, parameter validation, the Newton solver."""

import numpy as np
import pytest

from vehicle_physics import car as c
from vehicle_physics.equilibrium import EquilibriumError, newton_solve
from vehicle_physics.parameters import ParameterError

G = 9.81
NOSE_LOAD = 545.6      # N, the default caravan's static tow-ball load (thesis ch. 6)


@pytest.fixture(scope="module")
def baseline():
    return c.CarParameters.baseline()


@pytest.fixture(scope="module")
def model(baseline):
    return c.CarModel(baseline)


def axle_loads(model, x, torque, hitch_fz=0.0, hitch_fx=0.0):
    out = model.outputs(x, c.CarInputs(drive_torque=torque, hitch_fz=hitch_fz, hitch_fx=hitch_fx))
    return out["wheel_load_1"] + out["wheel_load_2"], out["wheel_load_3"] + out["wheel_load_4"], out


def hand_statics(p):
    """Axle loads from the masses and the CoG position alone (moments about each axle)."""
    m = p.sprung_mass + 2 * (p.unsprung_mass_front + p.unsprung_mass_rear)
    b = p.wheelbase - p.front_axle_to_cog
    return m * G * b / p.wheelbase, m * G * p.front_axle_to_cog / p.wheelbase, m


def test_static_axle_loads_equal_the_statics_of_masses_and_cog(baseline, model):
    # Trim at walking pace: the aerodynamic drag (0.7 N) moves < 0.2 N between the axles.
    x0, torque = c.car_initial_state(model, 1.0)
    front, rear, _ = axle_loads(model, x0, torque)
    f_hand, r_hand, m = hand_statics(baseline)
    assert front == pytest.approx(f_hand, abs=0.5)
    assert rear == pytest.approx(r_hand, abs=0.5)
    assert front + rear == pytest.approx(m * G, rel=1e-9)     # vertical equilibrium is exact
    # Appendix F's masses and CoG position against table 4.2's weighed 807 kg / 727 kg:
    # the same car within 5 % per axle (docs/car.md reports the figures).
    assert f_hand / (807.0 * G) == pytest.approx(1.0, abs=0.05)
    assert r_hand / (727.0 * G) == pytest.approx(1.0, abs=0.05)


def test_nose_load_moves_axle_loads_as_statics_says(baseline, model):
    """A load F behind the rear axle: rear gains F (a + l_tb)/l, front loses F (l_tb - b)/l."""
    x0, t0 = c.car_initial_state(model, 1.0)
    x1, t1 = c.car_initial_state(model, 1.0, hitch_fz=NOSE_LOAD)
    f0, r0, o0 = axle_loads(model, x0, t0)
    f1, r1, o1 = axle_loads(model, x1, t1, hitch_fz=NOSE_LOAD)
    p = baseline
    a, l, l_tb = p.front_axle_to_cog, p.wheelbase, p.cog_to_hitch
    b = l - a
    assert r1 - r0 == pytest.approx(NOSE_LOAD * (a + l_tb) / l, rel=1e-3)
    assert f1 - f0 == pytest.approx(-NOSE_LOAD * (l_tb - b) / l, rel=1e-3)
    # The car squats at the rear: nose up, ball lower.
    assert o1["pitch"] > o0["pitch"]
    assert o1["hitch_z"] > o0["hitch_z"]


@pytest.mark.parametrize("speed, hitch_fz, hitch_fx", [(25.0, 0.0, 0.0), (25.0, NOSE_LOAD, -300.0),
                                                       (10.0, NOSE_LOAD, 0.0), (0.0, NOSE_LOAD, 0.0)])
def test_trim_is_an_equilibrium(baseline, model, speed, hitch_fz, hitch_fx):
    x0, torque = c.car_initial_state(model, speed, hitch_fz=hitch_fz, hitch_fx=hitch_fx)
    dx = model.derivatives(0.0, x0, c.CarInputs(drive_torque=torque, hitch_fz=hitch_fz, hitch_fx=hitch_fx))
    assert dx[c.X] == pytest.approx(speed, rel=1e-12, abs=1e-15)
    accel = [c.U, c.V, c.YAW_RATE, c.PITCH_RATE, c.ROLL_RATE, c.W, c.ZWD1, c.ZWD2, c.ZWD3, c.ZWD4]
    assert np.max(np.abs(dx[accel])) < 1e-9                      # m/s2, rad/s2
    assert np.max(np.abs(dx[c.OMEGA1:c.OMEGA4 + 1])) < 1e-8      # rad/s2
    assert np.max(np.abs(dx[c.FX1:])) < 1e-6                     # N/s: < 1e-5 N in 10 s
    assert np.max(np.abs(dx[[c.Y, c.YAW, c.PITCH, c.ROLL, c.Z]])) == 0.0
    # the drive torque balances the drag and the pull at the ball
    drag = 0.5 * baseline.air_density * baseline.frontal_area * baseline.drag_coefficient * speed ** 2
    r_rear = model.d.loaded_radius_rear
    assert torque / r_rear == pytest.approx(drag - hitch_fx, rel=0.02)   # + small toe drag


def test_standing_car_reproduces_the_statics_exactly(baseline, model):
    """At rest (no drag, no rolling) the equilibrium is pure rigid-body statics: 1e-9 relative."""
    f_hand, r_hand, _ = hand_statics(baseline)
    p = baseline
    b = p.wheelbase - p.front_axle_to_cog
    for load in (0.0, NOSE_LOAD, 1068.0):
        x0, torque = c.car_initial_state(model, 0.0, hitch_fz=load)
        assert torque == 0.0
        front, rear, _ = axle_loads(model, x0, torque, hitch_fz=load)
        assert front == pytest.approx(f_hand - load * (p.cog_to_hitch - b) / p.wheelbase, rel=1e-9)
        assert rear == pytest.approx(r_hand + load * (p.front_axle_to_cog + p.cog_to_hitch) / p.wheelbase,
                                     rel=1e-9)


def test_tow_ball_starts_at_the_origin_at_the_link_height(baseline, model):
    x0, _ = c.car_initial_state(model, 20.0, hitch_fz=NOSE_LOAD)
    hx, hy, hz, hvx, hvy, hvz = c.hitch_kinematics(x0, model)
    assert abs(hx) < 1e-12 and abs(hy) < 1e-12
    assert hvx == pytest.approx(20.0, rel=1e-12) and abs(hvy) < 1e-12 and abs(hvz) < 1e-12
    # Appendix F3: initial tow-ball height 0.36 m (design state)
    assert model.d.hitch_height == pytest.approx(0.36, abs=0.005)
    # The nose load lowers the ball as the axles' wheel rates (spring slope at the design ride
    # height in series with the tyre) predict: rear axle + F(a+l_tb)/l, front - F(l_tb-b)/l, and
    # the ball l_tb-b behind the rear axle. The springs stiffen in bump, so within 10 %.
    x_free, _ = c.car_initial_state(model, 20.0)
    drop = hz - c.hitch_kinematics(x_free, model)[2]
    p, d = baseline, model.d

    def wheel_rate(c1, c2, c3, x):
        k_s = -(c1 + 2 * c2 * x + 3 * c3 * x * x)       # rebound positive: rate = -dF/dx
        return k_s * p.tyre_vertical_stiffness / (k_s + p.tyre_vertical_stiffness)
    k_f = wheel_rate(p.spring_front_1, p.spring_front_2, p.spring_front_3, d.design_ride_change_front)
    k_r = wheel_rate(p.spring_rear_1, p.spring_rear_2, p.spring_rear_3, d.design_ride_change_rear)
    l, a = p.wheelbase, p.front_axle_to_cog
    b, l_tb = l - a, p.cog_to_hitch
    d_r = NOSE_LOAD * (a + l_tb) / l / (2 * k_r)
    d_f = -NOSE_LOAD * (l_tb - b) / l / (2 * k_f)
    assert drop == pytest.approx(d_r + (d_r - d_f) * (l_tb - b) / l, rel=0.10)
    # the ball is cog_to_hitch behind the CoG
    assert x0[c.X] == pytest.approx(baseline.cog_to_hitch, abs=1e-3)


def test_derived_quantities_follow_the_parameters(baseline):
    d = c.derive_car(baseline)
    p = baseline
    mf, mr = p.unsprung_mass_front, p.unsprung_mass_rear
    # whole-car CoG: at the frame origin horizontally and at cog_height
    assert p.sprung_mass * d.sprung_cog_x + 2 * mf * p.front_axle_to_cog - 2 * mr * d.cog_to_rear_axle \
        == pytest.approx(0.0, abs=1e-12)
    h = (p.sprung_mass * d.sprung_cog_height + 2 * mf * d.loaded_radius_front
         + 2 * mr * d.loaded_radius_rear) / d.total_mass
    assert h == pytest.approx(p.cog_height, rel=1e-12)
    # static tyre deflection gives Appendix F's initial wheel positions (-0.276 / -0.279 m)
    assert -d.loaded_radius_front == pytest.approx(p.wheel_z_front, abs=1e-3)
    assert -d.loaded_radius_rear == pytest.approx(p.wheel_z_rear, abs=1e-3)
    # the Appendix F eyebrow heights satisfy the zero-pitch relation: design pitch ~ 0
    assert abs(d.design_pitch) < 1e-3


def test_a_heavier_car_with_a_moved_cog_still_starts_in_equilibrium(baseline):
    p = baseline.replace(sprung_mass=1500.0, front_axle_to_cog=1.30, cog_height=0.52)
    m = c.CarModel(p)
    x0, torque = c.car_initial_state(m, 20.0, hitch_fz=NOSE_LOAD)
    dx = m.derivatives(0.0, x0, c.CarInputs(drive_torque=torque, hitch_fz=NOSE_LOAD))
    dx[c.X] -= 20.0
    assert np.max(np.abs(dx[:c.FX1])) < 1e-8
    front, rear, _ = axle_loads(m, x0, torque, hitch_fz=NOSE_LOAD)
    f_hand, r_hand, mass = hand_statics(p)
    l_tb, l, a = p.cog_to_hitch, p.wheelbase, p.front_axle_to_cog
    # 20 m/s: the drag at the CoG height moves drag * h / l to the rear axle
    u = x0[c.U]
    drag = 0.5 * p.air_density * p.frontal_area * p.drag_coefficient * u * u
    assert rear == pytest.approx(r_hand + NOSE_LOAD * (a + l_tb) / l + drag * p.cog_height / l, abs=5.0)
    assert front + rear == pytest.approx(mass * G + NOSE_LOAD, rel=1e-9)


@pytest.mark.parametrize("name, value", [
    ("sprung_mass", -1.0), ("unsprung_mass_front", 0.0), ("yaw_inertia", -5.0), ("roll_inertia", 0.0),
    ("pitch_inertia", -2114.0), ("tyre_free_radius", 0.0), ("tyre_free_radius", -0.3),
    ("wheelbase", 1.0), ("steering_ratio", 0.0), ("lateral_relaxation_length", 0.0),
    ("wheel_spin_inertia", -0.1), ("cog_height", float("nan"))])
def test_bad_parameters_are_named(baseline, name, value):
    with pytest.raises(ParameterError, match=name if name != "wheelbase" else "wheelbase"):
        baseline.replace(**{name: value})


def test_wheelbase_shorter_than_the_cog_offset_is_rejected(baseline):
    with pytest.raises(ParameterError, match="front_axle_to_cog"):
        baseline.replace(front_axle_to_cog=2.7)


def test_unknown_drive_axle_is_rejected(baseline):
    with pytest.raises(ParameterError, match="drive_axle"):
        baseline.replace(drive_axle="middle")


def test_newton_solver_solves_and_reports_failure():
    # intersection of a circle and a parabola: (1, 1) from a distant start (full Newton steps overshoot)
    def f(y):
        return np.array([y[0] ** 2 + y[1] ** 2 - 2.0, y[1] - y[0] ** 2])
    sol = newton_solve(f, [4.0, 9.0], tol=1e-13)
    assert sol.x == pytest.approx([1.0, 1.0], abs=1e-12)
    assert sol.iterations < 30
    with pytest.raises(EquilibriumError):
        newton_solve(lambda y: np.array([y[0] ** 2 + 1.0]), [0.5], max_iter=20)
    # a singular Jacobian (an unknown no residual depends on) is stepped by least squares, downhill
    sol = newton_solve(lambda y: np.array([y[0] ** 2 - 4.0, 0.0 * y[1]]), [5.0, 0.3], tol=1e-12)
    assert sol.x[0] == pytest.approx(2.0, abs=1e-10) and sol.x[1] == pytest.approx(0.3, abs=1e-12)
