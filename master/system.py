"""Plain description of a co-simulation system: units, connections, power bonds.

Nothing here talks to an FMU except :meth:`System.validate`, which checks
names and causalities against the units' model descriptions.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

from .interrupts import fmu_calls
from .units import MasterError, Unit

__all__ = ["Connection", "PowerBond", "System", "SystemOutput"]


RECORDABLE_TYPES = ("Real", "Integer", "Boolean", "Enumeration")     # what a run can record (a number)


def numeric_outputs(units) -> list[tuple[str, str]]:
    """(unit, variable) of every output a run can record, unit by unit in the order given."""
    return [(n, v.name) for n, unit in units.items() for v in unit.variables.values()
            if v.causality == "output" and v.type in RECORDABLE_TYPES]


def close_units(units) -> None:
    """Terminate and free each unit, swallowing their errors; a Ctrl-C meanwhile waits until all are freed."""
    with fmu_calls():
        for u in units:
            try:
                u.close()
            except Exception:
                pass


@dataclass(frozen=True)
class SystemOutput:
    """An output connector of the system itself (SSP: a system's interface), recorded under
    ``name`` ("System.connector") as ``factor * source + offset`` of the component output that
    its connections lead from, in the connector's ``unit``."""

    name: str
    source: str
    factor: float = 1.0
    offset: float = 0.0
    unit: str | None = None


@dataclass(frozen=True)
class Connection:
    """``target = factor * source + offset`` at every communication point.

    The linear factor/offset serve unit conversion (e.g. km/h -> m/s with
    ``factor=1/3.6``, degC -> K with ``offset=273.15``).
    """

    source_unit: str
    source_variable: str
    target_unit: str
    target_variable: str
    factor: float = 1.0
    offset: float = 0.0

    def __post_init__(self):
        for attr in ("factor", "offset"):
            v = getattr(self, attr)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"Connection {self.label}: {attr} must be a finite number, got {v!r}")

    @property
    def source(self) -> str:
        return f"{self.source_unit}.{self.source_variable}"

    @property
    def target(self) -> str:
        return f"{self.target_unit}.{self.target_variable}"

    @property
    def label(self) -> str:
        return f"{self.source} -> {self.target}"

    @property
    def is_identity(self) -> bool:
        return self.factor == 1.0 and self.offset == 0.0


def _names(v: str | Sequence[str]) -> tuple[str, ...]:
    if isinstance(v, str):
        return (v,)
    return tuple(v)


@dataclass(frozen=True)
class PowerBond:
    """An energy port between two units, for the ECCO step-size controller.

    Each side names, in its own unit, the force-like (effort) variable and the
    matching velocity-like (flow) variable; on each side one of the pair is an
    input and the other an output.  Example: the tow-ball link outputs the
    hitch force into the car and receives the car's hitch velocity::

        PowerBond("car", "F_hitch", "v_hitch",      # car: force input, velocity output
                  "link", "F_car", "v_car")         # link: force output, velocity input

    A bond may carry several components (e.g. ``("Fx", "Fy")`` with
    ``("vx", "vy")``); the power of a side is the dot product.  The power
    residual ``|P_a - P_b|`` is the energy error ECCO controls.
    """

    unit_a: str
    force_a: str | tuple[str, ...]
    velocity_a: str | tuple[str, ...]
    unit_b: str
    force_b: str | tuple[str, ...]
    velocity_b: str | tuple[str, ...]
    name: str = ""

    def __post_init__(self):
        for side in ("a", "b"):
            f = _names(getattr(self, f"force_{side}"))
            v = _names(getattr(self, f"velocity_{side}"))
            if len(f) != len(v) or not f:
                raise ValueError(f"PowerBond {self.label}: side {side} needs as many force as "
                                 f"velocity variables (got {len(f)} and {len(v)})")
            object.__setattr__(self, f"force_{side}", f)
            object.__setattr__(self, f"velocity_{side}", v)
        if len(self.force_a) != len(self.force_b):
            raise ValueError(f"PowerBond {self.label}: both sides need the same number of components")

    @property
    def label(self) -> str:
        return self.name or f"{self.unit_a}<->{self.unit_b}"

    def sides(self):
        """((unit, force names, velocity names) for side a, same for side b)."""
        return ((self.unit_a, self.force_a, self.velocity_a),
                (self.unit_b, self.force_b, self.velocity_b))


