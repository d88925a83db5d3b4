"""What would make a combination safer: each lever's effect on the least stable lateral mode.

A lever (`analysis/data/levers.toml`) is a quantity an owner or designer can
change: the caravan's mass, ball load, inertias, drawbar, track, suspension,
tyres, the tow car's mass. Each is moved by -step and +step (relative) about
the combination being analysed, and the linearised model (`analysis.linear`)
gives the least stable lateral mode at the lever speed: its damping ratio and
decay rate, and, where the combination has a critical speed, the critical
speed found again near it.

The verdict (which side is safer) and the ranking follow the critical speed
where the combination has one: the mode least stable at the lever speed need
not be the one that goes unstable (a caravan's wider track damps the 100 km/h
mode a little and lowers the speed where another one snakes), and the speed
where it starts to snake is what a change should raise. Where the
combination is stable over the searched range they follow the damping ratio
at the lever speed. A row says when the two measures point different ways.
Local slopes, not a study: a lever's effect over a wide range is
`caravan-cosim study` or `map`.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from scipy.optimize import brentq

from analysis import classic
from analysis import linear as ln
from analysis.studies import load_studies, thesis_side
from vehicle_physics.caravan import caravan_statics
from vehicle_physics.parameters import ParameterError

LEVERS_FILE = Path(__file__).resolve().parent / "data" / "levers.toml"
NO_EFFECT = 1e-3     # a change of the damping ratio below this is no effect, for a step of REFERENCE_STEP
REFERENCE_STEP = 0.1       # (a smaller step moves zeta in proportion: its threshold scales with it)
NO_EFFECT_SPEED = 0.2   # m/s: a change of the critical speed below this is no effect (the search's xtol is 0.05)
TARGET_AT_ZERO = 1.0    # a target quantity (a ball load in N) at or below this: no relative step of it
OTHER_MODE = 0.25       # a side whose least stable mode's frequency differs by more than this share is another mode
CLASSIC_OVERDAMPED = 0.7   # the classic model's least damped mode above this zeta (low speed): no verdict from it


@dataclass(frozen=True)
class Lever:
    name: str
    label: str
    scale: tuple = ()            # parameters moved by one factor
    target: str | None = None    # a CaravanStatics field reached by solving for `solve`
    solve: str | None = None
    thesis: str | None = None    # the thesis study that moves the same quantity (its verdict beside ours)
    practice: str | None = None  # the side towing practice calls safer ("lower"/"higher"), where it is firm
    step_of_practice: bool = False   # a target lever's step: of at least practice's least ball load


@dataclass(frozen=True)
class LeverSettings:
    step: float
    speed: float
    levers: tuple


def load_levers(path: Path = LEVERS_FILE) -> LeverSettings:
    with open(path, "rb") as fh:
        raw = tomllib.load(fh)
    levers = []
    studies = load_studies().studies
    for i, entry in enumerate(raw.get("lever", [])):
        lever = Lever(entry["name"], entry["label"], tuple(entry.get("scale", ())),
                      entry.get("target"), entry.get("solve"), entry.get("thesis"), entry.get("practice"),
                      bool(entry.get("step_of_practice", False)))
        if bool(lever.scale) == bool(lever.target) or bool(lever.target) != bool(lever.solve):
            raise ValueError(f"{path}: lever {i + 1} ({lever.name}): give either 'scale' or 'target' with 'solve'")
        if lever.thesis is not None and lever.thesis not in studies:
            raise ValueError(f"{path}: lever {i + 1} ({lever.name}): no thesis study {lever.thesis!r}")
        if lever.practice not in (None, "lower", "higher"):
            raise ValueError(f"{path}: lever {i + 1} ({lever.name}): practice must be 'lower' or 'higher', "
                             f"got {lever.practice!r}")
        levers.append(lever)
    return LeverSettings(float(raw["step"]), float(raw["speed"]), tuple(levers))


def load_practice(path: Path = LEVERS_FILE) -> dict:
    """Towing practice's loading guidance ([practice] of levers.toml): max_mass_ratio, ball_load_share."""
    with open(path, "rb") as fh:
        practice = tomllib.load(fh)["practice"]
    return {"max_mass_ratio": float(practice["max_mass_ratio"]),
            "ball_load_share": tuple(float(x) for x in practice["ball_load_share"])}


