"""The master runs any SSP: step order, power bonds and error signals come from the .ssd (its
connections, the FMUs' declared nominals, the master annotation) and never from component names."""
import re

import numpy as np
import pytest

from master.algorithms import AlgorithmSettings, run_cosimulation
from caravan_cosim.cli import main
from master.scenarios import Scenario, scenario_parameters
from master.ssp_system import algorithm_settings, load_ssp
from ssp_edit import edited_ssp

RENAMED = {"car": "tow_vehicle", "caravan": "trailer", "towball": "coupling", "driver": "pilot"}


def _rename(text: str, strip_annotation: bool) -> str:
    for old, new in RENAMED.items():
        text = re.sub(rf'(name|startElement|endElement|elementA|elementB)="{old}"', rf'\1="{new}"', text)
    order = re.search(r"<cc:StepOrder>([^<]*)</cc:StepOrder>", text)
    text = text.replace(order.group(0), "<cc:StepOrder>" + " ".join(RENAMED[n] for n in order.group(1).split())
                        + "</cc:StepOrder>")
    if strip_annotation:
        text = re.sub(r"<ssd:Annotations>.*</ssd:Annotations>", "", text, flags=re.S)
    return text


def _renamed_ssp(build_dir, tmp_path, strip_annotation=False):
    def edit(name, data):
        return _rename(data.decode(), strip_annotation).encode() if name == "SystemStructure.ssd" else data
    return edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / f"renamed{int(strip_annotation)}.ssp", edit)


def _run(ssp, names, settings_of, stop=3.0):
    params = {f"{names[k.split('.')[0]]}.{k.split('.', 1)[1]}": v
              for k, v in scenario_parameters(Scenario(name="impulse", speed=25.0, stop_time=stop)).items()}
    loaded = load_ssp(ssp, "baseline", params)
    try:
        r = run_cosimulation(loaded.system, settings_of(loaded.system), 0.0, stop, 0.01,
                             [f"{names['towball']}.articulation_angle"])
        return loaded.system.step_order, r
    finally:
        loaded.system.close()


SETTINGS = {
    "fixed": lambda s: AlgorithmSettings("fixed", step=5e-3),
    "gauss-seidel": lambda s: AlgorithmSettings("gauss-seidel", step=5e-3),
    "adaptive": lambda s: algorithm_settings(s, "adaptive"),
    "ecco": lambda s: algorithm_settings(s, "ecco"),
}


@pytest.mark.parametrize("algorithm", list(SETTINGS))
def test_a_system_with_other_component_names_runs_identically_through_every_algorithm(build_dir, tmp_path, algorithm):
    ours = _run(build_dir / "CarCaravan.ssp", {k: k for k in RENAMED}, SETTINGS[algorithm])
    theirs = _run(_renamed_ssp(build_dir, tmp_path), RENAMED, SETTINGS[algorithm])
    assert theirs[0] == [RENAMED[n] for n in ours[0]]
    a, b = ours[1]["towball.articulation_angle"], theirs[1]["coupling.articulation_angle"]
    assert ours[1].completed and theirs[1].completed
    assert np.max(np.abs(a)) > 1e-3 and np.array_equal(a, b)


def test_without_the_annotation_the_order_follows_feedthrough_and_ecco_says_what_is_missing(build_dir, tmp_path):
    ssp = _renamed_ssp(build_dir, tmp_path, strip_annotation=True)
    order, r = _run(ssp, RENAMED, SETTINGS["fixed"])
    # states first (in the .ssd's order), then the feedthrough units, each after the units that feed it
    assert order[:2] == ["tow_vehicle", "trailer"] and set(order[2:]) == {"coupling", "pilot"}
    assert r.completed
    loaded = load_ssp(ssp, "baseline")
    try:
        nominal = algorithm_settings(loaded.system, "adaptive").nominal   # declared by the FMUs themselves
        assert nominal["trailer.hitch_fy"] == 1000.0 and nominal["tow_vehicle.steering_wheel_angle"] == 0.1
        with pytest.raises(Exception, match="needs at least one PowerBond.*org.caravan-cosim.master annotation"):
            run_cosimulation(loaded.system, algorithm_settings(loaded.system, "ecco"), 0.0, 0.1, 0.01, [])
    finally:
        loaded.system.close()


# ----------------------------------------------------------------------------- a foreign tow vehicle
def _foreign_system_ssp(fmu_dir, tmp_path):
    """An .ssp of a tow vehicle made elsewhere (plain pythonfmu, tests/fixtures/tow_vehicle), our
    caravan and our link, under names of its author's choosing, with no parameter bindings."""
    import subprocess
    import sys
    import zipfile
    from pathlib import Path
    script = Path(__file__).parent / "fixtures" / "tow_vehicle" / "lane_change_tow.py"
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(tmp_path),
                    "--handle-state"], check=True, capture_output=True, cwd=tmp_path, timeout=300)
    hitch = ["x", "y", "z", "vx", "vy", "vz"]
    conns = ([("tow", f"hitch_{c}", "link", f"car_hitch_{c}") for c in hitch]
             + [("tow", "yaw", "link", "car_yaw"), ("tow", "yaw_rate", "link", "car_yaw_rate")]
             + [("trailer", f"hitch_{c}", "link", f"caravan_hitch_{c}") for c in hitch]
             + [("trailer", "yaw", "link", "caravan_yaw"), ("trailer", "yaw_rate", "link", "caravan_yaw_rate"),
                ("trailer", "static_nose_load", "link", "static_nose_load")]
             + [("link", f"car_{f}", "tow", f"hitch_{f}") for f in ("fx", "fy", "fz", "mz")]
             + [("link", f"caravan_{f}", "trailer", f"hitch_{f}") for f in ("fx", "fy", "fz", "mz")])
    comps = {"tow": "LaneChangeTow.fmu", "trailer": "Caravan.fmu", "link": "Towball.fmu"}
    xml = ['<?xml version="1.0" encoding="UTF-8"?>',
           '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
           'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="Foreign">',
           '<ssd:System name="Foreign"><ssd:Elements>']
    for name, source in comps.items():
        xml.append(f'<ssd:Component name="{name}" source="resources/{source}"/>')
    xml.append("</ssd:Elements><ssd:Connections>")
    xml += [f'<ssd:Connection startElement="{a}" startConnector="{av}" endElement="{b}" endConnector="{bv}"/>'
            for a, av, b, bv in conns]
    # the energy ports for ECCO, as its author states them (no step order: the master derives it)
    bonds = [(f"hitch-{side}", comp, f"{prefix}_") for side, comp, prefix in (("car", "tow", "car"),
                                                                             ("caravan", "trailer", "caravan"))]
    xml.append("</ssd:Connections><ssd:Annotations>"
               '<ssc:Annotation type="org.caravan-cosim.master">'
               '<cc:Master xmlns:cc="https://github.com/caravan-cosim/ssp-master/1.0">')
    for name, comp, prefix in bonds:
        xml.append(f'<cc:PowerBond name="{name}" elementA="{comp}" forcesA="hitch_fx hitch_fy hitch_fz" '
                   f'velocitiesA="hitch_vx hitch_vy hitch_vz" elementB="link" '
                   f'forcesB="{prefix}fx {prefix}fy {prefix}fz" '
                   f'velocitiesB="{prefix}hitch_vx {prefix}hitch_vy {prefix}hitch_vz"/>')
    xml.append("</cc:Master></ssc:Annotation></ssd:Annotations>"
               "</ssd:System></ssd:SystemStructureDescription>")
    ssp = tmp_path / "Foreign.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", "\n".join(xml))
        zf.write(tmp_path / "LaneChangeTow.fmu", "resources/LaneChangeTow.fmu")
        zf.write(fmu_dir / "Caravan.fmu", "resources/Caravan.fmu")
        zf.write(fmu_dir / "Towball.fmu", "resources/Towball.fmu")
    return ssp


@pytest.fixture(scope="module")
def foreign_ssp(fmu_dir, tmp_path_factory):
    return _foreign_system_ssp(fmu_dir, tmp_path_factory.mktemp("foreign"))


@pytest.mark.parametrize("algorithm", list(SETTINGS))
def test_our_caravan_behind_a_foreign_tow_vehicle_follows_its_lane_change(foreign_ssp, algorithm):
    # a gentle lane change, 0.2 m out and back in 4 s at 25 m/s (0.25 m/s2 at the ball)
    loaded = load_ssp(foreign_ssp, "baseline", {"trailer.initial_speed": 25.0, "tow.amplitude": 0.1,
                                                "tow.period": 4.0})
    try:
        # the caravan declares no direct feedthrough; the foreign FMU declares nothing (so counts as
        # feedthrough) and feeds the link: caravan, tow vehicle, link
        assert loaded.system.step_order == ["trailer", "tow", "link"]
        r = run_cosimulation(loaded.system, SETTINGS[algorithm](loaded.system), 0.0, 8.0, 0.01,
                             ["trailer.y", "link.articulation_angle", "trailer.tyre_load_1", "tow.hitch_y"])
    finally:
        loaded.system.close()
    assert r.completed
    y = r["trailer.y"]
    # the caravan follows the ball out and back with a lag, and settles on its lane
    assert 0.18 < np.max(y) < 0.23 and np.argmax(y) > np.argmax(r["tow.hitch_y"])
    assert abs(y[-1]) < 0.01 and np.max(np.abs(r["link.articulation_angle"])) < 0.005
    assert np.min(r["trailer.tyre_load_1"]) > 3000.0


def _edited_connection(build_dir, tmp_path, old: str, new: str, strip_units=False):
    def edit(name, data):
        if name != "SystemStructure.ssd":
            return data
        text = data.decode()
        assert text.count(old) == 1
        text = text.replace(old, new)
        if strip_units:
            text = re.sub(r'<ssc:Real unit="[^"]*"/>', "<ssc:Real/>", text)
        return text.encode()
    return edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "edited.ssp", edit)


def test_a_connection_to_a_connector_the_fmu_lacks_names_it(build_dir, tmp_path):
    ssp = _edited_connection(build_dir, tmp_path, 'endElement="car" endConnector="hitch_fy"',
                             'endElement="car" endConnector="hitch_force_y"')
    with pytest.raises(Exception, match=r"connection towball.car_fy -> car.hitch_force_y: component 'car' has "
                                        r"no connector 'hitch_force_y' \(did you mean 'hitch_fy'"):
        load_ssp(ssp, "baseline")


def test_connected_fmu_units_that_cannot_be_converted_are_an_error(build_dir, tmp_path):
    # the .ssd says nothing about units here: the FMUs' own (m/s against m) decide
    ssp = _edited_connection(build_dir, tmp_path, 'startElement="car" startConnector="x" endElement="driver"',
                             'startElement="car" startConnector="speed" endElement="driver"', strip_units=True)
    text = zipfile_text(ssp)
    assert 'unit="' not in text.split("<ssd:Units>")[0]
    with pytest.raises(Exception, match=r"connection car.speed -> driver.x: cannot convert m/s to m"):
        load_ssp(ssp, "baseline")


