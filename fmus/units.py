"""Units of the FMUs' variables as FMI 2.0 UnitDefinitions (and SSP 1.0 ssc:Unit).

The unit of every variable is stated once, beside the physics (a parameter
record field's metadata, an FMU's input/output table). This module turns such
a unit string ("N.m", "kg m2", "N.s3/m3", "deg/m") into the exponents of the
SI base units and a factor to them, as FMI 2.0 (section 2.2.2) and SSP 1.0
declare units, and adds display units where people think in others (deg for
rad, km/h for m/s).
"""
from __future__ import annotations

import math
import re

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

# symbol -> (exponents of the base units, factor to them)
_SYMBOLS: dict[str, tuple[dict[str, int], float]] = {
    "kg": ({"kg": 1}, 1.0), "m": ({"m": 1}, 1.0), "s": ({"s": 1}, 1.0), "rad": ({"rad": 1}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0), "deg": ({"rad": 1}, math.pi / 180.0),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, 1.0), "W": ({"kg": 1, "m": 2, "s": -3}, 1.0), "1": ({}, 1.0),
}
DISPLAY_UNITS = {"rad": ("deg", 180.0 / math.pi), "rad/s": ("deg/s", 180.0 / math.pi),
                 "m/s": ("km/h", 3.6)}
_TOKEN = re.compile(r"^([A-Za-z]+|1)(-?\d+)?$")


class UnitError(ValueError):
    """A unit string this module cannot read; the message names it."""


def unit_name(unit: str) -> str:
    """The FMI name of a unit: products written with '.', no spaces ("kg m2" -> "kg.m2")."""
    return ".".join(unit.split())


def si_unit(unit: str) -> tuple[dict[str, int], float]:
    """(base-unit exponents, factor) of a unit string such as 'N.s3/m3' or 'deg/N2'."""
    parts = unit_name(unit).split("/")
    if len(parts) > 2 or not all(parts):
        raise UnitError(f"unit {unit!r}: expected 'a.b/c.d'")
    exponents: dict[str, int] = {}
    factor = 1.0
    for sign, part in zip((1, -1), parts):
        for token in part.split("."):
            match = _TOKEN.match(token)
            if match is None or match.group(1) not in _SYMBOLS:
                raise UnitError(f"unit {unit!r}: unknown symbol {token!r}")
            power = int(match.group(2) or 1) * sign
            base, f = _SYMBOLS[match.group(1)]
            for b, e in base.items():
                exponents[b] = exponents.get(b, 0) + e * power
            factor *= f ** power
    return {b: e for b, e in exponents.items() if e != 0}, factor


def unit_table(units) -> list[tuple[str, dict[str, int], float, tuple[str, float] | None]]:
    """(name, base-unit exponents, factor, display unit or None) of each distinct unit, sorted."""
    table = []
    for name in sorted({unit_name(u) for u in units if u}):
        exponents, factor = si_unit(name)
        table.append((name, exponents, factor, DISPLAY_UNITS.get(name)))
    return table


def base_unit_attributes(exponents: dict[str, int], factor: float) -> dict[str, str]:
    """The attributes of an FMI BaseUnit / SSP ssc:BaseUnit element."""
    attrs = {b: str(exponents[b]) for b in BASE_UNITS if b in exponents}
    if factor != 1.0:
        attrs["factor"] = repr(factor)
    return attrs
