"""Command-line settings shared by the project's commands (`caravan-cosim`, `python -m analysis.*`)."""
from __future__ import annotations

# How a study is computed: time-domain runs of the FMUs, or the linearised monolithic model. Here,
# not in analysis.study_run, so that the command line can offer them without importing the studies.
STUDY_METHODS = ("time", "eigen")


class SetNumber(float):
    """A --set value that reads as a number, keeping the text it was given (for a text parameter)."""

    def __new__(cls, text):
        number = super().__new__(cls, text)
        number.text = str(text)
        return number


def parse_sets(items) -> dict[str, object]:
    """`component.parameter=value` strings as {key: float, or the text if it is not a number};
    ValueError naming the first item that is not of that form, or a parameter set twice (the last
    would win unseen, as a name twice in a --parameters file is refused too)."""
    out: dict[str, object] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        component, _, name = key.strip().partition(".")
        if not sep or not component or not name or not value:
            raise ValueError(f"--set {item!r}: expected component.parameter=value")
        if key.strip() in out:      # the first value as it was given (a SetNumber keeps its text)
            first = getattr(out[key.strip()], "text", out[key.strip()])
            raise ValueError(f"--set {key.strip()} is given twice ({first} and {value}); give it once")
        try:
            out[key.strip()] = SetNumber(value)
        except ValueError:
            out[key.strip()] = value
    return out


def changes_text(changes: dict[str, object]) -> str:
    """", k=v" for each change, as titles and headings show them (a number as %g)."""
    return "".join(f", {k}={getattr(v, 'text', None) or format(v, 'g')}" if isinstance(v, (int, float))
                   else f", {k}={v}" for k, v in changes.items())


def fmu_only_units(component: str) -> dict[str, str]:
    """The parameters a unit's FMU has beyond its physics record, with their units (read only to say
    so in a message: an error, a unit slip). Here, not in analysis.linear, so that `run` reads them
    without importing the linear analysis; from fmus.fmu_settings, which the slave scripts declare
    theirs from, so that neither pythonfmu nor the physics is imported for them."""
    from fmus.fmu_settings import FMU_SETTINGS
    return {name: unit for name, _, unit, _ in FMU_SETTINGS.get(component, ())}


def atypical_settings(settings: dict[str, object]) -> list[str]:
    """Lines for the `component.parameter` values outside the range their record declares typical of
    a car, caravan or driver (`vehicle_physics.parameters.atypical`), and for an FMU's own angle setting
    (a roll-over limit, say) of more than a turn: degrees typed where radians belong."""
    import math
    from vehicle_physics.parameters import atypical
    from vehicle_physics.records import RECORDS
    lines = []
    for component, record in RECORDS.items():
        mine = {k.partition(".")[2]: v for k, v in settings.items() if k.partition(".")[0] == component}
        lines += atypical(component, record, mine)
        units = fmu_only_units(component) if mine else {}
        for name, value in mine.items():
            if units.get(name) != "rad" or isinstance(value, bool) or not isinstance(value, (int, float)):
                continue
            if math.isfinite(value) and abs(value) > 2.0 * math.pi:
                lines.append(f"{component}.{name} = {value:g} rad is more than a turn: a value in deg? "
                             f"({value:g} deg = {math.radians(value):.4g} rad)")
    return lines + _unusual_geometry(settings)


