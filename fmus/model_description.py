"""The model description pythonfmu writes, completed: units, bounds, nominals, dependencies.

pythonfmu writes each variable's name, causality and start value; what a host needs besides
(the unit of every Real with its UnitDefinitions, the physical bounds, the inputs' nominal
magnitudes, which outputs depend on which inputs) is added here, from the unit's tables.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

from pythonfmu import Real as _PythonfmuReal

from .units import DISPLAY_UNITS, base_unit_attributes, unit_name, unit_table

# What every one of these FMUs needs from its host (docs/toolchains.md)
HOST_REQUIREMENT = ("Needs Python 3.11 with numpy on the host: in a Python host its own interpreter, "
                    "in a C host the one named in resources/python_host.txt.")


class Real(_PythonfmuReal):
    """pythonfmu's Real with its start value written as Python writes a float (the shortest text that
    reads back as the same number): pythonfmu writes 16 significant digits, which move some values by
    a bit (1.0471975511965976 read 1.047197551196598), so that a host applying the start values (and
    the .ssv files copied from them) did not run the FMU's own defaults."""

    def to_xml(self):
        parent = super().to_xml()
        real = parent.find("Real")
        if real is not None and self.start is not None:
            real.set("start", repr(float(self.start)))
        return parent


def complete_model_description(root: ET.Element, units: dict[str, str],
                               bounds: dict[str, tuple[float | None, float | None]],
                               input_nominals: dict[str, float], input_names: list[str],
                               direct_feedthrough: bool) -> ET.Element:
    """pythonfmu's `root`, completed: the unit of every Real (unit=, displayUnit=) with the
    UnitDefinitions they refer to, min/max where the physics bounds a value, the inputs' nominals,
    and the outputs' dependencies (on every input where the unit has direct feedthrough)."""
    used = []
    for sv in root.iter("ScalarVariable"):
        real = sv.find("Real")
        unit = units.get(sv.get("name"), "")
        if real is None or not unit:
            continue
        real.set("unit", unit_name(unit))
        if sv.get("name") in input_nominals and sv.get("causality") == "input":
            real.set("nominal", repr(float(input_nominals[sv.get("name")])))
        low, high = bounds.get(sv.get("name"), (None, None))
        if low is not None:
            real.set("min", repr(low))
        if high is not None:
            real.set("max", repr(float(high)))
        if unit_name(unit) in DISPLAY_UNITS:
            real.set("displayUnit", DISPLAY_UNITS[unit_name(unit)][0])
        used.append(unit)
    definitions = ET.Element("UnitDefinitions")
    for name, exponents, factor, display in unit_table(used):
        u = ET.SubElement(definitions, "Unit", name=name)
        ET.SubElement(u, "BaseUnit", base_unit_attributes(exponents, factor))
        if display:
            ET.SubElement(u, "DisplayUnit", name=display[0], factor=repr(display[1]))
    children = list(root)
    after = next((i for i, c in enumerate(children) if c.tag == "CoSimulation"), -1)
    root.insert(after + 1, definitions)
    # ModelStructure: which inputs each output depends on (pythonfmu leaves it open, which
    # means "all": every unit would count as direct feedthrough)
    index = {sv.get("name"): i for i, sv in enumerate(root.iter("ScalarVariable"), start=1)}
    dependencies = " ".join(str(index[n]) for n in input_names) if direct_feedthrough else ""
    for unknown in root.iterfind("ModelStructure/Outputs/Unknown"):
        unknown.set("dependencies", dependencies)
    # InitialUnknowns (FMI 2.0: every output that is not initial="exact"): in initialisation
    # mode each depends on the parameters and inputs, which no dependencies attribute says
    structure = root.find("ModelStructure")
    outputs = [u.get("index") for u in root.iterfind("ModelStructure/Outputs/Unknown")]
    if structure is not None and outputs:
        initial = ET.SubElement(structure, "InitialUnknowns")
        for i in outputs:
            ET.SubElement(initial, "Unknown", index=i)
    return root
