"""A tyre file's own radius and vertical rates against the vehicle's tyre parameters: a file that
states other values than the vehicle's is said (once, one line), the stand-ins agree."""
from __future__ import annotations

import dataclasses
import warnings

from vehicle_physics.car import CarParameters, car_tyres
from vehicle_physics.parameters import data_file

CAR_TIR = "tyres/car_185-65R14_standin.tir"


def _changed_tir(tmp_path, old: str, new: str):
    text = data_file(CAR_TIR).read_text()
    assert old in text
    path = tmp_path / "rear.tir"
    path.write_text(text.replace(old, new))
    return path


def test_the_stand_in_files_agree_with_the_cars_tyre_parameters():
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        car_tyres(CarParameters())
    assert not [w for w in said if "states" in str(w.message)]


def test_a_rear_tyre_file_of_another_vertical_rate_is_said_by_name(tmp_path):
    rear = _changed_tir(tmp_path, "VERTICAL_STIFFNESS       = 184000", "VERTICAL_STIFFNESS       = 200000")
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        car_tyres(dataclasses.replace(CarParameters(), rear_tyre_file=str(rear)))
    (w,) = [w for w in said if "states" in str(w.message)]
    text = str(w.message)
    assert "'tyre_vertical_stiffness' is still the baseline's 184000 N/m" in text
    assert f"rear_tyre_file {rear} states VERTICAL_STIFFNESS 200000 N/m" in text


def test_a_tyre_parameter_set_on_purpose_is_not_questioned(tmp_path):
    """A study of the tyres' vertical rate sets the parameter: the file's value is then no news."""
    rear = _changed_tir(tmp_path, "VERTICAL_STIFFNESS       = 184000", "VERTICAL_STIFFNESS       = 200000")
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        car_tyres(dataclasses.replace(CarParameters(), rear_tyre_file=str(rear), tyre_vertical_stiffness=200000.0))
        car_tyres(dataclasses.replace(CarParameters(), tyre_vertical_stiffness=250000.0))
    assert not [w for w in said if "states" in str(w.message)]


def test_an_analysis_says_it_once_in_one_line(tmp_path, capsys):
    from caravan_cosim.cli import main
    rear = _changed_tir(tmp_path, "VERTICAL_DAMPING         = 5000", "VERTICAL_DAMPING         = 4000")
    assert main(["levers", "--set", f"car.rear_tyre_file={rear}", "--out", str(tmp_path / "lv")]) == 0
    lines = [x for x in capsys.readouterr().err.splitlines() if "VERTICAL_DAMPING" in x]
    assert len(lines) == 1 and "'tyre_vertical_damping' is still the baseline's 5000 N s/m" in lines[0]
    assert "UserWarning" not in lines[0]