def zipfile_text(ssp) -> str:
    import zipfile
    with zipfile.ZipFile(ssp) as zf:
        return zf.read("SystemStructure.ssd").decode()


def test_caravan_cosim_run_runs_the_foreign_system_and_says_which_scenario_settings_had_no_place(
        foreign_ssp, tmp_path, caplog):
    import logging
    from caravan_cosim.cli import main
    out = tmp_path / "out"
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        rc = main(["run", "--ssp", str(foreign_ssp), "--scenario", "straight", "--stop-time", "1",
                   "--set", "trailer.initial_speed=25", "--record", "trailer.*", "--record", "link.car_f?",
                   "--quiet", "--out", str(out)])
    assert rc == 0
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert {"trailer.y", "trailer.tyre_load_1", "link.car_fy"} <= set(header)
    warned = " ".join(r.getMessage() for r in caplog.records)
    assert "not applied" in warned and "car.initial_speed" in warned and "driver.steering_mode" in warned
    # what the user asks for is strict: a parameter the system lacks is an error, exit 2
    assert main(["run", "--ssp", str(foreign_ssp), "--set", "trailer.no_such=1", "--quiet",
                 "--out", str(tmp_path / "bad")]) == 2


def _nested_ssp(build_dir, tmp_path, factor=1.0, members=("car", "driver")):
    from ssp_edit import nest_in_subsystem
    def edit(name, data):
        return nest_in_subsystem(data, members, "TowCar", factor) if name == "SystemStructure.ssd" else data
    return edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "nested.ssp", edit)


@pytest.mark.parametrize("factor", [1.0, 2.0])
def test_a_system_with_a_subsystem_runs_as_the_flat_one(build_dir, tmp_path, factor):
    """SSP lets a system hold systems: the car and the driver inside a 'TowCar' subsystem, every
    signal across its border split at its connectors (and scaled there and back by `factor`), is
    the same system once flattened, and runs to the same result bit for bit."""
    names = {k: k for k in RENAMED}
    flat = _run(build_dir / "CarCaravan.ssp", names, SETTINGS["fixed"])
    nested = _run(_nested_ssp(build_dir, tmp_path, factor), names, SETTINGS["fixed"])
    assert flat[0] == nested[0]
    a, b = flat[1]["towball.articulation_angle"], nested[1]["towball.articulation_angle"]
    assert nested[1].completed and np.max(np.abs(a)) > 1e-3
    if factor == 1.0:
        assert np.array_equal(a, b)
    else:                     # x 2 then x 0.5: the same to rounding
        assert np.allclose(a, b, rtol=1e-12, atol=1e-15)


def lts_list(ssp):
    from master.ssp_archive import read_ssd, ssd_root, connection_transformations
    from master.ssp_flatten import flatten_system
    return flatten_system(read_ssd(ssp).system, "x",
                          connection_transformations(ssd_root(ssp, "SystemStructure.ssd"))).connections


def test_the_flattened_connections_compose_the_transformations_and_keep_every_branch(build_dir, tmp_path):
    from master.ssp_archive import read_ssd, ssd_root, connection_transformations
    from master.ssp_flatten import flatten_system

    def flat_of(ssp):
        lts = connection_transformations(ssd_root(ssp, "SystemStructure.ssd"))
        return lts, {(c.start, c.end): c for c in flatten_system(read_ssd(ssp).system, "x", lts).connections}
    _, flat = flat_of(build_dir / "CarCaravan.ssp")
    halves, nested = flat_of(_nested_ssp(build_dir, tmp_path, 4.0))
    assert set(flat) == set(nested) and len(flat) > 10
    assert len(lts_list(build_dir / "CarCaravan.ssp")) == len(lts_list(tmp_path / "nested.ssp"))   # none twice
    # the halves carry their factors (x 4 outside, x 1/4 inside) and compose to the flat one's 1
    assert {f for f, _, _ in halves.values()} == {4.0, 0.25}
    assert all(nested[k].factor == pytest.approx(flat[k].factor) and nested[k].offset == flat[k].offset
               for k in flat)


def test_a_linear_transformation_on_a_connection_is_applied(build_dir, tmp_path):
    """SSP puts a connection's LinearTransformation in the ssc namespace, where fmpy's reader does
    not look: read by the master itself, a factor of 0.5 on the steering halves what the car gets."""
    steer = (b'<ssd:Connection startElement="driver" startConnector="steering_wheel_angle" '
             b'endElement="car" endConnector="steering_wheel_angle"/>')

    def edit(name, data):
        if name != "SystemStructure.ssd":
            return data
        assert steer in data
        return data.replace(steer, steer[:-2] + b'><ssc:LinearTransformation factor="0.5" offset="0.0"/>'
                                                b'</ssd:Connection>')
    ssp = edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "scaled.ssp", edit)
    params = scenario_parameters(Scenario(name="impulse", speed=25.0, stop_time=1.6))
    peaks = []
    for path in (build_dir / "CarCaravan.ssp", ssp):
        loaded = load_ssp(path, "baseline", params)
        try:
            r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=5e-3), 0.0, 1.6, 0.01,
                                 ["driver.steering_wheel_angle", "car.steering_wheel_angle"])
        finally:
            loaded.system.close()
        peaks.append((np.max(r["driver.steering_wheel_angle"]), np.max(r["car.steering_wheel_angle"])))
    (d0, c0), (d1, c1) = peaks
    assert d0 > 0.5 and c0 == pytest.approx(d0) and c1 == pytest.approx(0.5 * d1, rel=1e-9)


def _ssv(values: dict) -> bytes:
    rows = "".join(f'<ssv:Parameter name="{k}"><ssv:Real value="{v}"/></ssv:Parameter>' for k, v in values.items())
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet '
            'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
            'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" '
            f'name="integrator"><ssv:Parameters>{rows}</ssv:Parameters></ssv:ParameterSet>').encode()


def _binding(source: str, prefix: str = "", mapping: str = "") -> bytes:
    pre = f' prefix="{prefix}"' if prefix else ""
    inner = (f'<ssd:ParameterMapping source="{mapping}"/>' if mapping else "")
    return (f'<ssd:ParameterBindings><ssd:ParameterBinding source="{source}"{pre}>{inner}'
            f'</ssd:ParameterBinding></ssd:ParameterBindings>').encode()


def _with_system_binding(build_dir, tmp_path, values, towcar_values=None, prefix="", ssm=None):
    """The nested system with a binding on its top system to resources/system_values.ssv (with a
    prefix and an .ssm mapping if given), and on its TowCar subsystem to towcar_values.ssv."""
    from ssp_edit import nest_in_subsystem
    extra = [("resources/system_values.ssv", _ssv(values))]
    if towcar_values is not None:
        extra.append(("resources/towcar_values.ssv", _ssv(towcar_values)))
    if ssm is not None:
        extra.append(("resources/system_map.ssm", ssm))

    def edit(name, data):
        if name != "SystemStructure.ssd":
            return data
        data = nest_in_subsystem(data, ("car", "driver"), "TowCar")
        if towcar_values is not None:      # after the subsystem's Connectors, as the schema orders it
            assert data.count(b"</ssd:Connectors><ssd:Elements>") == 1
            data = data.replace(b"</ssd:Connectors><ssd:Elements>", b"</ssd:Connectors>"
                                + _binding("resources/towcar_values.ssv") + b"<ssd:Elements>")
        top = _binding("resources/system_values.ssv", prefix, "resources/system_map.ssm" if ssm else "")
        return data.replace(b"<ssd:Elements>", top + b"<ssd:Elements>", 1)
    return edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "bound.ssp", edit, extra_files=extra)


def _applied(ssp, *names):
    loaded = load_ssp(ssp, "baseline")
    try:
        return [loaded.parameters[c][p][1] for c, p in (n.split(".") for n in names)]
    finally:
        loaded.system.close()


def test_an_outer_systems_binding_wins_over_an_inner_ones(build_dir, tmp_path):
    both = _with_system_binding(build_dir, tmp_path, {"TowCar.car.yaw_inertia": 3000.0},
                                towcar_values={"car.yaw_inertia": 2500.0, "car.roll_inertia": 300.0})
    assert _applied(both, "car.yaw_inertia", "car.roll_inertia") == [3000.0, 300.0]
    inner = _with_system_binding(build_dir, tmp_path, {"caravan.yaw_inertia": 2156.0},
                                 towcar_values={"car.yaw_inertia": 2500.0})
    assert _applied(inner, "car.yaw_inertia", "caravan.yaw_inertia") == [2500.0, 2156.0]


def test_a_system_bindings_prefix_comes_before_its_mapping_and_a_source_may_bind_two_targets(build_dir, tmp_path):
    ssm = ('<?xml version="1.0" encoding="UTF-8"?><ssm:ParameterMapping '
           'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
           'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" version="1.0">'
           '<ssm:MappingEntry source="caravan.I" target="caravan.yaw_inertia">'
           '<ssc:LinearTransformation factor="2" offset="0"/></ssm:MappingEntry>'
           '<ssm:MappingEntry source="caravan.I" target="caravan.roll_inertia">'
           '<ssc:LinearTransformation factor="0.5" offset="0"/></ssm:MappingEntry>'
           '</ssm:ParameterMapping>').encode()
    ssp = _with_system_binding(build_dir, tmp_path, {"I": 1000.0}, prefix="caravan.", ssm=ssm)
    assert _applied(ssp, "caravan.yaw_inertia", "caravan.roll_inertia") == [2000.0, 500.0]


def test_a_binding_on_a_system_reaches_components_by_their_path_and_has_the_last_word(build_dir, tmp_path):
    """SSP tools (OMSimulator among them) put the values on the top system, each named by the path of
    elements below it: they reach the caravan directly and the car inside the TowCar subsystem, and
    win over the caravan's own binding (Appendix F's 1078.8 kg m2)."""
    ssp = _with_system_binding(build_dir, tmp_path, {"caravan.yaw_inertia": 2156.0,
                                                      "TowCar.car.yaw_inertia": 3000.0})
    loaded = load_ssp(ssp, "baseline")
    try:
        assert loaded.parameters["caravan"]["yaw_inertia"] == ("Real", 2156.0)
        assert loaded.parameters["car"]["yaw_inertia"] == ("Real", 3000.0)
        assert loaded.parameters["caravan"]["sprung_mass"] == ("Real", 762.1)     # the rest as bound
        assert loaded.system.parameter_sources["caravan.yaw_inertia"].endswith("resources/system_values.ssv")
    finally:
        loaded.system.close()
    # a run of it writes a run.ssp that holds those values, and loads again to the same ones
    out = tmp_path / "run"
    assert main(["run", "--ssp", str(ssp), "--out", str(out), "--stop-time", "0.1", "--quiet"]) == 0
    again = load_ssp(out / "run.ssp", "baseline")
    try:
        assert again.parameters["caravan"]["yaw_inertia"] == ("Real", 2156.0)
        assert again.parameters["car"]["yaw_inertia"] == ("Real", 3000.0)
    finally:
        again.system.close()


