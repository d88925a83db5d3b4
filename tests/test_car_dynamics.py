"""Car physics core: straight running, energy, steady cornering, understeer, wheel spin, hitch power."""
import dataclasses
import math

import numpy as np
import pytest

from analysis.linear import central_jacobian
from tyre_stubs import ZeroTyre
from vehicle_physics import car as c
from vehicle_physics.integrators import integrate_rk4

NOSE_LOAD = 545.6


@pytest.fixture(scope="module")
def baseline():
    return c.CarParameters.baseline()


@pytest.fixture(scope="module")
def model(baseline):
    return c.CarModel(baseline)


def simulate(model, x0, inputs_of_t, t_end, h_max, dt=0.05):
    """RK4 in sub-steps <= h_max; returns the state at t_end."""
    x = x0
    n = int(round(t_end / dt))
    for k in range(n):
        x = integrate_rk4(lambda t, y: model.derivatives(t, y, inputs_of_t(t)), k * dt, x, dt, h_max)
    return x


def steady_turn(p, speed, swa, t_end=4.0, h_max=2e-3, tyres=None):
    """Trim at `speed`, ramp the steering wheel to `swa` over 0.5 s, hold; state and outputs at t_end."""
    m = c.CarModel(p, tyres=tyres)
    x0, torque = c.car_initial_state(m, speed)
    x = simulate(m, x0, lambda t: c.CarInputs(swa * min(t / 0.5, 1.0), torque), t_end, h_max)
    return x, m.outputs(x, c.CarInputs(swa, torque)), m


def test_straight_running_from_trim_neither_drifts_nor_settles(baseline, model):
    x0, torque = c.car_initial_state(model, 25.0, hitch_fz=NOSE_LOAD)
    inp = c.CarInputs(drive_torque=torque, hitch_fz=NOSE_LOAD)
    x = simulate(model, x0, lambda t: inp, 10.0, 1e-3, dt=0.5)
    for i in (c.Y, c.YAW, c.V, c.YAW_RATE, c.ROLL, c.ROLL_RATE):
        assert abs(x[i]) < 1e-9, c.STATE_NAMES[i]
    assert x[c.X] - x0[c.X] == pytest.approx(250.0, abs=1e-6)
    assert x[c.U] == pytest.approx(25.0, abs=1e-9)
    vertical = [c.Z, c.ZW1, c.ZW2, c.ZW3, c.ZW4]
    assert np.max(np.abs(x[vertical] - x0[vertical])) < 1e-4        # < 0.1 mm
    assert abs(x[c.PITCH] - x0[c.PITCH]) < 1e-6


def test_free_oscillation_conserves_mechanical_energy(baseline):
    """No dampers, no tyre damping, no slip forces, no drag: bounce/roll/pitch/wheel hop keep their energy.

    The energy includes the nonlinear spring polynomials' potential and the
    anti-roll springs. Tolerance: what RK4 achieves -- the error must fall
    with the step at least as h^4 (it is the integrator's, not the model's)."""
    zero = {f.name: 0.0 for f in dataclasses.fields(baseline)
            if f.name.startswith("damper_") and not f.name.startswith("damper_ratio")}
    p = baseline.replace(tyre_vertical_damping=0.0, frontal_area=0.0, **zero)
    m = c.CarModel(p, tyres=(ZeroTyre(),) * 4)
    d = m.d
    x = np.zeros(c.N_STATES)
    x[c.U], x[c.V], x[c.YAW_RATE] = 10.0, 0.3, 0.1
    x[c.Z] = d.z_sprung + 0.02                       # 20 mm bounce, pitch, 1.7 deg roll
    x[c.PITCH] = d.design_pitch + 0.01
    x[c.ROLL] = 0.03
    x[c.W], x[c.ROLL_RATE] = 0.1, 0.2
    radii = (d.loaded_radius_front,) * 2 + (d.loaded_radius_rear,) * 2
    for i, r in enumerate(radii):
        x[c.ZW1 + i] = -r + 0.003 * i
        x[c.OMEGA1 + i] = 10.0 / r
    e0 = c.mechanical_energy(x, m)
    # the disturbance's energy, for scale: energy above the design state at rest
    rest = np.zeros(c.N_STATES)
    rest[c.Z], rest[c.PITCH] = d.z_sprung, d.design_pitch
    for i, r in enumerate(radii):
        rest[c.ZW1 + i] = -r
    scale = c.mechanical_energy(x, m) - c.mechanical_energy(rest, m) \
        - 0.5 * d.total_mass * (10.0 ** 2) - 0.5 * p.wheel_spin_inertia * sum((10.0 / r) ** 2 for r in radii)
    assert scale > 100.0     # J: a real oscillation
    inp = c.CarInputs()
    errors = []
    for h in (1e-3, 5e-4):
        y, worst = x.copy(), 0.0
        for k in range(150):
            y = integrate_rk4(lambda t, z: m.derivatives(t, z, inp), k * 0.02, y, 0.02, h)
            worst = max(worst, abs(c.mechanical_energy(y, m) - e0))
        errors.append(worst)
    assert errors[1] < 1e-7 * scale
    assert errors[0] / errors[1] > 12.0              # RK4: error falls like h^4 (ratio 16)
    assert abs(y[c.ROLL]) > 1e-3                     # still oscillating after 3 s


