"""SSP features beyond the plain bindings: .ssm parameter mappings and connector units."""
import math

import pytest

from master.ssp_archive import SspError
from master.ssp_system import load_ssp
from ssp_edit import edited_ssp, with_model_description


def _edited(build_dir, tmp_path, edit, extra_files=()):
    return edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "edited.ssp", edit, extra_files)


SSV = b"""<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="baseline">
  <ssv:Parameters>
    <ssv:Parameter name="Ms_tonnes"><ssv:Real value="0.7"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""
SSM = b"""<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">
  <ssm:MappingEntry source="Ms_tonnes" target="sprung_mass"><ssc:LinearTransformation factor="1000" offset="0"/></ssm:MappingEntry>
</ssm:ParameterMapping>
"""


def test_ssm_mapping_renames_and_transforms_a_parameter(build_dir, tmp_path):
    """A second binding after the baseline's, with a .ssm: the later value wins (SSP 1.0 order)."""
    def edit(name, data):
        if name == "SystemStructure.ssd":
            return data.replace(
                b'<ssd:ParameterBinding source="resources/caravan_baseline.ssv"/>',
                b'<ssd:ParameterBinding source="resources/caravan_baseline.ssv"/>'
                b'<ssd:ParameterBinding source="resources/tonnes.ssv">'
                b'<ssd:ParameterMapping source="resources/tonnes.ssm"/></ssd:ParameterBinding>')
        return data
    ssp = _edited(build_dir, tmp_path, edit, [("resources/tonnes.ssv", SSV), ("resources/tonnes.ssm", SSM)])
    loaded = load_ssp(ssp, "baseline")
    try:
        assert loaded.parameters["caravan"]["sprung_mass"][1] == pytest.approx(700.0)
        assert loaded.system.units["caravan"].get("sprung_mass") == pytest.approx(700.0)
    finally:
        loaded.system.close()


def _with_units(unit_a, unit_b):
    def edit(name, data):
        if name == "SystemStructure.ssd":
            text = data.decode()
            car = text.index('<ssd:Component name="car"')
            drv = text.index('<ssd:Component name="driver"')
            tag = '<ssd:Connector name="steering_wheel_angle" kind="{}"><ssc:Real unit="rad"/>'
            i = text.index(tag.format("input"), car)
            text = text[:i] + tag.format("input").replace('unit="rad"', f'unit="{unit_b}"') \
                + text[i + len(tag.format("input")):]
            j = text.index(tag.format("output"), drv)
            text = text[:j] + tag.format("output").replace('unit="rad"', f'unit="{unit_a}"') \
                + text[j + len(tag.format("output")):]
            return text.encode()
        return data
    return edit


def test_declared_connector_units_are_converted(build_dir, tmp_path):
    ssp = _edited(build_dir, tmp_path, _with_units("rad", "deg"))
    loaded = load_ssp(ssp, "baseline")
    try:
        conn = next(c for c in loaded.system.connections
                    if c.source == "driver.steering_wheel_angle" and c.target == "car.steering_wheel_angle")
        assert conn.factor == pytest.approx(180.0 / math.pi)
    finally:
        loaded.system.close()