@pytest.mark.parametrize("name,needle", [
    ("yaw_inertia", "parameter 'yaw_inertia' of the system 'CarCaravan' names no component's parameter"),
    ("TowCar.nobody.mass", "parameter 'TowCar.nobody.mass' of the system 'CarCaravan' names no component"),
    ("caravan.nonexistent", "parameter 'caravan.nonexistent' ('nonexistent' in the FMU) is unknown for component 'caravan'"),
    # an output is no start value a binding may set (an input's is: SSP 1.0, 5.3.5)
    ("caravan.yaw_rate", "parameter 'caravan.yaw_rate' ('yaw_rate' in the FMU) is the output variable (continuous) of "
                         "component 'caravan': a binding sets a parameter or an input's start value"),
])
def test_a_system_binding_that_names_no_components_parameter_is_an_error(build_dir, tmp_path, name, needle):
    from master.ssp_archive import SspError
    with pytest.raises(SspError, match=re.escape(needle)):
        load_ssp(_with_system_binding(build_dir, tmp_path, {name: 1.0}), "baseline")


def test_component_names_repeated_across_subsystems_are_refused(build_dir, tmp_path):
    from master.ssp_archive import SspError, read_ssd
    from master.ssp_flatten import flatten_system
    sysd = read_ssd(_nested_ssp(build_dir, tmp_path)).system
    towcar = next(e for e in sysd.elements if e.name == "TowCar")
    sysd.elements.append(next(e for e in towcar.elements if e.name == "car"))    # a second 'car' at the top
    with pytest.raises(SspError, match="component name 'car' is used in more than one system"):
        flatten_system(sysd, "nested.ssp")


def _nested_system(build_dir, tmp_path, edit_text=None):
    from master.ssp_archive import read_ssd
    from ssp_edit import nest_in_subsystem

    def edit(name, data):
        if name != "SystemStructure.ssd":
            return data
        data = nest_in_subsystem(data, ("car", "driver"), "TowCar")
        return edit_text(data) if edit_text else data
    return read_ssd(edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "n.ssp", edit)).system


@pytest.mark.parametrize("change,needle", [
    ((b'endElement="TowCar" endConnector="car_hitch_fy"', b'endElement="TowCar" endConnector="car_hitch_fyy"'),
     "the system 'CarCaravan/TowCar' has no connector 'car_hitch_fyy'"),       # a typo at the border
    ((b'startElement="car" startConnector="hitch_x" endConnector="car_hitch_x"',
      b'startElement="caravan" startConnector="hitch_x" endConnector="car_hitch_x"'),
     "connection caravan.hitch_x -> .car_hitch_x names 'caravan', which is no element of that system"),
])
def test_a_connection_to_what_its_system_does_not_hold_is_an_error(build_dir, tmp_path, change, needle):
    from master.ssp_archive import SspError
    from master.ssp_flatten import flatten_system

    def edit(data):
        assert data.count(change[0]) == 1
        return data.replace(*change)
    with pytest.raises(SspError, match=re.escape(needle)):
        flatten_system(_nested_system(build_dir, tmp_path, edit), "n.ssp")


def test_transformations_compose_in_path_order_and_a_suppressed_unit_conversion_stays_off(build_dir, tmp_path):
    """towball.car_fy -> TowCar.car_hitch_fy (x 2, + 0.1) -> car.hitch_fy (x 3, + 0.5): y = 3 (2 x + 0.1)
    + 0.5 = 6 x + 0.8 (the reverse order would give + 1.1)."""
    from master.ssp_flatten import flatten_system
    sysd = _nested_system(build_dir, tmp_path)
    lts = {(("CarCaravan",), "towball", "car_fy", "TowCar", "car_hitch_fy"): (2.0, 0.1, True),
           (("CarCaravan", "TowCar"), None, "car_hitch_fy", "car", "hitch_fy"): (3.0, 0.5, False)}
    conn = next(c for c in flatten_system(sysd, "n.ssp", lts).connections
                if c.start == ("towball", "car_fy") and c.end == ("car", "hitch_fy"))
    assert (conn.factor, conn.offset) == (pytest.approx(6.0), pytest.approx(0.8)) and not conn.convert_units


def _ssv_with_units(values: dict, units: str = "") -> bytes:
    """An .ssv whose values carry units ({name: (value, unit)}), with <ssv:Units> definitions."""
    rows = "".join(f'<ssv:Parameter name="{k}"><ssv:Real value="{v}" unit="{u}"/></ssv:Parameter>'
                   for k, (v, u) in values.items())
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet '
            'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
            'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" '
            f'name="integrator"><ssv:Parameters>{rows}</ssv:Parameters>'
            + (f"<ssv:Units>{units}</ssv:Units>" if units else "") + '</ssv:ParameterSet>').encode()


def _with_top_binding(build_dir, tmp_path, binding: bytes, extra=()):
    def edit(name, data):
        return data.replace(b"<ssd:Elements>", binding + b"<ssd:Elements>", 1) if name == "SystemStructure.ssd" else data
    return edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "units.ssp", edit, extra_files=extra)


def test_a_value_given_in_another_unit_is_converted_to_the_parameters(build_dir, tmp_path):
    # units defined in the .ssv itself, and a display unit the FMU declares (the driver's km/h)
    ssv = _ssv_with_units({"caravan.yaw_inertia": (2156000.0, "g.m2"), "caravan.hitch_to_axle": (3400.0, "mm"),
                           "driver.set_speed": (90.0, "km/h"), "caravan.roll_inertia": (706.7, "kg.m2")},
                          '<ssc:Unit name="g.m2"><ssc:BaseUnit kg="1" m="2" factor="0.001"/></ssc:Unit>'
                          '<ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>')
    ssp = _with_top_binding(build_dir, tmp_path, _binding("resources/with_units.ssv"),
                            [("resources/with_units.ssv", ssv)])
    got = _applied(ssp, "caravan.yaw_inertia", "caravan.hitch_to_axle", "driver.set_speed", "caravan.roll_inertia")
    assert got == pytest.approx([2156.0, 3.4, 25.0, 706.7], rel=1e-12)


@pytest.mark.parametrize("unit,why", [("m", "which does not convert to the parameter's kg.m2"),
                                       ("furlong", "a unit that neither the .ssv, the .ssd nor the FMU defines")])
def test_a_value_whose_unit_does_not_convert_names_the_file_and_the_parameter(build_dir, tmp_path, unit, why):
    from master.ssp_archive import SspError
    ssv = _ssv_with_units({"caravan.yaw_inertia": (1.2, unit)})
    ssp = _with_top_binding(build_dir, tmp_path, _binding("resources/with_units.ssv"),
                            [("resources/with_units.ssv", ssv)])
    with pytest.raises(SspError, match=re.escape(f"resources/with_units.ssv: parameter 'caravan.yaw_inertia' is "
                                                 f"given in {unit}, {why}")):
        load_ssp(ssp, "baseline")


@pytest.mark.parametrize("prefix,source", [("caravan.", "caravan.I"), ("", "I")])
def test_an_ssm_mapping_written_inline_in_the_ssd_is_applied(build_dir, tmp_path, prefix, source):
    # FMPy reads a ParameterMapping without a source as empty; the loader reads its entries itself,
    # before it resolves the names (a source that is no component's parameter is renamed first)
    inline = (f'<ssd:ParameterBindings><ssd:ParameterBinding source="resources/system_values.ssv" prefix="{prefix}">'
              f'<ssd:ParameterMapping><ssm:ParameterMapping '
              f'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping">'
              f'<ssm:MappingEntry source="{source}" target="caravan.yaw_inertia">'
              f'<ssc:LinearTransformation factor="2" offset="0"/></ssm:MappingEntry>'
              f'<ssm:MappingEntry source="{source}" target="caravan.roll_inertia"/>'
              f'</ssm:ParameterMapping></ssd:ParameterMapping></ssd:ParameterBinding></ssd:ParameterBindings>').encode()
    ssp = _with_top_binding(build_dir, tmp_path, inline, [("resources/system_values.ssv", _ssv({"I": 1000.0}))])
    assert _applied(ssp, "caravan.yaw_inertia", "caravan.roll_inertia") == [2000.0, 1000.0]


@pytest.mark.parametrize("suppress,expected", [(None, 50.0), ("true", 180.0), ("1", 180.0), ("false", 50.0)])
def test_a_mapping_entry_can_suppress_the_unit_conversion(build_dir, tmp_path, suppress, expected):
    # 90 km/h for the driver's set speed [m/s], mapped with a factor 2: converted first (25 m/s x 2),
    # or, with suppressUnitConversion (xs:boolean: true or 1), taken as it is (90 x 2)
    flag = f' suppressUnitConversion="{suppress}"' if suppress else ""
    inline = (f'<ssd:ParameterBindings><ssd:ParameterBinding source="resources/with_units.ssv">'
              f'<ssd:ParameterMapping><ssm:ParameterMapping '
              f'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping">'
              f'<ssm:MappingEntry source="S" target="driver.set_speed"{flag}>'
              f'<ssc:LinearTransformation factor="2" offset="0"/></ssm:MappingEntry>'
              f'</ssm:ParameterMapping></ssd:ParameterMapping></ssd:ParameterBinding></ssd:ParameterBindings>').encode()
    ssp = _with_top_binding(build_dir, tmp_path, inline,
                            [("resources/with_units.ssv", _ssv_with_units({"S": (90.0, "km/h")}))])
    assert _applied(ssp, "driver.set_speed") == [pytest.approx(expected, rel=1e-12)]


def test_a_parameters_unit_may_come_from_its_declared_type(tmp_path):
    # FMI 2.0: a variable without a unit of its own has its declared type's (fmpy does not copy it)
    from fmpy import read_model_description
    from master.units import variable_unit
    md = tmp_path / "modelDescription.xml"
    md.write_text('<?xml version="1.0" encoding="UTF-8"?><fmiModelDescription fmiVersion="2.0" modelName="m" '
                  'guid="{0}"><CoSimulation modelIdentifier="m"/><UnitDefinitions><Unit name="m/s">'
                  '<BaseUnit m="1" s="-1"/></Unit></UnitDefinitions><TypeDefinitions><SimpleType name="Velocity">'
                  '<Real unit="m/s"/></SimpleType></TypeDefinitions><ModelVariables>'
                  '<ScalarVariable name="v" valueReference="0" causality="parameter" variability="fixed">'
                  '<Real declaredType="Velocity" start="1"/></ScalarVariable>'
                  '<ScalarVariable name="w" valueReference="1" causality="parameter" variability="fixed">'
                  '<Real start="1"/></ScalarVariable></ModelVariables><ModelStructure/></fmiModelDescription>')
    variables = {v.name: v for v in read_model_description(str(md), validate=False).modelVariables}
    assert variables["v"].unit is None and variable_unit(variables["v"]) == "m/s"
    assert variable_unit(variables["w"]) is None