def test_a_rolling_pitched_yawing_car_exchanges_no_power_its_energy_does_not_hold(baseline):
    """At 25 m/s, rolled, pitched, yawing, rolling and pitching at once, with no force doing work
    (no slip forces, dampers or drag): dE/dt along the equations is zero to the finite difference.
    Before the longitudinal, lateral and yaw rows carried the rates of T's -E u r phi and
    S v r dtheta (docs/car.md) it was -298 W here (about -E u r p); each of those terms' signs
    moves it by tens of watts."""
    zero = {f.name: 0.0 for f in dataclasses.fields(baseline)
            if f.name.startswith("damper_") and not f.name.startswith("damper_ratio")}
    p = baseline.replace(tyre_vertical_damping=0.0, frontal_area=0.0, **zero)
    m = c.CarModel(p, tyres=(ZeroTyre(),) * 4)
    x, _ = c.car_initial_state(m, 25.0)
    x[c.V], x[c.YAW_RATE], x[c.ROLL], x[c.ROLL_RATE] = 0.3, 0.1, 0.03, 0.2
    x[c.PITCH] += 0.01
    x[c.PITCH_RATE], x[c.W] = 0.05, 0.02
    x[c.FX1:] = 0.0
    f = m.derivatives(0.0, x, c.CarInputs())
    grad = central_jacobian(lambda y: c.mechanical_energy(y, m), x).ravel()
    scale = m.d.rolling_moment * 25.0 * 0.1 * 0.2
    assert scale > 250.0
    assert abs(grad @ f) < 1e-3          # W: what the finite difference leaves (3e-5 W measured)


def kinematics_off_changes(p):
    """Compliance steer, bump steer and camber zeroed; roll 100x stiffer; no pneumatic trail."""
    changes = {"roll_stiffness_front": 100 * p.roll_stiffness_front,
               "roll_stiffness_rear": 100 * p.roll_stiffness_rear, "aligning_moment_scale": 0.0}
    for ax in ("front", "rear"):
        for k in range(3):
            changes[f"toe_{ax}_{k}"] = 0.0
            changes[f"camber_{ax}_{k}"] = 0.0
        changes[f"steer_per_side_force_{ax}"] = 0.0
        changes[f"toe_per_longitudinal_force_{ax}"] = 0.0
        changes[f"toe_per_longitudinal_force_{ax}_2"] = 0.0
    return changes


def _kinematics_off(p):
    return p.replace(**kinematics_off_changes(p))


@pytest.mark.parametrize("speed", [10.0, 20.0])
def test_steady_cornering_matches_the_linear_bicycle_model(baseline, speed):
    """Low lateral acceleration (< 0.15 g), kinematics off: yaw-rate gain and side slip within 5 %.

    Bicycle model: axle cornering stiffness = 2 x the tyre's at the static
    wheel load; K = (M/l)(b/C_f - a/C_r); r/delta = u/(l + K u^2);
    beta = r (b/u - a M u/(l C_r)). The pneumatic trail is switched off (the
    bicycle model has no aligning moment); load transfer and the track make
    the remaining difference (measured < 1 %)."""
    p = _kinematics_off(baseline)
    swa = math.radians(10.0)
    x, out, m = steady_turn(p, speed, swa)
    d, tyre = m.d, m.tyres[1]
    cf = 2 * tyre.cornering_stiffness(d.wheel_load_front)
    cr = 2 * tyre.cornering_stiffness(d.wheel_load_rear)
    mass, l, a = d.total_mass, p.wheelbase, p.front_axle_to_cog
    b = l - a
    u = x[c.U]
    delta = swa / p.steering_ratio
    k_us = mass / l * (b / cf - a / cr)
    r_bic = u * delta / (l + k_us * u * u)
    beta_bic = r_bic * (b / u - a * mass * u / (l * cr))
    assert abs(out["lateral_acceleration"]) < 0.15 * 9.81
    assert x[c.YAW_RATE] == pytest.approx(r_bic, rel=0.015)
    assert x[c.V] / u == pytest.approx(beta_bic, rel=0.015)
    # steady: no yaw acceleration left
    assert abs(m.derivatives(0.0, x, c.CarInputs(swa))[c.YAW_RATE]) < 1e-3


