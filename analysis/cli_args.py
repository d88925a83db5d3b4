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
    ValueError naming the first item that is not of that form."""
    out: dict[str, object] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        component, _, name = key.strip().partition(".")
        if not sep or not component or not name or not value:
            raise ValueError(f"--set {item!r}: expected component.parameter=value")
        try:
            out[key.strip()] = SetNumber(value)
        except ValueError:
            out[key.strip()] = value
    return out


def atypical_settings(settings: dict[str, object]) -> list[str]:
    """Lines for the `component.parameter` values (of the car, caravan and link) outside the range
    their record declares typical of a car or caravan (`vehicle_physics.parameters.atypical`)."""
    from vehicle_physics.car import CarParameters
    from vehicle_physics.caravan import CaravanParameters
    from vehicle_physics.parameters import atypical
    from vehicle_physics.towball import TowballParameters
    records = {"car": CarParameters, "caravan": CaravanParameters, "towball": TowballParameters}
    lines = []
    for component, record in records.items():
        mine = {k.partition(".")[2]: v for k, v in settings.items() if k.partition(".")[0] == component}
        lines += atypical(component, record, mine)
    return lines


def read_parameter_file(path) -> dict[str, object]:
    """A combination described in a TOML file: `[caravan]` (`[car]`, `[towball]`) tables of
    `parameter = value`, or quoted `"caravan.parameter" = value` keys, as {component.parameter: value}.
    ParameterError naming the file and line of what is not a parameter of the car, caravan or link."""
    import dataclasses
    import difflib
    import re
    import tomllib
    from pathlib import Path
    from vehicle_physics.car import CarParameters
    from vehicle_physics.caravan import CaravanParameters
    from vehicle_physics.parameters import ParameterError
    from vehicle_physics.towball import TowballParameters
    path = Path(path)
    try:
        text = path.read_text()
        raw = tomllib.loads(text)
    except OSError as exc:
        raise ParameterError(f"--parameters {path}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"--parameters {path}: {exc}") from None
    lines = text.splitlines()

    def line_of(component: str, name: str) -> str:
        quoted = re.compile(rf'^\s*["\']{re.escape(component)}\.{re.escape(name)}["\']\s*=')
        table, header = None, re.compile(r"^\s*\[\s*([^\]]+?)\s*\]")
        for i, line in enumerate(lines, 1):
            m = header.match(line)
            if m:
                table = m.group(1).strip("\"'")
            elif quoted.match(line) or (table == component and re.match(rf"^\s*{re.escape(name)}\s*=", line)):
                return f" line {i}"
        return ""
    records = {"car": CarParameters, "caravan": CaravanParameters, "towball": TowballParameters}
    out: dict[str, object] = {}
    for key, value in raw.items():
        items = [(f"{key}.{k}" if isinstance(value, dict) else key, v)
                 for k, v in (value.items() if isinstance(value, dict) else [(None, value)])]
        for full, v in items:
            component, _, name = full.partition(".")
            where = f"{path}{line_of(component, name)}"
            if component not in records or not name:
                raise ParameterError(f"{where}: {full!r} is not component.parameter with component one of "
                                     f"{', '.join(records)}")
            known = [f.name for f in dataclasses.fields(records[component])]
            if name not in known:
                near = difflib.get_close_matches(name, known, 1)
                raise ParameterError(f"{where}: component '{component}' has no parameter '{name}'"
                                     + (f" (did you mean '{near[0]}'?)" if near else ""))
            if isinstance(v, bool) or not isinstance(v, (int, float, str)):
                raise ParameterError(f"{where}: {full} must be a number or a text, got {v!r}")
            out[full] = float(v) if isinstance(v, int) else v
    return out