def test_an_fmus_own_unit_and_display_unit_definitions_convert(fmu_dir):
    # what a connection or a value between two units neither the .ssd nor the .ssv defines falls back on
    import math
    from fmpy import read_model_description
    from master.ssp_values import fmu_units, unit_conversion
    defined = fmu_units(read_model_description(str(fmu_dir / "Driver.fmu")))
    assert unit_conversion("deg/s", "rad/s", defined) == pytest.approx((math.pi / 180.0, 0.0), rel=1e-15)
    assert unit_conversion("m/s", "km/h", defined) == pytest.approx((3.6, 0.0), rel=1e-15)
    assert unit_conversion("N.m", "N/m", defined) is None                 # different dimensions


@pytest.mark.parametrize("sub,end,factor,offset", [("kN", None, 1.0, 500.0), (None, "kN", 1e-3, 0.5),
                                                    ("N", "kN", 1e-3, 5e-4)])
def test_a_unit_on_a_subsystem_connector_converts_hop_by_hop(build_dir, tmp_path, sub, end, factor, offset):
    """towball.car_fy [N] -> TowCar.car_hitch_fy [sub] -> car.hitch_fy [end, else the FMU's N], the outer
    hop offset by 0.5 in its end connector's unit: 500 N through a kN subsystem connector; with the
    subsystem's undeclared and the end in kN, the conversion comes first (0.5 kN); with it in N, the
    offset is 0.5 N, converted to kN after it."""
    from lxml import etree
    from ssp_edit import nest_in_subsystem
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}

    def edit(name, data):
        if name != "SystemStructure.ssd":
            return data
        root = etree.fromstring(nest_in_subsystem(data, ("car", "driver"), "TowCar"))
        unit = etree.SubElement(root.find("ssd:Units", ns), "{%s}Unit" % ns["ssc"], name="kN")
        etree.SubElement(unit, "{%s}BaseUnit" % ns["ssc"], kg="1", m="1", s="-2", factor="1000")
        if sub:
            root.find(".//ssd:System[@name='TowCar']/ssd:Connectors/ssd:Connector[@name='car_hitch_fy']/ssc:Real",
                      ns).set("unit", sub)
        if end:
            root.find(".//ssd:Component[@name='car']/ssd:Connectors/ssd:Connector[@name='hitch_fy']/ssc:Real",
                      ns).set("unit", end)
        outer = root.find(".//ssd:Connection[@startElement='towball'][@startConnector='car_fy']", ns)
        etree.SubElement(outer, "{%s}LinearTransformation" % ns["ssc"], factor="1", offset="0.5")
        return etree.tostring(root, xml_declaration=True, encoding="UTF-8")
    loaded = load_ssp(edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "units.ssp", edit), "baseline")
    try:
        conn = next(c for c in loaded.system.connections if (c.source_unit, c.source_variable, c.target_unit,
                                                              c.target_variable) == ("towball", "car_fy", "car", "hitch_fy"))
        assert (conn.factor, conn.offset) == (pytest.approx(factor, rel=1e-12), pytest.approx(offset, rel=1e-12))
    finally:
        loaded.system.close()


@pytest.mark.parametrize("inline", [False, True])
def test_a_mapping_entry_with_another_transformation_is_refused_by_name(build_dir, tmp_path, inline):
    # FMPy passes such a value on untransformed; an integer mapping of the caravan's yaw inertia
    from master.ssp_archive import SspError
    entry = (b'<ssm:MappingEntry source="caravan.I" target="caravan.yaw_inertia"><ssc:IntegerMappingTransformation>'
             b'<ssc:MapEntry source="1" target="2"/></ssc:IntegerMappingTransformation></ssm:MappingEntry>')
    ssm_ns = b'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"'
    if inline:
        binding = (b'<ssd:ParameterBindings><ssd:ParameterBinding source="resources/system_values.ssv" '
                   b'prefix="caravan."><ssd:ParameterMapping><ssm:ParameterMapping ' + ssm_ns + b'>' + entry
                   + b'</ssm:ParameterMapping></ssd:ParameterMapping></ssd:ParameterBinding></ssd:ParameterBindings>')
        ssp = _with_top_binding(build_dir, tmp_path, binding, [("resources/system_values.ssv", _ssv({"I": 1.0}))])
    else:
        ssm = (b'<?xml version="1.0" encoding="UTF-8"?><ssm:ParameterMapping '
               b'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" ' + ssm_ns + b' version="1.0">'
               + entry + b'</ssm:ParameterMapping>')
        ssp = _with_system_binding(build_dir, tmp_path, {"I": 1.0}, prefix="caravan.", ssm=ssm)
    with pytest.raises(SspError, match="mapping entry caravan.I -> caravan.yaw_inertia: its IntegerMappingTransformation "
                                       "is not supported"):
        load_ssp(ssp, "baseline")


@pytest.mark.parametrize("declared,expected", [('<ssc:Real unit="m/s"/>', 25.0), ("<ssc:Real/>", 90.0)])
def test_a_unitless_fmu_parameter_takes_the_unit_its_ssd_connector_declares(foreign_ssp, tmp_path, declared, expected):
    # the foreign tow vehicle's 'speed' has no unit in its FMU: the .ssd's connector says m/s, so 90 km/h
    # is converted; where nothing declares a unit the value is taken as it is
    tow = b'<ssd:Component name="tow" source="resources/LaneChangeTow.fmu"/>'
    with_binding = (b'<ssd:Component name="tow" source="resources/LaneChangeTow.fmu"><ssd:Connectors>'
                    b'<ssd:Connector name="speed" kind="parameter">' + declared.encode() + b'</ssd:Connector>'
                    b'</ssd:Connectors><ssd:ParameterBindings><ssd:ParameterBinding source="resources/tow.ssv"/>'
                    b'</ssd:ParameterBindings></ssd:Component>')

    def edit(name, data):
        if name == "SystemStructure.ssd":
            assert tow in data
            return data.replace(tow, with_binding)
        return data
    ssp = edited_ssp(foreign_ssp, tmp_path / "tow.ssp", edit,
                     [("resources/tow.ssv", _ssv_with_units({"speed": (90.0, "km/h")}))])
    assert _applied(ssp, "tow.speed") == [pytest.approx(expected, rel=1e-12)]


# ----------------------------------------------------------------------------- a system of another project
_OSP_STEP = ('<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm '
             'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"><osp:FixedStepAlgorithm '
             'baseStepSize="0.02"/></osp:Algorithm></ssc:Annotation></ssd:Annotations>')


def _tow_alone_ssp(foreign_ssp, path, name="tow", stop_time=None, deflate=False, loop=False, experiment_body="",
                   system_annotations=""):
    """An .ssp of the foreign tow vehicle alone (nothing of this project in it), as another tool packs
    one: its FMU deflated inside the zip where `deflate`, its DefaultExperiment where `stop_time`; where
    `loop`, its ball's y fed back into its (ignored) lateral force input, a signal another unit reads;
    another tool's annotations in its DefaultExperiment and its system where given."""
    import zipfile
    experiment = (f'<ssd:DefaultExperiment stopTime="{stop_time}">{experiment_body}</ssd:DefaultExperiment>'
                  if stop_time else "")
    loop = ('<ssd:Connections><ssd:Connection startElement="tow" startConnector="hitch_y" endElement="tow" '
            'endConnector="hitch_fy"/></ssd:Connections>') if loop else ""
    ssd = ('<?xml version="1.0" encoding="UTF-8"?>'
           '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
           'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="TowAlone">'
           f'<ssd:System name="TowAlone"><ssd:Elements><ssd:Component name="{name}" '
           f'source="resources/LaneChangeTow.fmu"/></ssd:Elements>{loop}{system_annotations}</ssd:System>'
           f'{experiment}</ssd:SystemStructureDescription>')
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED) as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        zf.write(foreign_ssp.parent / "LaneChangeTow.fmu", "resources/LaneChangeTow.fmu")
    return path


