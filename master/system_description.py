"""The project's systems, stated once: components, connections, step order, power bonds, records.

Everything that knows the shape of a system reads it from here: the `.ssd`
writer (`master.ssp_write`), the monolithic reference (`master.monolithic`
wires its physics cores by these connections), and the command line (system
choices, the signals a run records, whose error is the cause). Adding a
component is one entry in `SYSTEMS` plus its FMU (`fmus.layout.FMU_SCRIPTS`).

What SSP itself does not say, the `.ssd` carries in an annotation (step
order, power bonds), so a master reading any `.ssp` needs no names from
here. The error nominals of the signals are not repeated here either: each
FMU declares them as its inputs' `nominal` attributes.
"""
from __future__ import annotations

from dataclasses import dataclass

from fmus.layout import FMU_FILE_NAMES

from .system import Connection, PowerBond

__all__ = ["SystemDescription", "SYSTEMS", "DEFAULT_SYSTEM", "FMU_FILE_NAMES", "describing"]


@dataclass(frozen=True)
class SystemDescription:
    """One co-simulation system of the project's components."""

    name: str
    description: str
    components: tuple[str, ...]
    connections: tuple[Connection, ...]
    step_order: tuple[str, ...]            # Gauss-Seidel order: state outputs first, feedthrough last
    power_bonds: tuple[PowerBond, ...] = ()
    recorded: tuple[str, ...] = ()         # "unit.variable" a run records by default
    cause_order: tuple[str, ...] = ()      # whose error is reported first when failures cascade
    # the longest communication step [s] at which the explicit coupling is known to stay stable:
    # a variable-step master's steps are capped there unless told otherwise
    max_step: float | None = None

    def __post_init__(self):
        known = set(self.components)
        for c in self.connections:
            for unit in (c.source_unit, c.target_unit):
                if unit not in known:
                    raise ValueError(f"system {self.name}: connection {c.label} names unknown component {unit!r}")
        if sorted(self.step_order) != sorted(self.components):
            raise ValueError(f"system {self.name}: step order {self.step_order} must list each component once")
        for name in self.components:
            if name not in FMU_FILE_NAMES:
                raise ValueError(f"system {self.name}: component {name!r} has no FMU (fmus.layout.FMU_FILE_NAMES)")
        named = ([(f"power bond {b.name}", u) for b in self.power_bonds for u in (b.unit_a, b.unit_b)]
                 + [(f"recorded signal {r}", r.split(".", 1)[0]) for r in self.recorded]
                 + [("cause order", u) for u in self.cause_order])
        for what, unit in named:
            if unit not in known:
                raise ValueError(f"system {self.name}: {what} names unknown component {unit!r}")

    def fmu_file(self, component: str) -> str:
        return FMU_FILE_NAMES[component]

    def sources(self, target_unit: str) -> dict[str, tuple[str, str]]:
        """input name -> (source unit, source variable) of one component's connected inputs."""
        return {c.target_variable: (c.source_unit, c.source_variable)
                for c in self.connections if c.target_unit == target_unit}

    def with_connections(self, connections) -> "SystemDescription":
        """The same system with another connection list (what-if wiring, tests)."""
        return SystemDescription(self.name, self.description, self.components, tuple(connections),
                                 self.step_order, self.power_bonds, self.recorded, self.cause_order,
                                 self.max_step)


def _wire(*pairs: tuple[str, str, str, str]) -> tuple[Connection, ...]:
    return tuple(Connection(a, av, b, bv) for a, av, b, bv in pairs)


_HITCH = ("hitch_x", "hitch_y", "hitch_z", "hitch_vx", "hitch_vy", "hitch_vz", "yaw", "yaw_rate")
_LINK_OUT = ("fx", "fy", "fz", "mz")

_CAR_AND_DRIVER = _wire(
    ("car", "x", "driver", "x"), ("car", "y", "driver", "y"), ("car", "speed", "driver", "speed"),
    ("car", "yaw", "driver", "yaw"), ("car", "yaw_rate", "driver", "yaw_rate"),
    ("car", "lateral_velocity", "driver", "lateral_velocity"),
    ("car", "trim_drive_torque", "driver", "feedforward_drive_torque"),
    ("driver", "steering_wheel_angle", "car", "steering_wheel_angle"),
    ("driver", "drive_torque", "car", "drive_torque"),
    ("driver", "brake_torque", "car", "brake_torque"),
)
_HITCHED = _wire(
    *[("car", v, "towball", f"car_{v}") for v in _HITCH],
    *[("caravan", v, "towball", f"caravan_{v}") for v in _HITCH],
    ("caravan", "static_nose_load", "towball", "static_nose_load"),
    *[("towball", f"car_{v}", "car", f"hitch_{v}") for v in _LINK_OUT],
    *[("towball", f"caravan_{v}", "caravan", f"hitch_{v}") for v in _LINK_OUT],
    ("driver", "caravan_brake_torque", "caravan", "brake_torque"),
)