def practice_notes(combination: dict) -> list[str]:
    """Where a combination (analysis.stability.combination_summary) falls outside towing practice."""
    practice = load_practice()
    notes = []
    ratio = combination["caravan_to_car_mass_ratio"]
    if ratio > practice["max_mass_ratio"]:
        notes.append(f"a mass ratio above the {practice['max_mass_ratio']:g} towing practice allows")
    lo, hi = practice["ball_load_share"]
    share = combination["ball_load_share_of_caravan_weight"]
    if 0.0 <= share < lo:
        notes.append(f"a ball load below the {100 * lo:g}-{100 * hi:g} % of the caravan's weight practice asks "
                     f"for: move load forward")
    elif share > hi:      # a heavy nose: more than practice asks, and than many cars' tow balls take
        notes.append(f"a ball load above the {100 * lo:g}-{100 * hi:g} % of the caravan's weight practice asks "
                     f"for: move load back, and check it against the car's permitted nose load")
    return notes


def _value(system, key: str) -> float:
    comp, _, name = key.partition(".")
    record = {"car": system.car.p, "caravan": system.caravan.p, "towball": system.link}.get(comp)
    if record is None or not hasattr(record, name):
        raise ParameterError(f"lever parameter {key!r}: not a parameter of the car, caravan or towball")
    return float(getattr(record, name))


def lever_settings(lever: Lever, factor: float, overrides: Mapping[str, Any]) -> dict[str, float]:
    """The parameter values that move `lever`'s quantity by `factor` about the combination `overrides`."""
    base = ln.combination(20.0, overrides)
    if lever.scale:
        return {k: _value(base, k) * factor for k in lever.scale}
    now = getattr(caravan_statics(base.caravan.p), lever.target)
    if now <= TARGET_AT_ZERO and not lever.step_of_practice:
        # a relative step of nothing is nothing, and of a negative quantity (an uplift) reads backwards
        if lever.target == "nose_load":          # said as the loading rule an owner knows
            raise ParameterError(
                f"the static ball load is {0.0 if abs(now) <= TARGET_AT_ZERO else now:.0f} N"
                + (" (tail-heavy: the caravan lifts the tow ball)"
                                                          if now < -TARGET_AT_ZERO else "")
                + f": move load forward until the ball carries some ({_practice_share_text()} of the caravan's "
                f"weight, as practice asks), then ask again; a relative step of no load is none")
        raise ParameterError(f"lever {lever.name}: {lever.target} is {now:.3g}: a relative step of it is "
                             f"{'no change' if abs(now) <= TARGET_AT_ZERO else 'the wrong way round'}; "
                             f"give a combination where it is above zero")
    wanted = now + (factor - 1.0) * _step_base(lever, base, now, abs(factor - 1.0))
    p0 = _value(base, lever.solve)
    name = lever.solve.partition(".")[2]

    def miss(x: float) -> float:
        return getattr(caravan_statics(base.caravan.p.replace(**{name: x})), lever.target) - wanted
    lo, hi = p0 * 0.5, p0 * 1.5
    if miss(lo) * miss(hi) > 0.0:
        raise ParameterError(f"lever {lever.name}: no {lever.solve} within 0.5-1.5 x {p0:g} gives "
                             f"{lever.target} = {wanted:g}")
    return {lever.solve: brentq(miss, lo, hi, xtol=1e-9)}


def _practice_share_text() -> str:
    lo, hi = load_practice()["ball_load_share"]
    return f"{100 * lo:g}-{100 * hi:g} %"


