"""The SSP systems: writing `.ssd`/`.ssv`, packing `.ssp`, and loading one into a master System.

Reading uses fmpy's SSP readers (`fmpy.ssp.ssd`, which validate against the
SSP 1.0 schemas and read component parameter bindings and `.ssm` mappings).

One meaning in every tool: `SystemStructure.ssd` binds exactly one parameter
set per component, the baseline (`resources/<component>_baseline.ssv`); each
other set is a variant `.ssd` of its own in the same archive (`<set>.ssd`,
SSP 1.0 allows several), binding that set's `.ssv` files. A tool that applies
all bindings in order (SSP 1.0), one that takes the first (libcosim) and one
that picks by name (Ecos) all get the baseline from `SystemStructure.ssd`;
`load_ssp(ssp, "condition3")` reads `condition3.ssd`.
"""
from __future__ import annotations

import copy
import logging
import math
import shutil
import tempfile
import tomllib
import zipfile
from contextlib import contextmanager
import dataclasses
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any, Mapping

from fmus import experiment
from fmus.units import BASE_UNITS, DISPLAY_UNITS

from .interrupts import fmu_calls
from .suggest import did_you_mean
from .system import Connection, PowerBond, System, close_units
from .system_description import SYSTEMS, SystemDescription

ROOT = Path(__file__).resolve().parent.parent
SSP_SOURCE_DIR = ROOT / "ssp"

# The systems' shape (components, connections, step order, power bonds) is stated in
# master.system_description; this module writes and reads it as SSP.
# Where SSP leaves a choice (step order, power bonds) the .ssd says it in an annotation of this type.
MASTER_ANNOTATION = "org.caravan-cosim.master"
_CC_NS = "https://github.com/caravan-cosim/ssp-master/1.0"
OMS_ANNOTATION = "org.openmodelica"
_OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
FOREIGN_MASTER_STEP = 1e-3     # s: a fixed step with held inputs that the link's coupling takes at any speed


DEFAULT_SSD = "SystemStructure.ssd"
DEFAULT_SET = "baseline"     # the set SystemStructure.ssd binds (the first of parameter_sets.toml)


def variant_ssd(parameter_set: str, default_set: str) -> str:
    """The .ssd member of an .ssp that binds a parameter set."""
    return DEFAULT_SSD if parameter_set == default_set else f"{parameter_set}.ssd"


class SspError(ValueError):
    """A problem with an SSP file or a parameter set; the message names the file (and line)."""


def one_line(exc: BaseException) -> str:
    """An error's message in one line (a schema error spans several), for a one-line report."""
    return " ".join(part.strip() for part in str(exc).splitlines()) or type(exc).__name__