def test_another_projects_deflated_ssp_runs_to_its_default_experiment_recording_every_output(foreign_ssp, tmp_path):
    """What most tools write: FMUs deflated inside the .ssp (run.ssp's copy of them read the source's
    deflated bytes as stored and crashed after the run); no signal of this project's, so every output
    is recorded; its DefaultExperiment's stop time, not the scenario's 10 s."""
    import json
    import zipfile
    ssp = _tow_alone_ssp(foreign_ssp, tmp_path / "alone.ssp", stop_time=1.5, deflate=True)
    out = tmp_path / "out"
    assert main(["run", "--ssp", str(ssp), "--algorithm", "fixed", "--step", "0.01", "--quiet", "--out", str(out)]) == 0
    rows = (out / "results.csv").read_text().splitlines()
    assert rows[0].split(",")[1:] == [f"tow.{n}" for n in ("hitch_x", "hitch_y", "hitch_z", "hitch_vx", "hitch_vy",
                                                            "hitch_vz", "yaw", "yaw_rate")]
    assert float(rows[-1].split(",")[0]) == pytest.approx(1.5)
    # the lane change of the fixture: y = 0.5 (1 - cos(2 pi (t - 0.5) / 2)) at t = 1.5 s
    assert float(rows[-1].split(",")[2]) == pytest.approx(1.0, abs=1e-9)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["system"] == "TowAlone" and summary["completed"]
    with zipfile.ZipFile(out / "run.ssp") as zf:
        assert zf.testzip() is None
        inner = zf.read("resources/LaneChangeTow.fmu")
    with zipfile.ZipFile(__import__("io").BytesIO(inner)) as fmu:
        assert fmu.testzip() is None and "modelDescription.xml" in fmu.namelist()
    # and the run.ssp repeats the run
    assert main(["run", "--ssp", str(out / "run.ssp"), "--algorithm", "fixed", "--step", "0.01", "--quiet",
                 "--out", str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "results.csv").read_text() == (out / "results.csv").read_text()


def test_a_unit_output_another_reads_ends_the_run_where_it_turns_nan(foreign_ssp, tmp_path, capsys, caplog):
    import logging
    out = tmp_path / "out"
    rc = main(["run", "--ssp", str(_tow_alone_ssp(foreign_ssp, tmp_path / "loop.ssp", loop=True)), "--algorithm",
               "fixed", "--step", "0.01", "--stop-time", "2", "--set", "tow.amplitude=nan", "--quiet", "--out", str(out)])
    said = capsys.readouterr().out
    assert rc == 4 and "unit 'tow' failed: its output 'hitch_y' is nan at t=0.5" in said
    rows = (out / "results.csv").read_text().splitlines()
    assert float(rows[-1].split(",")[0]) == pytest.approx(0.5)      # the row that shows it, and no later one
    # recorded only (read by no unit), a NaN does not spread: the run goes on, and the column is said
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        rc = main(["run", "--ssp", str(_tow_alone_ssp(foreign_ssp, tmp_path / "alone.ssp")), "--algorithm", "fixed",
                   "--step", "0.01", "--stop-time", "2", "--set", "tow.amplitude=nan", "--quiet",
                   "--out", str(tmp_path / "out2")])
    assert rc == 0 and "results.csv: tow.hitch_y is not finite from t=0.5" in caplog.text


def test_a_component_name_with_a_dot_is_refused_at_load(foreign_ssp, tmp_path):
    from master.ssp_archive import SspError
    with pytest.raises(SspError, match=r"component name 'tow\.1' holds a dot"):
        load_ssp(_tow_alone_ssp(foreign_ssp, tmp_path / "dotted.ssp", name="tow.1"), "baseline")


def test_the_run_ssv_writes_each_value_as_its_type(tmp_path):
    """run.ssp's values are read back by SSP readers against the FMUs' types: an Integer or Boolean
    written as a Real was refused (fmpy's reader here, as any conforming one)."""
    from fmpy.ssp.ssd import read_ssv
    from master.ssp_write import ssv_text
    path = tmp_path / "v.ssv"
    path.write_text(ssv_text("run", {"n": ("Integer", 3), "on": ("Boolean", True), "off": ("Boolean", "false"),
                                     "x": ("Real", 0.1), "s": ("String", "a<b")}))
    read = {p.name: (p.type, str(p.value)) for p in read_ssv(str(path)).parameters}     # (fmpy keeps the text)
    assert read == {"n": ("Integer", "3"), "on": ("Boolean", "true"), "off": ("Boolean", "false"),
                    "x": ("Real", "0.1"), "s": ("String", "a<b")}


def test_a_binding_sets_an_inputs_start_value_as_ssp_allows(foreign_ssp, tmp_path):
    """SSP 1.0 (5.3.5): bindings set parameters and the start values of other variables, an input's too
    (it was refused as an unknown parameter): the tow vehicle's unconnected input holds the bound value
    (an output's is refused: the parametrised test above)."""
    import zipfile
    alone = _tow_alone_ssp(foreign_ssp, tmp_path / "alone.ssp")
    bound = tmp_path / "bound.ssp"
    with zipfile.ZipFile(alone) as zin, zipfile.ZipFile(bound, "w") as zout:
        ssd = zin.read("SystemStructure.ssd").replace(b'source="resources/LaneChangeTow.fmu"/>',
                                                      b'source="resources/LaneChangeTow.fmu">'
                                                      + _binding("resources/tow.ssv") + b"</ssd:Component>")
        zout.writestr("SystemStructure.ssd", ssd)
        zout.writestr("resources/LaneChangeTow.fmu", zin.read("resources/LaneChangeTow.fmu"))
        zout.writestr("resources/tow.ssv", _ssv({"hitch_fx": 12.5}))
    loaded = load_ssp(bound, "baseline")
    try:
        assert loaded.system.units["tow"].variable("hitch_fx").causality == "input"
        assert loaded.system.units["tow"].get("hitch_fx") == 12.5 and loaded.parameters["tow"]["hitch_fx"] == ("Real", 12.5)
    finally:
        loaded.system.close()


def test_set_gives_an_inputs_start_value_as_a_binding_may(foreign_ssp, tmp_path, capsys, caplog):
    """--set takes what a binding takes (it refused an input as "no parameter"): the unconnected input
    holds the value; a connected one is warned as a binding's is; an output is refused saying what
    it is."""
    import logging
    alone = _tow_alone_ssp(foreign_ssp, tmp_path / "alone.ssp")
    loaded = load_ssp(alone, "baseline", {"tow.hitch_fx": 12.5})
    try:
        assert loaded.system.units["tow"].get("hitch_fx") == 12.5 and loaded.parameters["tow"]["hitch_fx"] == ("Real", 12.5)
    finally:
        loaded.system.close()
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        load_ssp(_tow_alone_ssp(foreign_ssp, tmp_path / "loop.ssp", loop=True), "baseline",
                 {"tow.hitch_fy": 3.0}).system.close()
    assert "the start value given to tow.hitch_fy holds until its connection first sets the input" in caplog.text
    capsys.readouterr()
    assert main(["run", "--ssp", str(alone), "--set", "tow.hitch_y=1", "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "'hitch_y' is the output variable (continuous) of component 'tow'" in err and len(err.splitlines()) == 1


def test_what_the_master_does_not_run_is_said_by_name(foreign_ssp, tmp_path, caplog):
    """A nested .ssp component, a bare .ssd given as the .ssp: refused saying what they are; a component
    that asks for model exchange its FMU does not offer runs as co-simulation, which is said (one whose
    FMU offers it runs so: tests/test_model_exchange.py)."""
    import logging
    import zipfile
    from master.ssp_archive import SspError
    alone = _tow_alone_ssp(foreign_ssp, tmp_path / "alone.ssp")
    with zipfile.ZipFile(alone) as zf:
        ssd = zf.read("SystemStructure.ssd").decode()
    nested = tmp_path / "nested.ssp"
    with zipfile.ZipFile(nested, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd.replace('source="resources/LaneChangeTow.fmu"',
                                                       'source="resources/alone.ssp" type="application/x-ssp-package"'))
        zf.write(alone, "resources/alone.ssp")
    with pytest.raises(SspError, match=r"component 'tow' is an SSP package \(resources/alone.ssp\), which this "
                                       r"master does not run"):
        load_ssp(nested, "baseline")
    definition = tmp_path / "definition.ssp"      # (it was "cannot read the model description: ... not a zip")
    with zipfile.ZipFile(definition, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd.replace('source="resources/LaneChangeTow.fmu"',
                                                       'source="resources/tow.ssd" type="application/x-ssp-definition"'))
        zf.writestr("resources/tow.ssd", ssd)
    with pytest.raises(SspError, match=r"component 'tow' is a system structure definition \(resources/tow.ssd\), "
                                       r"which this master does not run as a component"):
        load_ssp(definition, "baseline")
    bare = tmp_path / "System.ssd"
    bare.write_text(ssd)
    with pytest.raises(SspError, match=r"a system structure description \(.ssd\), not an .ssp archive"):
        load_ssp(bare, "baseline")
    me = tmp_path / "me.ssp"
    with zipfile.ZipFile(me, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd.replace('<ssd:Component name="tow"',
                                                       '<ssd:Component name="tow" implementation="ModelExchange"'))
        zf.write(foreign_ssp.parent / "LaneChangeTow.fmu", "resources/LaneChangeTow.fmu")
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        load_ssp(me, "baseline").system.close()
    assert ("component 'tow' asks for ModelExchange, which its FMU does not offer; this master runs it as "
            "co-simulation") in caplog.text


def test_a_default_experiment_too_long_to_hold_is_refused_by_its_name_before_loading(foreign_ssp, tmp_path, capsys):
    ssp = _tow_alone_ssp(foreign_ssp, tmp_path / "long.ssp", stop_time=1e12)
    assert main(["run", "--ssp", str(ssp), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "long.ssp's DefaultExperiment stopTime 1e+12 s with results every 0.01 s" in err
    assert not (tmp_path / "o").exists()


def test_a_start_value_bound_to_a_connected_input_is_said_to_be_overwritten(build_dir, tmp_path, caplog):
    import logging
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        load_ssp(_with_system_binding(build_dir, tmp_path, {"caravan.hitch_fy": 12.5}), "baseline").system.close()
    assert "the start value bound to caravan.hitch_fy holds until its connection first sets the input" in caplog.text


@pytest.mark.parametrize("where", ["osp", "oms"])
def test_another_tools_system_runs_at_the_fixed_step_its_annotation_states(foreign_ssp, tmp_path, capsys, caplog,
                                                                            where):
    """libcosim's demo .ssp states its step in an OSP annotation of the DefaultExperiment, OMSimulator's
    in one of the system: without --algorithm or --step the run takes it (it ran the adaptive master
    at 1 ms instead), and says so; asked for, another master runs. A run of nothing of this project's
    does not warn that the scenario's car and driver settings had no place, unless a scenario was asked
    for."""
    import json
    import logging
    oms = ('<ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations xmlns:oms="https://raw.'
           'githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"><oms:SimulationInformation>'
           '<oms:FixedStepMaster description="oms-ma" stepSize="0.020000"/></oms:SimulationInformation>'
           '</oms:Annotations></ssc:Annotation></ssd:Annotations>')
    ssp = _tow_alone_ssp(foreign_ssp, tmp_path / "stated.ssp", stop_time=1.0,
                         experiment_body=_OSP_STEP if where == "osp" else "",
                         system_annotations=oms if where == "oms" else "")
    out = tmp_path / "out"
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        assert main(["run", "--ssp", str(ssp), "--quiet", "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert "stated.ssp states a fixed step of 0.02 s" in said
    assert ("OSP annotation (libcosim)" if where == "osp" else "OMSimulator annotation") in said
    assert "not applied" not in caplog.text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["algorithm"]["name"] == "fixed" and summary["algorithm"]["step"] == 0.02
    assert summary["statistics"]["macro_steps"] == 50
    assert summary["scenario"]["system"] == "TowAlone" and summary["scenario"]["applied"] is False
    # results every 20 ms, the step (not the 10 ms default a fixed 20 ms step cannot land on)
    times = [float(r.split(",")[0]) for r in (out / "results.csv").read_text().splitlines()[1:]]
    assert times[:3] == pytest.approx([0.0, 0.02, 0.04]) and times[-1] == pytest.approx(1.0)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        assert main(["run", "--ssp", str(ssp), "--algorithm", "adaptive", "--speed", "20", "--quiet",
                     "--out", str(tmp_path / "asked")]) == 0
    assert "states a fixed step" not in capsys.readouterr().out
    assert "the scenario's settings for what stated.ssp does not have were not applied" in caplog.text
    summary = json.loads((tmp_path / "asked" / "summary.json").read_text())
    assert summary["algorithm"]["name"] == "adaptive"


# ----------------------------------------------------------------------------- an enumeration
@pytest.fixture(scope="module")
def gear_selector_fmu(tmp_path_factory):
    """tests/fixtures/selector's FMU with its Integer input `gear` declared an Enumeration of the type
    Gear (first = 1, second = 2), as a Modelica tool exports a choice."""
    import subprocess
    import sys
    import zipfile
    from pathlib import Path
    where = tmp_path_factory.mktemp("selector")
    script = Path(__file__).parent / "fixtures" / "selector" / "gear_selector.py"
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(where)],
                   check=True, capture_output=True, cwd=where, timeout=300)
    built, fmu = where / "GearSelector.fmu", where / "GearSelectorEnum.fmu"
    with zipfile.ZipFile(built) as zin, zipfile.ZipFile(fmu, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                text = text.replace("<LogCategories>", '<TypeDefinitions><SimpleType name="Gear"><Enumeration>'
                                    '<Item name="first" value="1"/><Item name="second" value="2"/>'
                                    "</Enumeration></SimpleType></TypeDefinitions><LogCategories>", 1)
                text = text.replace('<Integer start="1"/>', '<Enumeration declaredType="Gear" start="1"/>', 1)
                assert 'declaredType="Gear"' in text
                data = text.encode()
            zout.writestr(info, data)
    return fmu


def _gear_ssp(fmu, path, bound: str | None):
    import zipfile
    binding = _binding("resources/gear.ssv").decode() if bound is not None else ""
    ssd = ('<?xml version="1.0" encoding="UTF-8"?>'
           '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
           'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="Gears">'
           '<ssd:System name="Gears"><ssd:Elements><ssd:Component name="box" source="resources/Gear.fmu">'
           f'{binding}</ssd:Component></ssd:Elements></ssd:System>'
           '<ssd:DefaultExperiment stopTime="0.05"/></ssd:SystemStructureDescription>')
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        zf.write(fmu, "resources/Gear.fmu")
        if bound is not None:
            zf.writestr("resources/gear.ssv", _ssv({}).replace(
                b"<ssv:Parameters>", f'<ssv:Parameters><ssv:Parameter name="gear"><ssv:Enumeration '
                                     f'value="{bound}"/></ssv:Parameter>'.encode()))
    return path


def test_an_enumeration_is_bound_and_written_by_its_item_name(gear_selector_fmu, tmp_path, capsys):
    """SSP 1.0 gives an Enumeration by its item's name: the name binds the item's number (it was
    refused as no integer), a run's run.ssv writes the name back (it wrote a Real, which a strict
    reader refuses) and its run.ssp repeats the run; --set takes a name or a number; an item the type
    does not have is one line listing the items."""
    from fmpy.ssp.ssd import read_ssv
    ssp = _gear_ssp(gear_selector_fmu, tmp_path / "gears.ssp", "second")
    out = tmp_path / "out"
    assert main(["run", "--ssp", str(ssp), "--algorithm", "fixed", "--step", "0.01", "--quiet", "--out", str(out)]) == 0
    rows = (out / "results.csv").read_text().splitlines()
    assert rows[0].split(",")[1] == "box.ratio" and float(rows[-1].split(",")[1]) == 20.0
    written = {p.name: (p.type, p.value) for p in read_ssv(str(out / "run.ssv")).parameters}
    assert written["box.gear"] == ("Enumeration", "second")
    again = tmp_path / "again"
    assert main(["run", "--ssp", str(out / "run.ssp"), "--algorithm", "fixed", "--step", "0.01", "--quiet",
                 "--out", str(again)]) == 0
    assert (again / "results.csv").read_text() == (out / "results.csv").read_text()
    for given, ratio in (("first", 10.0), ("2", 20.0), ("2.0", 20.0)):
        o = tmp_path / f"set-{given}"
        assert main(["run", "--ssp", str(ssp), "--set", f"box.gear={given}", "--algorithm", "fixed", "--step",
                     "0.01", "--quiet", "--out", str(o)]) == 0
        assert float((o / "results.csv").read_text().splitlines()[-1].split(",")[1]) == ratio
    capsys.readouterr()
    assert main(["run", "--ssp", str(ssp), "--set", "box.gear=third", "--quiet", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "'gear' is 'third', no item of its enumeration 'Gear': one of 'first' (1), 'second' (2)" in err
    with pytest.raises(__import__("master.ssp_archive", fromlist=["SspError"]).SspError,
                       match=r"gear.ssv: parameter 'gear' is 'reverse', no item of its enumeration 'Gear'"):
        load_ssp(_gear_ssp(gear_selector_fmu, tmp_path / "bad.ssp", "reverse"), "baseline")


def test_an_enumeration_item_keeps_its_name_through_a_copy_and_bad_items_are_left_out():
    """An item whose value is no integer (an FMU read unvalidated) blocked every other item with an
    int() message; it is left out. A copy or pickle of a value keeps its item's name."""
    import copy
    import pickle
    from types import SimpleNamespace as NS
    from master.ssp_values import enumeration_value
    variable = NS(declaredType=NS(name="Gear", items=[NS(name="odd", value="1.5"), NS(name="second", value="2"),
                                                      NS(name="none", value=None)]))
    value = enumeration_value(variable, 2.0)
    assert value == 2 and value.item == "second"
    assert copy.deepcopy(value).item == "second" and pickle.loads(pickle.dumps(value)).item == "second"
    with pytest.raises(ValueError, match=r"is 'odd', no item of its enumeration 'Gear': one of 'second' \(2\)$"):
        enumeration_value(variable, "odd")
    with pytest.raises(ValueError, match="its type declares no item with an integer value"):
        enumeration_value(NS(declaredType=NS(name="T", items=[NS(name="a", value="x")])), "a")


def test_a_stated_step_that_is_no_step_is_said_and_one_off_the_result_grid_sets_it(foreign_ssp, tmp_path, capsys,
                                                                                  caplog):
    """A step annotation whose value is no positive number of seconds ("0.02s", "-1", "1_0") was
    skipped in silence; it is warned and the run takes its default master. A stated 3 ms step puts
    the results 9 ms apart (the whole number of its steps nearest the 10 ms default), so that every
    step is 3 ms."""
    import json
    import logging
    for bad in ("0.02s", "-1", "1_0"):
        ssp = _tow_alone_ssp(foreign_ssp, tmp_path / "bad.ssp", stop_time=0.2,
                             experiment_body=_OSP_STEP.replace('"0.02"', f'"{bad}"'))
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
            assert main(["run", "--ssp", str(ssp), "--quiet", "--out", str(tmp_path / "o")]) == 0
        assert f"bad.ssp: its OSP annotation (libcosim) states FixedStepAlgorithm baseStepSize='{bad}', which is " \
               f"no step in seconds: not taken" in caplog.text
        assert json.loads((tmp_path / "o" / "summary.json").read_text())["algorithm"]["name"] == "adaptive"
    ssp = _tow_alone_ssp(foreign_ssp, tmp_path / "odd.ssp", stop_time=0.12,
                         experiment_body=_OSP_STEP.replace('"0.02"', '"0.003"'))
    assert main(["run", "--ssp", str(ssp), "--quiet", "--out", str(tmp_path / "odd")]) == 0
    summary = json.loads((tmp_path / "odd" / "summary.json").read_text())
    assert summary["statistics"]["macro_steps"] == 40
    times = [float(r.split(",")[0]) for r in (tmp_path / "odd" / "results.csv").read_text().splitlines()[1:]]
    assert times[:3] == pytest.approx([0.0, 0.009, 0.018])


def test_a_scenario_setting_on_an_input_is_said_to_be_one_not_missing(build_dir, tmp_path, caplog, monkeypatch):
    """A setting the scenario implies for a variable the system has, but as an input (another tool's
    car whose speed is an input, here the caravan's hitch_fy), is not applied, and the warning says it
    is an input rather than that the system does not have it; one it lacks is still said to be lacking."""
    import logging
    import master.scenarios as scenarios
    loaded = load_ssp(build_dir / "CarCaravan.ssp", "baseline",
                      optional_overrides={"caravan.hitch_fy": 1.0, "caravan.no_such_thing": 2.0, "trailer.mass": 3.0})
    loaded.system.close()
    assert loaded.skipped_settings == ("caravan.hitch_fy", "caravan.no_such_thing", "trailer.mass")
    assert loaded.skipped_not_parameters == (("caravan.hitch_fy", "input"),)
    plain = scenarios.scenario_parameters
    monkeypatch.setattr(scenarios, "scenario_parameters",
                        lambda s: {**plain(s), "caravan.hitch_fy": 0.0, "caravan.no_such_thing": 1.0})
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--stop-time", "0.05", "--quiet",
                     "--out", str(tmp_path / "out")]) == 0
    assert ("the scenario's settings for what CarCaravan.ssp does not have were not applied: "
            "caravan.no_such_thing\n") in caplog.text + "\n"
    assert ("settings for variables CarCaravan.ssp has, but not as parameters, were not applied: "
            "caravan.hitch_fy (its input)") in caplog.text


@pytest.mark.parametrize("declared", [True, False])
def test_a_connection_written_from_the_input_to_the_output_runs_as_the_data_flows(build_dir, tmp_path, declared):
    """SSP 1.0: a connection's start and end do not say which way its data flows; the connectors'
    kinds (or, where the .ssd declares none, the FMUs' causalities) do. The link's side force on the
    car, written car.hitch_fy -> towball.car_fy, was refused ("source 'car.hitch_fy' is not an
    output"); it runs, bit for bit as written the other way."""
    ssp = _edited_connection(build_dir, tmp_path,
                             'startElement="towball" startConnector="car_fy" endElement="car" endConnector="hitch_fy"',
                             'startElement="car" startConnector="hitch_fy" endElement="towball" endConnector="car_fy"')
    if not declared:            # neither end's connectors in the .ssd: the FMUs' causalities say it
        def drop_connectors(name, data):
            if name != "SystemStructure.ssd":
                return data
            text = data.decode()
            for comp in ("car", "towball"):
                text = re.sub(rf'(<ssd:Component name="{comp}"[^>]*>)\s*<ssd:Connectors>.*?</ssd:Connectors>',
                              r"\1", text, count=1, flags=re.S)
            return text.encode()
        ssp = edited_ssp(ssp, tmp_path / "undeclared.ssp", drop_connectors)
    runs = []
    for path in (build_dir / "CarCaravan.ssp", ssp):
        loaded = load_ssp(path, "baseline", {"driver.steering_mode": "impulse", "driver.steer_start": 0.1})
        try:
            assert ("towball", "car_fy", "car", "hitch_fy") in [
                (c.source_unit, c.source_variable, c.target_unit, c.target_variable) for c in loaded.system.connections]
            runs.append(run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=0.01), 0.0, 0.5, 0.01,
                                         ["car.yaw_rate", "towball.car_fy"]))
        finally:
            loaded.system.close()
    assert np.max(np.abs(runs[0]["towball.car_fy"])) > 1.0          # the link works on the car
    assert np.array_equal(runs[0]["car.yaw_rate"], runs[1]["car.yaw_rate"])


def _member_renamed(build_dir, tmp_path, member, renamed, written, change=lambda data: data):
    """The project's .ssp with `member` stored as `renamed` (its data changed by `change`) and the
    .ssd's source naming it as `written`."""
    import zipfile
    with zipfile.ZipFile(build_dir / "CarCaravan.ssp") as zf:
        data = change(zf.read(member))

    def edit(name, content):
        if name == member:
            return None
        if name == "SystemStructure.ssd":
            assert f'source="{member}"'.encode() in content
            return content.replace(f'source="{member}"'.encode(), f'source="{written}"'.encode())
        return content
    return edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "renamed.ssp", edit, extra_files=[(renamed, data)])


def _with_kn_per_m(ssv: bytes) -> bytes:
    """An .ssv with the unit kN/m defined in it (SSP 1.0: a parameter set may define its own units)."""
    assert b"kN/m" in ssv
    return ssv.replace(b"</ssv:Parameters>", b'</ssv:Parameters><ssv:Units><ssc:Unit name="kN/m">'
                       b'<ssc:BaseUnit kg="1" s="-2" factor="1000"/></ssc:Unit></ssv:Units>', 1)


def test_a_component_source_is_read_as_the_uri_reference_it_is(build_dir, tmp_path):
    """SSP 1.0 makes a component's source a URI reference: "resources/Tow%20Ball.fmu" names the member
    "resources/Tow Ball.fmu" (it was "refers to missing resources/Tow%20Ball.fmu"); a name with a raw
    space is still found as written."""
    for written in ("resources/Tow%20Ball.fmu", "resources/Tow Ball.fmu"):
        ssp = _member_renamed(build_dir, tmp_path, "resources/Towball.fmu", "resources/Tow Ball.fmu", written)
        loaded = load_ssp(ssp, "baseline")
        try:
            assert "towball" in loaded.system.units
        finally:
            loaded.system.close()


def test_a_parameter_set_source_is_read_as_the_uri_reference_it_is(build_dir, tmp_path):
    """A binding's .ssv source is a URI reference too: "resources/tow%20ball.ssv" names the member
    "resources/tow ball.ssv" (it was "missing member ... 'resources/tow%20ball.ssv'"), its values
    and its units both read from it; a raw space is still found as written."""
    def stiffer(ssv):
        return _with_kn_per_m(ssv.replace(b'name="stiffness_x"><ssv:Real value="100000.0"/>',
                                          b'name="stiffness_x"><ssv:Real value="120" unit="kN/m"/>'))
    for written in ("resources/tow%20ball.ssv", "resources/tow ball.ssv"):
        ssp = _member_renamed(build_dir, tmp_path, "resources/towball_baseline.ssv", "resources/tow ball.ssv",
                              written, stiffer)
        loaded = load_ssp(ssp, "baseline")
        try:
            assert loaded.parameters["towball"]["stiffness_x"] == ("Real", 120000.0)
        finally:
            loaded.system.close()


@pytest.mark.parametrize("in_archive_too", [False, True])
def test_a_parameter_file_inside_the_component_is_refused_by_name(build_dir, tmp_path, in_archive_too):
    """sourceBase="component" resolves a binding's source against its FMU (a parameter file the FMU
    carries): fmpy reads every source from the archive, so it was "missing member ...", or, where the
    archive has a file of that name, read that file instead. Now it is named with its line."""
    def edit(name, data):
        if name != "SystemStructure.ssd":
            return data
        return data.replace(b'source="resources/towball_baseline.ssv"',
                            b'source="resources/towball_baseline.ssv" sourceBase="component"', 1)
    def edit_and_drop(name, data):
        return None if name == "resources/towball_baseline.ssv" else edit(name, data)
    ssp = edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "component.ssp",
                     edit if in_archive_too else edit_and_drop)
    with pytest.raises(Exception, match=r"component\.ssp: SystemStructure\.ssd line \d+: ParameterBinding source "
                                        r"'resources/towball_baseline\.ssv' has sourceBase=\"component\""):
        load_ssp(ssp, "baseline")


def test_a_signal_dictionary_reference_is_refused_by_name(build_dir, tmp_path):
    """SSP 1.0's signal dictionaries (a bus of named signals) are not run: a reference to one among a
    system's elements is an error naming it, not a run without its signals."""
    ssp = _edited_connection(build_dir, tmp_path, "<ssd:Elements>",
                             '<ssd:Elements><ssd:SignalDictionaryReference name="bus" dictionary="signals"/>')
    with pytest.raises(Exception, match=r"element 'bus' is a SignalDictionaryReference, which this master "
                                        r"cannot run"):
        load_ssp(ssp, "baseline")


def test_a_connector_kind_the_fmu_contradicts_is_named(build_dir, tmp_path):
    """The .ssd declaring the car's input hitch_fy an output ran silently (and would now turn the
    connection round by that kind): it is refused, naming the connector and both sides."""
    def edit(name, data):
        if name != "SystemStructure.ssd":
            return data
        return data.replace(b'<ssd:Connector name="hitch_fy" kind="input">',
                            b'<ssd:Connector name="hitch_fy" kind="output">', 1)
    ssp = edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "kind.ssp", edit)
    with pytest.raises(Exception, match=r"component 'car': connector 'hitch_fy' is declared kind output in the "
                                        r"\.ssd, but the FMU's variable is an input"):
        load_ssp(ssp, "baseline")


def test_units_that_cannot_roll_back_run_on_the_fixed_step_unless_a_master_is_chosen(build_dir, tmp_path, capsys):
    """Most other tools' FMUs cannot get/set their state, which the default adaptive master needs:
    without --algorithm (or --tolerance) the run takes the fixed step and says why; asked for, the
    adaptive master is refused as before, naming the unit."""
    import io
    import json
    import zipfile

    def edit(name, data):
        if name != "resources/Driver.fmu":
            return data
        buf = io.BytesIO()
        with zipfile.ZipFile(io.BytesIO(data)) as fin, zipfile.ZipFile(buf, "w") as fout:
            for item in fin.infolist():
                member = fin.read(item)
                if item.filename == "modelDescription.xml":
                    member = member.replace(b'canGetAndSetFMUstate="true"', b'canGetAndSetFMUstate="false"')
                fout.writestr(item, member)
        return buf.getvalue()
    ssp = edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "stateless.ssp", edit)
    out = tmp_path / "out"
    assert main(["run", "--ssp", str(ssp), "--stop-time", "0.1", "--quiet", "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert "driver cannot get/set its state (canGetAndSetFMUstate)" in said and "fixed-step master" in said
    assert json.loads((out / "summary.json").read_text())["algorithm"]["name"] == "fixed"
    assert main(["run", "--ssp", str(ssp), "--stop-time", "0.1", "--algorithm", "adaptive", "--quiet",
                 "--out", str(tmp_path / "asked")]) == 2
    assert "the 'adaptive' algorithm needs rollback, but unit 'driver'" in capsys.readouterr().err
    # a --step longer than the results' interval: the fixed step it falls back to takes it (it stepped
    # 10 ms to land on the result grid while saying 50 ms)
    assert main(["run", "--ssp", str(ssp), "--stop-time", "0.1", "--step", "0.05", "--quiet",
                 "--out", str(tmp_path / "long")]) == 0
    assert "fixed-step master runs at 0.05 s" in capsys.readouterr().out
    assert json.loads((tmp_path / "long" / "summary.json").read_text())["statistics"]["macro_steps"] == 2


def _rig_ssp(foreign_ssp, path, reversed_parameter_connection=False, values=None, height_in_mm=False):
    """The foreign tow vehicle inside a subsystem 'Mount' of a system 'Rig' whose own connectors carry
    values, as OMSimulator's systems do: a parameter 'ball_height' led (negated) to the tow vehicle's
    ball_z through Mount's 'z', an input 'lateral_push' nothing drives led to its hitch_fy, and a
    parameter 'lost' connected to nothing. The tow vehicle's own binding sets ball_z too."""
    import zipfile

    def connector(name, kind):
        unit = {"ball_height": ' unit="mm"', "z": ' unit="m"', "ball_z": ' unit="m"'}.get(name, "") if height_in_mm else ""
        return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:Real{unit}/></ssd:Connector>'

    def connection(a, ac, b, bc, extra=""):
        if reversed_parameter_connection and bc in ("ball_z", "z"):
            a, ac, b, bc = b, bc, a, ac
        start = f' startElement="{a}"' if a else ' startElement=""'
        end = f' endElement="{b}"' if b else ' endElement=""'
        body = f">{extra}</ssd:Connection>" if extra else "/>"
        return f'<ssd:Connection{start} startConnector="{ac}"{end} endConnector="{bc}"{body}'
    own = ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet '
           'version="1.0" name="own"><ssv:Parameters><ssv:Parameter name="ball_z"><ssv:Real value="-0.3"/>'
           '</ssv:Parameter></ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
           '</ssd:ParameterBindings>')
    mount = ('<ssd:System name="Mount"><ssd:Connectors>' + connector("z", "parameter") + connector("push", "input")
             + connector("y", "output")
             + '</ssd:Connectors><ssd:Elements><ssd:Component name="tow" source="resources/LaneChangeTow.fmu">'
             '<ssd:Connectors>' + connector("ball_z", "parameter") + connector("hitch_fy", "input")
             + connector("hitch_y", "output") + f'</ssd:Connectors>{own}</ssd:Component></ssd:Elements>'
             '<ssd:Connections>' + connection("", "z", "tow", "ball_z") + connection("", "push", "tow", "hitch_fy")
             + connection("tow", "hitch_y", "", "y")
             + '</ssd:Connections></ssd:System>')
    ssd = ('<?xml version="1.0" encoding="UTF-8"?>'
           '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
           'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
           'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="Rig">'
           '<ssd:System name="Rig"><ssd:Connectors>' + connector("ball_height", "parameter")
           + connector("lateral_push", "input") + connector("lost", "parameter") + connector("ball_y", "output")
           + '</ssd:Connectors>'
           + _binding("resources/rig.ssv").decode() + f'<ssd:Elements>{mount}</ssd:Elements><ssd:Connections>'
           + connection("", "ball_height", "Mount", "z", '<ssc:LinearTransformation factor="-1" offset="0"/>')
           + connection("", "lateral_push", "Mount", "push") + connection("Mount", "y", "", "ball_y")
           + '</ssd:Connections></ssd:System>'
           + ('<ssd:Units><ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit><ssc:Unit name="mm">'
              '<ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit></ssd:Units>' if height_in_mm else "")
           + '</ssd:SystemStructureDescription>')
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        zf.writestr("resources/rig.ssv", _ssv(values or {"ball_height": 0.45, "lateral_push": 12.5, "lost": 1.0}))
        zf.write(foreign_ssp.parent / "LaneChangeTow.fmu", "resources/LaneChangeTow.fmu")
    return path


@pytest.mark.parametrize("reversed_parameter_connection", [False, True])
def test_a_value_bound_to_a_systems_own_connector_goes_along_its_connections(foreign_ssp, tmp_path, caplog,
                                                                           reversed_parameter_connection):
    """A system's own connectors may carry values (SSP 1.0; OMSimulator writes them, and its own test
    systems were refused here as 'a system's own parameters are not supported'): a parameter's value
    reaches the component parameter its connections lead to, transformed on the way and over the
    component's own binding (as OMSimulator takes it), and an input nothing drives holds its value; a
    value that reaches nothing is said. A parameter connection written from the component's end
    (SSP 1.0: the kinds, not start and end, say which way it goes) reads the same."""
    import logging
    ssp = _rig_ssp(foreign_ssp, tmp_path / "rig.ssp", reversed_parameter_connection)
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        loaded = load_ssp(ssp, "baseline")
    try:
        assert loaded.parameters["tow"]["ball_z"] == ("Real", -0.45)
        assert loaded.system.units["tow"].get("ball_z") == -0.45
        assert loaded.system.units["tow"].get("hitch_fy") == 12.5
    finally:
        loaded.system.close()
    said = [r.getMessage() for r in caplog.records]
    assert sum("'lost' of the system 'Rig' reaches no component" in m for m in said) == 1, said
    # a run of it writes the values as they reached the component, and runs again to the same ones
    out = tmp_path / "run"
    assert main(["run", "--ssp", str(ssp), "--out", str(out), "--stop-time", "0.1", "--quiet"]) == 0
    again = load_ssp(out / "run.ssp", "baseline")
    try:
        assert again.parameters["tow"]["ball_z"] == ("Real", -0.45)
        assert again.system.units["tow"].get("hitch_fy") == 12.5
    finally:
        again.system.close()


def test_a_value_bound_to_a_system_connector_is_in_its_unit_and_converted_on_the_way(foreign_ssp, tmp_path):
    """A value given without a unit is in the unit of the connector it is bound to (the system's
    'ball_height' in mm), converted to the component's (its ball_z in m) along the connections."""
    ssp = _rig_ssp(foreign_ssp, tmp_path / "rig.ssp", values={"ball_height": 450.0}, height_in_mm=True)
    loaded = load_ssp(ssp, "baseline")
    try:
        assert loaded.parameters["tow"]["ball_z"] == ("Real", pytest.approx(-0.45, rel=1e-12))
    finally:
        loaded.system.close()


@pytest.mark.parametrize("name", ["ball_y", "Mount.y"])
def test_a_value_bound_to_a_systems_output_connector_is_refused_saying_what_it_is(foreign_ssp, tmp_path, name):
    from master.ssp_archive import SspError
    with pytest.raises(SspError, match=f"parameter '{re.escape(name)}' is the output connector "
                                       f"'{name.split('.')[-1]}' of the system 'Rig(/Mount)?': a binding sets"):
        load_ssp(_rig_ssp(foreign_ssp, tmp_path / "rig.ssp", values={name: 1.0}), "baseline")


def test_a_system_with_no_component_is_one_error_naming_it(foreign_ssp, tmp_path):
    import zipfile
    from master.ssp_archive import SspError
    path = tmp_path / "empty.ssp"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", '<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription '
                    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
                    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="E">'
                    '<ssd:System name="Outer"><ssd:Elements><ssd:System name="Inner"/></ssd:Elements>'
                    '</ssd:System></ssd:SystemStructureDescription>')
    with pytest.raises(SspError, match="the system 'Outer' holds no component \\(no FMU\\) to run"):
        load_ssp(path, "baseline")


