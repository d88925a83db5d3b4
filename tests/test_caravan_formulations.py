"""The caravan's two formulations (docs/model.md): consistent and the thesis' printed eq. 2.6/2.8.

Both must hold the statics, keep straight running straight and conserve energy without
dissipation; their difference is the M_s h1 coupling, so it must vanish with h1.
"""
import math

import numpy as np
import pytest

from analysis.linear import central_jacobian
from tyre_stubs import LinearTyre, ZeroTyre
from vehicle_physics import caravan as cv
from vehicle_physics.integrators import integrate_rk4
from vehicle_physics.parameters import ParameterError

FORMULATIONS = cv.FORMULATIONS


@pytest.fixture(scope="module")
def baseline():
    return cv.CaravanParameters.baseline()


def _moving_state(m, speed=20.0):
    """A rolled, rolling, yawing, side-slipping state."""
    x = cv.caravan_initial_state(m, speed)
    x[cv.V], x[cv.YAW_RATE], x[cv.ROLL], x[cv.ROLL_RATE] = 0.3, 0.12, 0.02, 0.15
    return x


def _energy_rate_and_link_power(x, f, m):
    """dE/dt along the equations (central-difference gradient of mechanical_energy) and the link
    force's power F . v_ball, at state x with link force f (caravan axes, yaw 0)."""
    dx = cv.caravan_derivatives(x, cv.CaravanInputs(*f), m)
    grad = central_jacobian(lambda y: cv.mechanical_energy(y, m), x).ravel()
    return float(grad @ dx), float(f @ np.array(cv.hitch_kinematics(x, m)[3:]))


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_static_equilibrium_is_exact(baseline, formulation):
    m = cv.CaravanModel(baseline.replace(formulation=formulation))
    for speed in (0.0, 25.0):
        x = cv.caravan_initial_state(m, speed)
        dx = cv.caravan_derivatives(x, cv.CaravanInputs(hitch_fz=-m.s.nose_load), m)
        dx[cv.X] -= speed   # the only non-zero rate: moving on
        assert np.max(np.abs(dx)) < 1e-9


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_straight_running_stays_straight(baseline, formulation):
    m = cv.CaravanModel(baseline.replace(formulation=formulation))
    x = cv.caravan_initial_state(m, 25.0)
    inp = cv.CaravanInputs(hitch_fz=-m.s.nose_load)
    for i in range(200):
        x = integrate_rk4(lambda t, s: cv.caravan_derivatives(s, inp, m), i * 0.01, x, 0.01, 1e-3)
    for k in (cv.Y, cv.YAW, cv.V, cv.ROLL, cv.YAW_RATE):
        assert abs(x[k]) < 1e-12


