"""The calibration's pieces: writing fitted factors into the data files, and its residuals."""
import shutil

import numpy as np
import pytest

import vehicle_physics.parameters as params
from analysis import calibration as cal
from analysis.studies import load_studies
from vehicle_physics.tyre import MagicFormulaTyre, read_tir


@pytest.fixture
def data_copy(tmp_path, monkeypatch):
    shutil.copytree(params.DATA_DIR, tmp_path / "data")
    monkeypatch.setattr(params, "DATA_DIR", tmp_path / "data")
    return tmp_path / "data"


def test_write_calibration_puts_the_factors_into_the_files(data_copy):
    values = {"car_front_LKY": 1.1, "car_rear_LKY": 0.8, "caravan_LKY": 1.2, "caravan_LTR": 1.5, "pulse_width": 0.55}
    base = MagicFormulaTyre(read_tir(data_copy / cal.CARAVAN_TYRE))
    cal.write_calibration(values)
    van = MagicFormulaTyre(read_tir(data_copy / cal.CARAVAN_TYRE))
    rear = MagicFormulaTyre(read_tir(data_copy / cal.CAR_REAR_TYRE))
    front = MagicFormulaTyre(read_tir(data_copy / cal.CAR_TYRE))
    assert van.cornering_stiffness(3700.0) == pytest.approx(1.2 * base.cornering_stiffness(3700.0))
    assert van.scaling["LTR"] == pytest.approx(1.5)
    assert front.scaling["LKY"] == pytest.approx(1.1) and rear.scaling["LKY"] == pytest.approx(0.8)
    text = (data_copy / cal.CARAVAN_TYRE).read_text()
    assert "analysis.calibration" in text                       # the comment says where it came from
    car = params.load_toml(data_copy / "car_sierra.toml")
    assert car["wheels_and_tyres"]["rear_tyre_file"] == cal.CAR_REAR_TYRE
    assert params.load_toml(data_copy / "driver_f4.toml")["open_loop"]["steer_duration"] == pytest.approx(0.55)
    # the fit's values are absolute: the tyre built for a calibration ignores what the file holds now
    assert cal._tyre(cal.CARAVAN_TYRE, 1.0).cornering_stiffness(3700.0) == pytest.approx(
        base.cornering_stiffness(3700.0))


def test_residuals_are_the_damping_row_against_the_thesis_and_the_40_ms_statement():
    tables = load_studies()
    start = {p.name: p.start for p in cal.PARAMETERS}
    res = cal.baseline_residuals(list(start.values()), list(start), {}, list(tables.speeds),
                         np.asarray(tables.default_damping), tables.default_zero_damping_speed,
                         {"caravan.formulation": "consistent"})
    row = cal.damping_row(start, tables.speeds)
    assert res[:4] == pytest.approx(np.asarray(row) - np.asarray(tables.default_damping), abs=1e-12)
    osc, div = cal.growth_rates(start, cal.UNSTABLE_SPEED)
    assert osc < 0.0                                            # the stand-ins do not snake at 40 m/s
    assert res[5] == pytest.approx(0.25 * -osc) and res[6] == pytest.approx(0.25 * max(0.0, div))


def test_the_40_ms_statement_can_be_any_mode_or_left_out():
    tables = load_studies()
    start = cal.starting_values()
    args = (list(start.values()), list(start), {}, list(tables.speeds), np.asarray(tables.default_damping),
            tables.default_zero_damping_speed, {"caravan.formulation": "consistent"})
    osc, div = cal.growth_rates(start, cal.UNSTABLE_SPEED)
    assert len(cal.baseline_residuals(*args, at_40="none")) == 5
    res_any = cal.baseline_residuals(*args, at_40="any")
    assert len(res_any) == 6 and res_any[5] == pytest.approx(0.25 * -max(osc, div))
    with pytest.raises(ValueError, match="at_40"):
        cal.fit(starts=1, at_40="sometimes")


def test_out_of_sample_score_of_the_uncalibrated_tyres_is_the_studies_score():
    """The calibrated model's curve, at factor 1, is the baseline's: a study's scale (the caravan's
    cornering stiffness at 80 and 120 %) acts on top of the calibration, not instead of it."""
    from analysis.studies import linear_curve, run_studies, score
    tables = load_studies()
    ours = cal.out_of_sample(cal.starting_values(), {"caravan.formulation": "consistent"})
    direct = score(run_studies(linear_curve(tables.speeds), {}, None, tables))
    assert ours == direct
    assert direct["entries"] == 84 and direct["directions"] > 40
