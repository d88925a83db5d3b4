"""Scenarios: what the driver does and at what speed, as parameter settings of the SSP components.

A scenario is plain data (`Scenario`); `scenario_parameters` turns it into
`component.parameter` settings that the run applies on top of the chosen
parameter set. Scenario files are TOML with the same field names.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from fmus import experiment

from .toml_file import read_toml

SCENARIOS = ("impulse", "step", "sine", "steer-pad", "straight", "table")

# The scenario settings that shape each scenario's steering (the speed, its ramp and the stop
# time apply to every one); a setting given for a scenario that does not read it is a mistake.
STEERING_SETTINGS = {"impulse": ("amplitude_deg", "start_time", "duration"),
                     "step": ("amplitude_deg", "start_time", "duration"),
                     "sine": ("amplitude_deg", "start_time", "duration"),
                     "steer-pad": ("radius",), "straight": (), "table": ("table_file",)}

class ScenarioError(ValueError):
    """A bad scenario setting; the message names it."""


def _driver_defaults() -> dict[str, Any]:
    """The driver's data file (its FMU's parameter defaults), read as TOML: the one place the thesis'
    impulse (60 deg of steering wheel at 1 s), the steer-pad's circle and the towing speed are stated.
    Found without importing the physics package, which `run` does not otherwise load."""
    import importlib.util
    spec = importlib.util.find_spec("vehicle_physics")
    path = Path(next(iter(spec.submodule_search_locations))) / "data" / "driver_f4.toml"
    tables = read_toml(path, ScenarioError, "the driver's data file")
    values = {k: v for table in tables.values() if isinstance(table, dict) for k, v in table.items()}
    for key in _DRIVER_FACTS:
        if key not in values:
            raise ScenarioError(f"{path}: '{key}' is missing (a number)")
        if isinstance(values[key], bool) or not isinstance(values[key], (int, float)):
            raise ScenarioError(f"{path}: '{key}' must be a number, got {values[key]!r}")
    return values


# what the scenarios take from the driver's data file
_DRIVER_FACTS = ("steer_amplitude", "steer_start", "steer_duration", "set_speed", "pad_radius",
                 "speed_ramp_duration")
_DRIVER = _driver_defaults()
MAX_STEERING_WHEEL_DEG = 720.0    # two turns either way: beyond a car's steering lock
# The thesis' impulse, as the driver's open-loop input states it (degrees to 1e-9: 60, not 59.99999999999999)
IMPULSE_AMPLITUDE_DEG = round(math.degrees(_DRIVER["steer_amplitude"]), 9)
IMPULSE_START = float(_DRIVER["steer_start"])       # s
IMPULSE_WIDTH = float(_DRIVER["steer_duration"])    # s (the thesis does not state it)

# The initial speed where none is given: the steer-pad starts slowly (the thesis' 2 m/s, DRIV2's
# ramp then raises it), the others at a typical towing speed (the driver's set speed).
DEFAULT_SPEED = {"steer-pad": 2.0}
# The stop time where none is given: the thesis' test run (the FMUs' default experiment); the
# steer-pad runs to the end of its speed ramp (the driver's).
DEFAULT_STOP_TIME = {**{name: experiment.STOP_TIME for name in SCENARIOS},
                     "steer-pad": float(_DRIVER["speed_ramp_duration"])}
STEER_PAD_FINAL_SPEED = 15.0    # m/s at the end of the steer-pad's ramp unless given (the thesis' 2 -> 15)
TOWING_SPEED = float(_DRIVER["set_speed"])


def unread_settings(name: str, given) -> list[str]:
    """The steering settings among `given` that the scenario `name` does not read (a table file
    has its own check, in Scenario.resolved, that says which scenario reads it)."""
    steering = {f for fs in STEERING_SETTINGS.values() for f in fs} - {"table_file"}
    return [f for f in given if f in steering and f not in STEERING_SETTINGS.get(name, ())]


@dataclass(frozen=True)
class Scenario:
    name: str = "impulse"
    speed: float | None = None          # m/s, initial and set speed (None: DEFAULT_SPEED, else TOWING_SPEED)
    # The thesis' impulse: 60 deg of steering wheel at t = 1 s from straight running
    # (docs/thesis_results.md); its shape and width are not stated: ours is a
    # half-sine pulse of `duration`.
    amplitude_deg: float = IMPULSE_AMPLITUDE_DEG       # steering-wheel amplitude [deg]
    start_time: float = IMPULSE_START                  # s, start of the steering input
    duration: float = IMPULSE_WIDTH                    # s, pulse width / ramp time / sine period
    table_file: str = ""                               # CSV for scenario 'table'
    radius: float = float(_DRIVER["pad_radius"])       # m, steer-pad circle
    final_speed: float | None = None                   # m/s, speed at the end of the ramp (steer-pad: 15)
    ramp_time: float = float(_DRIVER["speed_ramp_duration"])   # s, duration of the speed ramp
    stop_time: float | None = None
    system: str = "CarCaravan"
    extra: dict = field(default_factory=dict)   # further component.parameter settings

    def resolved(self) -> "Scenario":
        s = self
        if s.name not in SCENARIOS:
            raise ScenarioError(f"unknown scenario '{s.name}' (choose from {', '.join(SCENARIOS)})")
        if s.stop_time is None:
            s = replace(s, stop_time=DEFAULT_STOP_TIME[s.name])
        if s.speed is None:
            s = replace(s, speed=DEFAULT_SPEED.get(s.name, TOWING_SPEED))
        defaults = Scenario()
        unread = unread_settings(s.name, [f.name for f in fields(Scenario)
                                          if getattr(s, f.name) != getattr(defaults, f.name)])
        if unread:
            raise ScenarioError(f"the scenario '{s.name}' does not read "
                                + ", ".join(f"{f} (= {getattr(s, f)!r})" for f in unread)
                                + f" (it takes {', '.join(STEERING_SETTINGS[s.name]) or 'no steering settings'})")
        if s.name == "steer-pad" and s.final_speed is None:
            s = replace(s, final_speed=STEER_PAD_FINAL_SPEED)
        for name in ("speed", "amplitude_deg", "start_time", "duration", "radius", "ramp_time", "stop_time"):
            v = getattr(s, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"scenario setting '{name}' must be a finite number, got {v!r}")
        if s.speed < 0:
            raise ScenarioError(f"speed must be >= 0 m/s, got {s.speed}")
        if s.final_speed is not None and (isinstance(s.final_speed, bool) or not isinstance(s.final_speed, (int, float))
                                          or not math.isfinite(s.final_speed) or s.final_speed < 0):
            raise ScenarioError(f"final speed must be >= 0 m/s, got {s.final_speed}")
        if s.stop_time <= 0:
            raise ScenarioError(f"stop time must be > 0 s, got {s.stop_time}")
        if abs(s.amplitude_deg) > MAX_STEERING_WHEEL_DEG and s.name in ("impulse", "step", "sine"):
            raise ScenarioError(f"amplitude must be within +-{MAX_STEERING_WHEEL_DEG:g} deg of steering wheel "
                                f"(two turns), got {s.amplitude_deg:g}")
        if s.duration <= 0 and s.name in ("impulse", "step", "sine"):
            raise ScenarioError(f"duration must be > 0 s, got {s.duration}")
        if s.radius <= 0:
            raise ScenarioError(f"radius must be > 0 m, got {s.radius}")
        if s.ramp_time <= 0:
            raise ScenarioError(f"ramp time must be > 0 s, got {s.ramp_time}")
        if s.name == "table":
            if not s.table_file:
                raise ScenarioError("scenario 'table' needs a table file (--table FILE)")
            if not Path(s.table_file).is_file():
                raise ScenarioError(f"table file not found: {s.table_file}")
        elif s.table_file:
            raise ScenarioError(f"a table file ({s.table_file}) is read only by the scenario 'table', "
                                f"not '{s.name}' (--scenario table)")
        if s.system not in ("CarCaravan", "CarAlone"):
            raise ScenarioError(f"unknown system '{s.system}' (CarCaravan or CarAlone)")
        return s


SCENARIO_FIELDS = tuple(f.name for f in fields(Scenario) if f.name != "extra")   # a scenario file's keys
NUMERIC_FIELDS = ("speed", "amplitude_deg", "start_time", "duration", "radius", "final_speed", "ramp_time",
                  "stop_time")


def load_scenario_file(path: Path) -> Scenario:
    """Read a scenario TOML: top-level keys are Scenario fields; [parameters] are component settings."""
    raw = read_toml(path, ScenarioError, "scenario file")
    extra = raw.pop("parameters", {})
    if not isinstance(extra, dict):
        raise ScenarioError(f"{path}: [parameters] must be a table of \"component.parameter\" = value")
    for key, value in extra.items():
        component, _, name = key.partition(".")
        if not component or not name or isinstance(value, (dict, list)):
            raise ScenarioError(f"{path}: [parameters] {key}: expected \"component.parameter\" = value")
    known = list(SCENARIO_FIELDS)
    unknown = sorted(set(raw) - set(known))
    if unknown:
        import difflib
        said = [u + "".join(f" (did you mean {m}?)" for m in difflib.get_close_matches(u, known, 1, 0.5))
                for u in unknown]
        raise ScenarioError(f"{path}: unknown scenario setting(s): {', '.join(said)}; "
                            f"the settings are {', '.join(known)} and a [parameters] table")
    name = raw.get("name", Scenario.name)
    if not isinstance(name, str) or name not in SCENARIOS:
        raise ScenarioError(f"{path}: unknown scenario {name!r} (choose from {', '.join(SCENARIOS)})")
    unread = unread_settings(name, raw)
    if unread:
        raise ScenarioError(f"{path}: the scenario '{name}' does not read "
                            f"{', '.join(unread)}")
    for key, value in raw.items():      # the file's own mistakes name the file
        if key in NUMERIC_FIELDS and (isinstance(value, bool) or not isinstance(value, (int, float))
                                      or not math.isfinite(value)):
            raise ScenarioError(f"{path}: scenario setting '{key}' must be a finite number, got {value!r}")
        if key in ("name", "table_file", "system") and not isinstance(value, str):
            raise ScenarioError(f"{path}: scenario setting '{key}' must be a string, got {value!r}")
    if "table_file" in raw and raw["table_file"] and not Path(raw["table_file"]).is_absolute():
        raw["table_file"] = str((Path(path).parent / raw["table_file"]).resolve())
    try:
        return Scenario(**raw, extra=dict(extra))
    except TypeError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


# Each component parameter a scenario sets: the scenario field it realises (a setting of both
# contradicts, `contradicting_settings`) and its value from the resolved scenario (None: not set).
_SCENARIO_PARAMETERS: tuple[tuple[str, str, Any], ...] = (
    ("car.initial_speed", "speed", lambda s: s.speed),
    ("caravan.initial_speed", "speed", lambda s: s.speed if s.system == "CarCaravan" else None),
    ("driver.steering_mode", "name", lambda s: {"straight": "none"}.get(s.name, s.name)),
    ("driver.steer_amplitude", "amplitude_deg", lambda s: math.radians(s.amplitude_deg)),
    ("driver.steer_start", "start_time", lambda s: s.start_time),
    ("driver.steer_duration", "duration", lambda s: s.duration),
    ("driver.set_speed", "speed", lambda s: s.speed),
    ("driver.final_set_speed", "final_speed", lambda s: s.speed if s.final_speed is None else s.final_speed),
    ("driver.speed_ramp_duration", "ramp_time", lambda s: s.ramp_time),
    ("driver.pad_radius", "radius", lambda s: s.radius),
    ("driver.steer_table_file", "table_file",
     lambda s: str(Path(s.table_file).resolve()) if s.name == "table" else None),
)


def scenario_parameters(s: Scenario) -> dict[str, Any]:
    """component.parameter settings that realise the scenario."""
    s = s.resolved()
    p = {key: value for key, _, of in _SCENARIO_PARAMETERS if (value := of(s)) is not None}
    p.update(s.extra)
    return p


def contradicting_settings(s: Scenario, given_fields, settings: dict[str, Any]) -> list[tuple[str, str, Any, Any]]:
    """(field, parameter, the scenario's value, the setting's value) for each parameter that a scenario
    field the user gave (`given_fields`) sets and `settings` sets to something else: `--amplitude 30`
    with `--set driver.steer_amplitude=0.5` asks for two amplitudes, and one would be dropped unsaid."""
    implied = scenario_parameters(replace(s, extra={}))
    found = []
    for key, source, _ in _SCENARIO_PARAMETERS:
        if source not in given_fields or key not in settings or key not in implied:
            continue
        ours, theirs = implied[key], settings[key]
        same = (ours == theirs if isinstance(ours, str) or isinstance(theirs, (str, bool))
                else isinstance(theirs, (int, float)) and math.isclose(ours, theirs, rel_tol=1e-9, abs_tol=1e-12))
        if not same:
            found.append((source, key, ours, theirs))
    return found
