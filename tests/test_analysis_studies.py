"""The thesis' study tables as data (analysis/data/thesis_studies.toml) and the score against them."""
import math

import pytest

from analysis.studies import fit_zero_damping_speed, load_studies, run_studies, score, score_table
from vehicle_physics import caravan as cv

TABLES = load_studies()


def thesis_curve(overrides):
    """A 'model' that returns the thesis' own numbers for each case (nan -> unmeasurable)."""
    for study in TABLES.studies.values():
        for case in study.cases:
            if case.overrides == dict(overrides):
                return [None if math.isnan(d) else d for d in case.thesis_damping]
    assert not overrides
    return list(TABLES.default_damping)


def test_the_transcribed_tables_reproduce_the_thesis_zero_damping_speeds():
    # the thesis fitted unrounded D, so its printed v_zd agree with a refit to ~0.5 m/s (docs/thesis_results.md)
    for study in TABLES.studies.values():
        for case in study.cases:
            d = [None if math.isnan(x) else x for x in case.thesis_damping]
            assert fit_zero_damping_speed(TABLES.speeds, d) == pytest.approx(case.thesis_zero_damping_speed, abs=0.5), \
                f"{study.name} {case.value}"
    assert fit_zero_damping_speed(TABLES.speeds, TABLES.default_damping) == pytest.approx(36.3, abs=0.1)


def test_ball_load_and_axle_cases_realise_the_stated_loads():
    base = cv.CaravanParameters.baseline()
    for case in TABLES.studies["towball-load"].cases:
        p = base.replace(**{k.split(".")[1]: v for k, v in case.overrides.items()})
        assert cv.caravan_statics(p).nose_load == pytest.approx(case.value, abs=1.0)
    for case in TABLES.studies["axle-position"].cases:
        p = base.replace(**{k.split(".")[1]: v for k, v in case.overrides.items()})
        assert cv.caravan_statics(p).nose_load == pytest.approx(cv.caravan_statics(base).nose_load, rel=1e-3)


def test_the_thesis_scores_full_marks_against_itself():
    rows = run_studies(thesis_curve)
    s = score(rows)
    assert s["entries"] == 4 * sum(len(st.cases) for st in TABLES.studies.values())
    assert s["within_tolerance"] == s["entries"]
    assert s["directions_right"] == s["directions"] > 40
    assert "Score: 84/84" in score_table(rows)


def test_reversed_changes_get_every_direction_wrong_and_offsets_fall_outside():
    default = list(TABLES.default_damping)

    def mirrored(overrides):
        d = thesis_curve(overrides)
        return [2 * b - (-1.0 if x is None else x) for x, b in zip(d, default)]
    s = score(run_studies(mirrored))
    assert s["directions_right"] == 0
    s = score(run_studies(lambda o: [None if x is None else x + 0.06 for x in thesis_curve(o)]))
    assert s["within_tolerance"] < 0.2 * s["entries"]   # only the 'unstable' entries still agree


def test_a_calibrated_scale_is_multiplied_by_the_study_scale():
    seen = []
    run_studies(lambda o: seen.append(dict(o)) or [0.1] * 4, {"caravan.cornering_stiffness_scale": 1.5},
                ["tyre-stiffness"])
    assert [o["caravan.cornering_stiffness_scale"] for o in seen] == [1.5, pytest.approx(1.2), pytest.approx(1.8)]


def test_the_thesis_verdict_on_a_quantity_reads_its_table_between_speeds():
    from analysis.studies import Case, Study, ThesisTables, thesis_side

    def tables(low, high):
        cases = (Case(0.5, {}, low, 30.0), Case(2.0, {}, high, 30.0))
        return ThesisTables((20.0, 30.0), (0.30, 0.20), 35.0, {"q": Study("q", "6.x", "q", "", cases, 1.0)})
    nan = float("nan")
    assert thesis_side(tables((0.20, 0.10), (0.40, 0.30)), "q", 25.0) == "higher"
    assert thesis_side(tables((0.40, 0.30), (0.20, nan)), "q", 25.0) == "lower"          # unstable: a fall
    assert thesis_side(tables((0.31, 0.21), (0.29, 0.19)), "q", 25.0) == "no clear change"
    assert thesis_side(tables((0.20, 0.10), (0.20, 0.10)), "q", 25.0) == "unclear"     # worse either way
    # read between the speeds: a change that appears at 30 m/s only is half as large at 25 m/s
    assert thesis_side(tables((0.30, 0.17), (0.30, 0.23)), "q", 30.0) == "higher"
    assert thesis_side(tables((0.30, 0.17), (0.30, 0.23)), "q", 25.0) == "no clear change"
    assert thesis_side(tables((0.20, 0.10), (0.40, 0.30)), "q", 31.0) is None          # beyond its table


def test_each_studys_default_value_is_the_baseline_parameter_it_varies():
    """A study that varies one parameter states the thesis' default beside its cases (which side of
    it a case lies is read from it); that default must be the baseline's value of the parameter
    (Appendix F), or the direction of every case would be judged about another point."""
    import dataclasses
    import re
    from analysis.studies import load_studies
    from vehicle_physics.records import RECORDS
    checked = 0
    for study in load_studies().studies.values():
        varied = re.match(r"(\w+)\.(\w+)\b", study.how)       # "caravan.spring_rate ...": the one it varies
        record = RECORDS.get(varied.group(1)) if varied else None
        if record is None or varied.group(2) not in {f.name for f in dataclasses.fields(record)}:
            continue                          # a derived quantity (ball load, mass): not one parameter
        scale = 100.0 if "[%" in study.quantity else 1.0         # a scale factor the table gives in percent
        assert scale * getattr(record(), varied.group(2)) == pytest.approx(study.default_value, rel=1e-12), study.name
        checked += 1
    assert checked >= 7         # yaw and roll inertia, CoG height, spring and damper rate, track, axle, tyres
