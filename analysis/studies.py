"""The thesis' sensitivity studies (chapter 6) as data, and the score of a model against them.

`analysis/data/thesis_studies.toml` holds every study: the thesis' value of
the changed quantity, the project parameters that realise it, and the
thesis' damping D at 15/20/25/30 m/s. `score` compares a model's damping
table with the thesis': entries within +-0.05, and the direction of each
change from the default wherever the thesis reports a clear change
(|delta D| >= 0.02).
"""
from __future__ import annotations

import math
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from analysis.damping import zero_damping_speed

STUDIES_FILE = Path(__file__).resolve().parent / "data" / "thesis_studies.toml"
TOLERANCE = 0.05        # an entry "agrees" within this of the thesis' D
CLEAR_CHANGE = 0.02     # a thesis change smaller than this has no direction to match


@dataclass(frozen=True)
class Case:
    value: float
    overrides: dict
    thesis_damping: tuple          # per speed; nan = "unstable"
    thesis_zero_damping_speed: float


@dataclass(frozen=True)
class Study:
    name: str
    table: str
    quantity: str
    how: str
    cases: tuple
    default_value: float = float("nan")    # the quantity's value in the default caravan
    # parameters the quantity's values follow from besides those the cases set (a ball load from the
    # CoG's position also follows from the mass and the axle's): changed, the values would be false
    depends_on: tuple = ()


@dataclass(frozen=True)
class ThesisTables:
    speeds: tuple
    default_damping: tuple
    default_zero_damping_speed: float
    studies: dict = field(default_factory=dict)


def refused_change(study: Study, overrides: Mapping[str, Any], set_name: str,
                   set_values: Mapping[str, Any], origins: Mapping[str, str] | None = None) -> str | None:
    """Why a study cannot run with these changes (--set values, a parameter set's), or None. A case
    sets its parameters over --set, which would vanish, and over a parameter set's, where the default
    row would be labelled with the thesis' value; a change of what the values follow from besides
    (`depends_on`) makes every value false. `origins` says where each change was given (default
    "--set"; a --parameters file's line)."""
    studied = sorted({k for c in study.cases for k in c.overrides})

    def said(key: str) -> str:
        where = (origins or {}).get(key, "--set")
        return f"--set {key}" if where == "--set" else f"{where}: {key}"
    for key in sorted(overrides):
        if key in studied:
            return (f"{said(key)}: the {study.name} study sets it in its cases (its value column would be "
                    f"false); change another parameter, or use map or levers")
    for key in study.depends_on:
        if key in overrides:
            return (f"{said(key)}: the {study.name} study's values ({study.quantity}) are the thesis' "
                    f"caravan's, set through {', '.join(studied)}; with another {key.partition('.')[2]} they "
                    f"would be other values. Use map or levers on this caravan (e.g. caravan-cosim map "
                    f"--x {studied[0]}=START:STOP:COUNT ...)")
    for key in (*studied, *study.depends_on):
        if key in set_values:
            return (f"the parameter set {set_name} changes {key}, which the {study.name} study's values "
                    f"({study.quantity}) follow from: they would be false; use map or levers on it")
    return None


def load_studies(path: Path = STUDIES_FILE) -> ThesisTables:
    with open(path, "rb") as fh:
        raw = tomllib.load(fh)
    studies = {}
    for name, s in raw.items():
        if not isinstance(s, dict):
            continue
        cases = tuple(Case(float(c["value"]), dict(c["set"]), tuple(float(d) for d in c["damping"]),
                           float(c["zero_damping_speed"])) for c in s["cases"])
        studies[name] = Study(name, s["table"], s["quantity"], s["how"], cases, float(s["default_value"]),
                              tuple(s.get("depends_on", ())))
    return ThesisTables(tuple(raw["speeds"]), tuple(raw["default_damping"]),
                        float(raw["default_zero_damping_speed"]), studies)


