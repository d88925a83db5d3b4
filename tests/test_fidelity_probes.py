"""The probes of analysis.fidelity that change an equation outside the physics core."""
import numpy as np
import pytest

from analysis import fidelity
from vehicle_physics import car as c


def test_the_car_written_the_thesis_way_changes_its_roll_and_yaw_equations_by_the_two_terms():
    """In a rolling, yawing state the probe's derivative meets the thesis-style equations: the lateral
    row [M E] (dv, dp) unchanged, the roll row [E J_x] (dv, dp) short of the -E u r term, the yaw
    row with -E u p; every other derivative as ours. The original comes back on leaving."""
    model = c.CarModel(c.CarParameters.baseline())
    x = c.car_initial_state(model, 25.0)[0].copy()
    x[c.V], x[c.YAW_RATE], x[c.ROLL], x[c.ROLL_RATE] = 0.3, 0.2, 0.02, 0.15
    inputs = c.CarInputs(0.1, 0.0, 0.0, -200.0, 150.0, 600.0, 0.0, 0.0, 0.0)
    original = c.car_derivatives
    ours = original(x, inputs, model)
    with fidelity._car_written_as_the_thesis():
        theirs = c.car_derivatives(x, inputs, model)
    assert c.car_derivatives is original                                             # restored
    d, u = model.d, x[c.U]
    e, m, jx = d.rolling_moment, d.total_mass, d.roll_inertia_axis
    dv, dp = theirs[c.V] - ours[c.V], theirs[c.ROLL_RATE] - ours[c.ROLL_RATE]
    assert m * dv + e * dp == pytest.approx(0.0, abs=1e-9)
    assert e * dv + jx * dp == pytest.approx(e * u * x[c.YAW_RATE], rel=1e-12)
    assert model.p.yaw_inertia * (theirs[c.YAW_RATE] - ours[c.YAW_RATE]) == pytest.approx(-e * u * x[c.ROLL_RATE],
                                                                                         rel=1e-12)
    others = [i for i in range(len(ours)) if i not in (c.V, c.ROLL_RATE, c.YAW_RATE)]
    assert np.array_equal(theirs[others], ours[others]) and abs(dp) > 1e-3
