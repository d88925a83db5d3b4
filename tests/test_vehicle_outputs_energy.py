"""What the vehicles publish beside their derivatives, against its definition: the accelerations
(the rate of the CoG's road velocity, in body axes), the bounce (from the static state), the tyre
loads the integrators watch (the same as the derivative's), and the mechanical energy the
conservation tests use (zero at rest in the static state; the wheels' spin and the caravan's
rolled-CoG term as the kinetic energy has them). Found needed by the sign-flip sweep
(scripts/sign_mutants.py): a flipped sign in any of these passed every physics test."""
import math

import numpy as np
import pytest

from vehicle_physics import car as cr
from vehicle_physics import caravan as cv

CAR = cr.CarModel(cr.CarParameters())
CARAVAN = cv.CaravanModel(cv.CaravanParameters())
CAR_INPUTS = cr.CarInputs(0.03, 150.0, 0.0, -120.0, 300.0, 545.6, 20.0, 0.0, 0.0)
CARAVAN_INPUTS = cv.CaravanInputs(150.0, -300.0, -545.6, -20.0, 0.0)


def _car_state():
    x, _ = cr.car_initial_state(CAR, 25.0, hitch_fz=545.6, yaw=0.6)
    x = x.copy()
    x[[cr.V, cr.YAW_RATE, cr.ROLL, cr.ROLL_RATE, cr.W, cr.Z]] += (0.8, 0.25, 0.04, 0.3, 0.07, 0.01)
    x[cr.ZWD1:cr.ZWD1 + 4] += (0.1, -0.2, 0.05, 0.15)
    x[cr.ZW1:cr.ZW1 + 4] += (0.004, -0.003, 0.002, 0.001)
    return x


def _caravan_state():
    x = cv.caravan_initial_state(CARAVAN, 25.0, yaw=0.55).copy()
    x[[cv.V, cv.YAW_RATE, cv.ROLL, cv.ROLL_RATE, cv.W, cv.Z]] += (-0.6, -0.2, 0.05, -0.35, -0.06, 0.008)
    x[cv.ZWD1] += 0.12
    x[cv.ZWD2] -= 0.09
    x[cv.ZW1] += 0.003
    return x


def _road_velocity(x, index):
    u, v, psi = x[index.U], x[index.V], x[index.YAW]
    return np.array([u * math.cos(psi) - v * math.sin(psi), u * math.sin(psi) + v * math.cos(psi)])


@pytest.mark.parametrize("vehicle", ["car", "caravan"])
def test_the_accelerations_are_the_rate_of_the_cog_velocity_in_body_axes(vehicle):
    if vehicle == "car":
        x, index = _car_state(), cr
        dx = cr.car_derivatives(x, CAR_INPUTS, CAR)
        out = cr.car_outputs(x, CAR_INPUTS, CAR)
    else:
        x, index = _caravan_state(), cv
        dx = cv.caravan_derivatives(x, CARAVAN_INPUTS, CARAVAN)
        out = cv.caravan_outputs(x, CARAVAN_INPUTS, CARAVAN)
    eps = 1e-5
    rate = (_road_velocity(x + eps * dx, index) - _road_velocity(x - eps * dx, index)) / (2.0 * eps)
    psi = x[index.YAW]
    body = np.array([[math.cos(psi), math.sin(psi)], [-math.sin(psi), math.cos(psi)]]) @ rate
    assert abs(body[1]) > 0.5
    assert out["lateral_acceleration"] == pytest.approx(body[1], rel=1e-6)
    if vehicle == "car":
        assert abs(body[0]) > 0.01
        assert out["longitudinal_acceleration"] == pytest.approx(body[0], rel=1e-6)


def test_the_bounce_is_measured_from_the_static_state():
    x, _ = cr.car_initial_state(CAR, 0.0)
    assert cr.car_state_outputs(x, CAR)["bounce"] == pytest.approx(0.0, abs=1e-9)
    x[cr.Z] += 0.02
    assert cr.car_state_outputs(x, CAR)["bounce"] == pytest.approx(0.02, abs=1e-9)
    x = cv.caravan_initial_state(CARAVAN, 0.0)
    assert cv.caravan_state_outputs(x, CARAVAN)["bounce"] == 0.0
    x[cv.Z] -= 0.03
    assert cv.caravan_state_outputs(x, CARAVAN)["bounce"] == pytest.approx(-0.03, abs=1e-12)


def test_the_tyre_loads_the_integrators_watch_are_the_derivative_s():
    x = _car_state()
    out = cr.car_outputs(x, CAR_INPUTS, CAR)
    loads = cr.car_tyre_loads(x, CAR.p)
    assert loads == pytest.approx([out[f"wheel_load_{i}"] for i in range(1, 5)], rel=1e-12)
    assert len(set(round(f) for f in loads)) == 4               # four different deflections and rates
    x = _caravan_state()
    out = cv.caravan_outputs(x, CARAVAN_INPUTS, CARAVAN)
    loads = cv.caravan_tyre_loads(x, CARAVAN.p)
    assert loads == pytest.approx([out["tyre_load_1"], out["tyre_load_2"]], rel=1e-12)
    assert abs(loads[0] - loads[1]) > 100.0