# Energy ports for ECCO: the link's force into each vehicle against that vehicle's hitch velocity.
_HITCH_BONDS = tuple(
    PowerBond(unit_a=side, force_a=tuple(f"hitch_f{c}" for c in "xyz"),
              velocity_a=tuple(f"hitch_v{c}" for c in "xyz"), unit_b="towball",
              force_b=tuple(f"{side}_f{c}" for c in "xyz"),
              velocity_b=tuple(f"{side}_hitch_v{c}" for c in "xyz"), name=f"hitch-{side}")
    for side in ("car", "caravan"))

_CAR_RECORDED = ("car.yaw", "car.yaw_rate", "car.speed", "car.x", "car.y", "car.roll", "car.pitch",
                 "car.lateral_acceleration", "car.side_slip")
_DRIVER_RECORDED = ("driver.steering_wheel_angle", "driver.drive_torque")

SYSTEMS: dict[str, SystemDescription] = {
    "CarAlone": SystemDescription(
        "CarAlone", "Fratila 1994 car alone with its driver (caravan-cosim)",
        components=("car", "driver"), connections=_CAR_AND_DRIVER, step_order=("car", "driver"),
        recorded=_CAR_RECORDED + _DRIVER_RECORDED, cause_order=("car", "driver")),
    "CarCaravan": SystemDescription(
        "CarCaravan", "Fratila 1994 car-caravan model (caravan-cosim)",
        components=("car", "caravan", "towball", "driver"), connections=_CAR_AND_DRIVER + _HITCHED,
        # outputs that are states go first; the feedthrough link last
        step_order=("car", "caravan", "driver", "towball"), power_bonds=_HITCH_BONDS,
        recorded=("towball.articulation_angle", "towball.articulation_rate") + _CAR_RECORDED
        + ("caravan.yaw", "caravan.yaw_rate", "caravan.speed", "caravan.x", "caravan.y", "caravan.roll",
           "caravan.pitch", "caravan.lateral_acceleration", "caravan.tyre_load_1", "caravan.tyre_load_2",
           "towball.car_fx", "towball.car_fy", "towball.car_fz") + _DRIVER_RECORDED,
        # a caravan's roll-over is reported before the link and car errors it causes
        cause_order=("caravan", "towball", "car", "driver"),
        # the stiff link under explicit coupling: the macro-step map is stable to 22.9 ms with the
        # vehicles' inputs extrapolated (python -m analysis.coupling; a fixed 25 ms diverges within
        # 10 s), a fixed 20 ms gives 0.5 % of the peak articulation, and ECCO, which cannot reject a
        # step, lets the link ring from 30 ms (benchmarks/bench_tolerance.py --output-interval 0.05)
        max_step=0.02),
}
DEFAULT_SYSTEM = "CarCaravan"


def describing(unit_names) -> SystemDescription:
    """The project's system with exactly these components; for any other (a foreign .ssp) the default
    one, whose records and cause order then apply to the units it shares with it."""
    names = set(unit_names)
    return next((d for d in SYSTEMS.values() if set(d.components) == names), SYSTEMS[DEFAULT_SYSTEM])


# What the driver knows of the car: its steer-pad feed-forward assumes the car's wheelbase and
# steering ratio, its speed controller turns force into torque at the car's tyre radius. A change of
# the car's value (--set, a combination file) is the driver's too, unless the driver's is set as well.
DRIVER_KNOWS = {"car.wheelbase": "driver.pad_feedforward_wheelbase",
                "car.steering_ratio": "driver.pad_feedforward_ratio",
                "car.tyre_free_radius": "driver.wheel_radius"}


def driver_knowledge(settings) -> dict[str, object]:
    """The driver's settings that follow the car's among `settings` ({"component.parameter": value}),
    where `settings` does not set the driver's own."""
    return {driver: settings[car] for car, driver in DRIVER_KNOWS.items() if car in settings and driver not in settings}


def default_records(units) -> list[str]:
    """The signals a run records by default: the system description's, where the units have them; in
    a system that has none of them (another project's), every numeric output of every unit."""
    from .system import numeric_outputs
    ours = [n for n in describing(units).recorded
            if n.split(".")[0] in units and n.split(".", 1)[1] in units[n.split(".")[0]].variables]
    return ours or [f"{u}.{v}" for u, v in numeric_outputs(units)]


def first_error(system) -> str:
    """The first error-level message any unit of a running system logged (the cause, where one unit's
    failure cascades: a caravan's roll-over is reported before the link and car errors it causes;
    other units after)."""
    preferred = [n for n in describing(system.units).cause_order if n in system.units]
    for name in preferred + [n for n in system.units if n not in preferred]:
        unit = system.units.get(name)
        for m in getattr(unit, "messages", ()):
            if getattr(m, "status", 0) >= 3:
                # the unit's reason, without the FMI call it came from
                text = str(getattr(m, "message", m)).splitlines()[0].replace("cannot leave initialisation mode: ", "")
                return _with_source(text, name, system)
    return ""


def _with_source(message: str, unit: str, system) -> str:
    """A unit's "parameter 'x' ..." complaint, with where the system's loader took x's value from."""
    import re
    named = re.search(r"parameter '(\w+)'", message)
    source = named and getattr(system, "parameter_sources", {}).get(f"{unit}.{named.group(1)}")
    return f"{message} (set in {source})" if source else message