def test_formulations_differ_in_exactly_the_printed_terms(baseline):
    """Thesis: roll lacks M_s h1 u r, yaw gains M_s h1 u p; and, upright (phi = 0, where the
    consistent T's phi dr and phi du terms vanish), the consistent longitudinal row has the second
    M_s h1 p r of its -M_s h1 u r phi."""
    mc = cv.CaravanModel(baseline.replace(formulation="consistent"), tyre=ZeroTyre())
    mt = cv.CaravanModel(baseline.replace(formulation="thesis"), tyre=ZeroTyre())
    x = _moving_state(mc)
    x[cv.ROLL] = 0.0
    inp = cv.CaravanInputs()     # no hitch force: the roll arm of the ball does not enter
    dc, dt = cv.caravan_derivatives(x, inp, mc), cv.caravan_derivatives(x, inp, mt)
    p, s = baseline, mc.s
    ms_h1, u = p.sprung_mass * s.h1, x[cv.U]
    # yaw: the thesis subtracts M_s h1 u p / I_zz
    assert dt[cv.YAW_RATE] - dc[cv.YAW_RATE] == pytest.approx(-ms_h1 * u * x[cv.ROLL_RATE] / p.yaw_inertia,
                                                              rel=1e-12)
    # roll: the thesis' extra +M_s h1 u r on the right acts through the lateral-roll inertia matrix
    j = p.roll_inertia + ms_h1 * s.h1
    det = s.total_mass * j - ms_h1 ** 2
    extra = ms_h1 * u * x[cv.YAW_RATE]
    assert dt[cv.ROLL_RATE] - dc[cv.ROLL_RATE] == pytest.approx(s.total_mass * extra / det, rel=1e-12)
    assert dt[cv.V] - dc[cv.V] == pytest.approx(-ms_h1 * extra / det, rel=1e-12)
    # longitudinal: -M_s h1 p r through the longitudinal-pitch inertia matrix [M S; S J_y']
    # (S the wheels' fore-aft moment 2 m_w (h_s - R), J_y' the pitch inertia with them)
    arm = p.cog_height - s.loaded_radius
    wheels_s, j_pitch = 2 * p.unsprung_mass * arm, p.pitch_inertia + 2 * p.unsprung_mass * arm ** 2
    det_a = s.total_mass * j_pitch - wheels_s ** 2
    extra_u = -ms_h1 * x[cv.ROLL_RATE] * x[cv.YAW_RATE]
    assert dt[cv.U] - dc[cv.U] == pytest.approx(j_pitch * extra_u / det_a, rel=1e-12)
    assert dt[cv.PITCH_RATE] - dc[cv.PITCH_RATE] == pytest.approx(-wheels_s * extra_u / det_a, rel=1e-9)
    others = [k for k in range(cv.N_STATES) if k not in (cv.YAW_RATE, cv.ROLL_RATE, cv.V, cv.U, cv.PITCH_RATE)]
    assert np.max(np.abs((dt - dc)[others])) < 1e-12


def test_hitch_roll_models_move_the_ball_by_the_arm(baseline):
    head = cv.CaravanModel(baseline.replace(hitch_roll_model="coupling-head"))
    axis = cv.CaravanModel(baseline.replace(hitch_roll_model="roll-axis"))
    x = _moving_state(head)
    yc, yt = cv.hitch_kinematics(x, head), cv.hitch_kinematics(x, axis)
    arm = baseline.hitch_height - baseline.roll_axis_height
    assert yc[1] - yt[1] == pytest.approx(arm * x[cv.ROLL], rel=1e-12)   # yaw 0: inertial y = body y
    assert yc[4] - yt[4] == pytest.approx(arm * x[cv.ROLL_RATE], rel=1e-12)


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("hitch", cv.HITCH_ROLL_MODELS)
def test_link_force_power_equals_the_rate_of_energy(baseline, formulation, hitch):
    """The moment arms the equations give the link force match the ball's velocity (virtual work):
    dE/dt = F . v_ball at a rolling, pitching, side-slipping instant (no dissipation, no slip forces;
    level and not yawing, where the consistent equations' dropped products of small quantities
    vanish too)."""
    p = baseline.replace(damping_rate=0.0, tyre_vertical_damping=0.0, formulation=formulation,
                         hitch_roll_model=hitch)
    m = cv.CaravanModel(p, tyre=ZeroTyre())
    x = cv.caravan_initial_state(m, 20.0)
    x[cv.V], x[cv.ROLL_RATE], x[cv.PITCH_RATE], x[cv.W] = 0.3, 0.15, 0.05, 0.02
    # lateral and vertical link force (a longitudinal one would also meet the wheels' inertia
    # moment in pitch, which the equations keep without its longitudinal counterpart)
    f = np.array([0.0, 800.0, -m.s.nose_load - 200.0])
    rate, power = _energy_rate_and_link_power(x, f, m)            # yaw 0: caravan axes = inertial
    assert rate == pytest.approx(power, rel=1e-6)
    assert abs(power) > 100.0