def test_units_the_ssd_defines_are_converted_by_their_base_units(build_dir, tmp_path):
    """<ssd:Units> defines a unit by its SI exponents, factor and offset: a 'decirad' (0.1 rad) and
    an offset 'radplus' (rad + 1) convert from rad where the small built-in table has neither."""
    units = ('<ssc:Unit name="decirad"><ssc:BaseUnit rad="1" factor="0.1"/></ssc:Unit>'
             '<ssc:Unit name="radplus"><ssc:BaseUnit rad="1" offset="-1"/></ssc:Unit>'
             '<ssc:Unit name="newton"><ssc:BaseUnit kg="1" m="1" s="-2"/></ssc:Unit>')

    def with_defined(unit_b):
        plain = _with_units("rad", unit_b)

        def edit(name, data):
            data = plain(name, data)
            if name == "SystemStructure.ssd":      # beside the units the .ssd defines (rad among them)
                assert b"<ssd:Units>" in data and b'<ssc:Unit name="rad">' in data
                data = data.replace(b"<ssd:Units>", b"<ssd:Units>" + units.encode(), 1)
            return data
        return edit
    for unit_b, factor, offset in (("decirad", 10.0, 0.0), ("radplus", 1.0, 1.0)):
        loaded = load_ssp(_edited(build_dir, tmp_path, with_defined(unit_b)), "baseline")
        try:
            conn = next(c for c in loaded.system.connections
                        if c.source == "driver.steering_wheel_angle" and c.target == "car.steering_wheel_angle")
            assert (conn.factor, conn.offset) == (pytest.approx(factor), pytest.approx(offset))
        finally:
            loaded.system.close()
    with pytest.raises(SspError, match="cannot convert rad to newton"):     # other dimensions
        load_ssp(_edited(build_dir, tmp_path, with_defined("newton")), "baseline")


def test_a_connection_that_suppresses_unit_conversion_is_not_converted(build_dir, tmp_path):
    plain = _with_units("rad", "deg")
    steer = b'<ssd:Connection startElement="driver" startConnector="steering_wheel_angle"'

    def edit(name, data):
        data = plain(name, data)
        return data.replace(steer, steer + b' suppressUnitConversion="true"') if name == "SystemStructure.ssd" else data
    loaded = load_ssp(_edited(build_dir, tmp_path, edit), "baseline")
    try:
        conn = next(c for c in loaded.system.connections
                    if c.source == "driver.steering_wheel_angle" and c.target == "car.steering_wheel_angle")
        assert (conn.factor, conn.offset) == (1.0, 0.0)
    finally:
        loaded.system.close()


def test_inconvertible_connector_units_are_an_error(build_dir, tmp_path):
    ssp = _edited(build_dir, tmp_path, _with_units("rad", "N"))
    with pytest.raises(SspError, match="steering_wheel_angle.*cannot convert rad to N"):
        load_ssp(ssp, "baseline")


def test_the_default_ssd_binds_only_the_baseline_and_variants_hold_the_other_sets(build_dir):
    import zipfile
    with zipfile.ZipFile(build_dir / "CarCaravan.ssp") as zf:
        names = zf.namelist()
        default = zf.read("SystemStructure.ssd").decode()
    assert {"SystemStructure.ssd", "condition2.ssd", "condition3.ssd", "unloaded.ssd"} <= set(names)
    assert default.count("<ssd:ParameterBinding ") == 4 and "_baseline.ssv" in default
    assert "_unloaded.ssv" not in default and "_condition3.ssv" not in default
    # applying every binding of SystemStructure.ssd in order, as SSP 1.0 says, gives the baseline
    loaded = load_ssp(build_dir / "CarCaravan.ssp", "baseline")
    try:
        assert loaded.system.units["caravan"].get("sprung_mass") == pytest.approx(762.1)
    finally:
        loaded.system.close()
    loaded = load_ssp(build_dir / "CarCaravan.ssp", "unloaded")
    try:
        assert loaded.system.units["caravan"].get("sprung_mass") == pytest.approx(380.7)
    finally:
        loaded.system.close()


def test_an_unknown_parameter_set_names_the_variants_there_are(build_dir):
    with pytest.raises(SspError, match=r"unknown parameter set 'loaded'.*available: baseline, condition2"):
        load_ssp(build_dir / "CarCaravan.ssp", "loaded")


def test_a_wrong_typed_ssv_entry_is_an_error_naming_file_and_parameter(build_dir, tmp_path):
    def edit(name, data):
        if name == "resources/caravan_baseline.ssv":
            return data.replace(b'<ssv:Parameter name="yaw_inertia"><ssv:Real value="1078.8"/>',
                                b'<ssv:Parameter name="yaw_inertia"><ssv:String value="1078.8"/>')
        return data
    ssp = _edited(build_dir, tmp_path, edit)
    with pytest.raises(SspError, match=r"caravan_baseline.ssv: parameter 'yaw_inertia' is given as String, "
                                       r"but 'caravan.yaw_inertia' is a Real"):
        load_ssp(ssp, "baseline")


