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
    records = {"car": cr.CarParameters.baseline(), "caravan": cv.CaravanParameters.baseline()}
    for key, value in first[0].overrides.items():
        component, name = key.split(".", 1)
        assert getattr(records[component], name) == value, key
    assert rd.in_sample_cost(first[0].overrides) == pytest.approx(rd.in_sample_cost({}), rel=1e-12)


@pytest.mark.parametrize("k", range(7))
def test_each_other_reading_changes_the_model(k):
    rs = rd.readings()
    base = damping_row(lambda v: combination(v, {}), (15.0, 30.0))
    for label, over in rs[k].options[1:]:
        assert over, f"{rs[k].item}: {label} sets nothing"
        row = damping_row(lambda v: combination(v, dict(over)), (15.0, 30.0))
        assert max(abs(a - b) for a, b in zip(row, base)) > 2e-3, f"{rs[k].item}: {label}"


def _option(item: str, k: int = 1) -> dict:
    return dict(next(r for r in rd.readings() if r.item == item).options[k][1])


def test_the_rear_camber_reading_is_the_printed_gradient():
    """Appendix F prints -45.28 deg/m for the rear camber gradient; the data file takes +45.28."""
    over = _option("car rear camber gradient")
    assert math.degrees(over["car.camber_rear_1"]) == pytest.approx(-45.28, abs=1e-9)
    assert over["car.camber_rear_1"] == -cr.CarParameters.baseline().camber_rear_1


def test_steer_read_as_toe_in_per_outward_force_toes_each_wheel_in_by_c_times_that_force():
    """With the reading, a lateral tyre force F on every wheel toes each one in by c F_outward, c
    Appendix F's coefficient of its axle (F_outward = F on the right wheels, -F on the left); the
    data's reading steers every wheel by c F instead (docs/car.md)."""
    p = cr.CarParameters.baseline()
    over = _option("car compliance steer")
    moved = p.replace(**{k.split(".", 1)[1]: v for k, v in over.items()})
    force = 800.0
    for params, reading in ((moved, "toe-in"), (p, "steer")):
        model = cr.CarModel(params)
        x0, torque = cr.car_initial_state(model, 20.0)
        x1 = x0.copy()
        x1[28:32] += force               # the four lagged side forces (fy1..fy4: FR, FL, RR, RL)
        inputs = cr.CarInputs(drive_torque=torque)
        o0, o1 = model.outputs(x0, inputs), model.outputs(x1, inputs)
        for i, side, c in ((1, 1, p.steer_per_side_force_front), (2, -1, p.steer_per_side_force_front),
                           (3, 1, p.steer_per_side_force_rear), (4, -1, p.steer_per_side_force_rear)):
            d_delta = o1[f"steer_angle_{i}"] - o0[f"steer_angle_{i}"]
            if reading == "toe-in":       # toe-in is nose-left on a right wheel: -side * steer
                assert -side * d_delta == pytest.approx(c * side * force, rel=1e-9), i
            else:
                assert d_delta == pytest.approx(c * force, rel=1e-9), i


def test_steer_read_as_toe_in_per_outward_force_makes_the_car_diverge_at_40_ms():
    """The compliance steer's other reading steers the front wheels into the turn with the side
    force (oversteer, docs/car.md): the combination then diverges without oscillating at 40 m/s,
    where the default reading is stable; the thesis' car understeers (its fig. 6.5)."""
    osc, div = rd.at_40(_option("car compliance steer"))
    osc0, div0 = rd.at_40({})
    assert div > 0.0 and not rd.snakes_at_40(osc, div)
    assert div0 <= 0.0 and osc0 < 0.0 and not rd.snakes_at_40(osc0, div0)


def test_the_printed_equations_snake_at_40_ms():
    osc, div = rd.at_40(_option("caravan equations"))
    assert rd.snakes_at_40(osc, div)


RS = (rd.Reading("a", (("a0", {}), ("a1", {"x": 1}))), rd.Reading("b", (("b0", {}), ("b1", {"y": 1}))))


def _combo(*labels):
    return rd.Combination(labels, {})


def test_what_a_group_shares_is_said():
    assert rd.shared_text([_combo("a1", "b0"), _combo("a1", "b1")], RS) == "every one with a: a1"
    assert rd.shared_text([_combo("a1", "b0"), _combo("a0", "b1"), _combo("a0", "b1")], RS) == "2 of them with b: b1"
    assert rd.shared_text([_combo("a1", "b0"), _combo("a0", "b1"), _combo("a1", "b1")], RS) == \
        "2 of them each with a: a1 / b: b1"
    assert rd.shared_text([_combo("a0", "b0")], RS) == "all the default's readings"
    assert rd.shared_text([], RS) == "none"


def test_the_summary_puts_each_combination_in_one_group_by_what_it_does_at_40_ms():
    order = [rd.Scored(0.1, _combo("a1", "b0"), -0.5, -1.0),       # stable, better than the default
             rd.Scored(0.2, _combo("a0", "b0"), -0.4, -1.0),       # the default
             rd.Scored(0.3, _combo("a1", "b1"), +0.2, -1.0),       # snakes
             rd.Scored(0.4, _combo("a0", "b1"), +0.3, +0.5),       # snakes and diverges
             rd.Scored(0.5, _combo("a1", "b1"), -0.3, +0.5),       # diverges
             rd.Scored(math.inf, _combo("a1", "b0"), math.nan, math.nan)]
    first = {("a1", "b1"): 12.5, ("a0", "b1"): 7.0}
    text = rd.summary(order, RS, lambda c: first.get(c.labels))
    assert text.startswith("Of the 6 combinations, at 40 m/s 1 snake, nothing diverging")
    assert "(every one with a: a1; b: b1), the first instability at 12.5 m/s" in text
    assert "; 1 snake and diverge (every one with b: b1), the first instability at 7.0 m/s" in text
    assert "; 1 diverge with no swing growing (every one with a: a1; b: b1), the first instability at 12.5 m/s" in text
    assert "; 2 are stable there; 1 cannot be built. 1 has a lower in-sample cost than the default " \
           "(every one with a: a1)." in text