def test_difference_vanishes_with_h1(baseline):
    """The formulations differ only through M_s h1: with the CoG on the roll axis they agree."""
    diffs = []
    for h1 in (0.4, 0.04, 0.0):
        p = baseline.replace(roll_axis_height=baseline.cog_height - max(h1, 1e-12), hitch_roll_model="coupling-head")
        mc = cv.CaravanModel(p.replace(formulation="consistent"), tyre=LinearTyre())
        mt = cv.CaravanModel(p.replace(formulation="thesis"), tyre=LinearTyre())
        x = _moving_state(mc)
        inp = cv.CaravanInputs(hitch_fy=300.0, hitch_fz=-mc.s.nose_load)
        diffs.append(np.max(np.abs(cv.caravan_derivatives(x, inp, mt) - cv.caravan_derivatives(x, inp, mc))))
    assert diffs[1] < 0.15 * diffs[0]       # linear in h1
    assert diffs[2] < 1e-6 * diffs[0]


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("yaw_rate", [0.0, 0.05])
@pytest.mark.parametrize("hitch", ["roll-axis", "through-ball"])
def test_energy_is_conserved_without_dissipation(baseline, formulation, yaw_rate, hitch):
    """No dampers, no slip forces: bounce, roll, pitch and yaw keep the energy of each formulation's
    T. (The consistent equations once lacked the longitudinal and yaw terms of their T's
    -M_s h1 u r phi: yawing, they then held energy to 1e-3 of the kinetic only.) Through the ball
    the roll and yaw rows share a product of inertia, which T must hold too."""
    p = baseline.replace(damping_rate=0.0, tyre_vertical_damping=0.0, formulation=formulation,
                         hitch_roll_model=hitch)
    m = cv.CaravanModel(p, tyre=ZeroTyre())
    k_ball = 2e5

    def energy(x):
        dz = cv.hitch_kinematics(x, m)[2] + p.hitch_height
        return cv.mechanical_energy(x, m) + m.s.nose_load * dz + 0.5 * k_ball * dz * dz

    def f(t, x):
        fz = -m.s.nose_load - k_ball * (cv.hitch_kinematics(x, m)[2] + p.hitch_height)
        return cv.caravan_derivatives(x, cv.CaravanInputs(hitch_fz=fz), m)

    x = cv.caravan_initial_state(m, 20.0)
    x[cv.Z] += 0.01
    x[cv.ROLL] = 0.02
    x[cv.PITCH] = -0.005
    x[cv.YAW_RATE] = yaw_rate
    e0 = energy(x)
    kinetic = 0.5 * m.s.total_mass * 20.0 ** 2
    worst = 0.0
    for i in range(400):
        x = integrate_rk4(f, i * 0.005, x, 0.005, 2.5e-4)
        worst = max(worst, abs(energy(x) - e0))
    # relative to the total kinetic energy (162 kJ); the disturbance itself is ~10 J
    assert worst / kinetic < 1e-7


def _undamped_at_25_rolling_yawing(baseline, formulation, pitch_rate, hitch="roll-axis"):
    """(parameters, model, state) of an undamped caravan without slip forces at 25 m/s, side-slipping,
    yawing (r 0.1 rad/s), rolled (0.03 rad) and rolling (0.2 rad/s), pitched and pitching."""
    p = baseline.replace(damping_rate=0.0, tyre_vertical_damping=0.0, formulation=formulation,
                         hitch_roll_model=hitch)
    m = cv.CaravanModel(p, tyre=ZeroTyre())
    x = cv.caravan_initial_state(m, 25.0)
    x[cv.V], x[cv.YAW_RATE], x[cv.ROLL], x[cv.ROLL_RATE] = 0.3, 0.1, 0.03, 0.2
    x[cv.PITCH], x[cv.PITCH_RATE], x[cv.W] = 0.01, pitch_rate, 0.02
    x[cv.FX1:] = 0.0
    return p, m, x


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("hitch", ["roll-axis", "through-ball"])
def test_a_rolling_yawing_caravan_exchanges_no_power_its_energy_does_not_hold(baseline, formulation, hitch):
    """At speed, yawing and rolling at once (u 25 m/s, r 0.1 rad/s, p 0.2 rad/s, phi 0.03 rad), with
    no force doing work: dE/dt was -M_s h1 u r p = -446 W for the consistent equations (their
    longitudinal and yaw rows were the thesis' T's); now zero to the finite difference."""
    p, m, x = _undamped_at_25_rolling_yawing(baseline, formulation, pitch_rate=0.05, hitch=hitch)
    rate, power = _energy_rate_and_link_power(x, np.zeros(3), m)
    scale = p.sprung_mass * m.s.h1 * 25.0 * 0.1 * 0.2
    assert power == 0.0 and scale > 400.0
    assert abs(rate) < 1e-3


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_a_pitching_caravan_pulled_back_by_the_link_takes_exactly_the_links_power(baseline, formulation):
    """At 25 m/s, decelerated by a drawbar force and pitching, rolled and yawing: dE/dt = F . v_ball.
    The pitch row carries the wheels' fore-aft inertia (the hubs move (h_s - R) theta with the body);
    before the longitudinal row carried its counterpart S dq/dt (and the pitch inertia their
    sum m_w (h_s - R)^2) the caravan took 52 W more than the link gave here."""
    p, m, x = _undamped_at_25_rolling_yawing(baseline, formulation, pitch_rate=0.3)
    f = np.array([-3000.0, 400.0, -m.s.nose_load - 300.0])
    rate, power = _energy_rate_and_link_power(x, f, m)
    assert abs(power) > 5e4
    assert rate == pytest.approx(power, abs=1e-3)


