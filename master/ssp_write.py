"""Writing the project's SSP from its FMUs: each component's `.ssv` per parameter set, the `.ssd`
of each system (its shape from master.system_description), the packed `.ssp`, and the `.ssp` of
a run with the values it applied (master.ssp_system's docstring: one set per .ssd)."""
from __future__ import annotations

import copy
import zipfile
from pathlib import Path
from typing import Any, Mapping

from fmus import experiment
from fmus.units import BASE_UNITS

from .system_description import SYSTEMS, SystemDescription
from .ssp_archive import DEFAULT_SSD, MASTER_ANNOTATION, OMS_ANNOTATION, SspError, CC_NS, OMS_NS, variant_ssd
from .ssp_sets import DEFAULT_SET, ROOT, SSP_SOURCE_DIR, parameter_sets
from .ssp_values import convert_text_value
FOREIGN_MASTER_STEP = 1e-3     # s: a fixed step with held inputs that the link's coupling takes at any speed


def fmu_parameters(fmu_path: Path) -> dict[str, tuple[str, Any, str]]:
    """name -> (type, start value, description) of an FMU's parameters."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path))
    out = {}
    for v in md.modelVariables:
        if v.causality == "parameter":
            out[v.name] = (v.type, v.start, v.description or "")
    return out


def _fmu_connectors(fmu_path: Path) -> tuple[list[tuple[str, str, str, str | None]], dict]:
    """(name, causality, type, unit) of an FMU's connectors, and its unit definitions by name."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path))
    connectors = [(v.name, v.causality, v.type, v.unit) for v in md.modelVariables
                  if v.causality in ("input", "output", "parameter")]
    return connectors, {u.name: u for u in md.unitDefinitions}


# ----------------------------------------------------------------------------- writing
def quoteattr(value: str) -> str:
    """An XML attribute value in double quotes, escaped as xml.sax.saxutils.quoteattr escapes it
    (which imports urllib.request and http.client with it: 15 ms of every run's start)."""
    for raw, escaped in (("&", "&amp;"), ("<", "&lt;"), (">", "&gt;"), ('"', "&quot;"),
                         ("\n", "&#10;"), ("\r", "&#13;"), ("\t", "&#9;")):
        value = value.replace(raw, escaped)
    return f'"{value}"'


def ssv_text(set_name: str, values: Mapping[str, tuple[str, Any]]) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<ssv:ParameterSet xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"',
             '    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"',
             f'    version="1.0" name={quoteattr(set_name)}>', '  <ssv:Parameters>']
    for name, (typ, value) in values.items():
        if typ == "String":
            body = f"<ssv:String value={quoteattr(str(value))}/>"
        elif typ == "Boolean":      # each value as its own type: a reader checks it against the FMU's
            body = f'<ssv:Boolean value="{str(convert_text_value(value, "Boolean")).lower()}"/>'
        elif typ == "Integer":
            body = f'<ssv:Integer value="{convert_text_value(value, "Integer")}"/>'
        elif typ == "Enumeration":  # by its item's name (SSP 1.0); the number where no name is known
            item = getattr(value, "item", None)
            body = f"<ssv:Enumeration value={quoteattr(item if item is not None else str(int(value)))}/>"
        else:
            body = f'<ssv:Real value="{float(value)!r}"/>'
        lines.append(f"    <ssv:Parameter name={quoteattr(name)}>{body}</ssv:Parameter>")
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    return "\n".join(lines)


def component_parameter_values(fmu_path: Path, component: str, overrides: Mapping[str, Any],
                               source: str = "") -> dict[str, tuple[str, Any]]:
    """All parameters of a component with the set's overrides applied; unknown names are errors."""
    params = fmu_parameters(fmu_path)
    values = {n: (t, v) for n, (t, v, _) in params.items()}
    for key, value in overrides.items():
        comp, _, name = key.partition(".")
        if comp != component:
            continue
        if name not in params:
            raise SspError(f"{source}: unknown parameter '{key}' (component '{component}' has no parameter '{name}')")
        values[name] = (params[name][0], value)
    return values