def _step_base(lever: Lever, base, now: float, step: float) -> float:
    """What a target lever's relative step is taken of: the quantity itself, or, for a lever stepped
    of practice, at least practice's least ball load."""
    if not lever.step_of_practice:
        return now
    statics = caravan_statics(base.caravan.p)
    floor = load_practice()["ball_load_share"][0] * statics.total_mass * base.caravan.p.gravity
    # below practice's least load (none, or an uplift, too) the step is of that least load, the same
    # however little the ball carries, so that two caravans alike get alike levers; its lower side
    # may then lift the ball, which the step note says
    return max(now, floor)


def step_note(lever: Lever, step: float, overrides: Mapping[str, Any]) -> str | None:
    """What a target lever's step is where practice's least ball load sets it (the load is below it)."""
    if not lever.target:
        return None
    base = ln.combination(20.0, overrides)
    now = getattr(caravan_statics(base.caravan.p), lever.target)
    if now <= TARGET_AT_ZERO and not lever.step_of_practice:
        return None
    used = _step_base(lever, base, now, step)
    if now <= TARGET_AT_ZERO:
        return (f"-/+{step * used:.0f} N: {percent(step)} % of practice's least ball load, {used:.0f} N "
                f"({100 * load_practice()['ball_load_share'][0]:g} % of the caravan's weight): the ball carries "
                + ("nothing, so the lower side lifts it" if abs(now) <= TARGET_AT_ZERO else
                   f"{now:.0f} N (tail-heavy: the caravan lifts it), so the lower side lifts it more")
                + "; move load forward first")
    if used <= now:
        return None
    return (f"-/+{step * used:.0f} N: {percent(step)} % of {used:.0f} N, towards practice's least ball load "
            f"({100 * load_practice()['ball_load_share'][0]:g} % of the caravan's weight), the {now:.0f} N on the "
            f"ball being less" + (", so the lower side lifts the ball" if step * used > now else ""))


def _least(v: float, overrides: Mapping[str, Any]) -> ln.Mode:
    return ln.least_stable_mode(ln.modes(ln.linearise(ln.combination(v, overrides))))


def _least_and_classic(v: float, overrides: Mapping[str, Any]) -> tuple[ln.Mode, classic.CarTrailer, float]:
    """The least stable lateral mode at v; the classic rigid-roll car-trailer (analysis.classic) fed
    with the same combination (its axle cornering stiffnesses at this combination's trim loads, so a
    heavier caravan's tyres stiffen in both), and its damping ratio at v."""
    lin = ln.linearise(ln.combination(v, overrides))
    equivalent = ln.classic_equivalent(lin)
    return ln.least_stable_mode(ln.modes(lin)), equivalent, classic.least_damped_ratio(equivalent, v)


def _critical_near(v_c: float, slope: float, overrides: Mapping[str, Any],
                   v_range: tuple[float, float]) -> float | None:
    """The speed near v_c where the least stable mode's real part crosses zero, or None above v_range.

    Secant steps from v_c, the first one along the unchanged combination's slope d(sigma)/dv there
    (a lever moves the crossing smoothly); where they do not settle, a bracket stepped out from v_c."""
    lo_v, hi_v = v_range

    def sigma(v):
        return _least(v, overrides).eigenvalue.real
    v0, s0 = v_c, sigma(v_c)
    v1 = min(max(v_c - s0 / slope, lo_v), hi_v) if slope > 0.0 else v_c + 2.5
    for _ in range(8):
        s1 = sigma(v1)
        if v1 >= hi_v and s1 < 0.0:
            return None
        if v1 <= lo_v and s1 >= 0.0:
            return lo_v
        if s1 == s0:
            break
        v2 = min(max(v1 - s1 * (v1 - v0) / (s1 - s0), lo_v), hi_v)
        if abs(v2 - v1) < 0.05:
            return v2
        v0, s0, v1 = v1, s1, v2
    return _critical_bracketed(v_c, sigma, v_range)