def test_an_ssp_2_0_file_whose_content_is_ssp_1_0s_is_read_as_it_and_said_once(foreign_ssp, tmp_path, caplog):
    """OMSimulator writes version="2.0" in SSP 1.0's namespaces; its files were refused by the 1.0
    schema's version pattern alone. Read as SSP 1.0 where the content meets that schema, said once for
    the archive (it is read more than once a run); content it does not meet is the schema's error."""
    import logging
    import zipfile
    rig = _rig_ssp(foreign_ssp, tmp_path / "rig.ssp")

    def as_2_0(path, extra=b""):
        with zipfile.ZipFile(rig) as zin, zipfile.ZipFile(path, "w") as zout:
            for name in zin.namelist():
                data = zin.read(name)
                if name.endswith((".ssd", ".ssv")):
                    data = data.replace(b'version="1.0" name=', b'version="2.0" name=', 1)   # (not <?xml's)
                if name.endswith(".ssd"):
                    data = data.replace(b"<ssd:Elements>", extra + b"<ssd:Elements>", 1)
                zout.writestr(name, data)
        return path
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        for _ in range(2):
            loaded = load_ssp(as_2_0(tmp_path / "two.ssp"), "baseline")
            try:
                assert loaded.parameters["tow"]["ball_z"] == ("Real", -0.45)
            finally:
                loaded.system.close()
    said = [r.getMessage() for r in caplog.records if "later SSP version" in r.getMessage()]
    assert said == ["two.ssp: SystemStructure.ssd, rig.ssv state a later SSP version (2.0): read as SSP 1.0, "
                    "whose schema their content meets; what the later version adds is not read"]
    from master.ssp_archive import SspError
    with pytest.raises(SspError, match=r"(?s)validate SystemStructure.ssd \(SSP 2.0, checked as SSP 1.0, the version "
                                       r"this master reads\).*Unknown"):
        load_ssp(as_2_0(tmp_path / "newer.ssp", b"<ssd:Unknown/>"), "baseline")