def _unusual_geometry(settings: dict[str, object]) -> list[str]:
    """Lines for a geometry each value of which is typical but which together no car or caravan has: a
    tow ball ahead of the car's rear axle (a gooseneck's place, not a tow bar's), caravan springs
    outboard of its wheels. The records' own checks refuse what the model cannot take at all."""
    from vehicle_physics.car import CarParameters, derive_car
    from vehicle_physics.caravan import CaravanParameters
    from vehicle_physics.parameters import ParameterError, record_from_mapping
    lines = []
    mine = {c: {k.partition(".")[2]: v for k, v in settings.items() if k.partition(".")[0] == c} for c in ("car", "caravan")}
    try:
        if {"cog_to_hitch", "wheelbase", "front_axle_to_cog"} & set(mine["car"]):
            car = record_from_mapping(CarParameters, mine["car"], "car")
            behind = derive_car(car).cog_to_rear_axle
            if car.cog_to_hitch <= behind:
                lines.append(f"car.cog_to_hitch = {car.cog_to_hitch:g} m puts the tow ball ahead of the car's rear "
                             f"axle ({behind:g} m behind its CoG): a tow bar's ball sits behind the rear bumper")
        if {"suspension_track", "tyre_track"} & set(mine["caravan"]):
            caravan = record_from_mapping(CaravanParameters, mine["caravan"], "caravan")
            if caravan.suspension_track > caravan.tyre_track:
                lines.append(f"caravan.suspension_track = {caravan.suspension_track:g} m is wider than its tyre track "
                             f"({caravan.tyre_track:g} m): springs outboard of the wheels")
    except (ParameterError, TypeError, ValueError):
        pass                    # a value the records refuse: said by their own check, with its line
    return lines


def text_as_meant(full: str, value: object, base, origin: str) -> object:
    """A value of a record's text parameter (`component.parameter`, given at `origin`: a file's line,
    or --set) as the user meant it: a --set number kept as typed (12, not 12.0); a relative file name
    (a `*_file` parameter) found beside the file that gives it, or in the working folder for --set
    (`base`), made absolute, since the models look for a relative one in their data folder, where a
    user keeps no file. ParameterError where it is in neither place. Anything else as it is."""
    import dataclasses
    from pathlib import Path
    from vehicle_physics.parameters import ParameterError, data_file
    from vehicle_physics.records import RECORDS
    component, _, name = full.partition(".")
    fields = {f.name: f for f in dataclasses.fields(RECORDS[component])} if component in RECORDS else {}
    if name not in fields or fields[name].metadata.get("kind") != "text":
        return value
    value = getattr(value, "text", value)
    if not (isinstance(value, str) and name.endswith("_file") and value.strip()):
        return value
    try:
        given = Path(value).expanduser()
    except RuntimeError:                    # ('~someone' who is no user here)
        given = Path(value)
    if given.is_absolute():
        if not given.is_file():
            raise ParameterError(f"{origin}: {full} = {value!r}: no such file")
        return str(given)
    beside = Path(base) / given
    if beside.is_file():
        return str(beside.resolve())
    if data_file(value).is_file():          # one of the project's own (the stand-in tyres)
        return value
    raise ParameterError(f"{origin}: {full} = {value!r}: no such file in {Path(base).resolve()} nor among "
                         f"the built-in data ({data_file('')})")


