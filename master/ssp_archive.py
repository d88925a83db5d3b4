"""Reading an .ssp archive: its .ssd members (fmpy's readers, which validate against the SSP 1.0
schemas), the .ssm mappings inline, and what an .ssd states beyond fmpy's dataclasses (the
default experiment, a stated step, the master's annotation, the connections' transformations).
Every problem is an SspError naming the file (and line)."""
from __future__ import annotations

import logging
import math
import zipfile
from contextlib import contextmanager
from pathlib import Path, PurePosixPath

from .system import PowerBond

# The systems' shape (components, connections, step order, power bonds) is stated in
# master.system_description; master.ssp_write writes it as SSP, and this module reads it back.
# Where SSP leaves a choice (step order, power bonds) the .ssd says it in an annotation of this type.
MASTER_ANNOTATION = "org.caravan-cosim.master"
CC_NS = "https://github.com/caravan-cosim/ssp-master/1.0"
OMS_ANNOTATION = "org.openmodelica"
OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"


DEFAULT_SSD = "SystemStructure.ssd"
NEWER_SSP_VERSIONS = ("2.0",)      # read as SSP 1.0 where their content is SSP 1.0's
# SSP 2.0's types for FMI 3.0 variables, as SSP 1.0's (a connector's and a parameter value's): the master
# reads an FMI 3.0 FMU in those terms too (master.fmi3), so a Float32 connector is a Real one
SSP2_TYPES = {**{t: "Real" for t in ("Float64", "Float32")},
              **{t: "Integer" for t in ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")}}
_TYPED_NAMESPACES = ("http://ssp-standard.org/SSP1/SystemStructureCommon",
                     "http://ssp-standard.org/SSP1/SystemStructureParameterValues")


def as_ssp_1_0_types(root) -> int:
    """An SSP 2.0 file's FMI 3.0 types (ssc:Float64, ssv:Int32, ...) turned in place into SSP 1.0's
    (ssc:Real, ssv:Integer), their attributes kept; how many. A file of SSP 1.0 is left as it is (its
    schema refuses them)."""
    if root.get("version") not in NEWER_SSP_VERSIONS:
        return 0
    renamed = 0
    for element in root.iter():
        if not isinstance(element.tag, str) or not element.tag.startswith("{"):
            continue
        namespace, _, local = element.tag[1:].partition("}")
        if namespace in _TYPED_NAMESPACES and local in SSP2_TYPES:
            element.tag = f"{{{namespace}}}{SSP2_TYPES[local]}"
            renamed += 1
    return renamed


def variant_ssd(parameter_set: str, default_set: str) -> str:
    """The .ssd member of an .ssp that binds a parameter set."""
    return DEFAULT_SSD if parameter_set == default_set else f"{parameter_set}.ssd"


class SspError(ValueError):
    """A problem with an SSP file or a parameter set; the message names the file (and line)."""


def one_line(exc: BaseException) -> str:
    """An error's message in one line (a schema error spans several), for a one-line report."""
    return " ".join(part.strip() for part in str(exc).splitlines()) or type(exc).__name__


SSD_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
           "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}


def ssd_root(ssp_path: Path, member: str):
    """The lxml root of one .ssd member of an .ssp (fmpy's dataclasses drop what SSP leaves open)."""
    from lxml import etree
    with zipfile.ZipFile(ssp_path) as zf:
        root = etree.parse(zf.open(member)).getroot()
    as_ssp_1_0_types(root)
    return root


def ssd_system_name(ssp_path: Path) -> str | None:
    """The name of the system an .ssp describes (the System of its SystemStructure.ssd; the .ssd's own
    name names the variant, `CarCaravan-condition2` made the default, say), or None where it cannot be
    read (load_ssp then says why)."""
    try:
        root = ssd_root(ssp_path, DEFAULT_SSD)
        system = root.find("ssd:System", SSD_NS)
        return system.get("name") if system is not None and system.get("name") else root.get("name")
    except Exception:
        return None


def not_an_archive(path) -> str:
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


def ssd_default_stop_time(ssp_path: Path) -> float | None:
    """The stopTime of the .ssp's DefaultExperiment (SystemStructure.ssd), or None where it states none."""
    try:
        experiment = ssd_root(ssp_path, DEFAULT_SSD).find("ssd:DefaultExperiment", SSD_NS)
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
        root = ssd_root(ssp_path, DEFAULT_SSD)
    except Exception:
        return None              # (load_ssp says what is wrong with the file)
    places = (("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation", OSP_ANNOTATION, "FixedStepAlgorithm",
               "baseStepSize", "its OSP annotation (libcosim)"),
              ("ssd:System/ssd:Annotations/ssc:Annotation", OMS_ANNOTATION, "FixedStepMaster",
               "stepSize", "its OMSimulator annotation"))
    for path, kind, tag, attribute, said in places:
        for annotation in root.iterfind(path, SSD_NS):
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


def uri_member(source: str, exists) -> str:
    """The archive member a `source` attribute names: SSP 1.0 makes it a URI reference, so
    percent-escapes are decoded ("My%20Sink.fmu" is "My Sink.fmu"); a name that `exists` as written
    (a raw space, a '%' that is no escape) is taken as it is."""
    from urllib.parse import unquote
    return source if exists(source) else unquote(source)


def _zip_member(zf: zipfile.ZipFile, source: str) -> str:
    names = set(zf.namelist())
    return uri_member(source, names.__contains__)


@contextmanager
def _fmpy_reads_as_ssp_means():
    """fmpy's readers, while an .ssd is read, as SSP means them: its schema check says "Failed to
    validate SystemStructure.ssd" for every file it checks (an .ssv, an .ssm too), so the message
    names the file whose XML it is; and it opens an .ssv's or .ssm's `source` as written, so a
    percent-escape is decoded first (uri_member)."""
    from fmpy.ssp import ssd as fs
    fmpy_validate, fmpy_read_ssv, fmpy_read_ssm = fs.validate_tree, fs.read_ssv, fs.read_ssm

    def decoded(fmpy_read):
        def read(filename, resource=None, validate=True):
            if resource is not None:
                with zipfile.ZipFile(filename) as zf:
                    resource = _zip_member(zf, resource)
            return fmpy_read(filename, resource=resource, validate=validate)
        return read

    def validate(root, schema_file):
        url = root.getroottree().docinfo.URL
        name = PurePosixPath(url).name if url else DEFAULT_SSD
        checked = root
        renamed = as_ssp_1_0_types(root)    # (in place: fmpy's dataclasses are read from this tree next)
        if root.get("version") in NEWER_SSP_VERSIONS:
            # a file of a later SSP version (OMSimulator writes 2.0) in SSP 1.0's namespaces: read as
            # SSP 1.0 where its content is SSP 1.0's, checked as such, and said once per file
            import copy
            checked = copy.deepcopy(root)
            for element in checked.iter():        # (the root, and a parameter set or mapping inline)
                if isinstance(element.tag, str) and element.get("version") in NEWER_SSP_VERSIONS:
                    element.set("version", "1.0")
        try:
            fmpy_validate(checked, schema_file)
        except Exception as exc:
            said = str(exc)
            if checked is not root:
                said = said.replace(f"validate {DEFAULT_SSD}:", f"validate {DEFAULT_SSD} (SSP {root.get('version')}, "
                                    "checked as SSP 1.0, the version this master reads):", 1)
            if name != DEFAULT_SSD:
                said = said.replace(f"validate {DEFAULT_SSD}", f"validate {name}", 1)
            if renamed:       # the schema's words name the SSP 1.0 type an FMI 3.0 one was read as
                said += (f"\n(its {renamed} FMI 3.0 type(s) checked as SSP 1.0's: Float64 and Float32 as "
                         "Real, Int8 to UInt64 as Integer)")
            raise Exception(said) from None
        if checked is not root and name not in read_as_1_0:
            read_as_1_0.append(name)
    read_as_1_0: list[str] = []
    fs.validate_tree, fs.read_ssv, fs.read_ssm = validate, decoded(fmpy_read_ssv), decoded(fmpy_read_ssm)
    try:
        yield read_as_1_0
    finally:
        fs.validate_tree, fs.read_ssv, fs.read_ssm = fmpy_validate, fmpy_read_ssv, fmpy_read_ssm


def _refuse_sources_in_components(root, where: str) -> None:
    """A parameter binding or mapping whose source is resolved against its component's source
    (sourceBase="component", a file of the FMU's own) is refused by name: fmpy, and so this master,
    read every source from the archive."""
    for element in root.iter():
        if isinstance(element.tag, str) and element.get("sourceBase") == "component":
            from lxml import etree
            raise SspError(f"{where} line {element.sourceline}: {etree.QName(element).localname} source "
                           f"{element.get('source')!r} has sourceBase=\"component\" (a file inside its "
                           "component's FMU), which is not supported: put the file into the archive and "
                           "name it from the .ssd")


def _read_variant(ssp_path: Path, member: str):
    """fmpy's read_ssd for any .ssd member of the archive (it reads SystemStructure.ssd only)."""
    with _fmpy_reads_as_ssp_means() as read_as_1_0:
        ssd = _read_variant_unchecked(ssp_path, member)
    key = (str(Path(ssp_path).resolve()), member)
    if read_as_1_0 and key not in _SAID_READ_AS_1_0:      # (an archive is read more than once per run)
        _SAID_READ_AS_1_0.add(key)
        logging.getLogger("caravan_cosim").warning(
            "%s: %s state%s a later SSP version (%s): read as SSP 1.0, whose schema %s content meets; "
            "what the later version adds is not read", Path(ssp_path).name, ", ".join(read_as_1_0),
            "" if len(read_as_1_0) > 1 else "s", "/".join(NEWER_SSP_VERSIONS), "their" if len(read_as_1_0) > 1 else "its")
    return ssd


_SAID_READ_AS_1_0: set[tuple[str, str]] = set()


def _read_variant_unchecked(ssp_path: Path, member: str):
    from fmpy.ssp import ssd as fs
    if member == DEFAULT_SSD:
        return fs.read_ssd(str(ssp_path))
    root = ssd_root(ssp_path, member)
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


def read_ssd(ssp_path: Path, member: str = DEFAULT_SSD):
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
                root = ssd_root(Path(ssp_path), member)
            fill_inline_mappings(ssd.system, root.find("ssd:System", SSD_NS),
                                 lambda source: zf.read(_zip_member(zf, source)), f"{Path(ssp_path).name}: {member}")
        _refuse_sources_in_components(root, f"{Path(ssp_path).name}: {member}")
        ssd.xml_root = root       # the XML itself, for what fmpy's dataclasses drop (parsed once per read)
        return ssd
    except SspError:
        raise
    except zipfile.BadZipFile:
        raise SspError(not_an_archive(ssp_path)) from None
    except KeyError as exc:
        try:       # fmpy looked for a component's own parameter file in the archive: say that instead
            root = ssd_root(Path(ssp_path), member)
        except Exception:
            root = None
        if root is not None:
            _refuse_sources_in_components(root, f"{Path(ssp_path).name}: {member}")
        raise SspError(f"{ssp_path}: missing member {exc}") from None
    except Exception as exc:  # schema validation and XML syntax errors carry line numbers
        raise SspError(f"{ssp_path}: {exc}") from None


def read_master_annotation(root, where: str) -> tuple[list[str] | None, list[PowerBond], float | None]:
    """Step order, power bonds and step limit from the .ssd's caravan-cosim annotation
    (None, [], None without one); `where` names the file for the messages."""
    ns = {**SSD_NS, "cc": CC_NS}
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


def connection_transformations(root) -> dict[tuple, tuple[float, float, bool]]:
    """(system path, startElement, startConnector, endElement, endConnector) -> (factor, offset,
    unit conversion) of every connection with a LinearTransformation or suppressUnitConversion, read
    from the .ssd's XML: the schema puts the transformation in the ssc namespace, where fmpy's reader
    (0.3) does not look, so it would be dropped. Another transformation (a Boolean, Integer or
    Enumeration mapping) is refused by name."""
    ns = SSD_NS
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


_SSM_NS = {**SSD_NS, "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"}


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
