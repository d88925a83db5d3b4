"""The fidelity tables of docs/validation.md, regenerated from the physics cores.

    python -m analysis.fidelity [modes|classic|levers-classic|critical|variants|inclined-axis|thesis-inertia|thesis-program|probes|car-thesis|integrator|stabiliser-limit-cycle|readings|all]

`modes`: the baseline's lateral modes per speed; `classic`: the classic
car-trailer model's critical speed with the combination's data; `levers-classic`: each lever
of `caravan-cosim levers` in ours beside the classic model; `critical`: the eigenvalue
critical speed of every chapter-6 case beside the thesis' zero-damping
speed; `variants`: the formulation and hitch choices (and the fidelity
issue's non-conservative variant) with D, the least stable mode and the
critical speed; `inclined-axis`: the caravan's roll axis through the ball
beside the horizontal one, with the out-of-sample score; `thesis-inertia` and `thesis-program` (analysis.thesis_program):
why the thesis' printed equations lose stability, and what its tables imply its
program computed; `probes`: physical effects the data leave open (camber
thrust, the thesis' ball lever, roll stiffness, tyre damping), each tried on
the baseline; `car-thesis`: the car's equations written as the thesis' caravan's
are, beside ours; `integrator`: whether a low-order implicit integrator's numerical damping could
have made the thesis' printed equations stable; `stabiliser-limit-cycle` (analysis.stabiliser): the swing a
friction stabiliser holds where the combination snakes without it; `readings` (analysis.readings): every
combination of the model's and the data's other readings (the probes' ambiguous items), scored in and
out of sample. Everything is the linearised monolithic combination
(analysis.linear); D is the thesis' amplitude-ratio damping of its impulse
response.
"""
from __future__ import annotations

import math
import sys
from contextlib import contextmanager

from analysis.linear import (combination, critical_speed, damping_row, least_stable_mode, linearise, modes,
                             tracked_modes)
from analysis import readings, stabiliser, thesis_program
from analysis.fidelity_format import SPEEDS, critical_text, damping_text, mode_text
from analysis.studies import load_studies
from vehicle_physics import car as cr
from vehicle_physics import caravan as cv
from vehicle_physics import towball as tb
from vehicle_physics.planar_body import symmetric_inverse


def modes_table() -> str:
    """The baseline's lateral modes per speed: the roll and snaking modes named at 15 m/s by their
    shapes and followed up in speed (analysis.linear.tracked_modes)."""
    lines = ["| speed | least stable lateral mode | roll mode | snaking mode |", "|---|---|---|---|"]
    for v, named in zip(SPEEDS, tracked_modes(combination, SPEEDS)):
        ms = modes(linearise(combination(v)))
        lines.append(f"| {v:g} m/s | {mode_text(least_stable_mode(ms))} | {mode_text(named['roll'])} | "
                     f"{mode_text(named['snaking'])} |")
    return "\n".join(lines)


def critical_table() -> str:
    tables = load_studies()
    lines = ["| case | thesis v_zd [m/s] | our critical speed (eigenvalues) | least stable lateral mode at 25 m/s |",
             "|---|---|---|---|"]
    cases = [("default", {}, tables.default_zero_damping_speed)]
    for name, st in tables.studies.items():
        cases += [(f"{name} {c.value:g}", c.overrides, c.thesis_zero_damping_speed) for c in st.cases]
    for label, over, vzd in cases:
        ls = least_stable_mode(modes(linearise(combination(25.0, over))))
        lines.append(f"| {label} | {vzd:g} | {critical_text(over)} | {mode_text(ls)} |")
    return "\n".join(lines)


@contextmanager
def _coefficients(roll_ur: float | None = None, yaw_up: float | None = None):
    """The fidelity issue's variant: the two formulation terms set independently (not a parameter:
    a model with one and not the other is not a mechanical system, docs/validation.md)."""
    orig = cv.CaravanModel.__init__

    def init(self, *a, **k):
        orig(self, *a, **k)
        ms_h1 = self.p.sprung_mass * self.s.h1
        if roll_ur is not None:
            self.roll_centrifugal_coeff = roll_ur * ms_h1
        if yaw_up is not None:
            self.yaw_roll_rate_coeff = yaw_up * ms_h1
    cv.CaravanModel.__init__ = init
    try:
        yield
    finally:
        cv.CaravanModel.__init__ = orig