def test_an_ssv_that_fails_the_schema_is_named_not_the_ssd(build_dir, tmp_path):
    # fmpy's schema check names SystemStructure.ssd for every file it validates
    def edit(name, data):
        if name == "resources/caravan_baseline.ssv":
            return data.replace(b'<ssv:Real value="1078.8"/>', b'<ssv:Real value="abc"/>')
        return data
    ssp = _edited(build_dir, tmp_path, edit)
    with pytest.raises(SspError, match=r"Failed to validate caravan_baseline.ssv:\nERROR \(line \d+.*'abc'") as err:
        load_ssp(ssp, "baseline")
    assert "SystemStructure.ssd" not in str(err.value)


def _driver_angle_in_degrees_by_declared_type(name, data):
    """The driver FMU states its steering output's unit only through a declared type (deg), and the
    .ssd's connector states none: the FMU's declared type is the unit left to convert by."""
    if name == "SystemStructure.ssd":
        text = data.decode()
        drv = text.index('<ssd:Component name="driver"')
        tag = '<ssd:Connector name="steering_wheel_angle" kind="output"><ssc:Real unit="rad"/>'
        i = text.index(tag, drv)
        return (text[:i] + tag.replace(' unit="rad"', '') + text[i + len(tag):]).encode()
    if name != "resources/Driver.fmu":
        return data

    def declared(md):
        md = md.replace("</UnitDefinitions>", '<Unit name="deg"><BaseUnit rad="1" factor="0.017453292519943295"/>'
                        '</Unit></UnitDefinitions><TypeDefinitions><SimpleType name="AngleInDegrees">'
                        '<Real quantity="Angle" unit="deg"/></SimpleType></TypeDefinitions>', 1)
        i = md.index('<ScalarVariable name="steering_wheel_angle"')
        j = md.index("</ScalarVariable>", i)
        edited = md[i:j].replace('unit="rad" displayUnit="deg"', 'declaredType="AngleInDegrees"')
        assert edited != md[i:j], "the steering output's unit attributes were not found"
        return md[:i] + edited + md[j:]
    return with_model_description(data, declared)


def test_an_fmu_variables_declared_type_gives_its_unit_to_the_connection(build_dir, tmp_path):
    loaded = load_ssp(_edited(build_dir, tmp_path, _driver_angle_in_degrees_by_declared_type), "baseline")
    try:
        conn = next(c for c in loaded.system.connections
                    if c.source == "driver.steering_wheel_angle" and c.target == "car.steering_wheel_angle")
        assert conn.factor == pytest.approx(math.pi / 180.0)
    finally:
        loaded.system.close()


def _model_exchange_only(name, data):
    """The Towball FMU's description made Model Exchange only."""
    if name != "resources/Towball.fmu":
        return data
    return with_model_description(data, lambda md: md.replace("<CoSimulation ", "<ModelExchange ", 1))


@pytest.mark.parametrize("edit,said", [
    (lambda name, data: b"not a zip" if name == "resources/Towball.fmu" else data,
     "cannot read the model description"),
    # (a model-exchange FMU runs, integrated by its unit: master.model_exchange; this binary has no
    # model-exchange functions)
    (_model_exchange_only, "cannot load the binary: binaries/linux64/TowballSlave.so: undefined symbol: fmi2"),
])
def test_a_broken_fmu_inside_the_ssp_is_named_by_the_ssp_and_its_member(build_dir, tmp_path, edit, said):
    """Not by the scratch folder the .ssp was unpacked into, which is gone when the user reads it."""
    with pytest.raises(SspError) as err:
        load_ssp(_edited(build_dir, tmp_path, edit), "baseline")
    assert str(err.value).startswith(f"edited.ssp: component 'towball': resources/Towball.fmu: {said}")
    assert "ssp_" not in str(err.value)


