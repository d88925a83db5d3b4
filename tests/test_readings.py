"""analysis.readings: the data's other readings, combined (docs/validation.md, "Every reading at once")."""
import math

import numpy as np
import pytest

from analysis import readings as rd
from analysis.linear import combination, damping_row
from vehicle_physics import car as cr
from vehicle_physics import caravan as cv

G = 9.81


def test_the_rig_suspension_bounces_as_appendix_e_fits_it():
    """Eq. e1, M z'' + 2c z' + 2k z = 0 on the caravan's sprung mass, with the rig's k and c:
    5.1 Hz undamped, damping ratio 0.15; and the quoted 344 N s/m is that fit for about 72 kg."""
    m = cv.CaravanParameters.baseline().sprung_mass
    rig = rd.RigSuspension.on(m)
    root = np.roots([m, 2.0 * rig.damping_rate, 2.0 * rig.spring_rate])[0]
    w_n = abs(root)
    assert w_n / (2.0 * math.pi) == pytest.approx(5.1, rel=1e-12)
    assert -root.real / w_n == pytest.approx(0.15, rel=1e-12)
    assert rd.RigSuspension.mass_of_damper(344.0) == pytest.approx(71.6, abs=0.1)


def test_the_ball_behind_the_rear_axle_gives_the_thesis_load_shifts():
    """The reading puts the ball 2.31 m behind the rear axle in the car model itself; its static
    axle-load shifts under the 545.6 N ball load are then the thesis' quoted +14.5 % / -6.1 % of
    table 4.2's weighed axles (807 / 727 kg), within the thesis' rounding."""
    p = cr.CarParameters.baseline()
    moved = p.replace(cog_to_hitch=rd.ball_behind_rear_axle(p))
    model = cr.CarModel(moved)
    loads = []
    for fz in (0.0, 545.6):
        x, torque = cr.car_initial_state(model, 1.0, hitch_fz=fz)
        out = model.outputs(x, cr.CarInputs(drive_torque=torque, hitch_fz=fz))
        loads.append((out["wheel_load_1"] + out["wheel_load_2"], out["wheel_load_3"] + out["wheel_load_4"]))
    (f0, r0), (f1, r1) = loads
    assert (r1 - r0) / (727.0 * G) == pytest.approx(0.145, abs=0.002)
    assert (f1 - f0) / (807.0 * G) == pytest.approx(-0.061, abs=0.001)


def test_every_combination_once_and_the_first_options_are_the_default():
    rs = rd.readings()
    combos = rd.combinations(rs)
    assert len(combos) == math.prod(len(r.options) for r in rs) == 192
    assert len({tuple(sorted(c.overrides.items())) for c in combos}) == len(combos)
    first = [c for c in combos if c.differs_from_default(rs) == "default"]
    assert len(first) == 1
    # the default's readings are the data files' values: the same model as no override at all
    assert rd.in_sample_cost(first[0].overrides) == pytest.approx(rd.in_sample_cost({}), rel=1e-12)


@pytest.mark.parametrize("k", range(7))
def test_each_other_reading_changes_the_model(k):
    rs = rd.readings()
    base = damping_row(lambda v: combination(v, {}), (15.0, 30.0))
    for label, over in rs[k].options[1:]:
        assert over, f"{rs[k].item}: {label} sets nothing"
        row = damping_row(lambda v: combination(v, dict(over)), (15.0, 30.0))
        assert max(abs(a - b) for a, b in zip(row, base)) > 2e-3, f"{rs[k].item}: {label}"


def test_steer_read_as_toe_in_per_outward_force_makes_the_car_diverge_at_40_ms():
    """The compliance steer's other reading steers the front wheels into the turn with the side
    force (oversteer, docs/car.md): the combination then diverges without oscillating at 40 m/s,
    where the default reading is stable; the thesis' car understeers (its fig. 6.5)."""
    item = next(r for r in rd.readings() if r.item == "car compliance steer")
    osc, div = rd.at_40(item.options[1][1])
    osc0, div0 = rd.at_40({})
    assert div > 0.0 and not rd.snakes_at_40(osc, div)
    assert div0 <= 0.0 and osc0 < 0.0 and not rd.snakes_at_40(osc0, div0)


def test_the_printed_equations_snake_at_40_ms():
    osc, div = rd.at_40({"caravan.formulation": "thesis"})
    assert rd.snakes_at_40(osc, div)


def test_what_a_group_shares_is_said():
    rs = (rd.Reading("a", (("a0", {}), ("a1", {"x": 1}))), rd.Reading("b", (("b0", {}), ("b1", {"y": 1}))))
    c = {labels: rd.Combination(labels, {}) for labels in (("a1", "b0"), ("a1", "b1"), ("a0", "b1"))}
    assert rd.shared_text([c["a1", "b0"], c["a1", "b1"]], rs) == "every one with a: a1"
    assert rd.shared_text([c["a1", "b0"], c["a0", "b1"], c["a1", "b1"]], rs) == "2 of them with b: b1"
    assert rd.shared_text([], rs) == "none"
