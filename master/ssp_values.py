"""Units and values in an SSP system: the units the .ssd, an .ssv and an FMU define and how one
converts to another (SSP 1.0: factor and offset to the base unit), enumeration values, and the
values a ParameterBinding gives (BoundValue), converted to the parameter's unit."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from fmus.units import BASE_UNITS, DISPLAY_UNITS

from .ssp_archive import SSD_NS

if TYPE_CHECKING:        # (ssp_flatten reads the bound values from here)
    from .ssp_flatten import FlatConnection


def declared_units(root) -> dict[tuple, str]:
    """The units the .ssd's connectors declare (fmpy's reader drops them), keyed as flatten_system's
    nodes: ("component", name, connector) and ("system", path, connector)."""
    from lxml import etree
    ns = SSD_NS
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


def convert_text_value(value: str, typ: str):
    """A value as an .ssv, an .ssd or a parameter-set file gives it, as the FMI type `typ` holds it."""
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
    ns = {**SSD_NS, "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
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
            name = (b.prefix or "") + p.name
            try:
                value = convert_text_value(p.value, p.type)
            except (TypeError, ValueError):      # (no value attribute, which the schema lets pass)
                raise ValueError(f"parameter '{p.name}' " + ("has no value" if p.value is None
                                                             else f"is {p.value!r}, no {p.type}")) from None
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
