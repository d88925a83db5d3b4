"""Loading an SSP system into a master System (`load_ssp`).

Reading uses fmpy's SSP readers (`fmpy.ssp.ssd`, which validate against the
SSP 1.0 schemas and read component parameter bindings and `.ssm` mappings),
through `ssp_archive` (the archive, its .ssd members, what they state beyond
fmpy's dataclasses), `ssp_values` (units, enumerations, bound values) and
`ssp_flatten` (a tree of systems flattened to components and connections).
`ssp_write` writes the project's `.ssv`, `.ssd` and `.ssp` from its parameter sets
(`ssp_sets`).

One meaning in every tool: `SystemStructure.ssd` binds exactly one parameter
set per component, the baseline (`resources/<component>_baseline.ssv`); each
other set is a variant `.ssd` of its own in the same archive (`<set>.ssd`,
SSP 1.0 allows several), binding that set's `.ssv` files. A tool that applies
all bindings in order (SSP 1.0), one that takes the first (libcosim) and one
that picks by name (Ecos) all get the baseline from `SystemStructure.ssd`;
`load_ssp(ssp, "condition3")` reads `condition3.ssd`.
"""
from __future__ import annotations

import logging
import shutil
import tempfile
import zipfile
import zlib
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from .interrupts import fmu_calls
from .suggest import did_you_mean
from .system import Connection, System, close_units
from .ssp_archive import (DEFAULT_SSD, SspError, SSD_NS, read_master_annotation, not_an_archive, read_ssd,
                          connection_transformations, ssd_variants, uri_member)
from .ssp_flatten import flatten_system
from .ssp_sets import DEFAULT_SET
from .ssp_values import (convert_text_value, binding_values, connection_factor, connector_unit,
                         declared_units, enumeration_value, fmu_units, ssv_units, unit_definitions,
                         value_in_parameter_unit)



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


def _project_system_facts(system_name: str, names: list[str], where: str) -> tuple:
    """(step order, power bonds, step limit) of this project's system of that name and those
    components, for an .ssd without the org.caravan-cosim.master annotation that states them (another
    tool's export of the project's .ssp drops it: OMSimulator's does); (None, [], None) otherwise."""
    from .system_description import SYSTEMS
    desc = SYSTEMS.get(system_name)
    if desc is None or sorted(desc.components) != sorted(names):
        return None, [], None
    logging.getLogger("caravan_cosim").info(
        "%s: no org.caravan-cosim.master annotation: the step order, power bonds and step limit of this "
        "project's system %s apply (master/system_description.py)", where, system_name)
    return list(desc.step_order), list(desc.power_bonds), desc.max_step


def _bindable(variable) -> bool:
    """Whether a parameter binding may set this FMU variable: a parameter, or the start value of an
    input that is not constant (SSP 1.0, 5.3.5: parameters and the start values of other variables)."""
    return variable.causality == "parameter" or (variable.causality == "input" and variable.variability != "constant")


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


def _member_path(extract_dir: Path, source: str) -> Path:
    """The file a `source` (a component's FMU, a binding's .ssv) names in the extracted archive."""
    return extract_dir / uri_member(source, lambda written: (extract_dir / written).exists())



def _system_outputs(flat_outputs, units, declared, fmu_defined, defined_units, where: str) -> dict:
    """The system's own output connectors as SystemOutput records, by their name "System.connector":
    each the component output its connections lead from, converted to the connector's declared unit
    (where it declares none, the last unit declared on the way, else the component output's) and
    transformed on the way. One that cannot be recorded (no numeric source, more than one, units that
    do not convert) is left out and said: it is a result column, and the system runs without it. A
    system named as one of its components has none (their names would read as that component's)."""
    from .system import SystemOutput
    from .ssp_values import connection_factor, connector_unit
    say = logging.getLogger("caravan_cosim").warning
    by_name: dict[str, list] = {}
    for conn in flat_outputs:
        by_name.setdefault(f"{conn.end[0]}.{conn.end[1]}", []).append(conn)
    out = {}
    for name, conns in by_name.items():
        conn = conns[0]
        (component, variable), (system, connector) = conn.start, conn.end
        if system in units:
            say("%s: the system '%s' has a component of its name: its output connectors are not recorded",
                where, system)
            return {}
        if len(conns) > 1:
            say("%s: the system's output connector '%s' is reached from %s: not recorded", where, connector,
                " and ".join(f"{c.start[0]}.{c.start[1]}" for c in conns))
            continue
        info = units[component].variables.get(variable) if component in units else None
        if info is None or info.type not in ("Real", "Integer", "Boolean", "Enumeration"):
            say("%s: the system's output connector '%s' comes from %s.%s, which is no number: not recorded",
                where, connector, component, variable)
            continue
        start_unit = connector_unit(declared, units[component], component, variable)
        end_unit = declared.get(("system", (system,), connector))
        found = connection_factor(conn, start_unit, end_unit, declared,
                                  {**fmu_defined.get(component, {}), **defined_units})
        if found is None:
            say("%s: the system's output connector '%s' (%s): %s does not convert to %s on the way: not recorded",
                where, connector, conn.label, start_unit, end_unit)
            continue
        on_the_way = [declared.get(node) for node, _, _ in conn.hops[:-1]]
        unit = end_unit or next((u for u in reversed(on_the_way) if u), None) or start_unit
        out[name] = SystemOutput(name, f"{component}.{variable}", *found, unit=unit)
    return out


