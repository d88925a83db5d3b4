"""Units in the model descriptions and the .ssd (fmus/units.py): every Real has one, defined in SI."""
import math
import zipfile

import pytest
from fmpy import read_model_description
from lxml import etree

from fmus.units import UnitError, si_unit


def test_unit_strings_reduce_to_si_base_units():
    assert si_unit("N.m") == ({"kg": 1, "m": 2, "s": -2}, 1.0)
    assert si_unit("kg m2") == ({"kg": 1, "m": 2}, 1.0)
    assert si_unit("N.s3/m3") == ({"kg": 1, "m": -2, "s": 1}, 1.0)     # kg m s-2 s3 / m3
    exponents, factor = si_unit("deg/N2")
    assert exponents == {"rad": 1, "kg": -2, "m": -2, "s": 4} and factor == pytest.approx(math.pi / 180)
    assert si_unit("1") == ({}, 1.0) and si_unit("m/m") == ({}, 1.0)
    with pytest.raises(UnitError, match="furlong"):
        si_unit("furlong/s")


@pytest.mark.parametrize("name", ["Car", "Caravan", "Towball", "Driver"])
def test_every_real_variable_has_a_defined_unit_and_a_default_experiment(fmu_dir, name):
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    defined = {u.name: u for u in md.unitDefinitions}
    reals = [v for v in md.modelVariables if v.type == "Real"]
    assert reals and all(v.unit in defined for v in reals), [v.name for v in reals if v.unit not in defined]
    assert float(md.defaultExperiment.stopTime) == 10.0 and float(md.defaultExperiment.stepSize) == 0.005
    assert "Python 3.11 with numpy" in md.description


def test_units_carry_the_physics(fmu_dir):
    car = read_model_description(str(fmu_dir / "Car.fmu"))
    v = {x.name: x for x in car.modelVariables}
    units = {u.name: u for u in car.unitDefinitions}
    inertia = units[v["yaw_inertia"].unit].baseUnit
    assert (inertia.kg, inertia.m, inertia.s) == (1, 2, 0)
    assert v["steering_wheel_angle"].unit == "rad" and v["steering_wheel_angle"].displayUnit == "deg"
    assert v["speed"].displayUnit == "km/h"
    force = units[v["hitch_fy"].unit].baseUnit
    assert (force.kg, force.m, force.s) == (1, 1, -2)
    camber = units[v["camber_front_1"].unit].baseUnit     # rad per m of ride height: angles in radians
    assert (camber.rad, camber.m) == (1, -1) and camber.factor == 1.0
    assert not [x.name for x in car.modelVariables if x.unit and "deg" in x.unit]


def test_ssd_connectors_carry_the_fmus_units(build_dir):
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    with zipfile.ZipFile(build_dir / "CarCaravan.ssp") as zf:
        root = etree.parse(zf.open("SystemStructure.ssd")).getroot()
    defined = {u.get("name") for u in root.iterfind("ssd:Units/ssc:Unit", ns)}
    reals = list(root.iterfind(".//ssd:Connector/ssc:Real", ns))
    assert reals and all(r.get("unit") in defined for r in reals)
    hitch = root.find(".//ssd:Component[@name='towball']/ssd:Connectors/ssd:Connector[@name='car_fx']/ssc:Real", ns)
    assert hitch.get("unit") == "N"


def test_physical_bounds_are_declared_as_min_and_max(fmu_dir):
    car = {v.name: v for v in read_model_description(str(fmu_dir / "Car.fmu")).modelVariables}
    # FMI's min is inclusive: a quantity that may be 0 declares it, one that must be > 0 cannot say so
    assert float(car["roll_stiffness_front"].min) == 0.0 and car["roll_stiffness_front"].max is None
    assert car["sprung_mass"].min is None and car["sprung_mass"].max is None
    assert float(car["substep_stability_fraction"].max) == 1.0
    assert car["eyebrow_z_front"].min is None          # a signed coordinate: no bound