@contextmanager
def _car_written_as_the_thesis():
    """The car's equations in the style of the thesis' printed caravan (a probe, not a parameter: the
    thesis prints no car equations, docs/car.md): the roll equation without `E u r`, the yaw
    equation with `E u p` on the left. Applied to car_derivatives' result: dropping `-E u r` from
    the roll row adds B^-1 (0, E u r) to (dv, dp) (B the [M E; E J_x] of docs/car.md). Exact
    where the car's rows decouple (upright, at the design pitch); elsewhere their second-order
    coupling through dr/dt is left out, which no linearised result about straight running sees
    (it enters through the trim pitch alone, S dtheta about 0.05 kg m)."""
    orig = cr.car_derivatives

    def derivatives(x, inputs, m, wheel_results_out=None, lag_rates=True):
        dx = orig(x, inputs, m, wheel_results_out, lag_rates)
        p, d = m.p, m.d
        e = d.rolling_moment
        _, b12, b22 = symmetric_inverse(d.total_mass, e, d.roll_inertia_axis)
        e_u_r = e * x[cr.U] * x[cr.YAW_RATE]
        dx[cr.V] += b12 * e_u_r
        dx[cr.ROLL_RATE] += b22 * e_u_r
        dx[cr.YAW_RATE] -= e * x[cr.U] * x[cr.ROLL_RATE] / p.yaw_inertia
        return dx
    cr.car_derivatives = derivatives
    try:
        yield
    finally:
        cr.car_derivatives = orig


def car_thesis_table() -> str:
    """The car written the thesis' way beside ours, with each of the caravan's formulations."""
    head = ["| caravan | car | D 15/20/25/30 m/s | least stable lateral mode at 30 m/s | critical speed |",
            "|---|---|---|---|---|"]
    rows = []
    from contextlib import nullcontext
    from master.ssp_sets import parameter_sets
    for label, over in (("consistent (default)", {}), ("thesis' printed equations", {"caravan.formulation": "thesis"}),
                        ("parameter set `thesis-program`", dict(parameter_sets()["thesis-program"]))):
        for car, written in (("ours (consistent)", nullcontext), ("written the thesis' way", _car_written_as_the_thesis)):
            with written():
                ls = least_stable_mode(modes(linearise(combination(30.0, over))))
                rows.append(f"| {label} | {car} | {damping_text(over)} | {mode_text(ls)} | {critical_text(over)} |")
    return "\n".join(head + rows)


def variants_table() -> str:
    head = ["| model | D 15/20/25/30 m/s | least stable lateral mode at 30 m/s | critical speed |",
            "|---|---|---|---|"]
    rows = []

    def add(label, over, **coeffs):
        with _coefficients(**coeffs):
            ls = least_stable_mode(modes(linearise(combination(30.0, over))))
            rows.append(f"| {label} | {damping_text(over)} | {mode_text(ls)} | {critical_text(over)} |")
    ch = {"caravan.hitch_roll_model": "coupling-head"}
    add("consistent, link on the roll axis (default)", {})
    add("consistent, link at the coupling head", ch)
    add("thesis' printed equations, link on the roll axis (the thesis' model)", {"caravan.formulation": "thesis"})
    add("thesis' printed equations, link at the coupling head", dict(ch, **{"caravan.formulation": "thesis"}))
    add("the issue's variant: roll as printed, yaw consistent", {}, roll_ur=1.0)
    for label, extra in (("  ... tyre vertical damping x3", {"caravan.tyre_vertical_damping": 15000.0}),
                         ("  ... suspension damping x20", {"caravan.damping_rate": 20 * 344.0}),
                         ("  ... roll axis at the ground", {"caravan.roll_axis_height": 0.0}),
                         ("  ... tyres rigid vertically", {"caravan.tyre_vertical_stiffness": 1.3e8}),
                         ("  ... unsprung mass x2", {"caravan.unsprung_mass": 48.0}),
                         ("  ... relaxation 0.05 m, both vehicles", {"caravan.lateral_relaxation_length": 0.05,
                                                                     "car.lateral_relaxation_length": 0.05}),
                         ("  ... link at the coupling head", ch)):
        add(label, extra, roll_ur=1.0)
    van = cv.CaravanParameters.baseline()
    add("caravan roll rigid (classic car-trailer)", {"caravan.spring_rate": 100 * van.spring_rate,
                                                     "caravan.tyre_vertical_stiffness": 100 * van.tyre_vertical_stiffness})
    return "\n".join(head + rows)


