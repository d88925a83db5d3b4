"""The data files are the one source of every baseline value (vehicle_physics.parameters.defaults_from)."""
import dataclasses

import pytest

from vehicle_physics import car, caravan, driver, towball
from vehicle_physics.parameters import (NUMERICS_FILE, ParameterError, data_file, defaults_from, load_toml,
                                        quantity, record_from_toml, text)

RECORDS = [(car.CarParameters, ("car_sierra.toml", NUMERICS_FILE)),
           (caravan.CaravanParameters, ("caravan_bailey.toml", NUMERICS_FILE)),
           (towball.TowballParameters, ("towball_link02.toml",)), (driver.DriverParameters, ("driver_f4.toml",))]


def _flat(name):
    out = {}
    for k, v in load_toml(data_file(name)).items():
        out.update(v) if isinstance(v, dict) else out.__setitem__(k, v)
    return out


@pytest.mark.parametrize("cls,files", RECORDS, ids=[r[1][0] for r in RECORDS])
def test_a_record_built_from_defaults_equals_its_files(cls, files):
    assert cls.data_files == files          # what an FMU reads again from its own resources
    values = {}
    for file in files:
        given = _flat(file)
        assert not set(given) & set(values), file        # each default in one file
        values.update(given)
    record = cls()
    assert {f.name for f in dataclasses.fields(cls)} == set(values)
    for f in dataclasses.fields(cls):
        want = values[f.name]
        assert getattr(record, f.name) == (want if isinstance(want, str) else float(want)), f.name
    assert record == cls.baseline()


def test_the_rear_camber_gradient_has_one_sign():
    # the code once said -45.28 where the file (and the FMU) said +45.28 deg/m (docs/car.md); radians now
    import math
    assert car.CarParameters().camber_rear_1 == _flat("car_sierra.toml")["camber_rear_1"]
    assert car.CarParameters().camber_rear_1 == pytest.approx(math.radians(45.28), rel=1e-15)


def _record(tmp_path, monkeypatch, text_of_file):
    (tmp_path / "rec.toml").write_text(text_of_file)
    monkeypatch.setattr("vehicle_physics.parameters.DATA_DIR", tmp_path)

    @defaults_from("rec.toml")
    class Rec:
        mass: float = quantity("kg", "a mass")
        name: str = text("a name")
    return dataclasses.dataclass(frozen=True)(Rec)


def test_a_file_missing_a_value_or_with_an_extra_key_is_named(tmp_path, monkeypatch):
    with pytest.raises(ParameterError, match="rec.toml.*missing value.*name"):
        _record(tmp_path, monkeypatch, "mass = 1.0\n")
    with pytest.raises(ParameterError, match="unknown key.*colour"):
        _record(tmp_path, monkeypatch, 'mass = 1.0\nname = "x"\ncolour = 3\n')
    with pytest.raises(ParameterError, match="'mass' must be a number"):
        _record(tmp_path, monkeypatch, 'mass = "heavy"\nname = "x"\n')
    rec = _record(tmp_path, monkeypatch, 'mass = 2\nname = "x"\n')
    assert rec().mass == 2.0 and rec().name == "x"


def test_a_record_of_two_files_takes_each_default_from_one_of_them(tmp_path, monkeypatch):
    """A vehicle's own file and the shared numerics: a value given in both is refused, naming both."""
    monkeypatch.setattr("vehicle_physics.parameters.DATA_DIR", tmp_path)
    (tmp_path / "shared.toml").write_text("[numerics]\ngravity = 9.81\n")

    def record(own):
        (tmp_path / "own.toml").write_text(own)

        @defaults_from("own.toml", "shared.toml")
        class Rec:
            mass: float = quantity("kg", "a mass")
            gravity: float = quantity("m/s2", "gravity")
        return dataclasses.dataclass(frozen=True)(Rec)
    assert record("mass = 3\n")().gravity == 9.81
    with pytest.raises(ParameterError, match=r"shared.toml: gravity given in .*own.toml too"):
        record("mass = 3\ngravity = 9.8\n")
    with pytest.raises(ParameterError, match=r"own.toml and .*shared.toml: missing value.*mass"):
        record("[other]\n")
    # an FMU reads the same files again from its resources (record_from_toml), by the same rule
    rec = record("mass = 3\n")
    assert record_from_toml(rec, tmp_path / "own.toml", tmp_path / "shared.toml") == rec()
    (tmp_path / "own.toml").write_text("mass = 4\ngravity = 9.8\n")
    with pytest.raises(ParameterError, match=r"shared.toml: gravity given in .*own.toml too"):
        record_from_toml(rec, tmp_path / "own.toml", tmp_path / "shared.toml")


