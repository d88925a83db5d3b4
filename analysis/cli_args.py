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