def inclined_axis_table() -> str:
    """The roll axis through the ball (`hitch_roll_model = through-ball`, docs/model.md) beside the
    horizontal one, for both formulations: the baseline row, the least stable mode, the critical
    speed and the out-of-sample score of the chapter-6 tables (linearised model)."""
    from analysis.studies import linear_curve, run_studies, score
    tables = load_studies()
    model = cv.CaravanModel(cv.CaravanParameters.baseline().replace(hitch_roll_model="through-ball"))
    tilt = math.degrees(math.asin(model.roll_axis_sin))
    lines = ["| model | D 15/20/25/30 m/s | least stable lateral mode at 25 m/s | critical speed | "
             "chapter-6 entries within ±0.05 | directions right |", "|---|---|---|---|---|---|"]
    through = f"roll axis through the ball ({tilt:.1f}° down to the rear)"
    for label, formulation, hitch in (
            ("consistent, roll axis horizontal, link on it (default)", "consistent", "roll-axis"),
            (f"consistent, {through}", "consistent", "through-ball"),
            ("thesis' printed equations, roll axis horizontal, link on it", "thesis", "roll-axis"),
            (f"thesis' printed equations, {through}", "thesis", "through-ball")):
        over = {"caravan.formulation": formulation, "caravan.hitch_roll_model": hitch}
        ls = least_stable_mode(modes(linearise(combination(25.0, over))))
        sc = score(run_studies(linear_curve(tables.speeds), over, None, tables))
        lines.append(f"| {label} | {damping_text(over)} | {mode_text(ls)} | {critical_text(over)} | "
                     f"{sc['within_tolerance']}/{sc['entries']} | {sc['directions_right']}/{sc['directions']} |")
    return "\n".join(lines)


def _implicit_impulse_damping(lin, h: float, method: str, stop_time: float = 9.0) -> float | None:
    """The thesis' D of the linear model's impulse response integrated with a fixed-step implicit
    method (analysis.linear.impulse_response: "bdf1" or "bdf2") instead of exactly; None where it
    does not oscillate measurably."""
    from analysis.damping import damping_and_frequency
    from analysis.linear import half_sine_pulse, impulse_response
    steer = half_sine_pulse()        # the driver's impulse (master.scenarios)
    try:
        return damping_and_frequency(*impulse_response(lin, steer, stop_time, h, method))[0]
    except ValueError:
        return None


def _implicit_growth_at(v: float, over, h: float, method: str) -> float:
    """The largest growth rate log|mu|/h of the method's step map at speed v (0: the neutral modes):
    backward Euler's (I - h A)^-1, BDF2's companion [[4/3 M, -1/3 M], [I, 0]], M = (I - 2/3 h A)^-1."""
    import numpy as np
    a = linearise(combination(v, over)).a
    n = len(a)
    if method == "bdf1":
        step = np.linalg.inv(np.eye(n) - h * a)
    else:
        m = np.linalg.inv(np.eye(n) - (2.0 / 3.0) * h * a)
        step = np.block([[4.0 / 3.0 * m, -1.0 / 3.0 * m], [np.eye(n), np.zeros((n, n))]])
    return float(np.log(np.max(np.abs(np.linalg.eigvals(step)))) / h)


def integrator_table() -> str:
    """Could the thesis' program's integrator have damped its printed equations into stability, or
    our consistent model up to its damping? The linearised combination integrated with fixed-step
    implicit methods of order 1 and 2 (Bathfp chose among its integration algorithms
    automatically; the thesis does not say which ran), scored on the chapter-6 tables as
    `analysis.studies` scores the exact integration."""
    from analysis import studies as st
    tables = load_studies()
    lines = ["| model | integration of the linearised model | D 15/20/25/30 m/s | at 40 m/s | "
             "chapter-6 entries within ±0.05 | directions right |", "|---|---|---|---|---|---|"]
    for label, over, cases in (("thesis' printed equations", {"caravan.formulation": "thesis"},
                                ((None, 0.0), ("bdf1", 0.05), ("bdf1", 0.1), ("bdf2", 0.05))),
                               ("consistent (default)", {},
                                ((None, 0.0), ("bdf1", 0.01), ("bdf1", 0.03), ("bdf1", 0.05), ("bdf2", 0.05)))):
        for method, h in cases:
            if method is None:
                curve = st.linear_curve(tables.speeds)
                name, growth = "exact (matrix exponential)", _exact_growth_at(40.0, over)
            else:
                def curve(o, method=method, h=h):
                    return [_implicit_impulse_damping(linearise(combination(float(v), o)), h, method)
                            for v in tables.speeds]
                name = f"{'backward Euler' if method == 'bdf1' else 'BDF2'}, {1e3 * h:g} ms steps"
                growth = _implicit_growth_at(40.0, over, h, method)
            sc = st.score(st.run_studies(curve, over, None, tables))
            row = " / ".join("-" if d is None else f"{d:.2f}" for d in curve(over))
            at_40 = f"grows ({growth:+.2f} 1/s)" if growth > 1e-3 else "decays"
            lines.append(f"| {label} | {name} | {row} | {at_40} | {sc['within_tolerance']}/{sc['entries']} "
                         f"| {sc['directions_right']}/{sc['directions']} |")
    return "\n".join(lines)


