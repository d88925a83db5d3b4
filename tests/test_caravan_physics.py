"""Caravan physics core: statics, straight towing, the classic trailer mode, energy."""
import math

import numpy as np
import pytest

from analysis.damping import fit_damped_oscillation
from tyre_stubs import ZeroTyre
from vehicle_physics import caravan as cv
from vehicle_physics.integrators import integrate_rk4
from vehicle_physics.parameters import ParameterError
from vehicle_physics.towball import TowballParameters
from vehicle_physics.towed_caravan import TowedCaravan, classic_trailer_mode, straight_ball_motion

G = 9.81


@pytest.fixture(scope="module")
def baseline():
    return cv.CaravanParameters.baseline()


@pytest.fixture(scope="module")
def model(baseline):
    return cv.CaravanModel(baseline)


def test_static_loads_match_hand_calculation(baseline, model):
    p = baseline
    m_total = p.sprung_mass + 2 * p.unsprung_mass
    # Hand calculation: moments about the axle of the whole caravan's weight.
    nose = m_total * G * (p.hitch_to_axle - p.hitch_to_cog) / p.hitch_to_axle
    tyre = (m_total * G - nose) / 2
    x0 = cv.caravan_initial_state(model, 25.0)
    out = cv.caravan_outputs(x0, cv.CaravanInputs(hitch_fz=-model.s.nose_load), model)
    # the model's statics are exact; the sampled tyre loads carry only the initial state's rounding
    assert model.s.nose_load == pytest.approx(nose, rel=1e-9)
    assert out["tyre_load_1"] == pytest.approx(tyre, rel=1e-9)
    assert out["tyre_load_2"] == pytest.approx(tyre, rel=1e-9)
    # Appendix F lists 3700.8 N per tyre and 3465.3 N per suspension side.
    assert out["tyre_load_1"] == pytest.approx(3700.8, rel=5e-3)
    assert model.s.suspension_preload == pytest.approx(3465.3, rel=5e-3)
    # the chapter-6 figures quote 545.6 N for the default caravan
    assert model.s.nose_load == pytest.approx(545.6, rel=5e-3)


def test_initial_state_is_an_equilibrium_at_speed(model):
    x0 = cv.caravan_initial_state(model, 25.0)
    dx = cv.caravan_derivatives(x0, cv.CaravanInputs(hitch_fz=-model.s.nose_load), model)
    dx[cv.X] -= 25.0  # the only non-zero rate: travel
    assert np.max(np.abs(dx)) < 1e-9


def test_moving_the_cog_moves_the_nose_load_as_statics_says(baseline):
    da = 0.10
    m1 = cv.CaravanModel(baseline)
    m2 = cv.CaravanModel(baseline.replace(hitch_to_cog=baseline.hitch_to_cog - da))
    m_total = baseline.sprung_mass + 2 * baseline.unsprung_mass
    expected = m_total * G * da / baseline.hitch_to_axle
    assert m2.s.nose_load - m1.s.nose_load == pytest.approx(expected, rel=1e-9)
    # and the dynamics agree: the moved caravan is in equilibrium with its new nose load
    x0 = cv.caravan_initial_state(m2, 20.0)
    dx = cv.caravan_derivatives(x0, cv.CaravanInputs(hitch_fz=-m2.s.nose_load), m2)
    assert abs(dx[cv.PITCH_RATE]) < 1e-9 and abs(dx[cv.W]) < 1e-9


def test_settles_to_the_static_loads_from_a_disturbed_start(baseline, model):
    """Towed at 10 m/s with the link at its design geometry; start 2 cm high and pitched:
    the ball load and the tyre loads settle to the hand-calculated statics."""
    from vehicle_physics.towball import link_forces
    speed = 10.0
    towed = TowedCaravan(model, TowballParameters.baseline(),
                         straight_ball_motion(speed, -baseline.hitch_height))
    x0 = cv.caravan_initial_state(model, speed)
    towed.rest = (0.0, 0.0, 0.0)
    x0[cv.Z] -= 0.02
    x0[cv.PITCH] = 0.01
    t, xs = towed.simulate(x0, 6.0, 0.01)
    m_total = baseline.sprung_mass + 2 * baseline.unsprung_mass
    nose = m_total * G * (baseline.hitch_to_axle - baseline.hitch_to_cog) / baseline.hitch_to_axle
    last = range(len(t) - 100, len(t))   # average over the last second
    ball = np.mean([-link_forces(towed.kinematics(t[i], xs[i]), towed.link, (0, 0, 0),
                                 model.s.nose_load).caravan_fz for i in last])
    tyre = np.mean([cv.caravan_outputs(xs[i], cv.CaravanInputs(), model)["tyre_load_1"] for i in last])
    assert ball == pytest.approx(nose, rel=5e-3)
    assert tyre == pytest.approx((m_total * G - nose) / 2, rel=5e-3)