def test_unknown_formulation_is_named(baseline):
    with pytest.raises(ParameterError, match="formulation"):
        cv.CaravanModel(baseline.replace(formulation="newton"))


@pytest.mark.parametrize("factor", [1.0, 23.0])
def test_roll_stiffness_factor_keeps_the_springs_and_tyres_conservative(baseline, factor):
    """dE/dt = F . v_ball with the body rolled and the wheels at different heights and moving
    (both tyres on the road): the factor's forces derive from the energy mechanical_energy
    states. At rest, where the consistent equations' dropped products (phi u r) vanish."""
    p = baseline.replace(damping_rate=0.0, tyre_vertical_damping=0.0, roll_stiffness_factor=factor)
    m = cv.CaravanModel(p, tyre=ZeroTyre())
    x = cv.caravan_initial_state(m, 0.0)
    x[cv.ROLL], x[cv.ROLL_RATE], x[cv.W] = 0.002, 0.15, 0.02
    x[cv.ZW1] += 0.0002
    x[cv.ZW2] -= 0.0001
    x[cv.ZWD1], x[cv.ZWD2] = 0.05, -0.03
    f = np.array([0.0, 800.0, -m.s.nose_load - 200.0])
    rate, power = _energy_rate_and_link_power(x, f, m)
    assert rate == pytest.approx(power, rel=1e-6)
    assert abs(power) > 10.0


def test_roll_stiffness_factor_scales_roll_and_leaves_bounce(baseline):
    """Body roll against fixed wheels and wheels moving in opposition: the springs' restoring forces
    scale with the factor; the body and wheels moving together (bounce) do not change at all."""
    def accelerations(factor, dphi=0.0, dz_wheels=(0.0, 0.0), dz_body=0.0):
        m = cv.CaravanModel(baseline.replace(roll_stiffness_factor=factor), tyre=ZeroTyre())
        x = cv.caravan_initial_state(m, 20.0)
        x[cv.ROLL] += dphi
        x[cv.ZW1] += dz_wheels[0]
        x[cv.ZW2] += dz_wheels[1]
        x[cv.Z] += dz_body
        inp = cv.CaravanInputs(hitch_fz=-m.s.nose_load)
        return cv.caravan_derivatives(x, inp, m) - cv.caravan_derivatives(cv.caravan_initial_state(m, 20.0), inp, m)
    roll1, roll4 = accelerations(1.0, dphi=0.01), accelerations(4.0, dphi=0.01)
    gravity = baseline.sprung_mass * baseline.gravity * cv.caravan_statics(baseline).h1 * math.sin(0.01)
    springs = 2 * baseline.spring_rate * (0.5 * baseline.suspension_track) ** 2 * 0.01
    # the roll acceleration follows gravity's moment less the springs' (four times as large)
    assert roll4[cv.ROLL_RATE] / roll1[cv.ROLL_RATE] == pytest.approx(
        (gravity - 4 * springs) / (gravity - springs), rel=1e-9)
    # wheels moving in opposition: the springs' pull on the wheel (its acceleration less the
    # tyre's, which the factor leaves) and the roll moment on the body both scale with it
    tyre_part = -baseline.tyre_vertical_stiffness * 0.002 / baseline.unsprung_mass   # the tyre's push back
    anti1 = accelerations(1.0, dz_wheels=(0.002, -0.002))
    anti4 = accelerations(4.0, dz_wheels=(0.002, -0.002))
    assert anti4[cv.ZWD1] - tyre_part == pytest.approx(4 * (anti1[cv.ZWD1] - tyre_part), rel=1e-9)
    assert anti4[cv.ROLL_RATE] == pytest.approx(4 * anti1[cv.ROLL_RATE], rel=1e-9)
    bounce1 = accelerations(1.0, dz_wheels=(0.002, 0.002), dz_body=0.003)
    bounce4 = accelerations(4.0, dz_wheels=(0.002, 0.002), dz_body=0.003)
    assert np.array_equal(bounce1, bounce4) and abs(bounce1[cv.W]) > 0.0