def _exact_growth_at(v: float, over) -> float:
    """The largest real part of the linearised combination's eigenvalues at v (0: the neutral modes)."""
    import numpy as np
    return max(0.0, float(np.max(np.linalg.eigvals(linearise(combination(v, over)).a).real)))


def _with_camber_thrust(m, car_pky6: float | None, caravan_pky6: float | None):
    """`m` with the stand-in tyres given a camber stiffness K_y,gamma = PKY6 * F_z (MF 6.1, ISO
    sign: PKY6 < 0 pushes a wheel leaning right to the right), which the public data lack."""
    from vehicle_physics.parameters import data_file
    from vehicle_physics.tyre import MagicFormulaTyre, mounted_pair, read_tir
    
    def tyre(name, pky6):
        return MagicFormulaTyre(read_tir(data_file(name)).with_values(PKY6=pky6))
    if car_pky6 is not None:
        front = tyre(m.car.p.tyre_file, car_pky6)
        rear = tyre(m.car.p.rear_tyre_file, car_pky6) if m.car.p.rear_tyre_file else front
        m.car = cr.CarModel(m.car.p, tyres=(*mounted_pair(front), *mounted_pair(rear)))
    if caravan_pky6 is not None:
        m.caravan = cv.CaravanModel(m.caravan.p, tyre=tyre(m.caravan.p.tyre_file, caravan_pky6))
    return m