def thesis_side(tables: ThesisTables, name: str, speed: float) -> str | None:
    """Which side of study `name`'s quantity the thesis' own table finds safer at `speed` (its D
    interpolated linearly between its speeds, "unstable" as a large fall): "lower", "higher", "no
    clear change" (neither neighbouring case moves D by CLEAR_CHANGE), or "unclear" (both move it
    the same way); None outside the table's speeds. For the thesis' caravan about its default."""
    if not min(tables.speeds) <= speed <= max(tables.speeds):
        return None
    study = tables.studies[name]

    def at(damping: Sequence[float]) -> float:
        d = [-1.0 if math.isnan(x) else x for x in damping]
        return float(next(d[i] + (d[i + 1] - d[i]) * (speed - v) / (tables.speeds[i + 1] - v)
                          for i, v in enumerate(tables.speeds[:-1]) if speed <= tables.speeds[i + 1]))
    d0 = at(tables.default_damping)
    below = [c for c in study.cases if c.value < study.default_value]
    above = [c for c in study.cases if c.value > study.default_value]
    d_low = at(max(below, key=lambda c: c.value).thesis_damping) - d0 if below else 0.0
    d_high = at(min(above, key=lambda c: c.value).thesis_damping) - d0 if above else 0.0
    if max(abs(d_low), abs(d_high)) < CLEAR_CHANGE:
        return "no clear change"
    if d_high - d_low >= CLEAR_CHANGE and d_high > -CLEAR_CHANGE and d_low < CLEAR_CHANGE:
        return "higher"
    if d_low - d_high >= CLEAR_CHANGE and d_low > -CLEAR_CHANGE and d_high < CLEAR_CHANGE:
        return "lower"
    return "unclear"


def thesis_case(overrides: Mapping[str, Any], tables: ThesisTables | None = None) -> tuple[Study, Case] | None:
    """The thesis' study case that is exactly this change of Appendix F's caravan (`component.parameter`
    values; yaw inertia 2156, say), or None."""
    tables = tables or load_studies()
    given = {k: float(v) for k, v in overrides.items() if not isinstance(v, str)}
    if not given or len(given) != len(overrides):
        return None
    for study in tables.studies.values():
        for case in study.cases:
            if case.overrides.keys() == given.keys() and all(
                    math.isclose(float(case.overrides[k]), given[k], rel_tol=1e-9) for k in given):
                return study, case
    return None


DampingCurve = Callable[[Mapping[str, float]], Sequence[float | None]]


@dataclass
class StudyRow:
    study: str
    value: float
    speed: float
    damping: float | None
    thesis: float
    default: float | None
    thesis_default: float

    @property
    def within(self) -> bool:
        if self.damping is None:
            return math.isnan(self.thesis)
        if math.isnan(self.thesis):
            return self.damping <= 0.0
        return abs(self.damping - self.thesis) <= TOLERANCE

    @property
    def thesis_change(self) -> float:
        t = -1.0 if math.isnan(self.thesis) else self.thesis   # "unstable": a large fall
        return t - self.thesis_default

    @property
    def has_direction(self) -> bool:
        return abs(self.thesis_change) >= CLEAR_CHANGE

    @property
    def direction_right(self) -> bool | None:
        if not self.has_direction or self.damping is None or self.default is None:
            return None
        ours = self.damping - self.default
        return ours * self.thesis_change > 0.0


def run_studies(curve: DampingCurve, base: Mapping[str, float] | None = None,
                names: Sequence[str] | None = None, tables: ThesisTables | None = None) -> list[StudyRow]:
    """Every case of the named studies (default all) through `curve`, on top of `base` overrides."""
    tables = tables or load_studies()
    base = dict(base or {})
    default = list(curve(base))
    rows = []
    for name in names or list(tables.studies):
        for case in tables.studies[name].cases:
            over = dict(base)
            for key, val in case.overrides.items():
                # a scale on top of a calibrated scale multiplies it
                over[key] = val * base[key] if key.endswith("_scale") and key in base else val
            d = list(curve(over))
            for i, v in enumerate(tables.speeds):
                rows.append(StudyRow(name, case.value, v, d[i], case.thesis_damping[i], default[i],
                                     tables.default_damping[i]))
    return rows