def test_at_rest_in_the_static_state_only_the_tyres_hold_energy():
    """The potentials are zero at the design state (the car alone, standing), the tyres' measured from
    the free tyre; the caravan's alike at its static state."""
    standing, _ = cr.car_initial_state(CAR, 0.0)
    deflections = standing[cr.ZW1:cr.ZW1 + 4] + CAR.p.tyre_free_radius
    assert np.all(deflections > 0.01)
    tyres = 0.5 * CAR.p.tyre_vertical_stiffness * float(np.sum(deflections ** 2))
    assert cr.mechanical_energy(standing, CAR) == pytest.approx(tyres, rel=1e-9)
    still = cv.caravan_initial_state(CARAVAN, 0.0)
    deflections = np.array([still[cv.ZW1], still[cv.ZW2]]) + CARAVAN.p.tyre_free_radius
    assert np.all(deflections > 0.01)
    tyres = 0.5 * CARAVAN.p.tyre_vertical_stiffness * float(np.sum(deflections ** 2))
    assert cv.mechanical_energy(still, CARAVAN) == pytest.approx(tyres, rel=1e-9)


def test_the_wheels_spin_energy_is_theirs():
    standing, _ = cr.car_initial_state(CAR, 0.0)
    spinning = standing.copy()
    spinning[cr.OMEGA1:cr.OMEGA1 + 4] = (10.0, 20.0, 30.0, 40.0)
    added = cr.mechanical_energy(spinning, CAR) - cr.mechanical_energy(standing, CAR)
    assert added == pytest.approx(0.5 * CAR.p.wheel_spin_inertia * (100 + 400 + 900 + 1600), rel=1e-9)
    still = cv.caravan_initial_state(CARAVAN, 0.0)
    spinning = still.copy()
    spinning[cv.OMEGA1], spinning[cv.OMEGA2] = 10.0, 30.0
    added = cv.mechanical_energy(spinning, CARAVAN) - cv.mechanical_energy(still, CARAVAN)
    assert added == pytest.approx(0.5 * CARAVAN.p.wheel_spin_inertia * (100 + 900), rel=1e-9)


@pytest.mark.parametrize("formulation", ["consistent", "thesis"])
def test_the_caravan_s_rolled_cog_term_is_the_formulation_s(formulation):
    """Moving forward while yawing and rolled: the consistent kinetic energy has -M_s h1 phi u r
    (the rolled CoG's forward velocity), the thesis' leaves it out (docs/model.md); the lateral
    velocity and roll rate couple by +M_s h1 v p in both."""
    import dataclasses
    m = cv.CaravanModel(dataclasses.replace(cv.CaravanParameters(), formulation=formulation))
    rolled = cv.caravan_initial_state(m, 0.0)
    rolled[cv.ROLL] = 0.05
    moving = rolled.copy()
    u, r = 20.0, 0.3
    moving[cv.U], moving[cv.YAW_RATE] = u, r
    free = (0.5 * m.s.total_mass * u * u + 0.5 * m.p.yaw_inertia * r * r
            + m.wheel_pitch_moment * (moving[cv.V] * r * moving[cv.PITCH]))
    coupling = cv.mechanical_energy(moving, m) - cv.mechanical_energy(rolled, m) - free
    expected = 0.0 if formulation == "thesis" else -m.p.sprung_mass * m.s.h1 * 0.05 * u * r
    assert coupling == pytest.approx(expected, abs=1e-9 * abs(free))
    sliding = rolled.copy()
    sliding[cv.V], sliding[cv.ROLL_RATE] = 0.7, 0.4
    coupling = (cv.mechanical_energy(sliding, m) - cv.mechanical_energy(rolled, m)
                - 0.5 * m.s.total_mass * 0.49 - 0.5 * (m.p.roll_inertia + m.p.sprung_mass * m.s.h1 ** 2) * 0.16)
    assert coupling == pytest.approx(m.p.sprung_mass * m.s.h1 * 0.7 * 0.4, rel=1e-9)


@pytest.mark.parametrize("key,shift", [("PHX1", 0.004), ("PHX1", -0.006), ("PVX1", 0.01)])
def test_a_caravan_tyre_with_a_longitudinal_offset_starts_free_rolling(tmp_path, key, shift):
    """A tyre whose F_x is not zero at zero slip (a horizontal shift PHX1, a vertical one PVX1) starts
    at the slip where it is zero, spinning so that its slip is that one: the spins and the lag
    forces start steady."""
    from vehicle_physics.parameters import data_file
    from vehicle_physics.tyre.magic_formula import MagicFormulaTyre
    text = data_file(CARAVAN.p.tyre_file).read_text()
    line = f"\n{key}                     = 0\n"
    assert line in text
    path = tmp_path / "shifted.tir"
    path.write_text(text.replace(line, f"\n{key}                     = {shift}\n"))
    tyre = MagicFormulaTyre.from_tir(path)
    m = cv.CaravanModel(CARAVAN.p, tyre=tyre)
    x = cv.caravan_initial_state(m, 25.0)
    dx = cv.caravan_derivatives(x, cv.CaravanInputs(0.0, 0.0, -m.s.nose_load, 0.0, 0.0), m)
    slip = x[cv.OMEGA1] * m.s.loaded_radius / 25.0 - 1.0
    assert abs(slip) > 1e-4 and abs(tyre.forces(m.s.tyre_load, slip, 0.0, 0.0)[0]) < 1e-6
    if key == "PHX1":
        assert slip == pytest.approx(-shift, rel=0.02)              # F_x(kappa + S_Hx) = 0
    assert abs(x[cv.FX1]) < 1e-6 and abs(x[cv.FX2]) < 1e-6
    assert abs(dx[cv.OMEGA1]) < 1e-6 and abs(dx[cv.FX1]) < 1e-3