def test_every_ssd_of_the_build_is_valid_ssp_1_0_and_names_a_master_for_omsimulator(build_dir):
    # OMSimulator imports an .ssp only with its own master annotation (SSP 1.0 cannot say how the
    # system is coupled; OpenModelica/OMSimulator#1094, #1318); the schema's any-content lets it in
    import zipfile
    from pathlib import Path
    import fmpy.ssp
    from lxml import etree
    from master.ssp_write import FOREIGN_MASTER_STEP
    schema = etree.XMLSchema(etree.parse(str(Path(fmpy.ssp.__file__).parent / "schema" / "SystemStructureDescription.xsd")))
    oms = "{https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd}"
    for archive in ("CarCaravan.ssp", "CarAlone.ssp"):
        with zipfile.ZipFile(build_dir / archive) as z:
            for name in (n for n in z.namelist() if n.endswith(".ssd")):
                root = etree.fromstring(z.read(name))
                assert schema.validate(root), (archive, name, schema.error_log.last_error)
                # found as OMSimulator looks for it: in the first annotation of the system (it reads
                # no other; behind our own master's, it failed: "[NewSystem] internal error")
                first = root.find("{*}System/{*}Annotations")[0]
                assert first.get("type") == "org.openmodelica", (archive, name)
                master = first.find(f"{oms}Annotations/{oms}SimulationInformation/{oms}FixedStepMaster")
                assert master is not None and master.get("description") == "oms-ma", (archive, name)
                assert float(master.get("stepSize")) == FOREIGN_MASTER_STEP


def test_an_ssv_value_with_xml_characters_reads_back_as_it_was():
    from lxml import etree
    from master.ssp_write import ssv_text
    text = 'a "quoted" <path> & it\'s\tall\nhere'
    root = etree.fromstring(ssv_text('set "x" & y', {"tyre_file": ("String", text)}).encode())
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    assert root.get("name") == 'set "x" & y'
    assert root.find(".//ssv:String", ns).get("value") == text


def test_a_damaged_member_of_the_ssp_is_one_error_naming_it(build_dir, tmp_path):
    """Bytes flipped inside a member (a bad download, a failing disk): its CRC no longer checks, and the
    load says which member, as an SspError (the command's one line, exit 2), not zipfile's traceback."""
    import zipfile
    src = build_dir / "CarCaravan.ssp"
    damaged = tmp_path / "damaged.ssp"
    data = bytearray(src.read_bytes())
    with zipfile.ZipFile(src) as z:
        info = z.getinfo("resources/Caravan.fmu")
    # the member's data starts after its local header: 30 bytes, then its name and extra field, whose
    # lengths the header's last four bytes give
    h = info.header_offset
    start = h + 30 + int.from_bytes(data[h + 26:h + 28], "little") + int.from_bytes(data[h + 28:h + 30], "little")
    middle = start + info.compress_size // 2
    data[middle:middle + 200] = bytes(b ^ 0xFF for b in data[middle:middle + 200])
    damaged.write_bytes(bytes(data))
    with pytest.raises(SspError) as err:
        load_ssp(damaged, "baseline")
    said = str(err.value)
    assert said.startswith(f"{damaged}: member resources/Caravan.fmu is damaged"), said
    assert "\n" not in said