def ssd_text(system: str | SystemDescription, fmu_dir: Path, parameter_set: str) -> str:
    """The .ssd of a system (a name of SYSTEMS, or a description) binding one parameter set."""
    desc = SYSTEMS[system] if isinstance(system, str) else system
    system_name = desc.name
    # each variant of the .ssp by a name of its own (SSP 1.0: the name a tool offers the variant by;
    # OMSimulator's reader refuses two variants of one name), the system inside it the same
    variant = system_name if parameter_set == DEFAULT_SET else f"{system_name}-{parameter_set}"
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"',
             '    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"',
             f'    version="1.0" name="{variant}">',
             f'  <ssd:System name="{system_name}" description={quoteattr(desc.description)}>',
             "    <ssd:Elements>"]
    units: dict = {}
    for comp in desc.components:
        lines.append(f'      <ssd:Component name="{comp}" source="resources/{desc.fmu_file(comp)}" '
                     'type="application/x-fmu-sharedlibrary">')
        lines.append("        <ssd:Connectors>")
        connectors, definitions = _fmu_connectors(fmu_dir / desc.fmu_file(comp))
        for name, causality, typ, unit in connectors:
            kind = causality
            tag = "Real" if typ == "Real" else typ
            body = f'<ssc:{tag} unit="{unit}"/>' if unit else f"<ssc:{tag}/>"
            if unit:
                units[unit] = definitions[unit].baseUnit
            lines.append(f'          <ssd:Connector name="{name}" kind="{kind}">{body}</ssd:Connector>')
        lines.append("        </ssd:Connectors>")
        lines.append("        <ssd:ParameterBindings>")
        lines.append(f'          <ssd:ParameterBinding source="resources/{comp}_{parameter_set}.ssv"/>')
        lines.append("        </ssd:ParameterBindings>")
        lines.append("      </ssd:Component>")
    lines.append("    </ssd:Elements>")
    lines.append("    <ssd:Connections>")
    for c in desc.connections:
        lines.append(f'      <ssd:Connection startElement="{c.source_unit}" startConnector="{c.source_variable}" '
                     f'endElement="{c.target_unit}" endConnector="{c.target_variable}"/>')
    lines += ["    </ssd:Connections>", "    <ssd:Annotations>",
              # OMSimulator imports an .ssp only with its own master named (SSP 1.0 cannot say whether a
              # system is weakly or strongly coupled): its fixed-step master, at the step a master that
              # holds its inputs needs for the stiff link (libcosim's, docs/toolchains.md). It reads
              # only the first annotation of a system, so this one comes first.
              f'      <ssc:Annotation type="{OMS_ANNOTATION}">',
              f'        <oms:Annotations xmlns:oms="{OMS_NS}">',
              "          <oms:SimulationInformation>",
              f'            <oms:FixedStepMaster description="oms-ma" stepSize="{FOREIGN_MASTER_STEP!r}"/>',
              "          </oms:SimulationInformation>",
              "        </oms:Annotations>",
              "      </ssc:Annotation>",
              f'      <ssc:Annotation type="{MASTER_ANNOTATION}">',
              f'        <cc:Master xmlns:cc="{CC_NS}">',
              f'          <cc:StepOrder>{" ".join(desc.step_order)}</cc:StepOrder>']
    if desc.max_step is not None:
        lines.append(f'          <cc:MaxStep>{desc.max_step!r}</cc:MaxStep>')
    for b in desc.power_bonds:
        lines.append(f'          <cc:PowerBond name="{b.name}" elementA="{b.unit_a}" forcesA="{" ".join(b.force_a)}" '
                     f'velocitiesA="{" ".join(b.velocity_a)}" elementB="{b.unit_b}" '
                     f'forcesB="{" ".join(b.force_b)}" velocitiesB="{" ".join(b.velocity_b)}"/>')
    lines += ["        </cc:Master>", "      </ssc:Annotation>",
              "    </ssd:Annotations>",
              "  </ssd:System>", "  <ssd:Units>"]
    for name in sorted(units):
        base = units[name]
        attrs = "".join(f' {b}="{getattr(base, b)}"' for b in BASE_UNITS if getattr(base, b))
        if base.factor != 1.0:
            attrs += f' factor="{base.factor!r}"'
        lines.append(f'    <ssc:Unit name="{name}"><ssc:BaseUnit{attrs}/></ssc:Unit>')
    lines += ["  </ssd:Units>",
              f'  <ssd:DefaultExperiment startTime="{experiment.START_TIME:g}" stopTime="{experiment.STOP_TIME:g}"/>',
              "</ssd:SystemStructureDescription>", ""]
    return "\n".join(lines)