def _critical_bracketed(v_c: float, sigma, v_range: tuple[float, float]) -> float | None:
    lo_v, hi_v = v_range
    step = 2.5
    if sigma(v_c) >= 0.0:                     # unstable at v_c: the crossing lies below
        v_hi, v = v_c, max(v_c - step, lo_v)
        while v_hi > lo_v:
            if sigma(v) < 0.0:
                return brentq(sigma, v, v_hi, xtol=0.05)
            v_hi, v = v, max(v - step, lo_v)
        return lo_v
    v_lo, v = v_c, min(v_c + step, hi_v)
    while v_lo < hi_v:
        if sigma(v) >= 0.0:
            return brentq(sigma, v_lo, v, xtol=0.05)
        v_lo, v = v, min(v + step, hi_v)
    return None


def lever_table(overrides: Mapping[str, Any], critical_speed: float | None = None,
                settings: LeverSettings | None = None, v_range: tuple[float, float] = ln.SEARCH_RANGE) -> dict:
    """The levers of the combination `overrides` (component.parameter values of the physics cores).

    `critical_speed`: the combination's own (from `analysis.stability.eigen_analysis`), or None when it is
    stable over `v_range`; each lever's critical speeds are then searched near it."""
    s = settings or load_levers()
    base, classic_model, classic_base = _least_and_classic(s.speed, overrides)
    slope = (None if critical_speed is None else
             _least(critical_speed + 1.0, overrides).eigenvalue.real - _least(critical_speed, overrides).eigenvalue.real)
    rows = []
    tables = load_studies()
    for lever in s.levers:
        # the thesis' own verdict, from its table for its caravan (a reference for the direction)
        thesis = ({"thesis_safer": thesis_side(tables, lever.thesis, s.speed),
                   "thesis_table": tables.studies[lever.thesis].table} if lever.thesis else
                  {"thesis_safer": None, "thesis_table": None})
        thesis["practice_safer"] = lever.practice
        try:
            thesis["step_note"] = step_note(lever, s.step, overrides)
        except ParameterError:
            thesis["step_note"] = None          # (the row says why the lever cannot move)
        row: dict[str, Any] = {"name": lever.name, "label": lever.label, "parameters": {}, "damping_ratio": [],
                               "frequency_hz": [], "change": [], "real_part": [], "critical_speed": [],
                               "classic_change": [], **thesis}
        in_classic = False
        try:
            for factor in (1.0 - s.step, 1.0 + s.step):
                changed = lever_settings(lever, factor, overrides)
                for k, x in changed.items():
                    row["parameters"].setdefault(k, []).append(x)
                over = {**overrides, **changed}
                md, equivalent, classic_zeta = _least_and_classic(s.speed, over)
                in_classic = in_classic or not _same_car_trailer(equivalent, classic_model)
                change = classic_zeta - classic_base
                row["classic_change"].append(change if math.isfinite(change) and classic_zeta < CLASSIC_OVERDAMPED
                                             else None)
                row["damping_ratio"].append(md.damping_ratio)
                row["frequency_hz"].append(md.frequency_hz)
                row["change"].append(md.damping_ratio - base.damping_ratio)
                row["real_part"].append(md.eigenvalue.real)
                row["critical_speed"].append(None if critical_speed is None else
                                             _critical_near(critical_speed, slope, over, v_range))
        except ParameterError as exc:    # the combination cannot be moved that way (a CoG below its roll axis)
            rows.append({"name": lever.name, "label": lever.label, "gain": None, "safer": "n/a", "note": str(exc),
                         "damping_safer": "n/a", "classic_safer": "n/a", "classic_change": [None, None], **thesis})
            continue
        no_effect = row["no_effect"] = NO_EFFECT * min(1.0, s.step / REFERENCE_STEP)
        by_damping = row["damping_safer"] = _verdict(row["change"], no_effect)
        # the same lever in the classic rigid-roll car-trailer, by its damping ratio at the lever speed
        # (set beside ours by zeta): where the two point different ways, what it lacks (mostly the
        # caravan's roll) decides ours. n/a where its mode is overdamped (low speed) or not oscillatory.
        if not in_classic:
            row["classic_safer"], row["classic_change"] = "not in model", [None, None]
        elif None in row["classic_change"] or not classic_base < CLASSIC_OVERDAMPED:
            row["classic_safer"] = "n/a"
        else:
            row["classic_safer"] = _verdict(row["classic_change"], no_effect)
        if critical_speed is None:
            row["gain"], row["safer"] = max(row["change"]), by_damping
        else:
            # a side with no crossing in the searched range snakes (if at all) beyond it
            gained = [(v_range[1] if c is None else c) - critical_speed for c in row["critical_speed"]]
            row["gain"], row["safer"] = max(gained), _verdict(gained, NO_EFFECT_SPEED)
            row["critical_speed_change"] = gained
            if abs(gained[0] - gained[1]) < NO_EFFECT_SPEED and max(gained) >= NO_EFFECT_SPEED:
                # both sides move the crossing up alike (both beyond the search, say): zeta tells them apart
                row["safer"] = by_damping if by_damping in ("lower", "higher") else "either way"
            row["damping_disagrees"] = (by_damping in ("lower", "higher") and row["safer"] in ("lower", "higher")
                                        and by_damping != row["safer"])
            row["damping_worse_either_way"] = by_damping == "worse either way" and row["safer"] in ("lower", "higher")
        row["against_practice"] = _opposite(row["safer"], row["practice_safer"])
        # which side's least stable mode is another mode than the combination's own (a roll mode, say)
        row["other_mode"] = [abs(f - base.frequency_hz) > OTHER_MODE * base.frequency_hz for f in row["frequency_hz"]]
        rows.append(row)
    # sides beyond the searched range tie on the critical speed: the damping ratio's change on the side
    # recommended ranks those
    rows.sort(key=lambda r: (r["gain"] is None, -(r["gain"] or 0.0), -_recommended_change(r)))
    return {"speed": s.speed, "step": s.step, "damping_ratio": base.damping_ratio,
            "frequency_hz": base.frequency_hz,
            "classic_damping_ratio": classic_base if math.isfinite(classic_base) else None,
            "critical_speed": critical_speed,
            "stable_up_to": None if critical_speed is not None else v_range[1], "searched_up_to": v_range[1],
            "verdict_from": "damping_ratio" if critical_speed is None else "critical_speed",
            "levers": rows}