def test_the_full_car_understeers(baseline):
    """Understeer measure: steering-wheel angle / ratio - l/R (R = u/r) against a_y at 20 m/s.

    Positive and growing with lateral acceleration = understeer (thesis fig.
    6.5: "the car alone exhibits an understeer characteristic")."""
    rows = []
    for swa_deg in (20.0, 40.0, 60.0):
        x, out, _ = steady_turn(baseline, 20.0, math.radians(swa_deg), t_end=3.0)
        radius = x[c.U] / x[c.YAW_RATE]
        rows.append((out["lateral_acceleration"], math.radians(swa_deg) / baseline.steering_ratio
                     - baseline.wheelbase / radius))
    ay = np.array([r[0] for r in rows])
    us = np.array([r[1] for r in rows])
    assert np.all(us > 0.0)
    assert np.all(np.diff(us) > 0.0) and np.all(np.diff(ay) > 0.0)
    gradient = np.polyfit(ay / 9.81, np.degrees(us), 1)[0]      # deg per g
    # More than the tyres alone give (bicycle model at the static axle loads): Appendix F's
    # compliance and roll steer add understeer on top of the axles' cornering stiffnesses.
    m = c.CarModel(baseline)
    d, tyre = m.d, m.tyres[1]
    cf, cr = 2 * tyre.cornering_stiffness(d.wheel_load_front), 2 * tyre.cornering_stiffness(d.wheel_load_rear)
    a = baseline.front_axle_to_cog
    b = baseline.wheelbase - a
    tyres_only = math.degrees(d.total_mass / baseline.wheelbase * (b / cf - a / cr)) * 9.81
    assert tyres_only > 0.0 and gradient > tyres_only


def test_free_rolling_wheels_have_no_longitudinal_slip(baseline, model):
    x0, torque = c.car_initial_state(model, 25.0)
    out = model.outputs(x0, c.CarInputs(drive_torque=torque))
    for i in (1, 2):                                  # undriven front wheels
        assert abs(out[f"slip_ratio_{i}"]) < 1e-9
        assert abs(out[f"tyre_fx_{i}"]) < 1e-6
    for i in (3, 4):                                  # driven rear wheels: drive slip against the drag
        assert out[f"slip_ratio_{i}"] > 0.0
    # no drag, no pull: all four roll free
    p = baseline.replace(frontal_area=0.0, toe_front_0=0.0, toe_front_1=0.0, toe_front_2=0.0,
                         toe_rear_0=0.0, toe_rear_1=0.0, toe_rear_2=0.0)
    m = c.CarModel(p, tyres=model.tyres)
    x0, torque = c.car_initial_state(m, 25.0)
    out = m.outputs(x0, c.CarInputs(drive_torque=torque))
    assert abs(torque) < 1e-6
    for i in range(1, 5):
        assert abs(out[f"slip_ratio_{i}"]) < 1e-9


def test_drive_torque_step_gives_the_predicted_slip_and_acceleration(baseline, model):
    """+200 N m: a = (T / R_rear - drag) / (M + sum I_w / R^2); rear slip = F_x / C_x(F_z).

    C_x from the tyre's longitudinal stiffness at the wheel's current load.
    Tolerances: 0.5 % on the acceleration (pitch and lag transients have
    decayed after 1.5 s), 2 % on the slip (the Magic Formula is 0.4 % below
    its tangent at this slip)."""
    x0, torque = c.car_initial_state(model, 20.0)
    total = torque + 200.0
    inp = c.CarInputs(drive_torque=total)
    x = simulate(model, x0, lambda t: inp, 1.5, 1e-3)
    out = model.outputs(x, inp)
    d, p = model.d, baseline
    u = x[c.U]
    radii = [p.tyre_free_radius - (x[c.ZW1 + i] + p.tyre_free_radius) for i in range(4)]
    drag = 0.5 * p.air_density * p.frontal_area * p.drag_coefficient * u * u
    m_eff = d.total_mass + sum(p.wheel_spin_inertia / r ** 2 for r in radii)
    a_pred = (total / radii[2] - drag) / m_eff
    assert out["longitudinal_acceleration"] == pytest.approx(a_pred, rel=5e-3)
    assert a_pred > 0.1
    for i in (3, 4):
        fx = 0.5 * total / radii[i - 1] - p.wheel_spin_inertia * a_pred / radii[i - 1] ** 2
        cx = model.tyres[i - 1].longitudinal_stiffness(out[f"wheel_load_{i}"])
        assert out[f"slip_ratio_{i}"] == pytest.approx(fx / cx, rel=6e-3)
    for i in (1, 2):   # front wheels: only the spin-up torque
        assert abs(out[f"slip_ratio_{i}"]) < 1e-3


