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