@dataclass
class System:
    """Units by name, their connections and (for ECCO) power bonds.

    ``step_order`` is the order in which Gauss-Seidel steps the units and in
    which outputs are propagated at a communication point.  Put units whose
    outputs are states (no direct feedthrough) before the units that compute
    outputs from their inputs (e.g. car, caravan before the tow-ball link).
    Default: the order of ``units``.
    """

    units: dict[str, Unit]
    connections: list[Connection] = field(default_factory=list)
    power_bonds: list[PowerBond] = field(default_factory=list)
    step_order: list[str] | None = None
    max_step: float | None = None     # longest stable communication step, if the system states one
    # "unit.parameter" -> where its value was set (an .ssv, --set, a scenario file), for error messages
    parameter_sources: dict[str, str] = field(default_factory=dict)
    # the system's own output connectors, by their recorded name ("System.connector")
    outputs: dict[str, SystemOutput] = field(default_factory=dict)

    def __post_init__(self):
        self.units = dict(self.units)
        self.connections = list(self.connections)
        self.power_bonds = list(self.power_bonds)
        if self.step_order is None:
            self.step_order = list(self.units)
        else:
            self.step_order = list(self.step_order)

    # ------------------------------------------------------------------
    def unit(self, name: str) -> Unit:
        try:
            return self.units[name]
        except KeyError:
            raise MasterError(f"no unit named '{name}' in the system (units: "
                              f"{', '.join(self.units) or 'none'})") from None

    def validate(self) -> None:
        """Check unit/variable names and causalities; raise MasterError on the first problem."""
        if not self.units:
            raise MasterError("the system has no units")
        order = self.step_order
        if sorted(order) != sorted(self.units) or len(set(order)) != len(order):
            missing = [n for n in self.units if n not in order]
            extra = [n for n in order if n not in self.units]
            dup = sorted({n for n in order if order.count(n) > 1})
            raise MasterError("step_order must list every unit exactly once"
                              + (f"; missing: {missing}" if missing else "")
                              + (f"; unknown: {extra}" if extra else "")
                              + (f"; repeated: {dup}" if dup else ""))
        targets: dict[tuple[str, str], Connection] = {}
        for c in self.connections:
            su = self.unit(c.source_unit)
            tu = self.unit(c.target_unit)
            sv = su.variable(c.source_variable)
            tv = tu.variable(c.target_variable)
            if sv.causality != "output":
                raise MasterError(f"connection {c.label}: source '{c.source}' is not an output "
                                  f"(causality {sv.causality})")
            if tv.causality != "input":
                raise MasterError(f"connection {c.label}: target '{c.target}' is not an input "
                                  f"(causality {tv.causality})")
            for v, where in ((sv, c.source), (tv, c.target)):
                if v.type not in ("Real", "Integer", "Boolean", "Enumeration"):
                    raise MasterError(f"connection {c.label}: '{where}' has type {v.type}; "
                                      f"only numeric signals can be connected")
            key = (c.target_unit, c.target_variable)
            if key in targets:
                raise MasterError(f"input '{c.target}' is the target of two connections: "
                                  f"{targets[key].label} and {c.label}")
            targets[key] = c
        for b in self.power_bonds:
            for unit_name, forces, vels in b.sides():
                u = self.unit(unit_name)
                for f, v in zip(forces, vels):
                    cf = u.variable(f).causality
                    cv = u.variable(v).causality
                    if {cf, cv} != {"input", "output"}:
                        raise MasterError(
                            f"power bond {b.label}: on unit '{unit_name}' one of '{f}' "
                            f"(causality {cf}) and '{v}' (causality {cv}) must be an input "
                            f"and the other an output")
                    inp = f if cf == "input" else v
                    if (unit_name, inp) not in targets:
                        raise MasterError(f"power bond {b.label}: input '{unit_name}.{inp}' "
                                          f"is not connected")

    def close(self) -> None:
        """Terminate and free every unit (errors are swallowed; idempotent)."""
        close_units(self.units.values())

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