def test_hitch_velocity_and_power_are_consistent(baseline):
    """The ball velocity is the rate of the ball position, and the link does power F . v_ball + M_z r.

    With slip forces, damping and drag removed the energy changes only by the
    link's power: checks that the hitch terms of the equations of motion use
    the moment arms of the ball position (virtual work)."""
    zero = {f.name: 0.0 for f in dataclasses.fields(baseline)
            if f.name.startswith("damper_") and not f.name.startswith("damper_ratio")}
    p = baseline.replace(tyre_vertical_damping=0.0, frontal_area=0.0, **zero)
    m = c.CarModel(p, tyres=(ZeroTyre(),) * 4)
    x0, _ = c.car_initial_state(m, 15.0)
    rng = np.random.default_rng(3)
    x = x0.copy()
    x[[c.V, c.YAW_RATE, c.PITCH_RATE, c.ROLL_RATE, c.W]] += rng.normal(0, 0.05, 5)
    x[[c.PITCH, c.ROLL, c.YAW]] += rng.normal(0, 0.02, 3)
    inp = c.CarInputs(hitch_fx=-800.0, hitch_fy=1200.0, hitch_fz=700.0, hitch_mz=150.0)
    f = m.derivatives(0.0, x, inp)
    eps = 1e-7
    pos0 = np.array(c.hitch_kinematics(x, m)[:3])
    pos1 = np.array(c.hitch_kinematics(x + eps * f, m)[:3])
    vel = np.array(c.hitch_kinematics(x, m)[3:])
    assert (pos1 - pos0) / eps == pytest.approx(vel, abs=1e-5)
    # power: dE/dt along the motion = F_ball . v_ball (inertial, F rotated) + M_z r
    e0 = c.mechanical_energy(x, m)
    grad = np.array([(c.mechanical_energy(x + eps * np.eye(c.N_STATES)[j], m) - e0) / eps
                     for j in range(c.N_STATES)])
    psi = x[c.YAW]
    fxi = inp.hitch_fx * math.cos(psi) - inp.hitch_fy * math.sin(psi)
    fyi = inp.hitch_fx * math.sin(psi) + inp.hitch_fy * math.cos(psi)
    power = fxi * vel[0] + fyi * vel[1] + inp.hitch_fz * vel[2] + inp.hitch_mz * x[c.YAW_RATE]
    assert grad @ f == pytest.approx(power, rel=1e-4, abs=0.05)


def test_the_outputs_computed_are_the_outputs_declared_and_no_others():
    """CAR_OUTPUTS and CARAVAN_OUTPUTS are what the FMUs publish: an output computed and not declared
    was thrown away (the wheel speeds and ride-height changes were), one declared and not computed
    would be read as missing. The trim's drive torque and nose load are the FMUs' to fill."""
    from vehicle_physics import caravan as cv
    model = c.CarModel(c.CarParameters.baseline())
    x, torque = c.car_initial_state(model, 20.0, hitch_fz=545.6)
    out = c.car_outputs(x, c.CarInputs(0.0, torque, 0.0, 0.0, 0.0, 545.6, 0.0, 0.0, 0.0), model)
    assert set(out) | {"trim_drive_torque"} == {n for n, _, _ in c.CAR_OUTPUTS}
    # rolling at 20 m/s on a radius between the loaded and the free one
    assert all(0.9 * model.p.tyre_free_radius < 20.0 / out[f"wheel_speed_{i}"] < model.p.tyre_free_radius
               for i in range(1, 5))
    m = cv.CaravanModel(cv.CaravanParameters.baseline())
    xc = cv.caravan_initial_state(m, 20.0)
    outc = cv.caravan_outputs(xc, cv.CaravanInputs(hitch_fz=-m.s.nose_load), m)
    assert set(outc) | {"static_nose_load"} == {n for n, _, _ in cv.CARAVAN_OUTPUTS}