def _extract(ssp_path: Path, extract_dir: Path) -> None:
    """Unpack the archive; a damaged member (a CRC or deflate error) is a user's file, named, not a crash."""
    with zipfile.ZipFile(ssp_path) as zf:
        for info in zf.infolist():
            try:
                zf.extract(info, extract_dir)
            except (zipfile.BadZipFile, zlib.error, EOFError) as exc:
                raise SspError(f"{ssp_path}: member {info.filename} is damaged ({exc}); "
                               f"rebuild or copy the .ssp again") from None


def _select_variant(ssp_path: Path, parameter_set: str | None):
    """(parsed .ssd, member name) of the variant that binds `parameter_set`."""
    if not ssp_path.exists():
        raise SspError(f"SSP file not found: {ssp_path}")
    try:
        members = ssd_variants(ssp_path)
    except zipfile.BadZipFile:
        raise SspError(not_an_archive(ssp_path)) from None
    if f"{parameter_set}.ssd" in members:
        return read_ssd(ssp_path, f"{parameter_set}.ssd"), f"{parameter_set}.ssd"
    ssd = read_ssd(ssp_path)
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
    from .units import MasterError, open_fmu_unit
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
    declared = declared_units(root)         # the connectors' units, which fmpy's reader drops
    flat = flatten_system(ssd.system, where, transformations, declared)
    comps, flat_connections = flat.components, flat.connections
    if not comps:
        raise SspError(f"{where}: the system '{ssd.system.name}' holds no component (no FMU) to run")
    for line in flat.unreached:
        logging.getLogger("caravan_cosim").warning("%s", line)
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
    xml_components = {e.get("name"): e for e in root.iter(f"{{{SSD_NS['ssd']}}}Component")}
    implementations = {n: e.get("implementation") for n, e in xml_components.items()}
    for c in comps:        # before any FMU is instantiated
        kind = xml_components[c.name].get("type")
        if kind == "application/x-ssp-package" or c.source.endswith(".ssp"):
            raise SspError(f"{ssp_path.name}: component '{c.name}' is an SSP package ({c.source}), which "
                           f"this master does not run: put its system into the .ssd as a subsystem")
        if kind == "application/x-ssp-definition" or c.source.endswith(".ssd"):
            raise SspError(f"{ssp_path.name}: component '{c.name}' is a system structure definition "
                           f"({c.source}), which this master does not run as a component: put its system "
                           f"into the .ssd as a subsystem")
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
            _extract(ssp_path, extract_dir)
            defined_units = unit_definitions(root)
            ssv_defined: dict[str, dict] = {}     # .ssv member -> its own unit definitions
            fmu_defined: dict[str, dict] = {}     # component -> its FMU's
            for c in comps:
                fmu = _member_path(extract_dir, c.source)
                if not fmu.exists():
                    raise SspError(f"{ssp_path.name}: component '{c.name}' refers to missing {c.source}")
                implementation = implementations.get(c.name)
                try:
                    unit = open_fmu_unit(fmu, c.name, implementation)
                except MasterError as exc:     # named by the .ssp and its member, not the scratch copy
                    said = str(exc).replace(f" of {fmu}", "").replace(f"{fmu}: ", "").replace(f" {fmu}", "")
                    raise SspError(f"{ssp_path.name}: component '{c.name}': {c.source}: {said}") from None
                units[c.name] = unit
                if implementation == "ModelExchange" and unit.model_description.modelExchange is None:
                    logging.getLogger("caravan_cosim").warning(
                        "%s: component '%s' asks for ModelExchange, which its FMU does not offer; this master "
                        "runs it as co-simulation", ssp_path.name, c.name)
                known = {v.name: v for v in unit.model_description.modelVariables}
                fmu_defined[c.name] = fmu_units(unit.model_description)
                values: dict[str, tuple[str, Any]] = {}
                # the component's own bindings (.ssm mappings applied), then those of the systems
                # around it, in flatten_system's order
                bound_values = []
                for b in c.parameterBindings:
                    try:
                        bound_values += list(binding_values(b))
                    except ValueError as exc:
                        raise SspError(f"{ssp_path.name}: {b.source or member}: {exc}") from None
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
                        ssv_defined[bv.source] = ssv_units(_member_path(extract_dir, bv.source))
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
                            new = (typ, convert_text_value(value, typ) if typ != "Real" else float(value))
                        except ValueError:
                            raise SspError(f"{origin(key)}={value}: not a valid {typ}") from None
                    bound = values.get(pname)
                    if key in optional and bound is not None and bound != new \
                            and bound[1] != convert_text_value(str(known[pname].start), typ):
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
                for pname, (_, value) in values.items():
                    try:
                        unit.set(pname, value)
                    except MasterError as exc:    # (a value the FMU's type cannot hold): named where it was given
                        where_given = sources.get(f"{c.name}.{pname}", f"{ssp_path.name}: {member}")
                        said = str(exc).removeprefix(f"unit '{unit.name}': ")
                        raise SspError(f"{where_given}: parameter '{pname}' of component '{c.name}': {said}") from None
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
            outputs = _system_outputs(flat.outputs, units, declared, fmu_defined, defined_units, ssp_path.name)
            order, bonds, max_step = read_master_annotation(root, where)
            if order is None and not bonds and max_step is None:
                order, bonds, max_step = _project_system_facts(ssd.system.name, names, where)
            if order is None:
                order = default_step_order(names, units, connections)
            elif sorted(order) != sorted(names):
                raise SspError(f"{ssp_path.name}: {member}: the step order annotation names {', '.join(order)}; "
                               f"the components are {', '.join(names)}")
            system = System(units=units, connections=connections, power_bonds=bonds, step_order=order,
                            max_step=max_step, parameter_sources=sources, outputs=outputs)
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
