"""The data files are the one source of every baseline value (vehicle_physics.parameters.defaults_from)."""
import dataclasses

import pytest

from vehicle_physics import car, caravan, driver, towball
from vehicle_physics.parameters import ParameterError, data_file, defaults_from, load_toml, quantity, text

RECORDS = [(car.CarParameters, "car_sierra.toml"), (caravan.CaravanParameters, "caravan_bailey.toml"),
           (towball.TowballParameters, "towball_link02.toml"), (driver.DriverParameters, "driver_f4.toml")]


def _flat(name):
    out = {}
    for k, v in load_toml(data_file(name)).items():
        out.update(v) if isinstance(v, dict) else out.__setitem__(k, v)
    return out


@pytest.mark.parametrize("cls,file", RECORDS, ids=[r[1] for r in RECORDS])
def test_a_record_built_from_defaults_equals_its_file(cls, file):
    values = _flat(file)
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