# ----------------------------------------------------------------------------- parameter sets
def parameter_sets(path: Path = SSP_SOURCE_DIR / "parameter_sets.toml") -> dict[str, dict[str, Any]]:
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except FileNotFoundError:
        raise SspError(f"parameter-set file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SspError(f"{path}: {exc}") from None
    return {name: dict(values) for name, values in raw.items()}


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
            body = f'<ssv:Boolean value="{str(_convert(value, "Boolean")).lower()}"/>'
        elif typ == "Integer":
            body = f'<ssv:Integer value="{_convert(value, "Integer")}"/>'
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
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"',
             '    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"',
             f'    version="1.0" name="{system_name}">',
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
              f'      <ssc:Annotation type="{MASTER_ANNOTATION}">',
              f'        <cc:Master xmlns:cc="{_CC_NS}">',
              f'          <cc:StepOrder>{" ".join(desc.step_order)}</cc:StepOrder>']
    if desc.max_step is not None:
        lines.append(f'          <cc:MaxStep>{desc.max_step!r}</cc:MaxStep>')
    for b in desc.power_bonds:
        lines.append(f'          <cc:PowerBond name="{b.name}" elementA="{b.unit_a}" forcesA="{" ".join(b.force_a)}" '
                     f'velocitiesA="{" ".join(b.velocity_a)}" elementB="{b.unit_b}" '
                     f'forcesB="{" ".join(b.force_b)}" velocitiesB="{" ".join(b.velocity_b)}"/>')
    lines += ["        </cc:Master>", "      </ssc:Annotation>",
              # OMSimulator imports an .ssp only with its own master named (SSP 1.0 cannot say whether a
              # system is weakly or strongly coupled): its fixed-step master, at the step a master that
              # holds its inputs needs for the stiff link (libcosim's, docs/toolchains.md)
              f'      <ssc:Annotation type="{OMS_ANNOTATION}">',
              f'        <oms:Annotations xmlns:oms="{_OMS_NS}">',
              "          <oms:SimulationInformation>",
              f'            <oms:FixedStepMaster description="oms-ma" stepSize="{FOREIGN_MASTER_STEP!r}"/>',
              "          </oms:SimulationInformation>",
              "        </oms:Annotations>",
              "      </ssc:Annotation>",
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


# ----------------------------------------------------------------------------- loading
@dataclass
class LoadedSystem:
    system: System
    parameters: dict[str, dict[str, tuple[str, Any]]]   # component -> name -> (type, value) applied
    parameter_set: str
    ssp_path: Path
    ssd_member: str = DEFAULT_SSD                        # the variant .ssd it was loaded from
    skipped_settings: tuple = ()                         # optional settings the system had no place for
    # optional settings that replaced a value the .ssp binds away from its FMU's default:
    # (component.parameter, the bound value, the value applied)
    replaced_bindings: tuple = ()
    # the skipped settings the system has, but not as a parameter: (component.name, its causality)
    skipped_not_parameters: tuple = ()


_SSD_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
           "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}


def _ssd_root(ssp_path: Path, member: str):
    """The lxml root of one .ssd member of an .ssp (fmpy's dataclasses drop what SSP leaves open)."""
    from lxml import etree
    with zipfile.ZipFile(ssp_path) as zf:
        return etree.parse(zf.open(member)).getroot()


def ssd_system_name(ssp_path: Path) -> str | None:
    """The name of the system an .ssp describes (its SystemStructure.ssd), or None where it cannot be read
    (load_ssp then says why)."""
    try:
        return _ssd_root(ssp_path, DEFAULT_SSD).get("name")
    except Exception:
        return None


def _not_an_archive(path) -> str:
    """What a file given as an .ssp that is no zip is, as far as one can tell."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(256).lstrip()
    except OSError:
        head = b""
    if head.startswith(b"<") and b"SystemStructureDescription" in head or str(path).endswith(".ssd"):
        return (f"{path}: a system structure description (.ssd), not an .ssp archive: zip it with the "
                f"resources/ it names (its FMUs, .ssv files) as an .ssp")
    return f"{path}: not an SSP archive (bad zip)"


def _bindable(variable) -> bool:
    """Whether a parameter binding may set this FMU variable: a parameter, or the start value of an
    input that is not constant (SSP 1.0, 5.3.5: parameters and the start values of other variables)."""
    return variable.causality == "parameter" or (variable.causality == "input" and variable.variability != "constant")


def ssd_default_stop_time(ssp_path: Path) -> float | None:
    """The stopTime of the .ssp's DefaultExperiment (SystemStructure.ssd), or None where it states none."""
    try:
        experiment = _ssd_root(ssp_path, DEFAULT_SSD).find("ssd:DefaultExperiment", _SSD_NS)
        stop = float(experiment.get("stopTime")) if experiment is not None and experiment.get("stopTime") else None
    except Exception:
        return None              # (load_ssp says what is wrong with the file)
    return stop if stop is not None and math.isfinite(stop) and stop > 0.0 else None


def ssp_identity(ssp_path: Path) -> str:
    """A digest of what an .ssp runs: every member's CRC, and an FMU's members' too, each
    modelDescription.xml read without the GUID and the generation time that a build gives it anew;
    so the same sources built again have the same identity, and a change of the archive's content
    another (files it names outside itself, an FMU by absolute path, a tyre file, are not read)."""
    import hashlib
    import io
    import re
    volatile = re.compile(rb'\s(guid|generationDateAndTime)="[^"]*"')
    digest = hashlib.sha256()
    with zipfile.ZipFile(ssp_path) as ssp:
        for info in sorted(ssp.infolist(), key=lambda i: i.filename):
            if not info.filename.endswith(".fmu"):
                digest.update(f"{info.filename} {info.CRC}\n".encode())
                continue
            with zipfile.ZipFile(io.BytesIO(ssp.read(info))) as fmu:
                for inner in sorted(fmu.infolist(), key=lambda i: i.filename):
                    if inner.filename == "modelDescription.xml":
                        digest.update(volatile.sub(b"", fmu.read(inner)))
                    else:
                        digest.update(f"{info.filename}/{inner.filename} {inner.CRC}\n".encode())
    return digest.hexdigest()[:16]


OSP_ANNOTATION = "com.opensimulationplatform"


def ssd_stated_step(ssp_path: Path) -> tuple[float, str] | None:
    """The fixed step another tool's annotation gives the system, as (step, what states it), or None:
    libcosim's (OSP, on the DefaultExperiment: FixedStepAlgorithm baseStepSize) first, else
    OMSimulator's (on the system: FixedStepMaster stepSize). Elements are matched by their local
    names, since the OSP namespace is written more than one way."""
    from lxml import etree
    try:
        root = _ssd_root(ssp_path, DEFAULT_SSD)
    except Exception:
        return None              # (load_ssp says what is wrong with the file)
    places = (("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation", OSP_ANNOTATION, "FixedStepAlgorithm",
               "baseStepSize", "its OSP annotation (libcosim)"),
              ("ssd:System/ssd:Annotations/ssc:Annotation", OMS_ANNOTATION, "FixedStepMaster",
               "stepSize", "its OMSimulator annotation"))
    for path, kind, tag, attribute, said in places:
        for annotation in root.iterfind(path, _SSD_NS):
            if annotation.get("type") != kind:
                continue
            for element in annotation.iter():
                if isinstance(element.tag, str) and etree.QName(element).localname == tag:
                    text = (element.get(attribute) or "").strip()
                    try:
                        step = float(text) if "_" not in text else math.nan   # (an XML double has no "_")
                    except ValueError:
                        step = math.nan
                    if math.isfinite(step) and step > 0.0:
                        return step, f"{said}: {tag} {attribute}={text}"
                    logging.getLogger("caravan_cosim").warning(
                        "%s: %s states %s %s=%r, which is no step in seconds: not taken", Path(ssp_path).name,
                        said, tag, attribute, text)
    return None


@contextmanager
def _validation_names_the_file():
    """fmpy's schema check says "Failed to validate SystemStructure.ssd" for every file it checks
    (an .ssv, an .ssm too): while reading, the message names the file whose XML it is."""
    from fmpy.ssp import ssd as fs
    fmpy_validate = fs.validate_tree

    def validate(root, schema_file):
        try:
            fmpy_validate(root, schema_file)
        except Exception as exc:
            url = root.getroottree().docinfo.URL
            name = PurePosixPath(url).name if url else None
            if name and name != DEFAULT_SSD:
                raise Exception(str(exc).replace(f"validate {DEFAULT_SSD}:", f"validate {name}:", 1)) from None
            raise
    fs.validate_tree = validate
    try:
        yield
    finally:
        fs.validate_tree = fmpy_validate


def _read_variant(ssp_path: Path, member: str):
    """fmpy's read_ssd for any .ssd member of the archive (it reads SystemStructure.ssd only)."""
    with _validation_names_the_file():
        return _read_variant_unchecked(ssp_path, member)


def _read_variant_unchecked(ssp_path: Path, member: str):
    from fmpy.ssp import ssd as fs
    if member == DEFAULT_SSD:
        return fs.read_ssd(str(ssp_path))
    root = _ssd_root(ssp_path, member)
    fs.validate_tree(root, "SystemStructureDescription.xsd")
    out = fs.SystemStructureDescription()
    out.version, out.name = root.get("version"), root.get("name")
    out.system = fs.handle_system(root.find("ssd:System", namespaces=fs.ns), filename=str(ssp_path))
    fs.add_tree_info(out.system)
    out.system.parent = None
    out.xml_root = root
    return out


def ssd_variants(ssp_path: Path) -> list[str]:
    """The .ssd members at the root of an .ssp (SystemStructure.ssd first)."""
    with zipfile.ZipFile(ssp_path) as zf:
        names = [n for n in zf.namelist() if n.endswith(".ssd") and "/" not in n]
    return sorted(names, key=lambda n: (n != DEFAULT_SSD, n))


def _intact_zip(path: Path) -> bool:
    """Whether the archive's end-of-directory record closes the file and its first member opens
    it, as in every intact .ssp. A cut-off .ssp can still open as a zip: its last FMU is a stored
    zip whose own directory the reader then finds (at the end when the cut falls just after that
    FMU), and the .ssp would be read as that FMU, whose first member lies far into the file."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        fh.seek(max(0, size - (22 + 65535)))
        tail = fh.read()
    at = tail.rfind(b"PK\x05\x06")
    while at >= 0 and not (at + 22 <= len(tail)
                           and at + 22 + int.from_bytes(tail[at + 20:at + 22], "little") == len(tail)):
        at = tail.rfind(b"PK\x05\x06", 0, at)
    if at < 0:
        return False
    try:
        with zipfile.ZipFile(path) as zf:
            return min((i.header_offset for i in zf.infolist()), default=0) == 0
    except zipfile.BadZipFile:
        return False


def _read_ssd(ssp_path: Path, member: str = DEFAULT_SSD):
    if not Path(ssp_path).exists():
        raise SspError(f"SSP file not found: {ssp_path}")
    if Path(ssp_path).is_file() and not _intact_zip(Path(ssp_path)):
        raise SspError(f"{ssp_path}: not an intact SSP archive (its zip directory does not end the file: "
                       "cut off or damaged)")
    try:
        ssd = _read_variant(Path(ssp_path), member)
        with zipfile.ZipFile(ssp_path) as zf:
            root = getattr(ssd, "xml_root", None)          # a variant's was read with it
            if root is None:
                root = _ssd_root(Path(ssp_path), member)
            fill_inline_mappings(ssd.system, root.find("ssd:System", _SSD_NS), zf.read, f"{Path(ssp_path).name}: {member}")
        ssd.xml_root = root       # the XML itself, for what fmpy's dataclasses drop (parsed once per read)
        return ssd
    except SspError:
        raise
    except zipfile.BadZipFile:
        raise SspError(_not_an_archive(ssp_path)) from None
    except KeyError as exc:
        raise SspError(f"{ssp_path}: missing member {exc}") from None
    except Exception as exc:  # schema validation and XML syntax errors carry line numbers
        raise SspError(f"{ssp_path}: {exc}") from None


def declared_units(root) -> dict[tuple, str]:
    """The units the .ssd's connectors declare (fmpy's reader drops them), keyed as flatten_system's
    nodes: ("component", name, connector) and ("system", path, connector)."""
    from lxml import etree
    ns = _SSD_NS
    out = {}

    def declare(key, element) -> None:
        for conn in element.iterfind("ssd:Connectors/ssd:Connector", ns):
            real = conn.find("ssc:Real", ns)
            if real is not None and real.get("unit"):
                out[key(conn.get("name"))] = real.get("unit")

    def walk(system, path) -> None:
        declare(lambda c: ("system", path, c), system)
        for element in system.iterfind("ssd:Elements/*", ns):
            kind = etree.QName(element).localname if isinstance(element.tag, str) else None
            if kind == "Component":
                declare(lambda c, name=element.get("name"): ("component", name, c), element)
            elif kind == "System":
                walk(element, path + (element.get("name"),))
    top = root.find("ssd:System", ns)
    if top is not None:
        walk(top, (top.get("name"),))
    return out


def connection_factor(conn: FlatConnection, start_unit: str | None, end_unit: str | None,
                      declared: Mapping[tuple, str], defined: Mapping[str, tuple]) -> tuple[float, float] | None:
    """(factor, offset) of a flattened connection with its unit conversions, None where two units on
    the way do not convert. `start_unit`, `end_unit`: the two component connectors' (connector_unit).
    Each subsystem connector on the way that declares a unit converts, and each connection's
    transformation works in its end connector's unit (SSP 1.0); an undeclared one takes the next
    declared unit downstream, so that without declarations the conversion comes first."""
    if not conn.convert_units:
        return conn.factor, conn.offset
    units = [start_unit] + [declared.get(node) for node, _, _ in conn.hops[:-1]] + [end_unit]
    for i in range(len(units) - 2, -1, -1):
        units[i] = units[i] or units[i + 1]
    factor, offset = 1.0, 0.0
    for (_, f, o), ua, ub in zip(conn.hops, units, units[1:]):
        if ua and ub and ua != ub:
            converted = unit_conversion(ua, ub, defined)
            if converted is None:
                return None
            factor, offset = converted[0] * factor, converted[0] * offset + converted[1]
        factor, offset = f * factor, f * offset + o
    return factor, offset


def connector_unit(declared: Mapping[tuple, str], unit, component: str, connector: str) -> str | None:
    """A component connector's unit: the .ssd's where it declares one (SSP 1.0: the FMU's is the
    default), else its FMU's variable's."""
    info = unit.variables.get(connector)
    return declared.get(("component", component, connector)) or (info.unit if info is not None else None)


def _master_annotation(root, where: str) -> tuple[list[str] | None, list[PowerBond], float | None]:
    """Step order, power bonds and step limit from the .ssd's caravan-cosim annotation
    (None, [], None without one); `where` names the file for the messages."""
    ns = {**_SSD_NS, "cc": _CC_NS}
    ann = root.find(f"ssd:System/ssd:Annotations/ssc:Annotation[@type='{MASTER_ANNOTATION}']/cc:Master", ns)
    if ann is None:
        return None, [], None
    order_el = ann.find("cc:StepOrder", ns)
    order = order_el.text.split() if order_el is not None and order_el.text else None
    max_el = ann.find("cc:MaxStep", ns)
    max_step = None
    if max_el is not None:
        try:
            max_step = float(max_el.text)
        except (TypeError, ValueError):
            max_step = math.nan
        if not (math.isfinite(max_step) and max_step > 0.0):
            raise SspError(f"{where}: MaxStep of the {MASTER_ANNOTATION} annotation must be "
                           f"a positive number of seconds, got {max_el.text!r}")
    bonds = [PowerBond(unit_a=b.get("elementA"), force_a=tuple(b.get("forcesA").split()),
                       velocity_a=tuple(b.get("velocitiesA").split()), unit_b=b.get("elementB"),
                       force_b=tuple(b.get("forcesB").split()), velocity_b=tuple(b.get("velocitiesB").split()),
                       name=b.get("name", "")) for b in ann.iterfind("cc:PowerBond", ns)]
    return order, bonds, max_step


def default_step_order(names: list[str], units: Mapping[str, Any], connections: list[Connection]) -> list[str]:
    """Where the .ssd does not say: units with states first, then feedthrough units, each after
    the units that feed it where possible (a topological order; ties keep the .ssd's order)."""
    order = [n for n in names if not units[n].feedthrough]
    pending = [n for n in names if units[n].feedthrough]
    while pending:
        ready = [n for n in pending if all(c.source_unit not in pending or c.source_unit == n
                                           for c in connections if c.target_unit == n)]
        nxt = ready[0] if ready else pending[0]    # an algebraic loop: keep the .ssd's order
        order.append(nxt)
        pending.remove(nxt)
    return order


class EnumerationItem(int):
    """An Enumeration value: its number, which the FMU takes, and the item name that SSP writes it by."""
    def __new__(cls, number: int, item: str | None):
        obj = super().__new__(cls, number)
        obj.item = item
        return obj

    def __getnewargs__(self):          # (copy and pickle rebuild it with its name)
        return int(self), self.item


def _whole_number(given) -> int | None:
    """An integer given as one (3, 3.0, "3", "3.0"); None for anything else."""
    try:
        number = float(given.strip()) if isinstance(given, str) else float(given)
    except (TypeError, ValueError, AttributeError):
        return None
    return int(number) if math.isfinite(number) and number.is_integer() else None


def enumeration_value(variable, given) -> EnumerationItem:
    """`given` (an item name, as an .ssv writes it, or the item's number) as an item of the variable's
    enumeration type; ValueError naming the items where it is none of them. An item whose value in
    the model description is no integer can be chosen by no one: it is left out."""
    declared = getattr(variable, "declaredType", None)
    items = [(str(it.name), _whole_number(it.value)) for it in (getattr(declared, "items", None) or [])]
    items = [(name, value) for name, value in items if value is not None]
    if isinstance(given, str):
        for name, value in items:
            if given == name:
                return EnumerationItem(value, name)
    number = _whole_number(given)
    for name, value in items:
        if number is not None and number == value:
            return EnumerationItem(number, name)
    if number is not None and not items:     # a type the model description does not list: the number
        return EnumerationItem(number, None)
    listed = ", ".join(f"'{name}' ({value})" for name, value in items)
    raise ValueError(f"is {given!r}, no item of its enumeration {getattr(declared, 'name', None) or ''!r}: "
                     + (f"one of {listed}" if listed else "its type declares no item with an integer value"))


def _convert(value: str, typ: str):
    if typ in ("Real",):
        return float(value)
    if typ == "Integer":
        return int(value)
    if typ == "Boolean":
        return value in ("true", "1", True)
    return value


# what a file may convert without defining the units: the FMUs' display units and back (deg for rad, km/h for m/s)
_UNIT_FACTORS = {pair: f for unit, (display, factor) in DISPLAY_UNITS.items()
                 for pair, f in (((unit, display), factor), ((display, unit), 1.0 / factor))}


def unit_definitions(root, path: str = "ssd:Units") -> dict[str, tuple[tuple[int, ...], float, float]]:
    """name -> (SI exponents, factor, offset) of the ssc:Unit elements under `path` of an XML root: the
    .ssd's <ssd:Units>, an .ssv's <ssv:Units> (SSP 1.0: a value v in the unit is factor * v + offset in
    its base unit)."""
    ns = {**_SSD_NS, "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    out = {}
    for unit in root.iterfind(f"{path}/ssc:Unit", ns):
        base = unit.find("ssc:BaseUnit", ns)
        if base is None:
            continue
        out[unit.get("name")] = (tuple(int(base.get(e, 0)) for e in BASE_UNITS),
                                 float(base.get("factor", 1.0)), float(base.get("offset", 0.0)))
    return out


def fmu_units(model_description) -> dict[str, tuple[tuple[int, ...], float, float]]:
    """name -> (SI exponents, factor, offset) of an FMU's UnitDefinitions (FMI 2.0: the same meaning
    as SSP's), their display units too (a display value is factor * v + offset of the unit's v)."""
    out = {}
    for unit in getattr(model_description, "unitDefinitions", None) or []:
        base = unit.baseUnit
        if base is None:
            continue
        exponents = tuple(int(getattr(base, e, 0) or 0) for e in BASE_UNITS)
        factor, offset = float(base.factor or 1.0), float(base.offset or 0.0)
        out[unit.name] = (exponents, factor, offset)
        for d in getattr(unit, "displayUnits", None) or []:
            df, do = float(d.factor or 1.0), float(d.offset or 0.0)
            out.setdefault(d.name, (exponents, factor / df, offset - factor * do / df))
    return out


def ssv_units(path: Path) -> dict[str, tuple[tuple[int, ...], float, float]]:
    """The unit definitions of an .ssv file (its <ssv:Units>, which FMPy's reader leaves out)."""
    from lxml import etree
    return unit_definitions(etree.parse(str(path)).getroot(), "ssv:Units")


def unit_conversion(ua: str, ub: str, defined: Mapping[str, tuple]) -> tuple[float, float] | None:
    """(factor, offset) taking a value in unit ua to unit ub: from the .ssd's unit definitions where
    it defines both (the same base dimensions), else from the few it may leave undefined; None when
    they do not convert."""
    if ua in defined and ub in defined:
        (ea, fa, oa), (eb, fb, ob) = defined[ua], defined[ub]
        if ea != eb:
            return None
        return fa / fb, (oa - ob) / fb           # v_b = (f_a v_a + o_a - o_b) / f_b
    if (ua, ub) in _UNIT_FACTORS:
        return _UNIT_FACTORS[(ua, ub)], 0.0
    return None


@dataclass(frozen=True)
class FlatConnection:
    """A connection from one component's connector to another's, with the linear
    transformations of the connections it was made of (through subsystems' connectors)."""
    start: tuple[str, str]
    end: tuple[str, str]
    factor: float = 1.0
    offset: float = 0.0
    convert_units: bool = True     # False where a connection on the way suppresses unit conversion
    # each connection on the way: (the connector it ends at, its factor, its offset); the last
    # ends at `end`. Through a subsystem connector that declares a unit, the conversion goes hop
    # by hop (each connection's transformation works in its end connector's unit)
    hops: tuple = ()

    @property
    def label(self) -> str:
        return f"{self.start[0]}.{self.start[1]} -> {self.end[0]}.{self.end[1]}"


def connection_transformations(root) -> dict[tuple, tuple[float, float, bool]]:
    """(system path, startElement, startConnector, endElement, endConnector) -> (factor, offset,
    unit conversion) of every connection with a LinearTransformation or suppressUnitConversion, read
    from the .ssd's XML: the schema puts the transformation in the ssc namespace, where fmpy's reader
    (0.3) does not look, so it would be dropped. Another transformation (a Boolean, Integer or
    Enumeration mapping) is refused by name."""
    ns = _SSD_NS
    out = {}

    def walk(system, path):
        for c in system.iterfind("ssd:Connections/ssd:Connection", ns):
            key = (path, c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
            if c.get("suppressUnitConversion") in ("true", "1"):
                out[key] = (1.0, 0.0, False)
            lt = c.find("ssc:LinearTransformation", ns)
            if lt is not None:
                out[key] = (float(lt.get("factor", 1.0)), float(lt.get("offset", 0.0)), out.get(key, (1.0, 0.0, True))[2])
            other = _mapping_transformation(c)
            if other:
                raise SspError(f"connection {key[1] or ''}.{key[2]} -> {key[3] or ''}.{key[4]} in "
                               f"'{'/'.join(path)}': a {other} is not supported")
        for sub in system.iterfind("ssd:Elements/ssd:System", ns):
            walk(sub, path + (sub.get("name"),))
    top = root.find("ssd:System", ns)
    walk(top, (top.get("name"),))
    return out


_SSM_NS = {**_SSD_NS, "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"}


def _mapping_transformation(element) -> str | None:
    """The name of a Boolean, Integer or Enumeration mapping transformation on a connection or a
    parameter mapping entry (FMPy reads only linear ones), or None."""
    from lxml import etree
    for child in element:
        tag = etree.QName(child).localname if isinstance(child.tag, str) else ""
        if tag.endswith("MappingTransformation"):
            return tag
    return None


def _refuse_other_transformations(entries, where: str) -> None:
    """A mapping entry with a transformation other than a linear one is refused by name: FMPy would
    pass the value on untransformed."""
    for entry in entries:
        other = _mapping_transformation(entry)
        if other:
            raise SspError(f"{where}: mapping entry {entry.get('source')} -> {entry.get('target')}: "
                           f"its {other} is not supported (only linear transformations)")


def fill_inline_mappings(system, xml_system, read_member, where: str = "") -> None:
    """Give fmpy's parsed `system` the .ssm mappings written inline in the .ssd (a ParameterMapping
    without a source holding an ssm:ParameterMapping), which FMPy (0.3) reads as empty: each
    binding's, on systems and components, matched by element name and binding order. A mapping
    entry (inline, or in an .ssm that `read_member` opens) whose transformation is not linear is
    an error naming it."""
    from fmpy.ssp.ssd import LinearTransformation, MappingEntry
    from lxml import etree
    ns = _SSM_NS

    def fill(obj, xml) -> None:
        xml_bindings = xml.findall("ssd:ParameterBindings/ssd:ParameterBinding", ns)
        for binding, xml_binding in zip(getattr(obj, "parameterBindings", []), xml_bindings):
            xml_mappings = xml_binding.findall("ssd:ParameterMapping", ns)
            for mapping, xml_mapping in zip(binding.parameterMapping, xml_mappings):
                source = xml_mapping.get("source")
                if source:
                    _refuse_other_transformations(
                        etree.fromstring(read_member(source)).iterfind("ssm:MappingEntry", ns), f"{where}: {source}")
                    continue
                entries = list(xml_mapping.iterfind("ssm:ParameterMapping/ssm:MappingEntry", ns))
                _refuse_other_transformations(entries, where)
                if mapping.mappingEntries:
                    continue
                for entry in entries:
                    me = MappingEntry(**entry.attrib)
                    lt = entry.find("ssc:LinearTransformation", ns)
                    me.transformation = None if lt is None else LinearTransformation(**lt.attrib)
                    mapping.mappingEntries.append(me)
        if obj.__class__.__name__ != "System":
            return
        xml_elements = {e.get("name"): e for e in xml.iterfind("ssd:Elements/*", ns)}
        for element in obj.elements:
            if element.name in xml_elements:
                fill(element, xml_elements[element.name])
    fill(system, xml_system)


def _member_path(extract_dir: Path, source: str) -> Path:
    """The file a component's `source` names in the extracted archive: SSP 1.0 makes it a URI
    reference, so percent-escapes are decoded ("My%20Sink.fmu"); a name that exists as written
    (a raw space, a '%' that is no escape) is taken as it is."""
    from urllib.parse import unquote
    raw = extract_dir / source
    return raw if raw.exists() else extract_dir / unquote(source)


def flatten_system(system, where: str, transformations: Mapping[tuple, tuple[float, float, bool]] | None = None
                   ) -> "FlatSystem":
    """The components of an SSP system with its subsystems opened (SSP 1.0 lets a system hold
    systems), and its connections traced through the subsystems' connectors to component ends.

    A component keeps its own name, which must then be unique in the whole tree (it is the unit's
    name on the command line). A binding on a system names its parameters by the path of elements
    below it ("car.yaw_inertia", "TowCar.car.yaw_inertia"); its values apply after the components'
    own, an outer system's after an inner one's (the integrator's level has the last word); a
    system's own parameters (an unqualified name) are refused by name. `transformations`
    (connection_transformations) are the connections' linear transformations; `where` names the
    file for the messages."""
    comps, edges = [], []          # edges: (start node, end node, (factor, offset, unit conversion))
    bindings = []                  # (system path, binding) of the bindings on systems
    tree = {}                      # system path -> {element: ("system", its path) | ("component", name)}

    declared = {}                  # system path -> the names of its own connectors

    def node(path: tuple, element: str | None, connector: str, kinds: dict, label: str) -> tuple:
        if not element:                               # the system's own connector
            at = path
        elif kinds.get(element) == "system":
            at = path + (element,)
        elif kinds.get(element) == "component":
            return ("component", element, connector)
        else:
            raise SspError(f"{where}: system '{'/'.join(path)}': connection {label} names '{element}', "
                           f"which is no element of that system")
        if connector not in declared[at]:
            raise SspError(f"{where}: system '{'/'.join(path)}': connection {label}: the system "
                           f"'{'/'.join(at)}' has no connector '{connector}'")
        return ("system", at, connector)

    def flow(sys_el, element: str | None, connector: str) -> str | None:
        """'out' where data leaves this end into the connection, 'in' where it enters, by the
        connector's kind (SSP 1.0: start and end do not say which way the data flows); None where
        the kind does not say (a parameter, inout, or none given)."""
        if not element:                 # the system's own connector, seen from inside the system
            kind = next((c.kind for c in sys_el.connectors if c.name == connector), None)
            return {"input": "out", "output": "in"}.get(kind)
        owner = next((e for e in sys_el.elements if e.name == element), None)
        kind = next((c.kind for c in getattr(owner, "connectors", []) if c.name == connector), None)
        return {"output": "out", "input": "in"}.get(kind)

    def walk(sys_el, path: tuple) -> None:
        label = "/".join(path)
        declared[path] = {c.name for c in sys_el.connectors}
        kinds = {}
        for e in sys_el.elements:
            kind = e.__class__.__name__
            if kind == "System":
                kinds[e.name] = "system"
                walk(e, path + (e.name,))
            elif kind == "Component":
                kinds[e.name] = "component"
                comps.append(e)
            else:
                raise SspError(f"{where}: system '{label}': element '{e.name}' is a {kind}, which this "
                               f"master cannot run")
        tree[path] = {e.name: (("system", path + (e.name,)) if kinds[e.name] == "system" else ("component", e.name))
                      for e in sys_el.elements}
        bindings.extend((path, b) for b in sys_el.parameterBindings)
        for c in sys_el.connections:
            ends = f"{c.startElement or ''}.{c.startConnector} -> {c.endElement or ''}.{c.endConnector}"
            hop = (transformations or {}).get(
                (path, c.startElement, c.startConnector, c.endElement, c.endConnector), (1.0, 0.0, True))
            a = node(path, c.startElement, c.startConnector, kinds, ends)
            b = node(path, c.endElement, c.endConnector, kinds, ends)
            at_start = flow(sys_el, c.startElement, c.startConnector)
            at_end = flow(sys_el, c.endElement, c.endConnector)
            # written from the input to the output (by either end's kind, the other not saying
            # otherwise): the data flows from end to start
            if (at_start == "in" or at_end == "out") and at_start != "out" and at_end != "in":
                a, b = b, a
            edges.append((a, b, hop))
    walk(system, (system.name,))
    # outer systems' bindings after inner ones: the integrator's level has the last word
    bindings.sort(key=lambda pb: -len(pb[0]))
    names = [c.name for c in comps]
    dotted = next((n for n in names if "." in n), None)
    if dotted:          # component.variable is how --set, --record and system bindings name things
        raise SspError(f"{where}: component name '{dotted}' holds a dot, which this master splits names at "
                       f"(component.variable): rename it in the .ssd")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise SspError(f"{where}: component name '{twice[0]}' is used in more than one system: "
                       f"the names must be unique across subsystems")
    onward: dict[tuple, list] = {}
    for a, b, hop in edges:
        onward.setdefault(a, []).append((b, hop))
    flat, traced = [], set()

    def follow(start, at, factor, offset, convert, seen, hops):
        for nxt, (f, o, conv) in onward.get(at, []):
            if nxt in seen:
                continue
            # y = f (factor x + offset) + o: the transformations compose along the path
            comp_f, comp_o, comp_conv = f * factor, f * offset + o, convert and conv
            path = hops + ((nxt, f, o),)
            if nxt[0] == "component":
                flat.append(FlatConnection(start, (nxt[1], nxt[2]), comp_f, comp_o, comp_conv, path))
            else:
                follow(start, nxt, comp_f, comp_o, comp_conv, seen | {nxt}, path)
    for a, _b, _hop in edges:
        if a[0] == "component" and a not in traced:      # each output once, all its branches
            traced.add(a)
            follow((a[1], a[2]), a, 1.0, 0.0, True, {a}, ())
    pairs = [(fc.start, fc.end) for fc in flat]
    twice = next((p for p in pairs if pairs.count(p) > 1), None)
    if twice:
        raise SspError(f"{where}: {twice[0][0]}.{twice[0][1]} reaches {twice[1][0]}.{twice[1][1]} by more than "
                       f"one path through the subsystems")
    sets = {ps.name for b in [b for _, b in bindings] + [b for c in comps for b in c.parameterBindings]
            for ps in b.parameterValues}
    return FlatSystem(comps, flat, _system_values(bindings, tree, where), sets)


@dataclass(frozen=True)
class FlatSystem:
    components: list
    connections: list
    # component -> [(name as given, parameter, type, value, source)] bound on the systems around
    # it, in the order they apply (after the component's own bindings)
    system_values: dict
    parameter_sets: set      # the names of the ParameterSets any binding in the tree holds


@dataclass(frozen=True)
class BoundValue:
    """One value a ParameterBinding gives a parameter, as the .ssv states it: in `unit` (None: the
    parameter's own), and, through an .ssm entry, to be transformed by (factor, offset) after its
    unit is converted to the parameter's (SSP 1.0, as on connections)."""
    given: str                     # the name in the .ssv
    name: str                      # the name it binds (prefix and mapping applied)
    type: str
    value: Any
    unit: str | None = None
    transformation: tuple[float, float] | None = None
    convert_units: bool = True     # False where the mapping entry suppresses unit conversion
    source: str | None = None      # the binding's .ssv (None: inline in the .ssd)


def binding_values(b):
    """A BoundValue for every parameter of a ParameterBinding. The binding's prefix comes first,
    then the .ssm mapping (SSP 1.0): a source mapped to several targets binds each, a mapped Real
    takes its entry's linear transformation."""
    entries = [e for m in b.parameterMapping for e in m.mappingEntries]
    for ps in b.parameterValues:
        for p in ps.parameters:
            name, value = (b.prefix or "") + p.name, _convert(p.value, p.type)
            unit = p.unit if p.type == "Real" else None
            mapped = [e for e in entries if e.source == name]
            if not mapped:
                yield BoundValue(p.name, name, p.type, value, unit, source=b.source)
            for e in mapped:
                lt = e.transformation if p.type == "Real" else None
                yield BoundValue(p.name, e.target, p.type, value, unit,
                                 None if lt is None else (float(lt.factor or 1.0), float(lt.offset or 0.0)),
                                 str(e.suppressUnitConversion).lower() not in ("true", "1"), b.source)


def value_in_parameter_unit(bv: BoundValue, unit: str | None, defined: Mapping[str, tuple]) -> Any:
    """A bound Real in the parameter's `unit` (conversion first, then the mapping's transformation);
    ValueError where the value's unit does not convert to it. A parameter that declares no unit
    (neither its FMU nor the .ssd) takes the value as it is: there is nothing to convert to."""
    value = bv.value
    if bv.type != "Real":
        return value
    if bv.unit and unit and bv.unit != unit and bv.convert_units:
        converted = unit_conversion(bv.unit, unit, defined)
        if converted is None:
            if bv.unit not in defined and not any(bv.unit in pair for pair in _UNIT_FACTORS):
                raise ValueError(f"is given in {bv.unit}, a unit that neither the .ssv, the .ssd nor the FMU "
                                 f"defines")
            raise ValueError(f"is given in {bv.unit}, which does not convert to the parameter's {unit}")
        value = converted[0] * value + converted[1]
    if bv.transformation is not None:
        value = bv.transformation[0] * value + bv.transformation[1]
    return value


def _system_values(bindings, tree, where: str) -> dict:
    """The values of bindings on systems, each resolved to its component: a name is the path of
    elements below the binding's system, dot-separated, ending in the component's parameter."""
    out: dict[str, list] = {}
    for path, b in bindings:
        for bv in binding_values(b):
            given, name = bv.given, bv.name
            head, _, rest = name.partition(".")
            kinds = tree[path]
            while rest and kinds.get(head, (None,))[0] == "system":
                kinds = tree[kinds[head][1]]
                head, _, rest = rest.partition(".")
            if not rest or kinds.get(head, (None,))[0] != "component":
                raise SspError(f"{where}: {b.source or 'its inline parameter values'}: parameter '{given}' of the "
                               f"system '{'/'.join(path)}' "
                               f"names no component's parameter (a system's own parameters are not supported)")
            out.setdefault(kinds[head][1], []).append(dataclasses.replace(bv, name=rest))
    return out



def _select_variant(ssp_path: Path, parameter_set: str | None):
    """(parsed .ssd, member name) of the variant that binds `parameter_set`."""
    if not ssp_path.exists():
        raise SspError(f"SSP file not found: {ssp_path}")
    try:
        members = ssd_variants(ssp_path)
    except zipfile.BadZipFile:
        raise SspError(_not_an_archive(ssp_path)) from None
    if f"{parameter_set}.ssd" in members:
        return _read_ssd(ssp_path, f"{parameter_set}.ssd"), f"{parameter_set}.ssd"
    ssd = _read_ssd(ssp_path)
    bound = flatten_system(ssd.system, ssp_path.name).parameter_sets
    if parameter_set in bound or parameter_set in (None, DEFAULT_SET):
        return ssd, DEFAULT_SSD      # the default .ssd as it is, whatever it binds (SSP 1.0)
    available = sorted(bound) + [m[:-4] for m in members if m != DEFAULT_SSD]
    raise SspError(f"unknown parameter set '{parameter_set}' in {ssp_path.name}: no {parameter_set}.ssd "
                   f"and no such ParameterSet in {DEFAULT_SSD} (available: {', '.join(available)})")


def load_ssp(ssp_path: Path, parameter_set: str = "baseline",
             overrides: Mapping[str, Any] | None = None,
             optional_overrides: Mapping[str, Any] | None = None,
             origins: Mapping[str, str] | None = None) -> LoadedSystem:
    """Instantiate an .ssp's components with one parameter set (+ overrides 'comp.param').

    `origins` names where an override came from, for its error message (default "--set").

    The set is a variant of the system: `<set>.ssd` in the archive, or SystemStructure.ssd
    when that binds a ParameterSet of that name. All bindings of the chosen .ssd apply, in
    order, later values winning (SSP 1.0). A value whose type is not the FMU variable's is
    an error naming the .ssv file and the parameter."""
    from .units import FmuUnit, MasterError
    ssp_path = Path(ssp_path)

    def origin(key: str) -> str:
        return f"{(origins or {}).get(key, '--set')} {key}"
    ssd, member = _select_variant(ssp_path, parameter_set)
    where = f"{ssp_path.name}: {member}"
    root = ssd.xml_root                     # the XML itself, for what fmpy's dataclasses drop
    try:
        transformations = connection_transformations(root)
    except SspError as exc:
        raise SspError(f"{where}: {exc}") from None
    flat = flatten_system(ssd.system, where, transformations)
    comps, flat_connections = flat.components, flat.connections
    names = [c.name for c in comps]
    overrides = dict(overrides or {})
    user_keys = set(overrides)      # the caller's own settings (they win over the scenario's)
    # the driver's knowledge of a changed car follows it, where the system's driver has the parameter
    # (applied below, after the bindings: the new car's, not a parameter set's old one)
    from .system_description import DRIVER_KNOWS, driver_knowledge
    following = {k: v for k, v in driver_knowledge(overrides).items() if k not in (optional_overrides or {})}
    # settings a scenario implies (car.initial_speed, driver.*): applied where the system has them
    skipped, not_parameters = [], []
    for key, value in (optional_overrides or {}).items():
        comp, _, pname = key.partition(".")
        element = next((e for e in comps if e.name == comp), None)
        if key in overrides:
            continue
        if element is None:
            skipped.append(key)
        else:
            overrides[key] = value      # checked against the FMU below; dropped there if it lacks it
    optional = set(optional_overrides or {}) - set(skipped) - user_keys
    for key in overrides:
        comp, _, pname = key.partition(".")
        if comp not in names or not pname:
            raise SspError(f"{origin(key)}: no component '{comp}' in {ssp_path.name} (components: {', '.join(names)})")
    # (fmpy's reader keeps neither a component's type nor its implementation: read from the XML)
    xml_components = {e.get("name"): e for e in root.iter(f"{{{_SSD_NS['ssd']}}}Component")}
    implementations = {n: e.get("implementation") for n, e in xml_components.items()}
    for c in comps:        # before any FMU is instantiated
        if xml_components[c.name].get("type") == "application/x-ssp-package" or c.source.endswith(".ssp"):
            raise SspError(f"{ssp_path.name}: component '{c.name}' is an SSP package ({c.source}), which "
                           f"this master does not run: put its system into the .ssd as a subsystem")
    connected_inputs = {conn.end for conn in flat_connections}
    units: dict[str, Any] = {}
    replaced: list[tuple] = []
    applied: dict[str, dict[str, tuple[str, Any]]] = {}
    sources: dict[str, str] = {}
    extract_dir = None
    try:
        # a Ctrl-C while the FMUs are instantiated and set up is held until they are (pythonfmu makes a
        # KeyboardInterrupt inside an FMU's Python fmi2Fatal); raised on leaving, the units then freed
        with fmu_calls():
            extract_dir = Path(tempfile.mkdtemp(prefix="ssp_"))
            with zipfile.ZipFile(ssp_path) as zf:
                zf.extractall(extract_dir)
            defined_units = unit_definitions(root)
            declared = declared_units(root)
            ssv_defined: dict[str, dict] = {}     # .ssv member -> its own unit definitions
            fmu_defined: dict[str, dict] = {}     # component -> its FMU's
            for c in comps:
                fmu = _member_path(extract_dir, c.source)
                if not fmu.exists():
                    raise SspError(f"{ssp_path.name}: component '{c.name}' refers to missing {c.source}")
                if implementations.get(c.name) == "ModelExchange":
                    logging.getLogger("caravan_cosim").warning(
                        "%s: component '%s' asks for ModelExchange; this master runs it as co-simulation",
                        ssp_path.name, c.name)
                try:
                    unit = FmuUnit(fmu, c.name)
                except MasterError as exc:     # named by the .ssp and its member, not the scratch copy
                    said = str(exc).replace(f" of {fmu}", "").replace(f"{fmu}: ", "").replace(f" {fmu}", "")
                    raise SspError(f"{ssp_path.name}: component '{c.name}': {c.source}: {said}") from None
                units[c.name] = unit
                known = {v.name: v for v in unit.model_description.modelVariables}
                fmu_defined[c.name] = fmu_units(unit.model_description)
                values: dict[str, tuple[str, Any]] = {}
                # the component's own bindings (.ssm mappings applied), then those of the systems
                # around it, in flatten_system's order
                bound_values = [bv for b in c.parameterBindings for bv in binding_values(b)]
                bound_values += flat.system_values.get(c.name, [])
                for bv in bound_values:
                    name, typ, source = bv.name, bv.type, bv.source or member
                    if name not in known or not _bindable(known[name]):
                        mapped = f" ('{name}' in the FMU)" if name != bv.given else ""
                        what = (f"the {known[name].causality} variable ({known[name].variability}) of component '{c.name}': "
                                f"a binding sets a parameter or an input's start value" if name in known
                                else f"unknown for component '{c.name}'")
                        raise SspError(f"{ssp_path.name}: {source}: parameter '{bv.given}'{mapped} is {what}")
                    if known[name].causality == "input" and (c.name, name) in connected_inputs:
                        logging.getLogger("caravan_cosim").warning(
                            "%s: %s: the start value bound to %s.%s holds until its connection first sets "
                            "the input (at initialisation)", ssp_path.name, source, c.name, name)
                    if typ != known[name].type:
                        raise SspError(f"{ssp_path.name}: {source}: parameter '{bv.given}' is given as "
                                       f"{typ}, but '{c.name}.{name}' is a {known[name].type}")
                    if typ == "Enumeration":
                        try:
                            bv = dataclasses.replace(bv, value=enumeration_value(known[name], bv.value))
                        except ValueError as exc:
                            raise SspError(f"{ssp_path.name}: {source}: parameter '{bv.given}' {exc}") from None
                    if bv.source and bv.source not in ssv_defined:
                        ssv_defined[bv.source] = ssv_units(extract_dir / bv.source)
                    try:
                        value = value_in_parameter_unit(bv, connector_unit(declared, unit, c.name, name), {
                            **fmu_defined[c.name], **defined_units, **ssv_defined.get(bv.source, {})}
                            if bv.unit else {})
                    except ValueError as exc:
                        raise SspError(f"{ssp_path.name}: {source}: parameter '{bv.given}' {exc}") from None
                    values[name] = (typ, value)
                    sources[f"{c.name}.{name}"] = f"{ssp_path.name}: {source}"
                for key, value in overrides.items():
                    comp, _, pname = key.partition(".")
                    if comp != c.name:
                        continue
                    if pname not in known or not _bindable(known[pname]) or (
                            key in optional and known[pname].causality != "parameter"):
                        if key in optional:
                            skipped.append(key)
                            if pname in known:
                                not_parameters.append((key, known[pname].causality))
                            continue
                        if pname in known:      # as a binding may: a parameter or an input's start value
                            v = known[pname]
                            raise SspError(f"{origin(key)}: '{pname}' is the {v.causality} variable ({v.variability}) "
                                           f"of component '{comp}': a parameter or an input's start value takes "
                                           f"a value")
                        raise SspError(f"{origin(key)}: component '{comp}' has no parameter '{pname}'" + did_you_mean(
                            pname, [n for n, v in known.items() if _bindable(v)]))
                    if known[pname].causality == "input" and (c.name, pname) in connected_inputs:
                        logging.getLogger("caravan_cosim").warning(
                            "%s: the start value given to %s.%s holds until its connection first sets the input "
                            "(at initialisation)", origin(key), c.name, pname)
                    typ = known[pname].type
                    if isinstance(value, bool) and typ != "Boolean":    # TOML's true is no number
                        raise SspError(f"{origin(key)}={str(value).lower()}: not a valid {typ} "
                                       f"(a true/false for a {typ} parameter)")
                    if typ == "String" and isinstance(value, float):
                        value = getattr(value, "text", format(value, "g"))   # a --set text that reads as a number
                    if typ == "Enumeration":
                        try:
                            new = (typ, enumeration_value(known[pname], getattr(value, "text", value)))
                        except ValueError as exc:
                            raise SspError(f"{origin(key)}: '{pname}' {exc}") from None
                    else:
                        try:
                            new = (typ, _convert(value, typ) if typ != "Real" else float(value))
                        except ValueError:
                            raise SspError(f"{origin(key)}={value}: not a valid {typ}") from None
                    bound = values.get(pname)
                    if key in optional and bound is not None and bound != new \
                            and bound[1] != _convert(str(known[pname].start), typ):
                        replaced.append((key, bound[1], new[1]))
                    values[pname] = new
                    sources[key] = f"the scenario's {key}" if key in optional else origin(key)
                for key, value in following.items():
                    comp, _, pname = key.partition(".")
                    v = known.get(pname) if comp == c.name else None
                    if v is not None and v.causality == "parameter" and v.type == "Real":
                        values[pname] = ("Real", float(value))
                        car_key = next(k for k, d in DRIVER_KNOWS.items() if d == key)
                        sources[key] = f"{origin(car_key)} (the driver's knowledge of the car follows it)"
                unit.set_parameters({n: v for n, (t, v) in values.items()})
                applied[c.name] = values
            for c in comps:         # a connector's kind the FMU contradicts: one of the two is wrong
                for k in getattr(c, "connectors", None) or []:
                    v = units[c.name].variables.get(k.name) if c.name in units else None
                    if v is not None and k.kind in ("input", "output") and v.causality in ("input", "output") \
                            and k.kind != v.causality:
                        raise SspError(f"{ssp_path.name}: component '{c.name}': connector '{k.name}' is declared "
                                       f"kind {k.kind} in the .ssd, but the FMU's variable is an {v.causality}")
            connections = []
            for conn in flat_connections:
                label = conn.label
                (se, sc), (ee, ec) = conn.start, conn.end
                if (len(conn.hops) <= 1 and se in units and ee in units and sc in units[se].variables
                        and ec in units[ee].variables and units[se].variables[sc].causality == "input"
                        and units[ee].variables[ec].causality == "output"):
                    # one connection written from the input to the output, neither connector's kind in
                    # the .ssd saying so: the FMUs' causalities give the data's direction (SSP 1.0)
                    conn = dataclasses.replace(conn, start=conn.end, end=conn.start, hops=tuple(
                        (("component", se, sc), f, o) for _node, f, o in conn.hops))
                ends = []
                for element, connector in (conn.start, conn.end):
                    if element not in units:
                        raise SspError(f"{ssp_path.name}: connection {label}: no component '{element}'")
                    if connector not in units[element].variables:
                        raise SspError(f"{ssp_path.name}: connection {label}: component '{element}' has no "
                                       f"connector '{connector}'" + did_you_mean(connector, units[element].variables))
                    ends.append(connector_unit(declared, units[element], element, connector))
                # the .ssd's definitions where it has them, else the two FMUs' own
                found = connection_factor(conn, *ends, declared, {**fmu_defined[conn.start[0]],
                                                                  **fmu_defined[conn.end[0]], **defined_units})
                if found is None:
                    on_the_way = [ends[0]] + [declared.get(node) for node, _, _ in conn.hops[:-1]] + [ends[1]]
                    raise SspError(f"{ssp_path.name}: connection {label}: cannot convert "
                                   f"{' to '.join(dict.fromkeys(u for u in on_the_way if u))}")
                connections.append(Connection(*conn.start, *conn.end, *found))
            order, bonds, max_step = _master_annotation(root, where)
            if order is None:
                order = default_step_order(names, units, connections)
            elif sorted(order) != sorted(names):
                raise SspError(f"{ssp_path.name}: {member}: the step order annotation names {', '.join(order)}; "
                               f"the components are {', '.join(names)}")
            system = System(units=units, connections=connections, power_bonds=bonds, step_order=order,
                            max_step=max_step, parameter_sources=sources)
            system.validate()
    except BaseException:
        close_units(units.values())
        raise
    finally:
        # each FmuUnit has extracted its own copy of its FMU: this one is no longer needed
        if extract_dir is not None:
            shutil.rmtree(extract_dir, ignore_errors=True)
    return LoadedSystem(system, applied, parameter_set, ssp_path, member, tuple(sorted(skipped)), tuple(replaced),
                        tuple(sorted(not_parameters)))


def error_nominals(system: System) -> dict[str, float]:
    """The coupling signals the adaptive master measures, with the magnitude each is scaled by:
    the connected inputs whose FMU declares a `nominal` (the FMU's author knows the signal's
    size: a force in N, an angle in rad); where no connected input declares one, every
    connected Real input with magnitude 1."""
    inputs = {(c.target_unit, c.target_variable) for c in system.connections}
    infos = {(u, v): system.units[u].variable(v) for u, v in inputs}
    declared = {f"{u}.{v}": i.nominal for (u, v), i in infos.items() if i.nominal is not None}
    if declared:
        return dict(sorted(declared.items()))
    return {f"{u}.{v}": 1.0 for (u, v), i in sorted(infos.items()) if i.type == "Real"}


def extrapolates_inputs(system: System, unit: str, applied: dict | None = None) -> bool:
    """Whether a unit extrapolates its inputs over a step (this project's FMUs: parameter
    `input_extrapolation`, from the applied settings or else the model description's start)."""
    u = system.units[unit]
    info = u.variables.get("input_extrapolation")
    if info is None:
        return False
    value = (applied or {}).get(unit, {}).get("input_extrapolation", (None, info.start))[1]
    try:
        return float(value) != 0.0
    except (TypeError, ValueError):
        return False


def algorithm_settings(system: System, name: str = "adaptive", step: float = 1e-3,
                       tolerance: float | None = None, h_max: float | None = None,
                       applied: dict | None = None):
    """AlgorithmSettings for a loaded car/caravan system with the error scaling above.

    The adaptive master measures the coupling defect the receivers actually make:
    against the linear extrapolation when every receiving unit extrapolates its
    inputs, against the held value otherwise."""
    from .algorithms.registry import strategy_class
    from .algorithms.settings import COMMAND_TOLERANCE
    strategy = strategy_class(name)
    if h_max is None and system.max_step is not None and strategy.variable_step:
        h_max = system.max_step          # the system's own coupling limit
        step = min(step, h_max)          # an initial step beyond it starts at it
    nominal = error_nominals(system)
    receivers = {k.split(".", 1)[0] for k in nominal}
    extrapolating = bool(receivers) and all(extrapolates_inputs(system, r, applied) for r in receivers)
    return strategy.settings_for(step, COMMAND_TOLERANCE if tolerance is None else tolerance, h_max,
                                 nominal, extrapolating)