def test_a_value_far_outside_a_car_or_caravan_is_said_with_the_unit_slip():
    from analysis.cli_args import atypical_settings
    lines = atypical_settings({"caravan.hitch_to_axle": 3600.0, "caravan.yaw_inertia": 1.8,
                               "car.sprung_mass": 1.4, "caravan.tyre_track": 17.0,
                               "car.wheelbase": 2.61, "caravan.formulation": "thesis"})
    assert len(lines) == 4
    said = {line.split(" =")[0]: line for line in lines}
    assert said["caravan.hitch_to_axle"].endswith("a value in mm?")
    assert said["caravan.yaw_inertia"].endswith("a value in t m2?")
    assert said["car.sprung_mass"].endswith("a value in t?")
    assert "(0.8 to 2.8 m)" in said["caravan.tyre_track"] and "?" not in said["caravan.tyre_track"]
    assert atypical_settings({"caravan.cog_height": 127.0})[0].endswith("a value in cm?")
    assert atypical_settings({"caravan.spring_rate": 88.82})[0].endswith("a value in N/mm?")
    # degrees typed for radians: the driver's amplitude (its record's range), an FMU's roll-over limit
    # (more than a turn; 20 "rad" switched the roll-over stop off)
    assert atypical_settings({"driver.steer_amplitude": 60.0})[0].endswith("a value in deg?")
    assert atypical_settings({"driver.steer_amplitude": 1.047}) == []
    limit = atypical_settings({"caravan.max_roll_angle": 20.0})
    assert len(limit) == 1 and "more than a turn: a value in deg? (20 deg = 0.3491 rad)" in limit[0]
    assert atypical_settings({"caravan.max_roll_angle": 0.35, "car.max_pitch_angle": 1.0}) == []


def test_a_geometry_no_car_or_caravan_has_is_said_though_each_value_is_typical():
    from analysis.cli_args import atypical_settings
    ahead = atypical_settings({"car.cog_to_hitch": 1.0})      # the rear axle is 1.425 m behind the CoG
    assert len(ahead) == 1 and ahead[0].startswith("car.cog_to_hitch = 1 m puts the tow ball ahead of the car's rear axle")
    assert atypical_settings({"car.cog_to_hitch": 1.5}) == []
    # the same ball with the axle moved behind it (a longer wheelbase) is said too
    assert len(atypical_settings({"car.wheelbase": 3.7})) == 1
    wide = atypical_settings({"caravan.suspension_track": 2.0})
    assert len(wide) == 1 and "wider than its tyre track (1.7 m)" in wide[0]
    assert atypical_settings({"caravan.suspension_track": 1.6}) == []


def test_a_steering_table_in_degrees_is_said(tmp_path, caplog):
    from caravan_cosim.common import _warn_table_in_degrees
    table = tmp_path / "steer.csv"
    table.write_text("time_s,steering_wheel_angle_rad\n0,0\n1.5,-30\n3,0\n")
    _warn_table_in_degrees(str(table))
    assert "angle of -30 rad is outside what a driver's input takes (-6.3 to 6.3 rad): a value in deg?" in caplog.text
    caplog.clear()
    table.write_text("time_s,steering_wheel_angle_rad\n0,0\n1.5,-0.5\n3,0\n")
    _warn_table_in_degrees(str(table))
    assert caplog.text == ""


def test_the_baseline_every_thesis_case_and_parameter_set_are_typical():
    """The typical ranges hold Appendix F's car and caravan, every value the thesis' studies and the
    project's parameter sets use: none of them is said to be a slip."""
    from analysis.cli_args import atypical_settings
    from analysis.studies import load_studies
    from master.ssp_sets import parameter_sets
    for component, record in (("car", car.CarParameters), ("caravan", caravan.CaravanParameters)):
        values = {f"{component}.{f.name}": getattr(record(), f.name) for f in dataclasses.fields(record)}
        assert atypical_settings(values) == []
        assert any(f.metadata.get("typical") for f in dataclasses.fields(record))
    for study in load_studies().studies.values():
        for case in study.cases:
            assert atypical_settings(dict(case.overrides)) == [], (study.name, case.value)
    for name, values in parameter_sets().items():
        assert atypical_settings(values) == [], name