def score(rows: Sequence[StudyRow]) -> dict:
    n = len(rows)
    within = sum(r.within for r in rows)
    directed = [r for r in rows if r.has_direction and r.direction_right is not None]
    right = sum(bool(r.direction_right) for r in directed)
    return {"entries": n, "within_tolerance": within, "fraction_within": within / n if n else float("nan"),
            "directions": len(directed), "directions_right": right,
            "wrong_directions": sorted({f"{r.study} {r.value:g} @ {r.speed:g} m/s" for r in directed
                                        if not r.direction_right})}


def fit_zero_damping_speed(speeds, damping) -> float | None:
    pts = [(v, d) for v, d in zip(speeds, damping) if d is not None and d > 0.0]
    if len(pts) < 2:
        return None
    try:
        return zero_damping_speed([p[0] for p in pts], [p[1] for p in pts])
    except ValueError:
        return None


def linear_curve(speeds: Sequence[float]) -> DampingCurve:
    """The thesis' D of the linearised combination (analysis.linear), per speed; None if unmeasurable."""
    from analysis.linear import combination, damping_row
    return lambda overrides: damping_row(lambda v: combination(v, overrides), speeds)


def score_table(rows: Sequence[StudyRow]) -> str:
    """Markdown: one line per case, ours / thesis per speed, and the score line."""
    speeds = sorted({r.speed for r in rows})
    head = "| study | value | " + " | ".join(f"{v:g} m/s" for v in speeds) + " |"
    lines = [head, "|---|---|" + "---|" * len(speeds)]
    cases: dict = {}
    for r in rows:
        cases.setdefault((r.study, r.value), {})[r.speed] = r

    def cell(r):
        ours = "-" if r.damping is None else f"{r.damping:.2f}"
        thesis = "unstable" if math.isnan(r.thesis) else f"{r.thesis:.2f}"
        mark = "" if r.within else " ✗"
        if r.direction_right is False:
            mark += " (dir)"
        return f"{ours} / {thesis}{mark}"
    for (study, value), by_speed in cases.items():
        lines.append(f"| {study} | {value:g} | " + " | ".join(cell(by_speed[v]) for v in speeds) + " |")
    s = score(rows)
    lines.append("")
    lines.append(f"Score: {s['within_tolerance']}/{s['entries']} entries within ±{TOLERANCE} of the thesis "
                 f"({100 * s['fraction_within']:.0f} %), {s['directions_right']}/{s['directions']} directions right.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="python -m analysis.studies",
                                 description="Score the model against the thesis' chapter-6 tables "
                                             "(linearised combination, thesis' D of the impulse response).")
    ap.add_argument("--study", action="append", help="study name (default: all)")
    ap.add_argument("--set", action="append", default=[], metavar="COMPONENT.PARAMETER=VALUE",
                    help="a change to every case, the default included")
    args = ap.parse_args(argv)
    tables = load_studies()
    unknown = [n for n in (args.study or []) if n not in tables.studies]
    if unknown:
        print(f"studies: error: unknown study {unknown[0]!r} "
              f"(choose from {', '.join(tables.studies)})", file=sys.stderr)
        return 2
    from analysis.cli_args import parse_sets
    try:
        base = parse_sets(args.set)
    except ValueError as exc:
        print(f"studies: error: {exc}", file=sys.stderr)
        return 2
    from vehicle_physics.parameters import ParameterError
    try:
        rows = run_studies(linear_curve(tables.speeds), base, args.study, tables)
    except ParameterError as exc:
        print(f"studies: error: {exc}", file=sys.stderr)
        return 2
    print(score_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