def test_each_variant_has_a_name_of_its_own_and_a_runs_ssp_the_systems(build_dir, tmp_path):
    """SSP 1.0 offers an archive's variants by their names; OMSimulator's reader refuses two of one
    name (every variant here was 'CarCaravan'). The system inside each keeps its name, and by it the
    run.ssp of a run on a variant, read again, is this project's system, the scenario applied."""
    import json
    import zipfile
    from lxml import etree
    from caravan_cosim.cli import main
    from master.ssp_sets import parameter_sets
    for archive in ("CarCaravan.ssp", "CarAlone.ssp"):
        system = archive[:-4]
        with zipfile.ZipFile(build_dir / archive) as z:
            roots = {n: etree.fromstring(z.read(n)) for n in z.namelist() if n.endswith(".ssd")}
        names = [r.get("name") for r in roots.values()]
        assert len(set(names)) == len(names) == len(parameter_sets())
        assert roots["SystemStructure.ssd"].get("name") == system
        assert {r.find("{*}System").get("name") for r in roots.values()} == {system}
    out = tmp_path / "run"
    assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--parameter-set", "condition2",
                 "--stop-time", "0.2", "--out", str(out), "--quiet"]) == 0
    with zipfile.ZipFile(out / "run.ssp") as z:      # the variant it ran, its system the project's
        run_ssd = etree.fromstring(z.read("SystemStructure.ssd"))
        assert run_ssd.get("name") == "CarCaravan-condition2" and run_ssd.find("{*}System").get("name") == "CarCaravan"
    again = tmp_path / "again"
    assert main(["run", "--ssp", str(out / "run.ssp"), "--stop-time", "0.2", "--out", str(again), "--quiet"]) == 0
    summary = json.loads((again / "summary.json").read_text())
    assert summary["system"] == "CarCaravan" and summary["scenario"]["applied"] is True
    # a variant made the default (as for Ecos, which reads SystemStructure.ssd only) is still the system
    promoted = tmp_path / "promoted.ssp"
    with zipfile.ZipFile(build_dir / "CarCaravan.ssp") as zin, zipfile.ZipFile(promoted, "w") as zout:
        for item in zin.infolist():
            if not item.filename.endswith(".ssd"):
                zout.writestr(item, zin.read(item.filename))
        zout.writestr("SystemStructure.ssd", zin.read("condition2.ssd"))
    third = tmp_path / "third"
    assert main(["run", "--ssp", str(promoted), "--parameter-set", "condition2", "--stop-time", "0.2",
                 "--out", str(third), "--quiet"]) == 0
    summary = json.loads((third / "summary.json").read_text())
    assert summary["system"] == "CarCaravan" and summary["scenario"]["applied"] is True


def test_the_projects_system_without_its_master_annotation_keeps_its_coupling_facts(build_dir, tmp_path):
    """Another tool's export of the .ssp drops this project's org.caravan-cosim.master annotation
    (OMSimulator's does): the system is still ours by name and components, so its step order, power
    bonds and step limit come from master/system_description.py, and it runs as the original (the
    export above ran at 10 ms steps instead of 20 ms, 0.08 % of the peak off). A system of that name
    with other components gets none of them."""
    import re
    import zipfile
    from master.ssp_system import load_ssp
    from master.system_description import SYSTEMS

    def stripped(path, rename=None):
        with zipfile.ZipFile(build_dir / "CarCaravan.ssp") as zin, zipfile.ZipFile(path, "w") as zout:
            for item in zin.infolist():
                data = zin.read(item.filename)
                if item.filename.endswith(".ssd"):
                    data = re.sub(rb'<ssc:Annotation type="org.caravan-cosim.master">.*?</ssc:Annotation>', b"",
                                  data, flags=re.S)
                    if rename:
                        data = data.replace(b'name="%s"' % rename[0].encode(), b'name="%s"' % rename[1].encode())
                        data = data.replace(b'Element="%s"' % rename[0].encode(), b'Element="%s"' % rename[1].encode())
                zout.writestr(item, data)
        return path
    desc = SYSTEMS["CarCaravan"]
    loaded = load_ssp(stripped(tmp_path / "exported.ssp"), "baseline")
    try:
        s = loaded.system
        assert s.step_order == list(desc.step_order) and s.max_step == desc.max_step
        assert [b.name for b in s.power_bonds] == [b.name for b in desc.power_bonds]
    finally:
        loaded.system.close()
    other = load_ssp(stripped(tmp_path / "other.ssp", rename=("driver", "pilot")), "baseline")
    try:
        assert other.system.max_step is None and not other.system.power_bonds
    finally:
        other.system.close()