def write_ssp_sources(fmu_dir: Path, out_dir: Path = SSP_SOURCE_DIR) -> list[Path]:
    """Write each system's SystemStructure.ssd (the first set of parameter_sets.toml, the
    baseline), a variant <set>.ssd per other set, and every component's .ssv per set."""
    sets = parameter_sets()
    written = []
    ssv_dir = out_dir / "resources"
    ssv_dir.mkdir(parents=True, exist_ok=True)
    components = dict.fromkeys(c for d in SYSTEMS.values() for c in d.components)
    for comp in components:
        fmu_name = next(d.fmu_file(comp) for d in SYSTEMS.values() if comp in d.components)
        for set_name, overrides in sets.items():
            values = component_parameter_values(fmu_dir / fmu_name, comp, overrides,
                                                f"parameter set '{set_name}'")
            path = ssv_dir / f"{comp}_{set_name}.ssv"
            path.write_text(ssv_text(set_name, values))
            written.append(path)
    default_set = next(iter(sets))
    if default_set != DEFAULT_SET:
        raise SspError(f"parameter_sets.toml: the first set must be '{DEFAULT_SET}' (SystemStructure.ssd binds it)")
    for system in SYSTEMS:
        d = out_dir / system
        d.mkdir(parents=True, exist_ok=True)
        for stale in d.glob("*.ssd"):
            stale.unlink()
        for set_name in sets:
            path = d / variant_ssd(set_name, default_set)
            path.write_text(ssd_text(system, fmu_dir, set_name))
            written.append(path)
    return written


def pack_ssp(system: str, fmu_dir: Path, out_path: Path, source_dir: Path = SSP_SOURCE_DIR) -> Path:
    """Pack an .ssp archive: SystemStructure.ssd, the FMUs and the .ssv files in resources/."""
    ssd = source_dir / system / DEFAULT_SSD
    if not ssd.exists():
        raise SspError(f"missing {ssd}")
    from fmus.layout import readable_member
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_suffix(".ssp.part")

    def add(path: Path, name: str, stored: bool = False) -> None:
        # as a file everyone may read, whatever its mode here (a umask of 077, say)
        info = readable_member(name)
        if stored:
            info.compress_type = zipfile.ZIP_STORED
        zf.writestr(info, path.read_bytes())
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        add(ssd, DEFAULT_SSD)
        for variant in sorted((source_dir / system).glob("*.ssd")):
            if variant.name != DEFAULT_SSD:
                add(variant, variant.name)
        desc = SYSTEMS[system]
        for comp in desc.components:
            fmu = fmu_dir / desc.fmu_file(comp)
            if not fmu.exists():
                raise SspError(f"missing FMU {fmu} for component '{comp}'")
            # stored, not deflated: an FMU is a zip already (2 % smaller deflated, at a cost per run)
            add(fmu, f"resources/{desc.fmu_file(comp)}", stored=True)
            for ssv in sorted((source_dir / "resources").glob(f"{comp}_*.ssv")):
                add(ssv, f"resources/{ssv.name}")
        # The tyre property files, for reference and for other tools: each FMU carries its own copy
        # (its `tyre_file` parameter is relative to the FMU's data folder, or an absolute path).
        for tir in sorted((ROOT / "vehicle_physics" / "data" / "tyres").iterdir()):
            if tir.suffix in (".tir", ".csv", ".md"):
                add(tir, f"resources/tyres/{tir.name}")
    tmp.replace(out_path)
    return out_path


