"""The model's and the data's other readings, in every combination: does any give the thesis?

    python -m analysis.fidelity readings

Each probe of docs/validation.md tried one item on the baseline alone: an item the thesis states two
ways (Appendix E against F, the ball lever its load shifts imply), one its scan leaves open (two signs
of the car's data), or one of the model's own choices where the thesis prints one form that this
project departs from (the caravan's equations, where the link acts in roll: docs/model.md). Effects
can add up or cancel, so here every combination of those readings is scored (linearised combination,
analysis.linear), none of them fitted:

- in sample on what the calibration uses and nothing else (analysis.calibration.baseline_residuals:
  the thesis' default row, its 36.3 m/s zero-damping speed, its snaking at 40 m/s);
- the best few by that, and the default, out of sample on every chapter-6 table (analysis.studies).

A reading is an option of the model or of its data that a source supports; the first option of each
is the default's (docs: validation.md, car.md, model.md say why it is the default).
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from vehicle_physics import car as cr
from vehicle_physics import caravan as cv

# Appendix E (the road-rig bounce test of the caravan's suspension, eq. e11): the fitted damping
# ratio and natural frequency.
APPENDIX_E_BOUNCE_ZETA = 0.15
APPENDIX_E_BOUNCE_HZ = 5.1


@dataclass(frozen=True)
class RigSuspension:
    """Appendix E's bounce fit (eq. e1: M z'' = -2k z - 2c z', both sides in parallel) on a mass."""
    spring_rate: float      # N/m per side
    damping_rate: float     # N s/m per side

    @classmethod
    def on(cls, mass: float) -> "RigSuspension":
        w_n = 2.0 * math.pi * APPENDIX_E_BOUNCE_HZ
        return cls(mass * w_n * w_n / 2.0, APPENDIX_E_BOUNCE_ZETA * w_n * mass)

    @staticmethod
    def mass_of_damper(damping_rate: float) -> float:
        """The bouncing mass for which Appendix E's zeta and f_n give this damper rate."""
        return damping_rate / (APPENDIX_E_BOUNCE_ZETA * 2.0 * math.pi * APPENDIX_E_BOUNCE_HZ)


@dataclass(frozen=True)
class Reading:
    item: str                                       # what has more than one reading
    options: tuple[tuple[str, Mapping], ...]        # (label, overrides); the first is the default's


def ball_behind_rear_axle(car: cr.CarParameters) -> float:
    """car.cog_to_hitch with the ball 2.31 m behind the rear axle: the lever that gives the thesis'
    quoted axle-load shifts (+14.5 % / -6.1 %, §6.4) against table 4.2's loads (docs/validation.md)."""
    return (car.wheelbase - car.front_axle_to_cog) + car.cog_to_hitch


def readings() -> tuple[Reading, ...]:
    car, van = cr.CarParameters.baseline(), cv.CaravanParameters.baseline()
    rig = RigSuspension.on(van.sprung_mass)
    return (
        Reading("caravan equations", (("consistent", {"caravan.formulation": "consistent"}),
                                      ("printed (eq. 2.3-2.8)", {"caravan.formulation": "thesis"}))),
        Reading("where the link acts in roll",
                tuple((m, {"caravan.hitch_roll_model": m}) for m in cv.HITCH_ROLL_MODELS)),
        Reading("caravan suspension", (
            ("Appendix F", {}),
            (f"Appendix E's rig ({rig.spring_rate / 1e3:.0f} kN/m, {rig.damping_rate:.0f} N s/m)",
             {"caravan.spring_rate": rig.spring_rate, "caravan.damping_rate": rig.damping_rate}))),
        Reading("caravan roll axis", (
            (f"{van.roll_axis_height:g} m (h1 = {van.cog_height - van.roll_axis_height:.2f} m)", {}),
            (f"at the ground (h1 = {van.cog_height:.2f} m)", {"caravan.roll_axis_height": 0.0}))),
        Reading("tow-ball position", (
            (f"{car.cog_to_hitch:g} m behind the car's CoG", {}),
            (f"{car.cog_to_hitch:g} m behind its rear axle", {"car.cog_to_hitch": ball_behind_rear_axle(car)}))),
        Reading("car rear camber gradient", (
            ("semi-trailing arm's sign", {}),
            ("as printed", {"car.camber_rear_1": -car.camber_rear_1}))),
        Reading("car compliance steer", (
            ("steer per side force", {}),
            ("toe-in per outward force", {"car.steer_per_side_force_front": -car.steer_per_side_force_front,
                                          "car.steer_per_side_force_rear": -car.steer_per_side_force_rear}))),
    )