def probes_table() -> str:
    """Physical effects the data leave open, each tried on the baseline (not calibrations)."""
    head = ["| probe | D 15/20/25/30 m/s | least stable lateral mode at 25 m/s | critical speed |",
            "|---|---|---|---|"]
    rows = []
    car, van, link = cr.CarParameters.baseline(), cv.CaravanParameters.baseline(), tb.TowballParameters.baseline()
    # Appendix E fits its road-rig bounce test (analysis.readings.RigSuspension); the damper rate it quotes
    # is that fit for a mass of rig_mass, and the same fit on the caravan's sprung mass gives rig_spring, rig_damper
    rig = readings.RigSuspension.on(van.sprung_mass)
    rig_spring, rig_damper = rig.spring_rate, rig.damping_rate
    rig_mass = readings.RigSuspension.mass_of_damper(van.damping_rate)
    probes = (
        ("baseline", {}, None),
        ("camber thrust, caravan tyres (PKY6 = -1: K_y,gamma = F_z per rad)", {}, (None, -1.0)),
        ("camber thrust, car and caravan tyres", {}, (-1.0, -1.0)),
        ("camber thrust reversed, caravan (unphysical: the lever's sign)", {}, (None, 1.0)),
        ("ball 2.31 m behind the car's rear axle (the thesis' load shifts)",
         {"car.cog_to_hitch": readings.ball_behind_rear_axle(car)}, None),
        ("caravan roll stiffness x4 (springs and tyres)",
         {"caravan.spring_rate": 4 * van.spring_rate,
          "caravan.tyre_vertical_stiffness": 4 * van.tyre_vertical_stiffness}, None),
        (f"caravan springs {rig_spring / 1e3:.0f} kN/m (Appendix E's {readings.APPENDIX_E_BOUNCE_HZ:g} Hz bounce on the "
         f"{van.sprung_mass:.0f} kg sprung mass)", {"caravan.spring_rate": rig_spring}, None),
        (f"caravan dampers {rig_damper:.0f} N s/m (Appendix E's zeta {readings.APPENDIX_E_BOUNCE_ZETA:g} at "
         f"{readings.APPENDIX_E_BOUNCE_HZ:g} Hz on {van.sprung_mass:.0f} kg; "
         f"its {van.damping_rate:.0f} N s/m fits {rig_mass:.0f} kg)", {"caravan.damping_rate": rig_damper}, None),
        ("both (the rig's suspension on the caravan's mass)",
         {"caravan.spring_rate": rig_spring, "caravan.damping_rate": rig_damper}, None),
        ("caravan tyre vertical damping 500 N s/m (a tenth)", {"caravan.tyre_vertical_damping": 500.0}, None),
        ("caravan spring rate x2 (thesis table 6.13: 0.54/0.34/0.22/0.18)",
         {"caravan.spring_rate": 2 * van.spring_rate}, None),
        ("caravan tyre vertical stiffness x2", {"caravan.tyre_vertical_stiffness": 2 * van.tyre_vertical_stiffness},
         None),
        ("caravan lateral relaxation length 0.3 m (Appendix F: 0.6 m)",
         {"caravan.lateral_relaxation_length": 0.3}, None),
        ("caravan tyres without trail", {"caravan.aligning_moment_scale": 0.0}, None),
        # the roll axis' own height does nothing here (the tyres' side forces act at it, not at the
        # ground): this row is h1 = 1.27 m, the roll axis at the ground as the thesis words it
        ("caravan roll axis at the ground (the thesis' words): h1 = 1.27 m", {"caravan.roll_axis_height": 0.0},
         None),
        # the wheel stations sit at the suspension track (thesis eq. 2.10), so the tyres act in roll at
        # 1.43 m; a beam axle puts them at the tyre track: their vertical rates scaled by (B_t / B)^2
        (f"caravan tyres acting in roll at the tyre track {van.tyre_track:g} m (a beam axle: tyre rates "
         f"x(B_t/B)^2 = {(van.tyre_track / van.suspension_track) ** 2:.2f})",
         {"caravan.tyre_vertical_stiffness": van.tyre_vertical_stiffness * (van.tyre_track / van.suspension_track) ** 2,
          "caravan.tyre_vertical_damping": van.tyre_vertical_damping * (van.tyre_track / van.suspension_track) ** 2},
         None),
        # a trailing-arm axle whose 88.8 kN/m is a wheel rate (Appendix E's rig drove the hubs): springs,
        # dampers and tyres all at the tyre track
        (f"caravan springs, dampers and tyres at the tyre track {van.tyre_track:g} m (a trailing arm, "
         f"Appendix F's rates at the wheel)", {"caravan.suspension_track": van.tyre_track}, None),
        ("car cornering stiffness x1.2", {"car.cornering_stiffness_scale": 1.2}, None),
        # the car's own kinematics and compliance, which set its understeer
        ("car front compliance steer x0.5", {"car.steer_per_side_force_front": 0.5 * car.steer_per_side_force_front},
         None),
        ("car rear compliance steer x3", {"car.steer_per_side_force_rear": 3.0 * car.steer_per_side_force_rear},
         None),
        ("car bump steer off", {"car.toe_front_1": 0.0, "car.toe_front_2": 0.0, "car.toe_rear_1": 0.0,
                                "car.toe_rear_2": 0.0}, None),
        ("car tyres without trail", {"car.aligning_moment_scale": 0.0}, None),
        # D is not zeta: a car rolling ten times as heavily brings its roll mode down onto the
        # snaking frequency, where it mixes into the articulation (not data: Appendix F says 289)
        (f"car roll inertia x10 ({10 * car.roll_inertia:g} kg m², not a car)",
         {"car.roll_inertia": 10 * car.roll_inertia}, None),
        # the link's compliance (LINK02, Appendix F) sets the coupling's stable step: does it set the
        # snaking? a tenth and ten times of it, each way
        *((f"tow-ball link stiffness x{f:g} ({f * link.stiffness_y / 1e3:g} kN/m each way)",
           {f"towball.stiffness_{a}": f * getattr(link, f"stiffness_{a}") for a in "xyz"}, None)
          for f in (0.1, 10.0)),
    )
    for label, over, camber in probes:
        def make(v, over=over, camber=camber):
            m = combination(v, over)
            return m if camber is None else _with_camber_thrust(m, *camber)
        row = " / ".join("-" if d is None else f"{d:.2f}" for d in damping_row(make, SPEEDS))
        ls = least_stable_mode([md for md in modes(linearise(make(25.0))) if md.lateral])
        r = critical_speed(make, 10.0, 80.0, 15)
        crit = ("none ≤ 80" if r["critical_speed"] is None
                else f"{r['critical_speed']:.1f} ({r['kind']}, {r['frequency_hz']:.2f} Hz)")
        rows.append(f"| {label} | {row} | {mode_text(ls)} | {crit} |")
    return "\n".join(head + rows)


