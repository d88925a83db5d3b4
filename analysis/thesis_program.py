"""The thesis' printed equations: why they lose stability, and what its tables imply it computed.

    python -m analysis.fidelity thesis-inertia     # the printed yaw term as a yaw inertia growing with u^2
    python -m analysis.fidelity thesis-program     # its equations on a caravan stiffer in roll or lower in CoG

docs/validation.md, sections "The thesis' own formulation" and "What the thesis' program
computed"; the parameter set `thesis-program` (ssp/parameter_sets.toml) holds the fitted h1.
"""
from __future__ import annotations

import math

from analysis.fidelity_format import critical_text, damping_text, mode_text
from analysis.linear import combination, critical_speed, least_stable_mode, linearise, modes
from analysis.studies import load_studies
from vehicle_physics import caravan as cv


def net_roll_stiffness(p: cv.CaravanParameters) -> float:
    """Quasi-static roll stiffness of the caravan about its roll axis [N m/rad]: the springs (times
    roll_stiffness_factor) in series with the tyres, both at the suspension track, where the model's
    wheel stations are (as the thesis' eq. 2.10 puts them: the tyre track enters only the yaw terms
    and the contact velocities), less gravity's M_s g h1."""
    springs = 2.0 * p.spring_rate * p.roll_stiffness_factor * (0.5 * p.suspension_track) ** 2
    tyres = 2.0 * p.tyre_vertical_stiffness * (0.5 * p.suspension_track) ** 2
    return springs * tyres / (springs + tyres) - p.sprung_mass * p.gravity * cv.caravan_statics(p).h1


def roll_yaw_coupling(p: cv.CaravanParameters) -> float:
    """(M_s h1)^2 / K [kg s^2]: times u^2, the yaw inertia the printed yaw term adds; the one group
    of the caravan's roll that the thesis' tables fix (K with the roll stiffness factor)."""
    h1 = cv.caravan_statics(p).h1
    return (p.sprung_mass * h1) ** 2 / net_roll_stiffness(p)


def thesis_added_yaw_inertia(p: cv.CaravanParameters, speed: float) -> float:
    """What the thesis' printed yaw term M_s h1 u p amounts to below the roll resonance [kg m^2].

    Its roll equation drives the roll by dv/dt alone, so quasi-statically
    phi = -(M_s h1 / K) dv/dt, and for a caravan swinging about the ball dv/dt ~ -u r'
    (the yaw acceleration r' times u); the yaw equation's M_s h1 u p then reads
    (M_s h1 u)^2 / K * r': an extra yaw inertia growing with u^2."""
    return roll_yaw_coupling(p) * speed * speed


def thesis_inertia_table(speeds=(10.0, 15.0, 20.0, 25.0), stiffer=(4.0, 20.0)) -> str:
    """The thesis' printed equations beside the consistent model given that extra yaw inertia,
    and both critical speeds, also with the caravan's roll made stiffer (thesis_program)."""
    base = cv.CaravanParameters.baseline()

    def cases(factor):
        stiff = thesis_program(factor, "consistent")
        van = base.replace(**{k.split(".", 1)[1]: val for k, val in stiff.items()})

        def inflated(v):
            return dict(stiff, **{"caravan.yaw_inertia": van.yaw_inertia + thesis_added_yaw_inertia(van, v)})
        return van, thesis_program(factor), inflated

    def critical(make):
        r = critical_speed(make, 5.0, 60.0, 12)
        return ("none ≤ 60" if r["critical_speed"] is None
                else f"{r['critical_speed']:.1f} m/s ({r['kind']}, {r['frequency_hz']:.2f} Hz)")
    van, thesis, inflated = cases(1.0)
    lines = [f"| speed | added yaw inertia (M_s h1 u)^2/K [kg m²] | thesis' printed equations | "
             f"consistent, yaw inertia {van.yaw_inertia:g} + added |", "|---|---|---|---|"]
    for v in speeds:
        a = least_stable_mode(modes(linearise(combination(v, thesis))))
        b = least_stable_mode(modes(linearise(combination(v, inflated(v)))))
        lines.append(f"| {v:g} m/s | {thesis_added_yaw_inertia(van, v):.0f} | {mode_text(a)} | {mode_text(b)} |")
    for factor in (1.0, *stiffer):
        van, thesis, inflated = cases(factor)
        label = "critical speed" + ("" if factor == 1.0 else f", roll stiffness factor {factor:g}")
        lines.append(f"| {label} | K = {net_roll_stiffness(van) / 1e3:.1f} kN m/rad | "
                     f"{critical(lambda v: combination(v, thesis))} | "
                     f"{critical(lambda v: combination(v, inflated(v)))} |")
    return "\n".join(lines)