@dataclass(frozen=True)
class Combination:
    labels: tuple[str, ...]      # one option label per reading
    overrides: dict

    def differs_from_default(self, rs: tuple[Reading, ...]) -> str:
        changed = [f"{r.item}: {label}" for r, label in zip(rs, self.labels) if label != r.options[0][0]]
        return "; ".join(changed) or "default"


def combinations(rs: tuple[Reading, ...]) -> list[Combination]:
    out = []
    for choice in itertools.product(*(r.options for r in rs)):
        over: dict = {}
        for _, o in choice:
            over.update(o)
        out.append(Combination(tuple(label for label, _ in choice), over))
    return out


def in_sample_cost(overrides: Mapping) -> float:
    """Sum of squared residuals of analysis.calibration's baseline fit (no parameter free)."""
    from analysis import calibration as cal
    from analysis.studies import load_studies
    tables = load_studies()
    res = cal.baseline_residuals([], [], cal.starting_values(), list(tables.speeds),
                                 np.asarray(tables.default_damping), tables.default_zero_damping_speed,
                                 dict(overrides), "oscillatory")
    return float(np.sum(np.square(res)))


def ranked(rs: tuple[Reading, ...] | None = None) -> list[Scored]:
    """Every combination with its in-sample cost and its growth rates at 40 m/s, the best first (a
    combination the models refuse, a parameter out of range or no trim at some speed: cost inf)."""
    from vehicle_physics.equilibrium import EquilibriumError
    from vehicle_physics.parameters import ParameterError
    rs = rs or readings()
    scored = []
    for c in combinations(rs):
        try:
            cost, (osc, div) = in_sample_cost(c.overrides), at_40(c.overrides)
        except (EquilibriumError, ParameterError):
            cost, osc, div = math.inf, math.nan, math.nan
        scored.append(Scored(cost if math.isfinite(cost) else math.inf, c, osc, div))
    return sorted(scored, key=lambda sc: sc.cost)


@dataclass(frozen=True)
class Scored:
    cost: float                  # in-sample, inf where the combination cannot be built
    combination: Combination
    osc: float                   # largest growth rates at 40 m/s [1/s]: oscillatory lateral modes,
    div: float                   # and non-oscillatory ones (a divergence)

    @property
    def unstable_at_40(self) -> bool:
        return self.osc > 0.0 or self.div > 0.0


# what a combination does at 40 m/s, the groups of the table's summary (disjoint)
AT_40_GROUPS = (
    ("snake, nothing diverging, as the thesis' default does", lambda sc: snakes_at_40(sc.osc, sc.div)),
    ("snake and diverge", lambda sc: sc.osc > 0.0 and sc.div > 0.0),
    ("diverge with no swing growing", lambda sc: sc.div > 0.0 and not sc.osc > 0.0),
)


def shared_text(group: list[Combination], rs: tuple[Reading, ...]) -> str:
    """The readings every combination of the group has, other than the default's ("every one with
    ..."); where they share none, the other option (or the options, tied) most of them have."""
    if not group:
        return "none"
    common = [f"{r.item}: {group[0].labels[k]}" for k, r in enumerate(rs)
              if group[0].labels[k] != r.options[0][0] and all(c.labels[k] == group[0].labels[k] for c in group)]
    if common:
        return "every one with " + "; ".join(common)
    counts = [(sum(c.labels[k] == label for c in group), f"{r.item}: {label}")
              for k, r in enumerate(rs) for label, _ in r.options[1:]]
    most = max((n for n, _ in counts), default=0)
    if most == 0:
        return "all the default's readings"
    tied = [what for n, what in counts if n == most]
    return f"{most} of them with {tied[0]}" if len(tied) == 1 else f"{most} of them each with {' / '.join(tied)}"