def test_towed_straight_stays_straight(model):
    speed = 25.0
    towed = TowedCaravan(model, TowballParameters.baseline(),
                         straight_ball_motion(speed, -model.p.hitch_height))
    x0 = cv.caravan_initial_state(model, speed)
    towed.start(x0)
    t, xs = towed.simulate(x0, 20.0, 0.02, h_max=1e-3)
    assert np.max(np.abs(xs[:, cv.YAW])) < 1e-9
    assert np.max(np.abs(xs[:, cv.Y])) < 1e-9
    assert np.max(np.abs(xs[:, cv.ROLL])) < 1e-9


def _yaw_decay(model, link, speed, t_end, yaw0=0.02, dt=0.005):
    towed = TowedCaravan(model, link, straight_ball_motion(speed, -model.p.hitch_height))
    x0 = cv.caravan_initial_state(model, speed)
    towed.start(x0)
    # A small yaw disturbance about the ball (ball position unchanged).
    a_c = model.p.hitch_to_cog
    x0[cv.YAW] = yaw0
    x0[cv.X], x0[cv.Y] = -a_c * math.cos(yaw0), -a_c * math.sin(yaw0)
    t, xs = towed.simulate(x0, t_end, dt)
    return t, xs[:, cv.YAW]


def test_classic_single_trailer_mode(baseline):
    """Stiff roll, short relaxation, no aligning moment, near-rigid ball: the 1-DOF trailer model.

    Roll is stiffened at the springs *and* the tyres: the tyres' vertical
    stiffness is in series with the suspension and alone limits the roll
    stiffness to about 1.3e5 N m/rad, which puts the baseline roll mode
    (5.5 rad/s) right at the yaw mode."""
    p = baseline.replace(spring_rate=100 * baseline.spring_rate, damping_rate=20 * baseline.damping_rate,
                         tyre_vertical_stiffness=100 * baseline.tyre_vertical_stiffness,
                         lateral_relaxation_length=0.02, longitudinal_relaxation_length=0.02,
                         aligning_moment_scale=0.0, max_substep=2.5e-4)
    m = cv.CaravanModel(p)
    stiff = 1e7
    link = TowballParameters(stiff, stiff, stiff, 4e4, 4e4, 4e4, 0.0, 0.005)
    speed = 30.0
    omega_n, zeta = classic_trailer_mode(m, speed)
    t, yaw = _yaw_decay(m, link, speed, 4.0)
    fit = fit_damped_oscillation(t, yaw)
    assert fit.natural_frequency == pytest.approx(omega_n, rel=0.05)
    assert fit.damping_ratio == pytest.approx(zeta, rel=0.05)


def test_full_model_damping_falls_with_speed(model):
    link = TowballParameters.baseline()
    zetas = []
    for speed in (15.0, 30.0):
        t, yaw = _yaw_decay(model, link, speed, 5.0)
        zetas.append(fit_damped_oscillation(t, yaw).damping_ratio)
    assert zetas[1] < 0.8 * zetas[0]


@pytest.mark.parametrize("speed", [0.0, 20.0])
def test_energy_is_conserved_without_dissipation(baseline, speed):
    # Without yaw motion: once the caravan also yaws, the small-angle equations
    # drop products of small quantities (docs/model.md) and conserve energy only to that order.
    """No dampers, no tyre damping, no slip forces: a free bounce/roll/pitch oscillation keeps its energy."""
    p = baseline.replace(damping_rate=0.0, tyre_vertical_damping=0.0)
    m = cv.CaravanModel(p, tyre=ZeroTyre())
    k_ball = 2e5   # a conservative vertical spring holding the ball at its static height

    def energy(x):
        z_h = cv.hitch_kinematics(x, m)[2]
        dz = z_h - (-p.hitch_height)
        # the link pushes up with nose + k dz; its potential is nose*dz + k dz^2 / 2
        return cv.mechanical_energy(x, m) + m.s.nose_load * dz + 0.5 * k_ball * dz * dz

    def f(t, x):
        z_h = cv.hitch_kinematics(x, m)[2]
        fz = -m.s.nose_load - k_ball * (z_h + p.hitch_height)
        return cv.caravan_derivatives(x, cv.CaravanInputs(hitch_fz=fz), m)

    x = cv.caravan_initial_state(m, speed)
    x[cv.Z] += 0.01
    x[cv.ROLL] = 0.02
    x[cv.PITCH] = -0.005
    x[cv.ZW1] += 0.003
    e0 = energy(x)
    scale = 0.5 * p.spring_rate * 0.01 ** 2 * 2  # energy of the disturbance, order of magnitude
    worst = 0.0
    for i in range(400):
        x = integrate_rk4(f, i * 0.005, x, 0.005, 2.5e-4)
        worst = max(worst, abs(energy(x) - e0))
    assert worst / scale < 1e-6