def _system_output_ssp(foreign_ssp, path, top_unit="mm", sub_unit=None):
    """The foreign tow vehicle inside a subsystem, its ball's lateral offset led out to the top
    system's own output connector in mm (the component's connector declared in m)."""
    import zipfile

    def real(unit):
        return f'<ssc:Real unit="{unit}"/>' if unit else ""
    ssd = ('<?xml version="1.0" encoding="UTF-8"?>'
           '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
           'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="Outer">'
           '<ssd:System name="Outer"><ssd:Connectors>'
           f'<ssd:Connector name="ball_offset" kind="output">{real(top_unit)}</ssd:Connector>'
           '</ssd:Connectors><ssd:Elements>'
           f'<ssd:System name="Body"><ssd:Connectors><ssd:Connector name="y_out" kind="output">{real(sub_unit)}'
           '</ssd:Connector></ssd:Connectors>'
           '<ssd:Elements><ssd:Component name="tow" source="resources/LaneChangeTow.fmu">'
           '<ssd:Connectors><ssd:Connector name="hitch_y" kind="output"><ssc:Real unit="m"/></ssd:Connector>'
           '</ssd:Connectors></ssd:Component></ssd:Elements><ssd:Connections>'
           '<ssd:Connection startElement="tow" startConnector="hitch_y" endConnector="y_out"/>'
           '</ssd:Connections></ssd:System></ssd:Elements><ssd:Connections>'
           '<ssd:Connection startElement="Body" startConnector="y_out" endConnector="ball_offset"/>'
           '</ssd:Connections></ssd:System>'
           '<ssd:Units><ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>'
           '<ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>'
           '<ssc:Unit name="kg"><ssc:BaseUnit kg="1"/></ssc:Unit></ssd:Units>'
           '<ssd:DefaultExperiment stopTime="3"/></ssd:SystemStructureDescription>')
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        zf.write(foreign_ssp.parent / "LaneChangeTow.fmu", "resources/LaneChangeTow.fmu")
    return path


