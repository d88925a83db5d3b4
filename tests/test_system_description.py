"""One description of each system (master.system_description): the .ssd and the monolithic
reference are both built from it, so a change to it shows in both."""
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from analysis.linear import combination
from master.monolithic import Assembly
from master.ssp_write import ssd_text
from master.system import Connection
from master.system_description import SYSTEMS, SystemDescription
from vehicle_physics import car as cr
from vehicle_physics import caravan as cv

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "cc": "https://github.com/caravan-cosim/ssp-master/1.0"}


def _ssd_wiring(text):
    root = ET.fromstring(text)
    conns = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.iterfind(".//ssd:Connection", NS)}
    comps = [c.get("name") for c in root.iterfind(".//ssd:Component", NS)]
    order = root.find(".//cc:StepOrder", NS).text.split()
    return comps, conns, order


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_the_ssd_states_the_description(build_dir, name):
    desc = SYSTEMS[name]
    comps, conns, order = _ssd_wiring(ssd_text(name, build_dir / "fmus", "baseline"))
    assert comps == list(desc.components)
    assert conns == {(c.source_unit, c.source_variable, c.target_unit, c.target_variable)
                     for c in desc.connections}
    assert order == list(desc.step_order)


def _lateral_offset_state(asm):
    """Straight running with the caravan 2 cm to the right of where the link rests."""
    y = asm.x0.copy()
    y[asm.nc + cv.Y] += 0.02
    return y


def test_one_connection_changed_shows_in_the_ssd_and_in_the_monolithic_reference(build_dir):
    full = SYSTEMS["CarCaravan"]
    cut = full.with_connections([c for c in full.connections if c.target != "car.hitch_fy"])
    text_full = ssd_text(full, build_dir / "fmus", "baseline")
    text_cut = ssd_text(cut, build_dir / "fmus", "baseline")
    assert 'endElement="car" endConnector="hitch_fy"' in text_full
    assert 'endElement="car" endConnector="hitch_fy"' not in text_cut

    m = combination(25.0)
    a_full, a_cut = Assembly(m, full), Assembly(m, cut)
    y = _lateral_offset_state(a_full)
    d_full, d_cut = a_full.rhs(0.0, y), a_cut.rhs(0.0, y)
    # the link pulls the car to the right with ~2 kN (1e5 N/m x 2 cm); without the connection
    # the car does not feel it, while the caravan still does
    dv_car = d_full[cr.V] - d_cut[cr.V]
    assert dv_car > 0.5
    assert np.array_equal(d_full[a_full.nc:a_full.nc + a_full.nv], d_cut[a_cut.nc:a_cut.nc + a_cut.nv])


def test_the_monolithic_reference_follows_a_rewired_input():
    """Wire the car's steering from the driver's caravan brake output (0 here): the impulse then
    no longer steers the car in the monolithic reference either."""
    full = SYSTEMS["CarCaravan"]
    rewired = full.with_connections(
        [c for c in full.connections if c.target != "car.steering_wheel_angle"]
        + [Connection("driver", "caravan_brake_torque", "car", "steering_wheel_angle")])
    straight = combination(25.0)
    pulsed = combination(25.0)
    pulsed.driver = pulsed.driver.replace(steering_mode="impulse", steer_start=0.0)
    t = 0.5 * pulsed.driver.steer_duration          # the pulse's peak
    base = Assembly(straight, full)
    d_steered = Assembly(pulsed, full).rhs(t, base.x0)
    d_rewired = Assembly(pulsed, rewired).rhs(t, base.x0)
    d_straight = base.rhs(t, base.x0)
    assert abs(d_steered[cr.FY1] - d_straight[cr.FY1]) > 100.0     # N/s: the front tyres start to push
    np.testing.assert_array_equal(d_rewired, d_straight)


def test_a_description_is_checked_when_it_is_made():
    full = SYSTEMS["CarCaravan"]
    with pytest.raises(ValueError, match="unknown component 'trailer'"):
        full.with_connections(list(full.connections) + [Connection("trailer", "x", "car", "hitch_fx")])
    with pytest.raises(ValueError, match="step order"):
        SystemDescription("S", "", ("car", "driver"), (), ("car",))
    with pytest.raises(ValueError, match="has no FMU"):
        SystemDescription("S", "", ("car", "boat"), (), ("car", "boat"))
    with pytest.raises(ValueError, match="recorded signal boat.x names unknown component 'boat'"):
        SystemDescription("S", "", ("car", "driver"), (), ("car", "driver"), recorded=("boat.x",))


def test_the_monolithic_reference_names_a_connection_it_cannot_route():
    full = SYSTEMS["CarCaravan"]
    odd = full.with_connections(list(full.connections)
                                + [Connection("car", "lateral_acceleration", "driver", "lateral_velocity")])
    with pytest.raises(ValueError, match="cannot route car.lateral_acceleration -> driver.lateral_velocity"):
        Assembly(combination(25.0), odd)


def test_the_fmus_the_ssd_and_the_scenarios_state_one_default_experiment(build_dir):
    """The thesis' 10 s test is stated once (fmus.experiment): every FMU declares it, the .ssd states
    it for the system, and a scenario without a stop time runs for it (the steer-pad for its ramp)."""
    import zipfile
    from fmus import experiment
    from master.scenarios import Scenario
    from vehicle_physics.driver import DriverParameters
    for fmu in sorted((build_dir / "fmus").glob("*.fmu")):
        with zipfile.ZipFile(fmu) as zf:
            found = ET.fromstring(zf.read("modelDescription.xml")).find("DefaultExperiment")
        assert (float(found.get("startTime")), float(found.get("stopTime")), float(found.get("stepSize"))) == \
            (experiment.START_TIME, experiment.STOP_TIME, experiment.STEP_SIZE), fmu.name
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    for name in SYSTEMS:
        stated = ET.fromstring(ssd_text(name, build_dir / "fmus", "baseline")).find("ssd:DefaultExperiment", ns)
        assert float(stated.get("stopTime")) == experiment.STOP_TIME
    assert Scenario().resolved().stop_time == experiment.STOP_TIME
    assert Scenario(name="steer-pad").resolved().stop_time == DriverParameters().speed_ramp_duration


def test_each_fmus_own_settings_are_what_it_declares_beyond_its_record(build_dir):
    """fmus.fmu_settings is the one list of each FMU's parameters beyond its physics record, which the
    command line's messages read without importing pythonfmu: every FMU declares exactly those."""
    import dataclasses
    from fmpy import read_model_description
    from fmus.fmu_settings import FMU_SETTINGS
    from vehicle_physics.records import RECORDS
    desc = SYSTEMS["CarCaravan"]
    assert set(FMU_SETTINGS) == set(desc.components)
    for comp in desc.components:
        md = read_model_description(str(build_dir / "fmus" / desc.fmu_file(comp)))
        declared = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
        record = {f.name for f in dataclasses.fields(RECORDS[comp])}
        own = {name: default for name, default, _, _ in FMU_SETTINGS[comp]}
        assert set(declared) - record == set(own), comp
        for name, default in own.items():
            assert float(declared[name].start) == default, (comp, name)