def _same_car_trailer(a: classic.CarTrailer, b: classic.CarTrailer) -> bool:
    """Whether two classic models are the same: a lever it has no quantity for (a spring rate, a roll
    inertia) leaves every field as it is (to the last bit at the baseline); the tolerance only keeps
    rounding out, far below the smallest step a lever takes."""
    return all(math.isclose(x, y, rel_tol=1e-12) for x, y in zip(dataclasses.astuple(a), dataclasses.astuple(b)))


def _recommended_change(row: dict) -> float:
    """The change of zeta on the side a row calls safer (the larger one where it names none)."""
    change = row.get("change") or [0.0]
    side = {"lower": 0, "higher": 1}.get(row.get("safer"))
    return change[side] if side is not None else max(change)


def _opposite(one: str | None, other: str | None) -> bool:
    """Whether two verdicts name opposite sides (one "lower", the other "higher")."""
    return {one, other} == {"lower", "higher"}


def _verdict(changes: list[float], no_effect: float) -> str:
    """Which side of a lever is safer, from its two changes (-step, +step) of a measure where more is safer."""
    if max(abs(c) for c in changes) < no_effect:
        return "no effect"
    if max(changes) <= -no_effect:       # both sides clearly worse (an optimum); one within the
        return "worse either way"        # threshold of none is the safer side, however little
    if min(changes) >= no_effect and abs(changes[0] - changes[1]) < no_effect:
        return "either way"              # both better, alike: the combination sits at a worst point
    return "lower" if changes[0] > changes[1] else "higher"


def percent(step: float) -> str:
    """A relative step in percent as it was given (0.001 is 0.1 %, not 0 %)."""
    return f"{100 * step:.3g}"