def test_a_systems_own_output_connector_is_recorded_in_its_unit(foreign_ssp, tmp_path):
    """A system's output connectors are its interface (what OMSimulator names its results by): each
    is recorded as "System.connector", from the component output its connections lead from (here
    through a subsystem's connector), converted to the connector's unit: the ball's 0.5 m lane change
    as 1000 times its metres. Asked alone, the component output it is computed from is not a column."""
    import csv
    import json
    ssp = _system_output_ssp(foreign_ssp, tmp_path / "Outer.ssp")
    loaded = load_ssp(ssp, "baseline")
    try:
        assert loaded.system.outputs["Outer.ball_offset"].source == "tow.hitch_y"
        r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=0.01), 0.0, 3.0, 0.01,
                             ["Outer.ball_offset", "tow.hitch_y"])
    finally:
        loaded.system.close()
    assert r.names == ["tow.hitch_y", "Outer.ball_offset"]
    assert np.max(r["tow.hitch_y"]) > 0.9 and np.allclose(r["Outer.ball_offset"], 1000.0 * r["tow.hitch_y"],
                                                         rtol=1e-12, atol=0.0)
    loaded = load_ssp(ssp, "baseline")
    try:
        alone = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=0.01), 0.0, 1.0, 0.01,
                                 ["Outer.ball_offset"])
    finally:
        loaded.system.close()
    assert alone.names == ["Outer.ball_offset"] and alone.values.shape[1] == 1
    out = tmp_path / "run"
    assert main(["run", "--ssp", str(ssp), "--out", str(out)]) == 0
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert float(rows[-1]["time"]) == pytest.approx(3.0)
    assert max(float(x["Outer.ball_offset"]) for x in rows) == pytest.approx(
        1000.0 * max(float(x["tow.hitch_y"]) for x in rows), rel=1e-9)
    assert json.loads((out / "summary.json").read_text())["units"]["Outer.ball_offset"] == "mm"


def test_a_system_output_takes_the_unit_declared_on_its_way_and_one_that_cannot_be_recorded_is_said(
        foreign_ssp, tmp_path, caplog):
    """The top connector declaring no unit: the subsystem's mm, which the value was converted to, names
    it (not the component's m); a connector whose unit does not convert (kg from m) is left out of the
    results and said, and the system still runs; a regress case names a system output's unit too."""
    import logging
    loaded = load_ssp(_system_output_ssp(foreign_ssp, tmp_path / "sub.ssp", top_unit=None, sub_unit="mm"), "baseline")
    try:
        out = loaded.system.outputs["Outer.ball_offset"]
        assert (out.unit, out.factor) == ("mm", 1000.0)
    finally:
        loaded.system.close()
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        loaded = load_ssp(_system_output_ssp(foreign_ssp, tmp_path / "kg.ssp", top_unit="kg"), "baseline")
    try:
        assert loaded.system.outputs == {}
        r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=0.01), 0.0, 0.1, 0.01, ["tow.hitch_y"])
    finally:
        loaded.system.close()
    assert r.completed
    assert "the system's output connector 'ball_offset'" in caplog.text and "m does not convert to kg" in caplog.text
    from analysis.regress import run_case
    units = {}
    case = {"ssp_path": str(_system_output_ssp(foreign_ssp, tmp_path / "reg.ssp")), "signals": ["Outer.ball_offset"],
            "scenario": {"stop_time": 0.2}}
    run_case("own", case, tmp_path, {}, units)
    assert units == {"Outer.ball_offset": "mm"}