def classic_table() -> str:
    """What sets the snaking speed: the classic car-trailer model with the combination's data."""
    from analysis import classic
    from analysis.linear import classic_equivalent
    import math
    base = classic_equivalent(linearise(combination(25.0)))
    lines = ["| classic car-trailer, Appendix F data | car understeer [deg/g] | critical speed [m/s] |",
             "|---|---|---|"]

    def row(label, p):
        vc = classic.critical_speed(p)
        k = math.degrees(p.understeer_gradient) * 9.81
        lines.append(f"| {label} | {k:+.2f} | {'none ≤ 150' if vc is None else f'{vc:.1f}'} |")
    row(f"stand-in tyres (C_f {base.cf / 1e3:.0f}, C_r {base.cr / 1e3:.0f}, C_t {base.ct / 1e3:.0f} kN/rad)", base)
    row("caravan yaw inertia 2156 kg m²", base.replace(i2=2156.0))
    for f in (0.9, 0.85, 0.8):
        row(f"car rear axle x{f:g}", base.replace(cr=f * base.cr))
    row("car rear axle x0.85, caravan yaw inertia 2156 kg m²", base.replace(cr=0.85 * base.cr, i2=2156.0))
    row("caravan axle x0.7", base.replace(ct=0.7 * base.ct))
    return "\n".join(lines)


def levers_classic_table() -> str:
    """Each lever of `caravan-cosim levers` in our model beside the classic rigid-roll car-trailer
    (analysis.classic) fed with the same change, as the levers table gives both (analysis.levers:
    the classic model's axle cornering stiffnesses at the changed combination's trim loads, so a
    heavier caravan's tyres stiffen as ours do). Where the two point different ways, the roll
    coupling (which the classic model lacks) decides ours."""
    from analysis.levers import lever_table, load_levers, percent
    table = lever_table({})
    zeta = table["classic_damping_ratio"]
    lines = [f"| lever, -/+{percent(table['step'])} % at {table['speed']:.1f} m/s | ours: change of ζ (least "
             f"stable mode, {table['damping_ratio']:.3f}) | classic rigid-roll car-trailer: change of ζ "
             f"({'n/a' if zeta is None else f'{zeta:.3f}'}) | the two |",
             "|---|---|---|---|"]
    by_name = {r["name"]: r for r in table["levers"]}
    for lever in load_levers().levers:           # in the levers file's order, not ranked
        r = by_name[lever.name]
        if r["gain"] is None:
            lines.append(f"| {r['label']} | n/a ({r['note']}) | | |")
            continue
        ours, theirs = r["damping_safer"], r["classic_safer"]
        verdict = ("not in the classic model" if theirs == "not in model"
                   else "n/a in the classic model" if theirs == "n/a"
                   else "no effect in either" if ours == theirs == "no effect"
                   else "no effect in the classic model" if theirs == "no effect"
                   else "same way" if ours == theirs else "ours has no effect" if ours == "no effect"
                   else "**opposite ways**" if {ours, theirs} == {"lower", "higher"} else "differ")
        classic = " / ".join("-" if c is None else f"{c:+.3f}" for c in r["classic_change"])
        lines.append(f"| {r['label']} | {r['change'][0]:+.3f} / {r['change'][1]:+.3f} | {classic} | {verdict} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    what = args[0] if args else "all"
    parts = {"modes": modes_table, "critical": critical_table, "variants": variants_table,
             "thesis-inertia": thesis_program.thesis_inertia_table,
             "thesis-program": thesis_program.thesis_program_table, "classic": classic_table,
             "levers-classic": levers_classic_table, "probes": probes_table, "car-thesis": car_thesis_table,
             "integrator": integrator_table, "inclined-axis": inclined_axis_table,
             "stabiliser-limit-cycle": stabiliser.limit_cycle_table, "readings": readings.readings_table}
    if what != "all" and what not in parts:
        print(f"fidelity: error: unknown table {what!r} ({', '.join(parts)} or all)", file=sys.stderr)
        return 2
    for name, fn in parts.items():
        if what in ("all", name):
            print(fn())
            print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
