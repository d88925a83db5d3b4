"""The data's other readings, in every combination: does any defensible reading give the thesis?

    python -m analysis.fidelity readings

Each probe of docs/validation.md tried one item the thesis states two ways, or that its scan leaves
open, on the baseline alone. Effects can add up or cancel, so here every combination of those
readings is scored (linearised combination, analysis.linear), none of them fitted:

- in sample on what the calibration uses and nothing else (analysis.calibration.baseline_residuals:
  the thesis' default row, its 36.3 m/s zero-damping speed, its snaking at 40 m/s);
- the best few by that, and the default, out of sample on every chapter-6 table (analysis.studies).

A reading is an option of the model or of its data that a source in the thesis supports; the first
option of each is the default's (docs: validation.md, car.md, model.md say why it is the default).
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
    item: str                                       # what the thesis states two ways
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
        Reading("where the link acts in roll", tuple(
            (m, {"caravan.hitch_roll_model": m}) for m in ("roll-axis", "coupling-head", "through-ball"))),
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


def ranked(rs: tuple[Reading, ...] | None = None) -> list[tuple[float, Combination]]:
    """Every combination with its in-sample cost, the best first (a model that cannot be built or
    run straight at some speed: cost inf)."""
    rs = rs or readings()
    scored = []
    for c in combinations(rs):
        try:
            cost = in_sample_cost(c.overrides)
        except Exception:        # an unbuildable combination (no trim): not a candidate
            cost = math.inf
        scored.append((cost if math.isfinite(cost) else math.inf, c))
    return sorted(scored, key=lambda sc: sc[0])


def shared_text(group: list[Combination], rs: tuple[Reading, ...]) -> str:
    """The readings every combination of the group has, other than the default's ("every one with
    ..."); or, where they share none, how many have each reading's commonest other option."""
    if not group:
        return "none"
    common = [f"{r.item}: {group[0].labels[k]}" for k, r in enumerate(rs)
              if group[0].labels[k] != r.options[0][0] and all(c.labels[k] == group[0].labels[k] for c in group)]
    if common:
        return "every one with " + "; ".join(common)
    counts = []
    for k, r in enumerate(rs):
        for label, _ in r.options[1:]:
            n = sum(c.labels[k] == label for c in group)
            if n:
                counts.append((n, f"{r.item}: {label}"))
    n, what = max(counts) if counts else (0, "")
    return f"{n} of them with {what}" if counts else "all the default's readings"


def at_40(overrides: Mapping) -> tuple[float, float]:
    """(oscillatory, divergent) largest growth rates [1/s] of the lateral modes at 40 m/s, where the
    thesis' default snakes (analysis.calibration.growth_rates)."""
    from analysis import calibration as cal
    return cal.growth_rates(cal.starting_values(), cal.UNSTABLE_SPEED, dict(overrides))


def snakes_at_40(osc: float, div: float) -> bool:
    """As the thesis' default at 40 m/s: an oscillation grows and nothing diverges without one."""
    return osc > 0.0 and div <= 0.0


def readings_table(top: int = 6) -> str:
    """The best combinations in sample, the best that snake at 40 m/s as the thesis' default does, the
    default; each with its out-of-sample score; then how many combinations do what at 40 m/s."""
    from analysis.fidelity_format import at_40_text, critical_text, damping_text
    from analysis.linear import combination, critical_speed
    from analysis.studies import linear_curve, load_studies, run_studies, score
    rs = readings()
    tables = load_studies()
    order = [(cost, c, at_40(c.overrides) if math.isfinite(cost) else (math.nan, math.nan))
             for cost, c in ranked(rs)]
    snakers = [i for i, (cost, _, g) in enumerate(order) if math.isfinite(cost) and snakes_at_40(*g)]
    diverging = [i for i, (cost, _, g) in enumerate(order) if math.isfinite(cost) and g[1] > 0.0]
    default = next(i for i, (_, c, _) in enumerate(order) if c.differs_from_default(rs) == "default")
    shown = sorted(set(range(min(top, len(order)))) | set(snakers[:2]) | {default})
    lines = [f"| rank of {len(order)} | readings other than the default's | in-sample cost | D 15/20/25/30 m/s | "
             "at 40 m/s | critical speed | chapter-6 entries within ±0.05 | directions right |",
             "|---|---|---|---|---|---|---|---|"]
    for i in shown:
        cost, c, g = order[i]
        s = score(run_studies(linear_curve(tables.speeds), c.overrides, None, tables))
        lines.append(f"| {i + 1} | {c.differs_from_default(rs)} | {cost:.4f} | {damping_text(c.overrides)} | "
                     f"{at_40_text(*g)} | {critical_text(c.overrides)} | {s['within_tolerance']}/{s['entries']} | "
                     f"{s['directions_right']}/{s['directions']} |")
    # what the groups have in common, and where the snaking ones start to snake
    crit = [critical_speed(lambda v, o=order[i][1].overrides: combination(v, o), 5.0, 80.0, 16)["critical_speed"]
            for i in snakers]
    crit = [v for v in crit if v is not None]
    better = list(range(default))    # (ranked: the default's index is how many do better)
    lines.append("")
    lines.append(f"Of the {len(order)} combinations, {len(snakers)} snake at 40 m/s as the thesis' default does"
                 + (f" ({shared_text([order[i][1] for i in snakers], rs)}), their critical speeds between "
                    f"{min(crit):.1f} and {max(crit):.1f} m/s" if crit else "")
                 + f"; {len(diverging)} diverge there without oscillating"
                 + (f" ({shared_text([order[i][1] for i in diverging], rs)})" if diverging else "")
                 + f"; {len(better)} meet the baseline row, its 36.3 m/s and its 40 m/s snaking better than the "
                 f"default ({shared_text([order[i][1] for i in better], rs)}).")
    return "\n".join(lines)
