"""Parameter records: plain frozen dataclasses read from TOML data files.

Each physical quantity is a dataclass field whose metadata carries its unit,
its description and its admissible range, so the FMU wrappers can publish
every field as an FMI parameter and the validation can name the offender.
The values live in one place only, the record's TOML data file: the class
decorator `defaults_from` makes that file's values the fields' defaults, so
`Record()` is the baseline and nothing in the code can disagree with it.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any, TypeVar

DATA_DIR = Path(__file__).resolve().parent / "data"

T = TypeVar("T")


class ParameterError(ValueError):
    """A parameter value or parameter file is not usable; the message names it."""


def quantity(unit: str, description: str, *, positive: bool = False, nonnegative: bool = False,
             maximum: float | None = None, typical: tuple[float, float] | None = None) -> Any:
    """A dataclass field for a physical quantity with unit, description, sign rule and
    optional upper bound (its default comes from the data file: `defaults_from`). `typical` is the
    range a passenger car or caravan has: a value outside it is allowed, but said (`atypical`), since
    it is most likely a slip of unit (millimetres for metres, tonnes for kilograms)."""
    return dataclasses.field(metadata={"unit": unit, "description": description, "kind": "number",
                                       "positive": positive, "nonnegative": nonnegative,
                                       "maximum": maximum, "typical": typical})


def atypical(component: str, record_type: type, values: dict[str, Any]) -> list[str]:
    """A line for each of `values` ({field: value}) outside its field's typical range, with the
    unit slip that would bring it into the range where one does."""
    fields = {f.name: f for f in dataclasses.fields(record_type)}
    lines = []
    for name, value in values.items():
        f = fields.get(name)
        span = f.metadata.get("typical") if f is not None else None
        if isinstance(value, bool):          # not a number, whatever Python says: refused elsewhere
            continue
        try:
            v = float(value)
        except (TypeError, ValueError):
            continue
        if span is None or not math.isfinite(v) or span[0] <= v <= span[1]:
            continue
        meta = f.metadata
        if (meta["positive"] and v <= 0.0) or (meta["nonnegative"] and v < 0.0) \
                or (meta["maximum"] is not None and v > meta["maximum"]):
            continue            # refused by the record's own validation, with its own line
        unit = f.metadata["unit"]
        slips = {"m": (("mm", 1e-3), ("cm", 1e-2)), "kg": (("t", 1e3),), "kg m2": (("t m2", 1e3),),
                 "N/m": (("N/mm", 1e3),), "rad": (("deg", math.pi / 180.0),)}.get(unit, ())
        hint = next((f": a value in {name}?" for name, factor in slips if span[0] <= v * factor <= span[1]), "")
        what = "a driver's input takes" if component == "driver" else "a car or caravan has"
        lines.append(f"{component}.{name} = {v:g} {unit} is outside what {what} "
                     f"({span[0]:g} to {span[1]:g} {unit}){hint}")
    return lines


def text(description: str) -> Any:
    """A dataclass field holding a string (a file name, a mode); default from the data file."""
    return dataclasses.field(metadata={"unit": "", "description": description, "kind": "text"})


# gravity and the numerical settings both vehicles carry: one file holds their defaults
NUMERICS_FILE = "numerics.toml"


def numerics_fields() -> dict:
    """The fields of NUMERICS_FILE that the car's and the caravan's records carry, as dataclass fields:
    one description for both."""
    from .integrators import integration_fields
    return {
        "gravity": quantity("m/s2", "gravitational acceleration", positive=True),
        "min_slip_speed": quantity("m/s", "speed below which slip is computed against this speed "
                                          "(low-speed guard)", positive=True),
        "brake_smoothing_speed": quantity("rad/s", "wheel spin rate over which the brake torque builds up "
                                                   "(Coulomb regularisation)", positive=True),
        **integration_fields(),
    }


def defaults_from(*file_names: str):
    """Class decorator (inside @dataclass): every field's default is its value in the data files
    (the record's own, then shared ones such as NUMERICS_FILE).

    A field no file gives, a key the record does not have or that two of the files give, or a
    value of the wrong kind is an error at import, naming the file and the key."""
    def apply(cls):
        flat, source = read_data_files(*(data_file(n) for n in file_names))
        path = " and ".join(str(data_file(n)) for n in file_names)
        fields = {k: v for k, v in vars(cls).items() if isinstance(v, dataclasses.Field)}
        missing = sorted(set(fields) - set(flat))
        unknown = sorted(set(flat) - set(fields))
        if missing or unknown:
            raise ParameterError(f"{path}: " + "; ".join(
                part for part in (f"missing value(s) for {', '.join(missing)}" if missing else "",
                                  f"unknown key(s) {', '.join(unknown)}" if unknown else "") if part))
        cls.data_files = tuple(file_names)      # where its defaults are stated (an FMU reads them again)
        for name, f in fields.items():
            value = flat[name]
            path = source[name]
            if f.metadata.get("kind") == "text":
                if not isinstance(value, str):
                    raise ParameterError(f"{path}: '{name}' must be a string, got {value!r}")
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{path}: '{name}' must be a number, got {value!r}")
            else:
                value = float(value)
            f.default = value
        return cls
    return apply


def read_data_files(*paths: Path | str) -> tuple[dict[str, Any], dict[str, Path | str]]:
    """The `name = value` pairs of TOML data files (their tables flattened), merged, and the file
    each came from. A value that two of the files give is refused, naming both: each value is stated
    in one file."""
    values: dict[str, Any] = {}
    source: dict[str, Path | str] = {}
    for path in paths:
        given = _flatten(load_toml(path))
        twice = sorted(set(given) & set(values))
        if twice:
            raise ParameterError(f"{path}: {', '.join(twice)} given in {source[twice[0]]} too "
                                 "(each value in one file)")
        values.update(given)
        source.update(dict.fromkeys(given, path))
    return values, source


def _flatten(raw: dict[str, Any]) -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in raw.items():
        if isinstance(value, dict):
            flat.update(value)
        else:
            flat[key] = value
    return flat


def validate_fields(record: Any) -> None:
    """Check every numeric field for finiteness and its sign rule; raise ParameterError naming it."""
    for f in dataclasses.fields(record):
        value = getattr(record, f.name)
        if not isinstance(value, str):
            check_number(f, value)


def check_number(f: dataclasses.Field, value: Any) -> None:
    """One numeric field's value: a finite number within its sign rule and bound (ParameterError)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"parameter '{f.name}' must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ParameterError(f"parameter '{f.name}' must be finite, got {value!r}")
    unit = f.metadata.get("unit", "")
    unit = "" if unit in ("", "1") else " " + unit      # a dimensionless bound reads "> 0", not "> 0 1"
    if f.metadata.get("positive") and value <= 0.0:
        raise ParameterError(f"parameter '{f.name}' must be > 0{unit}, got {value!r}")
    if f.metadata.get("nonnegative") and value < 0.0:
        raise ParameterError(f"parameter '{f.name}' must be >= 0{unit}, got {value!r}")
    maximum = f.metadata.get("maximum")
    if maximum is not None and value > maximum:
        raise ParameterError(f"parameter '{f.name}' must be <= {maximum}{unit}, got {value!r}")


def load_toml(path: Path | str) -> dict[str, Any]:
    """Read a TOML data file; errors name the file (and the line, where TOML reports one)."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ParameterError(f"parameter file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: malformed TOML: {exc}") from None


def record_from_mapping(cls: type[T], values: dict[str, Any], source: str = "") -> T:
    """Build a parameter record from a flat mapping; unknown names are errors."""
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(names))
    where = f"{source}: " if source else ""
    if unknown:
        raise ParameterError(f"{where}unknown parameter(s) for {cls.__name__}: {', '.join(unknown)}")
    converted = {}
    for key, value in values.items():
        if names[key].metadata.get("kind") == "text":
            converted[key] = str(value)
        else:
            try:
                converted[key] = float(value)
            except (TypeError, ValueError):
                raise ParameterError(f"{where}parameter '{key}' must be a number, got {value!r}") from None
    return cls(**converted)


def record_from_toml(cls: type[T], *paths: Path | str) -> T:
    """Read a record from TOML data files (read_data_files); what none gives keeps its default."""
    values, _ = read_data_files(*paths)
    return record_from_mapping(cls, values, " and ".join(map(str, paths)))


def data_file(name: str) -> Path:
    """Path of a file shipped in vehicle_physics/data."""
    return DATA_DIR / name