def read_parameter_file(path, fmu_settings: bool = False) -> tuple[dict[str, object], dict[str, str]]:
    """A combination described in a TOML file: `[caravan]` (`[car]`, `[towball]`, `[driver]`) tables
    of `parameter = value`, or `"caravan.parameter" = value` keys before any table, as
    ({component.parameter: value}, {component.parameter: "FILE line N"}). ParameterError naming the
    file and line of a name that is not a parameter, a value of the wrong kind or sign, a name
    given twice. `fmu_settings`: an FMU's own settings (its start, limits, numerics) are taken too,
    as `run` takes them (the FMU checks their values)."""
    import dataclasses
    import tomllib
    from pathlib import Path
    from analysis.linear import fmu_only_parameters, parameter_name_problem
    from vehicle_physics.parameters import ParameterError, check_number
    from vehicle_physics.records import RECORDS
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")          # (a byte-order mark, as Notepad writes)
        raw = tomllib.loads(text)
    except OSError as exc:
        raise ParameterError(f"--parameters {path}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"--parameters {path}: {exc}") from None
    all_lines = _key_lines(text)
    lines = {k: f" line {v[0]}" for k, v in all_lines.items()}
    values: dict[str, object] = {}
    where: dict[str, str] = {}
    for key, value in raw.items():
        if isinstance(value, dict):
            items = []
            for name, v in value.items():
                full = f"{key}.{name}"
                if isinstance(v, dict):
                    raise ParameterError(f"{path}{lines.get(full, '')}: [{full}]: a table is one component, "
                                         f"[{key}], holding its parameters (tables nest one level only)")
                if "." in name:
                    raise ParameterError(f"{path}{lines.get(full, '')}: {name!r} inside [{key}]: write the "
                                         f"parameter's own name there (the dotted form belongs before any table)")
                items.append((full, v))
        else:
            items = [(key, value)]
        for full, v in items:
            at = f"{path}{lines.get(full, '')}"
            if full in values:
                at_both = " and ".join(str(n) for n in all_lines.get(full, []))
                raise ParameterError(f"{path}" + (f" lines {at_both}" if at_both else "")
                                     + f": {full} is given twice in the file")
            component, _, name = full.partition(".")
            if fmu_settings and component in RECORDS and name in fmu_only_parameters(component):
                values[full], where[full] = v, at
                continue
            problem = parameter_name_problem(full)
            if problem:
                raise ParameterError(f"{at}: {full}: {problem}")
            field = {f.name: f for f in dataclasses.fields(RECORDS[component])}[name]
            if field.metadata.get("kind") == "number":
                try:
                    v = float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                    check_number(field, v)          # the record's own rule for the value
                except OverflowError:
                    raise ParameterError(f"{at}: parameter '{name}' must be finite, got a number of "
                                         f"{len(str(v))} digits") from None
                except ParameterError as exc:
                    raise ParameterError(f"{at}: {exc}{_quoted_number_hint(v)}") from None
            elif not isinstance(v, str):
                raise ParameterError(f"{at}: parameter '{name}' must be a text, got {v!r}")
            else:
                v = text_as_meant(full, v, path.parent, at)
            values[full] = v
            where[full] = at
    if not values:
        raise ParameterError(f"--parameters {path}: the file sets no parameter (a [caravan] table of "
                             f"name = value lines, say)")
    return values, where


def _quoted_number_hint(value: object) -> str:
    """What to do about a number written in quotes in a TOML file (a text to TOML)."""
    if isinstance(value, str):
        try:
            float(value)
            return " (a number in quotes is a text: write it without them)"
        except ValueError:
            pass
    return ""


def _key_lines(text: str) -> dict[str, list[int]]:
    """The lines on which a TOML text gives each component.parameter: under a [component] header, as
    a dotted or quoted key before any table, or inside an inline table."""
    import re
    found: dict[str, list[int]] = {}
    bare = r"[A-Za-z0-9_-]+"
    name = rf"(?:{bare}|\"[^\"]*\"|'[^']*')"
    table = None
    in_string = None
    for i, line in enumerate(text.splitlines(), 1):
        if in_string:                        # inside a multi-line string: no keys here
            if in_string in line:
                in_string = None
            continue
        stripped = line.split("#", 1)[0].strip() if '"' not in line and "'" not in line else line.strip()
        m = re.match(rf"^\[\s*({name})\s*\]", stripped)
        if m:
            table = m.group(1).strip("\"'")
            continue
        m = re.match(rf"^({name}(?:\s*\.\s*{name})*)\s*=\s*(.*)$", stripped)
        if not m:
            continue
        parts = [x.strip().strip("\"'") for x in re.findall(name, m.group(1))]
        key = ".".join(([table] if table else []) + parts)
        rest = m.group(2)
        for quote in ('"""', "'''"):
            if rest.startswith(quote) and rest.count(quote) == 1:
                in_string = quote
        if rest.startswith("{"):             # an inline table: component = { name = value, ... }
            for inner in re.findall(rf"({name})\s*=", rest):
                found.setdefault(f"{key}.{inner.strip(chr(34) + chr(39))}", []).append(i)
        found.setdefault(key, []).append(i)
    return found