def _pack_files_into_fmu(fmu_bytes: bytes, values: dict[str, tuple[str, Any]]) -> bytes | None:
    """Files a run's String parameters name by absolute path (a driver's table, a tyre file),
    copied into the FMU's data folder, the values made relative to it (the FMUs resolve relative
    paths there). Changes `values`; returns the new FMU, or None if there was nothing to pack."""
    import io
    import re
    files = {n: Path(v) for n, (t, v) in values.items()
             if t == "String" and v and Path(str(v)).is_absolute() and Path(str(v)).is_file()}
    if not files:
        return None
    with zipfile.ZipFile(io.BytesIO(fmu_bytes)) as zf:
        data = next((m.group(0) for m in map(re.compile(r"^resources/[^/]+/data/").match, zf.namelist()) if m), None)
        if data is None:
            return None               # not one of ours: it keeps its absolute paths
        packed = {f"{data}run_files/{path.name}" for path in files.values()}
        out = io.BytesIO()
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zo:
            for info in zf.infolist():
                if info.filename not in packed:     # a run.ssp run again: its earlier copy is replaced
                    zo.writestr(info, zf.read(info.filename))
            from fmus.layout import readable_member
            for name, path in files.items():
                zo.writestr(readable_member(f"{data}run_files/{path.name}"), path.read_bytes())
                values[name] = ("String", f"run_files/{path.name}")
    return out.getvalue()


def write_run_ssp(path: Path, source_ssp: Path, member: str, applied: Mapping[str, Mapping[str, tuple[str, Any]]],
                  set_name: str, stop_time: float | None = None) -> Path:
    """An .ssp that repeats a run in any SSP tool: the source archive's FMUs and files, and as
    SystemStructure.ssd the variant the run used, each component bound to one .ssv holding every
    parameter value the run applied (the scenario's driver settings and --set included), and its
    DefaultExperiment the run's stop time, where given (a run starts at 0)."""
    from lxml import etree
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    applied = {comp: dict(values) for comp, values in applied.items()}
    with zipfile.ZipFile(source_ssp) as zin:
        root = etree.fromstring(zin.read(member))
        fmus = {}          # archive member -> the FMU's bytes with the run's files packed in
        for comp in root.iterfind(".//ssd:Component", ns):
            name = comp.get("name")
            source = comp.get("source")
            if name in applied and source in zin.namelist():
                packed = _pack_files_into_fmu(zin.read(source), applied[name])
                if packed is not None:
                    fmus[source] = packed
            old = comp.find("ssd:ParameterBindings", ns)
            children = list(comp)
            # SSP 1.0 order inside a component: Connectors, ElementGeometry, ParameterBindings, ...
            at = children.index(old) if old is not None else sum(
                1 for c in children if etree.QName(c).localname in ("Connectors", "ElementGeometry"))
            if old is not None:
                comp.remove(old)
            if name in applied:
                bindings = etree.Element(f"{{{ns['ssd']}}}ParameterBindings")
                etree.SubElement(bindings, f"{{{ns['ssd']}}}ParameterBinding", source=f"resources/{name}_run.ssv")
                comp.insert(at, bindings)
        # the values bound on systems are in the components' run .ssv now
        for system in root.iter(f"{{{ns['ssd']}}}System"):
            for old in system.findall("ssd:ParameterBindings", ns):
                system.remove(old)
        if stop_time is not None:
            experiment = root.find("ssd:DefaultExperiment", ns)
            if experiment is None:
                experiment = etree.SubElement(root, f"{{{ns['ssd']}}}DefaultExperiment")
            experiment.set("stopTime", repr(float(stop_time)))
        from fmus.layout import readable_member
        tmp = Path(path).with_suffix(".ssp.part")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
            zout.writestr(readable_member(DEFAULT_SSD), etree.tostring(root, xml_declaration=True, encoding="UTF-8"))
            for info in zin.infolist():
                if info.filename.endswith((".ssd", ".ssv")):
                    continue          # one meaning: the run's system and values only
                data = fmus.get(info.filename) or zin.read(info.filename)
                out_info = copy.copy(info)          # (the source archive's own entry reads its data)
                if info.filename.endswith(".fmu"):
                    out_info.compress_type = zipfile.ZIP_STORED      # a zip already (see pack_ssp)
                zout.writestr(out_info, data)
            for name, values in applied.items():
                zout.writestr(readable_member(f"resources/{name}_run.ssv"), ssv_text(set_name, values))
    tmp.replace(path)
    return Path(path)