def describe_levers(table: dict) -> list[str]:
    """The levers as the command prints them, the most effective first."""
    pct = percent(table["step"])
    if table["critical_speed"] is not None:
        ranked = "change of zeta and the critical speed, the most critical speed gained first"
    else:
        ranked = "change of zeta, the largest gain first"
    head = (f"levers at {table['speed']:.1f} m/s ({3.6 * table['speed']:.0f} km/h), each quantity -/+{pct} %: "
            f"least stable mode zeta {table['damping_ratio']:.3f}; {ranked}")
    lines = [head]
    if table.get("classic_damping_ratio") is not None:
        lines += [f"  column 'classic': the side the classic rigid-roll car-trailer finds safer by its zeta "
                  f"({table['classic_damping_ratio']:.3f} at {table['speed']:.1f} m/s), beside ours by zeta;",
                  f"    '-' where it has no such quantity, n/a where its mode is overdamped (zeta above "
                  f"{CLASSIC_OVERDAMPED:g}); where the two differ, what it lacks",
                  "    (mostly the caravan's roll) decides ours"]
    lines += ["  column 'thesis': the side the thesis' own table finds safer for its caravan at this speed (its D, "
              "chapter 6);",
              "    '-' where it has no such study; marked where it is the opposite of the verdict shown"]
    # three decimals at the reference step, one more for each tenth of it (a change moves with the step)
    digits = 3 + max(0, math.ceil(math.log10(REFERENCE_STEP / table["step"]) - 1e-9))
    rows = []           # (the lever and its changes, the verdict, the classic model's, remarks)
    for r in table["levers"]:
        if r["gain"] is None:
            rows.append((f"  {r['label']:<48s} n/a: {r['note']}", None, "", ""))
            continue
        lo, hi = r["change"]
        crit = ""
        if table["critical_speed"] is not None:
            cs = [f"none <= {table['searched_up_to']:.0f}" if c is None else f"{c:.1f}" for c in r["critical_speed"]]
            crit = f", critical speed {cs[0]} / {cs[1]} m/s"
        verdict = f"safer {r['safer']}" if r["safer"] in ("lower", "higher", "either way") else r["safer"]
        remarks = ""            # after the classic column, so that its '|' stays in line
        if r.get("damping_disagrees"):
            remarks += f" (zeta at {table['speed']:.1f} m/s points the other way)"
        elif r.get("damping_worse_either_way"):
            remarks += f" (zeta at {table['speed']:.1f} m/s is worse either way)"
        for side, other, f in zip((f"-{pct} %", f"+{pct} %"), r["other_mode"], r["frequency_hz"]):
            if other:
                remarks += f" (at {side} a {f:.2f} Hz mode is the least stable)"
        (classic_col, classic_remark), (thesis_col, thesis_remark) = _classic_note(r), _thesis_note(r)
        remarks = _practice_remark(r) + classic_remark + thesis_remark + remarks
        if r.get("step_note"):
            remarks = f" (step {r['step_note']})" + remarks
        # a change within twice the threshold of no effect: one more digit, so that the verdict's
        # ground shows (+0.0012 is an effect, +0.0007 none, both +0.001 at three), and said to be close
        small = max(abs(lo), abs(hi)) < 2 * r.get("no_effect", 0.0)
        if small and r["safer"] != "no effect" and table["critical_speed"] is None:
            remarks = f" (close to no effect: under {2 * r['no_effect']:.{digits}f} either way)" + remarks
        shown = digits + int(small)
        rows.append((f"  {r['label']:<48s} zeta {lo:+.{shown}f} / {hi:+.{shown}f}{crit}", verdict,
                     (classic_col + thesis_col) if classic_col else thesis_col.lstrip(), remarks))
    width = max((len(left) for left, verdict, *_ in rows if verdict is not None), default=0)
    for left, verdict, note, remarks in rows:      # n/a rows are whole already
        if verdict is None:
            lines.append(left)
        else:
            lines.append(f"{left:<{width}s}  -> {verdict:<17s}{note} {remarks}".rstrip())
    against = [r["label"] for r in table["levers"] if r.get("against_practice")]
    if against:
        lines.append(f"  {len(against)} verdict{'s' if len(against) > 1 else ''} above "
                     f"{'are' if len(against) > 1 else 'is'} against towing practice ({'; '.join(against)}): "
                     "where this model's caravan rolls and yaws together it answers for that caravan, not as a "
                     "loading rule (docs/validation.md, the levers)")
    return lines