def _through_ball_tilt(p):
    """sin of the roll axis' inclination from the ball down to roll_axis_height below the sprung CoG."""
    rise = p.hitch_height - p.roll_axis_height
    return rise / math.hypot(rise, cv.caravan_statics(p).sprung_cog_behind_hitch)


def test_through_the_ball_a_rolled_caravan_running_straight_steers_its_axle_away_from_the_lean(baseline):
    """Rolled right side down (phi 0.05) and running straight at 20 m/s: on the inclined axis the axle
    has turned nose-left by sin(eps) phi, so both tyres slip by that angle and push left; on the
    horizontal axis they do not slip."""
    results, rates = {}, {}
    for hitch in ("roll-axis", "through-ball"):
        m = cv.CaravanModel(baseline.replace(hitch_roll_model=hitch), tyre=LinearTyre())
        x = cv.caravan_initial_state(m, 20.0)
        x[cv.ROLL] = 0.05
        wheels = [0.0] * 12
        rates[hitch] = cv.caravan_derivatives(x, cv.CaravanInputs(hitch_fz=-m.s.nose_load), m, wheels)
        results[hitch] = wheels
    tilt = _through_ball_tilt(baseline)
    assert 0.07 < tilt < 0.10                        # 4.8 degrees with Appendix F's data
    assert results["roll-axis"][2:4] == [0.0, 0.0]
    assert results["through-ball"][2] == pytest.approx(tilt * 0.05, rel=1e-12)
    assert results["through-ball"][3] == pytest.approx(tilt * 0.05, rel=1e-12)
    assert all(rate < 0.0 for rate in rates["through-ball"][cv.FY1:cv.FY2 + 1])   # side forces grow leftward


def test_through_a_ball_on_the_roll_axis_height_the_axis_is_horizontal_again(baseline):
    """With the ball at the roll axis' height the inclined axis is the horizontal one: the derivative
    of a rolling, yawing, slipping caravan is the roll-axis model's."""
    level = baseline.replace(hitch_height=baseline.roll_axis_height)
    ma = cv.CaravanModel(level.replace(hitch_roll_model="roll-axis"), tyre=LinearTyre())
    mb = cv.CaravanModel(level.replace(hitch_roll_model="through-ball"), tyre=LinearTyre())
    x = _moving_state(ma)
    x[cv.FY1], x[cv.FX2], x[cv.MZ1] = -400.0, 150.0, 30.0
    inp = cv.CaravanInputs(hitch_fy=300.0, hitch_fz=-ma.s.nose_load)
    assert np.array_equal(cv.caravan_derivatives(x, inp, mb), cv.caravan_derivatives(x, inp, ma))