@pytest.mark.parametrize("name,value", [("sprung_mass", -1.0), ("roll_inertia", 0.0),
                                        ("spring_rate", -5.0), ("tyre_free_radius", 0.0),
                                        ("yaw_inertia", float("nan"))])
def test_bad_parameters_are_named(baseline, name, value):
    with pytest.raises(ParameterError, match=name):
        cv.CaravanModel(baseline.replace(**{name: value}))


def test_cog_at_or_behind_the_axle_gives_zero_or_negative_nose_load(baseline):
    """Thesis table 6.11 runs a 0 N ball load (CoG over the axle); behind it the ball is pulled up."""
    m0 = cv.CaravanModel(baseline.replace(hitch_to_cog=baseline.hitch_to_axle))
    assert m0.s.nose_load == pytest.approx(0.0, abs=1e-9)
    m1 = cv.CaravanModel(baseline.replace(hitch_to_cog=baseline.hitch_to_axle + 0.1))
    m_total = baseline.sprung_mass + 2 * baseline.unsprung_mass
    assert m1.s.nose_load == pytest.approx(-m_total * G * 0.1 / baseline.hitch_to_axle, rel=1e-9)
    x0 = cv.caravan_initial_state(m1, 20.0)
    dx = cv.caravan_derivatives(x0, cv.CaravanInputs(hitch_fz=-m1.s.nose_load), m1)
    assert abs(dx[cv.PITCH_RATE]) < 1e-9 and abs(dx[cv.W]) < 1e-9


def test_a_caravan_too_tail_heavy_to_stand_is_rejected(baseline):
    with pytest.raises(ParameterError, match="hitch_to_cog"):
        cv.CaravanModel(baseline.replace(hitch_to_cog=40.0))


def test_a_lifted_wheel_carries_no_force_and_its_lag_decays(model):
    x = cv.caravan_initial_state(model, 20.0)
    x[cv.ZW1] = -model.p.tyre_free_radius - 0.02   # right wheel 2 cm off the road
    x[cv.FY1] = 500.0
    out = cv.caravan_outputs(x, cv.CaravanInputs(hitch_fz=-model.s.nose_load), model)
    assert out["tyre_load_1"] == 0.0 and out["tyre_fy_1"] == 0.0
    dx = cv.caravan_derivatives(x, cv.CaravanInputs(hitch_fz=-model.s.nose_load), model)
    # first-order decay towards zero at the rolling speed over the relaxation length
    assert dx[cv.FY1] == pytest.approx(-500.0 * 20.0 / model.p.lateral_relaxation_length, rel=1e-6)


def test_the_link_refuses_a_start_the_two_vehicles_cannot_be_coupled_in():
    """A ball 2 cm above the coupling head, both at 25 m/s and yawed alike, is a start the link takes
    (its rest length absorbs it); metres apart or different speeds are two vehicles started apart."""
    from vehicle_physics.towball import LinkKinematics, start_mismatch
    yaw = 0.3

    def kin(dx=0.0, dy=0.0, dz=0.02, caravan_speed=25.0):
        c, s = math.cos(yaw), math.sin(yaw)
        return LinkKinematics(dx, dy, dz, 25.0 * c, 25.0 * s, 0.0, yaw, 0.0,
                              0.0, 0.0, 0.0, caravan_speed * c, caravan_speed * s, 0.0, yaw, 0.0)
    assert start_mismatch(kin()) is None
    assert start_mismatch(kin(dx=0.45 * math.cos(yaw), dy=0.45 * math.sin(yaw), dz=0.0)) is None
    apart = start_mismatch(kin(dx=50.0 * math.cos(yaw), dy=50.0 * math.sin(yaw)))
    assert apart.startswith("the car's ball and the caravan's coupling head start 50 m apart (caravan axes x +50,")
    assert "initial positions disagree" in apart
    assert start_mismatch(kin(caravan_speed=24.6)) is None
    slower = start_mismatch(kin(caravan_speed=5.0))
    assert "start 20 m/s apart in velocity" in slower
    assert "initial speeds disagree (car 25 m/s, caravan 5 m/s; initial_speed)" in slower
    # both at 25 m/s, the car yawed 0.3 rad and the caravan not: the heading, not the speed
    c = math.cos(yaw)
    turned = start_mismatch(LinkKinematics(0.0, 0.0, 0.02, 25.0 * c, 25.0 * math.sin(yaw), 0.0, yaw, 0.0,
                                           0.0, 0.0, 0.0, 25.0, 0.0, 0.0, 0.0, 0.0))
    assert "their headings differ by 17.2 deg (car yaw 17.2 deg, caravan yaw 0 deg)" in turned
    assert "initial yaw angles disagree (initial_yaw)" in turned and "speeds disagree" not in turned