def _classic_note(row: dict) -> tuple[str, str]:
    """The classic car-trailer's verdict on a lever (its column) and, where it is the opposite of
    ours by zeta, a remark saying so."""
    theirs = row.get("classic_safer")
    if theirs is None:
        return "", ""
    said = f"safer {theirs}" if theirs in ("lower", "higher") else "-" if theirs == "not in model" else theirs
    opposite = _opposite(row.get("damping_safer"), theirs)
    return f"| classic: {said:<12s}", " (classic: the opposite of ours)" if opposite else ""


def _practice_remark(row: dict) -> str:
    """Where our verdict is the opposite of what towing practice calls safer: said first, since an owner
    acts on it (load low, a light caravan behind a heavy car), with where the model's reason is."""
    if not row.get("against_practice"):
        return ""
    return (f" (AGAINST TOWING PRACTICE, which calls {row['practice_safer']} safer: this verdict follows this "
            f"model's roll-coupled caravan, docs/validation.md; do not act on it)")


def _thesis_note(row: dict) -> tuple[str, str]:
    """The thesis' verdict on a lever, from its own caravan's table (its column), and, where it is the
    opposite of ours, a remark naming the table."""
    theirs = row.get("thesis_safer")
    if not row.get("thesis_table"):
        return f" | thesis: {'-':<15s}", ""
    said = f"safer {theirs}" if theirs in ("lower", "higher") else theirs or "-"
    opposite = _opposite(row.get("safer"), theirs)
    return f" | thesis: {said:<15s}", f" (thesis, table {row['thesis_table']}: the opposite of ours)" if opposite else ""


def plot_levers(path: Path, table: dict, title: str = "") -> None:
    """A tornado chart: each lever's change, -step and +step, of what its verdict follows: the critical
    speed where the combination has one (a side with no crossing is drawn to the searched range's end),
    else the least stable mode's damping ratio at the lever speed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from master.results import save_figure, wrapped_title
    rows = [r for r in table["levers"] if r["gain"] is not None][::-1]      # the most effective on top
    pct = percent(table["step"])
    fig, ax = plt.subplots(figsize=(9, 0.32 * len(rows) + 1.9))
    y = range(len(rows))
    by_speed = table.get("verdict_from") == "critical_speed"
    key = "critical_speed_change" if by_speed else "change"
    ax.barh(y, [r[key][0] for r in rows], color="C0", height=0.4, align="edge", label=f"-{pct} %")
    ax.barh([i - 0.4 for i in y], [r[key][1] for r in rows], color="C3", height=0.4, align="edge",
            label=f"+{pct} %")
    ax.set_yticks(list(y))
    # a verdict against towing practice is marked on the chart too: the picture travels without the console
    ax.set_yticklabels([r["label"] + (" (AGAINST TOWING PRACTICE)" if r.get("against_practice") else "") for r in rows], fontsize=7)
    for tick, r in zip(ax.get_yticklabels(), rows):
        if r.get("against_practice"):
            tick.set_color("C3")
    ax.axvline(0.0, color="k", lw=0.6)
    if by_speed:
        beyond = any(c is None for r in rows for c in r["critical_speed"])
        ax.set_xlabel(f"change of the critical speed from {table['critical_speed']:.1f} m/s [m/s]"
                      + (f"\n(a bar to {table['searched_up_to']:.0f} m/s: no crossing up to there)" if beyond else ""),
                      fontsize=8)
    else:
        ax.set_xlabel(f"change of the least stable mode's damping ratio at {table['speed']:.1f} m/s\n"
                      f"(ζ = {table['damping_ratio']:.3f}) [-]", fontsize=8)
    # over the whole figure: the axes sit right of the levers' names, and a title over them ran off its edge
    fig.suptitle(wrapped_title((title + "\n" if title else "") + "levers: what makes the combination safer (right)",
                               100), fontsize=9)
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