def at_40(overrides: Mapping) -> tuple[float, float]:
    """(oscillatory, divergent) largest growth rates [1/s] of the lateral modes at 40 m/s, where the
    thesis' default snakes (analysis.calibration.growth_rates)."""
    from analysis import calibration as cal
    return cal.growth_rates(cal.starting_values(), cal.UNSTABLE_SPEED, dict(overrides))


def snakes_at_40(osc: float, div: float) -> bool:
    """As the thesis' default at 40 m/s: an oscillation grows and nothing diverges without one."""
    return osc > 0.0 and div <= 0.0


def summary(order: list[Scored], rs: tuple[Reading, ...], first_instability) -> str:
    """What the ranked combinations do at 40 m/s, group by group (AT_40_GROUPS), with what each group
    shares and the range of its first instability (`first_instability(combination)`: m/s or None);
    and how many have a lower in-sample cost than the default."""
    parts = []
    for label, member in AT_40_GROUPS:
        group = [sc.combination for sc in order if math.isfinite(sc.cost) and member(sc)]
        if not group:
            continue
        speeds = [v for v in (first_instability(c) for c in group) if v is not None]
        lo, hi = (f"{min(speeds):.1f}", f"{max(speeds):.1f}") if speeds else (None, None)
        where = "" if lo is None else (f", the first instability at {lo} m/s" if lo == hi else
                                       f", the first instability from {lo} to {hi} m/s")
        parts.append(f"{len(group)} {label} ({shared_text(group, rs)}){where}")
    stable = sum(1 for sc in order if math.isfinite(sc.cost) and not sc.unstable_at_40)
    refused = sum(1 for sc in order if not math.isfinite(sc.cost))
    default = next(i for i, sc in enumerate(order) if sc.combination.differs_from_default(rs) == "default")
    better = [sc.combination for sc in order[:default] if sc.cost < order[default].cost]
    return (f"Of the {len(order)} combinations, at 40 m/s " + "; ".join(parts)
            + f"; {stable} are stable there" + (f"; {refused} cannot be built" if refused else "")
            + f". {len(better)} {'has' if len(better) == 1 else 'have'} a lower in-sample cost than the default "
            f"({shared_text(better, rs)}).")


def readings_table(top: int = 6) -> str:
    """The best combinations in sample, the best two that snake at 40 m/s as the thesis' default does,
    the default; each with its out-of-sample score; the parameter set `thesis-program` for comparison;
    then what the combinations do at 40 m/s (summary)."""
    from analysis.fidelity_format import at_40_text, critical_result, critical_text, damping_text
    from analysis.studies import linear_curve, load_studies, run_studies, score
    from master.ssp_sets import parameter_sets
    rs = readings()
    tables = load_studies()
    order = ranked(rs)
    snakers = [i for i, sc in enumerate(order) if math.isfinite(sc.cost) and snakes_at_40(sc.osc, sc.div)]
    default = next(i for i, sc in enumerate(order) if sc.combination.differs_from_default(rs) == "default")
    lines = [f"| rank of {len(order)} | readings other than the default's | in-sample cost | D 15/20/25/30 m/s | "
             "at 40 m/s | critical speed | chapter-6 entries within ±0.05 | directions right |",
             "|---|---|---|---|---|---|---|---|"]

    def row(rank: str, label: str, cost: float, over: Mapping, osc: float, div: float) -> str:
        s = score(run_studies(linear_curve(tables.speeds), dict(over), None, tables))
        return (f"| {rank} | {label} | {cost:.4f} | {damping_text(over)} | {at_40_text(osc, div)} | "
                f"{critical_text(over)} | {s['within_tolerance']}/{s['entries']} | "
                f"{s['directions_right']}/{s['directions']} |")
    for i in sorted(set(range(min(top, len(order)))) | set(snakers[:2]) | {default}):
        sc = order[i]
        lines.append(row(str(i + 1), sc.combination.differs_from_default(rs), sc.cost, sc.combination.overrides,
                         sc.osc, sc.div))
    # for comparison, not a reading: the inference about the thesis' program (docs/validation.md)
    program = dict(parameter_sets()["thesis-program"])
    lines.append(row("–", "not a reading: the parameter set `thesis-program`", in_sample_cost(program), program,
                     *at_40(program)))
    lines.append("")
    lines.append(summary(order, rs, lambda c: critical_result(c.overrides)["critical_speed"]))
    return "\n".join(lines)