def thesis_program(factor: float, formulation: str = "thesis") -> dict:
    """Overrides: the caravan's roll stiffness `factor` times Appendix F's, through the springs'
    roll stiffness (roll_stiffness_factor) and the tyres' vertical stiffness in series with them
    (without the tyres the springs alone cannot give more than 2.75 times, the tyres' own roll
    stiffness at the suspension track)."""
    van = cv.CaravanParameters.baseline()
    return {"caravan.formulation": formulation, "caravan.roll_stiffness_factor": factor,
            "caravan.tyre_vertical_stiffness": factor * van.tyre_vertical_stiffness}


def _baseline_fit(overrides_of, lower: float, upper: float, at_40: str = "oscillatory") -> float:
    """The value x in [lower, upper] whose overrides_of(x) best meet the thesis' baseline row, its
    zero-damping speed and its 40 m/s statement (the residuals of analysis.calibration, nothing
    from a sensitivity table): a bounded scalar search on log(x)."""
    import numpy as np
    from scipy.optimize import minimize_scalar
    from analysis import calibration as cal
    tables = load_studies()
    values = cal.starting_values()

    def cost(log_x):
        res = cal.baseline_residuals([], [], values, list(tables.speeds), np.asarray(tables.default_damping),
                                     tables.default_zero_damping_speed, overrides_of(math.exp(log_x)), at_40)
        return float(np.sum(np.square(res)))
    best = minimize_scalar(cost, bounds=(math.log(lower), math.log(upper)), method="bounded",
                           options={"xatol": 1e-3})
    return math.exp(best.x)


def thesis_program_factor(at_40: str = "oscillatory") -> float:
    """The roll stiffness factor (1-100) with which the thesis' printed equations best meet its
    baseline row (_baseline_fit)."""
    return _baseline_fit(thesis_program, 1.0, 100.0, at_40)


def thesis_low_cog(h1: float) -> dict:
    """Overrides: the thesis' printed equations with the sprung CoG h1 above the roll axis (Appendix
    F's springs and tyres); the other way to the same (M_s h1)^2/K."""
    van = cv.CaravanParameters.baseline()
    return {"caravan.formulation": "thesis", "caravan.roll_axis_height": van.cog_height - h1}


def thesis_low_cog_h1() -> float:
    """The h1 (0.05 m up to Appendix F's) with which the printed equations best meet the baseline row."""
    return _baseline_fit(thesis_low_cog, 0.05, cv.caravan_statics(cv.CaravanParameters.baseline()).h1)


def thesis_program_table() -> str:
    """The thesis' printed equations with the caravan's roll made stiffer or its CoG nearer the roll
    axis, each fitted to the baseline row alone: the baseline row, the critical speed and the
    out-of-sample score of the chapter-6 tables (linearised model)."""
    from analysis.studies import linear_curve, run_studies, score
    from master.ssp_sets import parameter_sets
    tables = load_studies()
    factor, h1 = thesis_program_factor(), thesis_low_cog_h1()
    base = cv.CaravanParameters.baseline()
    lines = ["| model | roll stiffness factor | h1 [m] | (M_s h1)²/K [kg s²] | D 15/20/25/30 m/s | critical speed | "
             "chapter-6 entries within ±0.05 | directions right |", "|---|---|---|---|---|---|---|---|"]

    def row(label, over):
        s = score(run_studies(linear_curve(tables.speeds), over, None, tables))
        p = base.replace(**{k.split(".", 1)[1]: v for k, v in over.items() if k.startswith("caravan.")})
        lines.append(f"| {label} | {p.roll_stiffness_factor:.3g} | {cv.caravan_statics(p).h1:.3g} | "
                     f"{roll_yaw_coupling(p):.2f} | {damping_text(over)} | "
                     f"{critical_text(over)} | {s['within_tolerance']}/{s['entries']} | "
                     f"{s['directions_right']}/{s['directions']} |")
    row("consistent (default)", {})
    row("consistent, roll as stiff as the fitted factor's", thesis_program(factor, "consistent"))
    for f in (1.0, 10.0):
        row("thesis' printed equations", thesis_program(f))
    row("thesis' printed equations, roll stiffness factor fitted to the baseline row", thesis_program(factor))
    row("thesis' printed equations", thesis_program(50.0))
    row("thesis' printed equations, h1 fitted to the baseline row", thesis_low_cog(h1))
    row("parameter set `thesis-program`", dict(parameter_sets()["thesis-program"]))
    return "\n".join(lines)
