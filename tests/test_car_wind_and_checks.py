"""The car's wind terms and its static-load checks against their definitions. Found needed by the
sign-flip sweep (scripts/sign_mutants.py): a flipped sign in the wind's components along the car, or
in the loads the checks compute, passed every physics test."""
import dataclasses
import math

import pytest

from vehicle_physics import car as cr
from vehicle_physics.parameters import ParameterError

CAR = cr.CarModel(cr.CarParameters())
STILL_AIR = cr.CarModel(dataclasses.replace(cr.CarParameters(), air_density=0.0))


def _rates(model, wind_speed, wind_direction, yaw=0.6):
    x, _ = cr.car_initial_state(CAR, 25.0, yaw=yaw)
    return cr.car_derivatives(x, cr.CarInputs(0.0, 150.0, 0.0, 0.0, 0.0, 0.0, 0.0, wind_speed, wind_direction),
                              model)


def test_a_tailwind_at_the_car_s_speed_leaves_no_air_to_push_on():
    """The wind blowing the way the car heads, as fast as it drives: no relative air, so the car
    accelerates as in still air; into a headwind it slows more than without wind."""
    yaw = 0.6
    calm, tail = _rates(CAR, 0.0, 0.0, yaw), _rates(CAR, 25.0, yaw, yaw)
    no_air = _rates(STILL_AIR, 0.0, 0.0, yaw)
    assert tail[cr.U] == pytest.approx(no_air[cr.U], abs=1e-9)
    assert tail[cr.V] == pytest.approx(no_air[cr.V], abs=1e-9)
    assert calm[cr.U] < no_air[cr.U] - 0.05                          # the drag of 25 m/s
    head = _rates(CAR, 10.0, yaw + math.pi, yaw)
    assert head[cr.U] < calm[cr.U] - 0.05


def test_a_crosswind_pushes_the_car_the_way_it_blows():
    """Wind blowing towards the car's right (+y, SAE) pushes it right; towards its left, left."""
    yaw = 0.6
    calm = _rates(CAR, 0.0, 0.0, yaw)
    to_right = _rates(CAR, 10.0, yaw + 0.5 * math.pi, yaw)
    to_left = _rates(CAR, 10.0, yaw - 0.5 * math.pi, yaw)
    assert to_right[cr.V] > calm[cr.V] + 0.05 and to_left[cr.V] < calm[cr.V] - 0.05


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_a_cog_so_near_an_axle_that_the_other_s_springs_carry_nothing_is_refused(axle):
    """The axle load per wheel, m g b / 2l at the front and m g a / 2l at the rear, must exceed the
    wheel's own weight: 1 cm either side of that CoG position is accepted and refused."""
    p = cr.CarParameters()
    l, m = p.wheelbase, CAR.d.total_mass          # (the derived car's: the checks compute their own)
    if axle == "front":       # a* where m g (l - a) / 2l = m_wf g
        limit = l - 2.0 * l * p.unsprung_mass_front / m
        accepted, refused = limit - 0.01, limit + 0.01
    else:                     # a* where m g a / 2l = m_wr g
        limit = 2.0 * l * p.unsprung_mass_rear / m
        accepted, refused = limit + 0.01, limit - 0.01
    cr.validate_car(dataclasses.replace(p, front_axle_to_cog=accepted))
    with pytest.raises(ParameterError, match=f"no {axle} spring load"):
        cr.validate_car(dataclasses.replace(p, front_axle_to_cog=refused))