def test_through_the_ball_a_caravan_with_its_cog_ahead_of_the_ball_is_refused(baseline):
    with pytest.raises(ParameterError, match="through-ball"):
        cv.CaravanModel(baseline.replace(hitch_roll_model="through-ball", hitch_to_cog=0.1, hitch_to_axle=2.0))


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("hitch", cv.HITCH_ROLL_MODELS)
def test_the_tyre_forces_power_is_what_their_contact_points_take(baseline, formulation, hitch):
    """Undamped, at 25 m/s, side-slipping, yawing and rolling (upright at this instant: the axle is
    not turned), with the lagged tyre forces and aligning moments acting and a stabiliser's yaw
    moment on the drawbar: dE/dt equals the power of the tyre forces at their contact points,
    F_x (V_x - omega R) + F_y V_y + M_z times the axle's yaw rate, plus the moment times the
    drawbar's yaw rate; through the ball both turn at r - sin(eps) p. So the roll row's share of
    the axle's tyre moments and of the link's moment has the sign the inclined axis gives."""
    p = baseline.replace(damping_rate=0.0, tyre_vertical_damping=0.0, formulation=formulation,
                         hitch_roll_model=hitch)
    m = cv.CaravanModel(p, tyre=ZeroTyre())
    x = cv.caravan_initial_state(m, 25.0)
    x[cv.V], x[cv.YAW_RATE], x[cv.ROLL_RATE] = 0.3, 0.1, 0.2
    x[cv.OMEGA1] *= 1.01
    x[cv.FX1:cv.MZ2 + 1] = [300.0, -200.0, -900.0, -700.0, 60.0, 40.0]
    inputs = cv.CaravanInputs(hitch_fz=-m.s.nose_load, hitch_mz=250.0)
    wheels = [0.0] * 12
    dx = cv.caravan_derivatives(x, inputs, m, wheels)
    rate = float(central_jacobian(lambda y: cv.mechanical_energy(y, m), x).ravel() @ dx)
    drawbar_rate = cv.drawbar_yaw(x, m)[1]
    link_power = inputs.hitch_mz * drawbar_rate + inputs.hitch_fz * cv.hitch_kinematics(x, m)[5]
    fz, kappa, alpha = wheels[0:2], wheels[4:6], wheels[2:4]
    half_bt, l_ax = 0.5 * p.tyre_track, m.s.cog_to_axle
    axle_yaw_rate = x[cv.YAW_RATE] - m.roll_axis_sin * x[cv.ROLL_RATE]
    assert drawbar_rate == axle_yaw_rate       # the trailing arms hold the axle square to the body
    power = 0.0
    for i, side in ((0, -1.0), (1, 1.0)):
        vx = x[cv.U] + side * half_bt * axle_yaw_rate           # right wheel (1) at y = +B_t/2
        vy = x[cv.V] - x[cv.YAW_RATE] * l_ax
        rolling = x[cv.OMEGA1 + i] * (p.tyre_free_radius - fz[i] / p.tyre_vertical_stiffness)
        power += x[cv.FX1 + i] * (vx - rolling) + x[cv.FY1 + i] * vy + x[cv.MZ1 + i] * axle_yaw_rate
        assert kappa[i] == pytest.approx((rolling - vx) / vx, rel=1e-9)     # the same contact velocities
        assert alpha[i] == pytest.approx(math.atan2(vy, vx), rel=1e-9)
    assert abs(power) > 300.0
    assert rate == pytest.approx(power + link_power, rel=1e-6, abs=1e-3)


def test_through_the_ball_the_drawbar_turns_away_from_the_roll(baseline):
    """The link sees the drawbar's heading: on the inclined axis a roll phi turns it nose-left by
    sin(eps) phi (its rate by sin(eps) p); on the horizontal axis it is the frame's."""
    for hitch, tilt in (("roll-axis", 0.0), ("through-ball", _through_ball_tilt(baseline))):
        m = cv.CaravanModel(baseline.replace(hitch_roll_model=hitch))
        x = _moving_state(m)
        x[cv.YAW] = 0.1
        out = cv.caravan_state_outputs(x, m)
        assert out["yaw"] == pytest.approx(0.1 - tilt * x[cv.ROLL], rel=1e-12, abs=1e-15)
        assert out["yaw_rate"] == pytest.approx(x[cv.YAW_RATE] - tilt * x[cv.ROLL_RATE], rel=1e-12)
