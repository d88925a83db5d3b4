"""Eigenvalues of the linearised combination (analysis/linear.py) against first principles.

The reference is the classic linear car-trailer model written here from Newton's laws:
a bicycle-model car (lateral velocity v1, yaw rate r) with a rigid single-axle trailer on
a hitch (articulation angle theta = car yaw - trailer yaw), linear tyres, no tyre lag, no
roll. The full 24-DOF model, made stiff in roll, link and tyre lag and with the
car's kinematics off, must collapse onto it.
"""
import math

import numpy as np
import pytest

from analysis import classic
from analysis import linear as ln
from analysis.damping import thesis_damping
from test_car_dynamics import kinematics_off_changes
from master.monolithic import run_monolithic
from vehicle_physics import car as cr
from vehicle_physics import caravan as cv
from vehicle_physics.parameters import ParameterError


def stiff_overrides() -> dict:
    """Car: compliance/bump steer and camber off, roll 100x stiffer, no trail, short lag.
    Caravan: roll stiff (springs and tyres 100x), no trail, short lag. Link: near rigid."""
    car, van = cr.CarParameters.baseline(), cv.CaravanParameters.baseline()
    o = {f"car.{k}": v for k, v in kinematics_off_changes(car).items()}
    o["car.lateral_relaxation_length"] = 0.02
    o.update({"caravan.spring_rate": 100 * van.spring_rate, "caravan.damping_rate": 20 * van.damping_rate,
              "caravan.tyre_vertical_stiffness": 100 * van.tyre_vertical_stiffness,
              "caravan.lateral_relaxation_length": 0.02, "caravan.aligning_moment_scale": 0.0})
    for axis in "xyz":
        o[f"towball.stiffness_{axis}"] = 1e7
        o[f"towball.damping_{axis}"] = 4e4
    return o


def reference_eigenvalue(lin):
    """The classic model's oscillatory eigenvalue for the stiffened combination `lin` describes."""
    lam = classic.eigenvalues(ln.classic_equivalent(lin), lin.speed)
    return max((v for v in lam if v.imag > 0), key=lambda v: v.real)


@pytest.mark.parametrize("speed", [15.0, 25.0, 35.0])
def test_stiff_combination_collapses_onto_the_classic_car_trailer_model(speed):
    lin = ln.linearise(ln.combination(speed, stiff_overrides()))
    snaking = ln.snaking_mode(ln.modes(lin))
    ref = reference_eigenvalue(lin)
    assert abs(snaking.eigenvalue - ref) < 0.01 * abs(ref)
    assert snaking.damping_ratio == pytest.approx(-ref.real / abs(ref), rel=0.02)
    assert snaking.articulation > 0.5       # the mode is the articulation


def test_classic_model_is_itself_sound():
    """Guards for the reference: no trailer gives the bicycle model's eigenvalues; a yaw-heavier
    trailer is less damped; an oversteering car diverges at its critical speed sqrt(-l/K)."""
    base = classic.CarTrailer(m1=1500.0, i1=2600.0, a=1.2, b=1.4, c=2.3, cf=9e4, cr=9e4, m2=800.0, i2=1100.0,
                              d=3.1, e=0.25, ct=8e4)
    assert np.all(classic.eigenvalues(base, 15.0).real < 0)
    zeta = lambda l: min(-v.real / abs(v) for v in l if v.imag > 0)   # the snaking pair
    assert zeta(classic.eigenvalues(base.replace(i2=2200.0), 25.0)) < zeta(classic.eigenvalues(base, 25.0))
    # a weightless, inertia-less trailer on tyres of no stiffness leaves the car alone: the bicycle model
    bare = base.replace(m2=1e-6, i2=1e-6, ct=1e-6)
    U, m, a, b, cf, cr_, iz = 20.0, 1500.0, 1.2, 1.4, 9e4, 9e4, 2600.0
    bicycle = np.array([[-(cf + cr_) / (m * U), -(a * cf - b * cr_) / (m * U) - U],
                        [-(a * cf - b * cr_) / (iz * U), -(a * a * cf + b * b * cr_) / (iz * U)]])
    got = classic.eigenvalues(bare, U)
    for z in np.linalg.eigvals(bicycle):            # the car's two modes are among the four
        assert np.min(np.abs(got - z)) < 1e-3 * abs(z)
    over = base.replace(cr=6e4)                                    # K < 0
    k = over.understeer_gradient
    assert k < 0.0
    v_crit = (2.6 / -k) ** 0.5
    assert classic.critical_speed(over.replace(m2=1e-6, i2=1e-6, ct=1e-6)) == pytest.approx(v_crit, abs=0.3)


def _inertial_frame_rates(p: classic.CarTrailer, speed: float, s: np.ndarray) -> np.ndarray:
    """The same car and trailer in other coordinates: the car's CoG (X, Y) and the two headings
    in the ground's frame, the trailer's CoG placed by the hitch; the equations of motion from
    Lagrange's, M(q) q'' = Q - (the velocity terms of the trailer CoG's acceleration). Tyre slip
    is atan2 of the contact point's velocity in the wheel's axes, the speed held by a stiff
    thrust along the car. Nonlinear; nothing shared with analysis.classic but the parameters."""
    q, qd = s[:4], s[4:]
    c1, s1, c2, s2 = math.cos(q[2]), math.sin(q[2]), math.cos(q[3]), math.sin(q[3])

    def jac(along1, along2):        # point (X, Y) + along1 e1 + along2 e2, d/dq
        return np.array([[1.0, 0.0, -along1 * s1, -along2 * s2], [0.0, 1.0, along1 * c1, along2 * c2]])

    j_car, j_van = jac(0.0, 0.0), jac(-p.c, -p.d)
    mass = p.m1 * j_car.T @ j_car + p.m2 * j_van.T @ j_van + np.diag([0.0, 0.0, p.i1, p.i2])
    centripetal = np.array([p.c * c1 * qd[2] ** 2 + p.d * c2 * qd[3] ** 2,
                            p.c * s1 * qd[2] ** 2 + p.d * s2 * qd[3] ** 2])
    force = -p.m2 * j_van.T @ centripetal
    e1, n1, e2, n2 = np.array([c1, s1]), np.array([-s1, c1]), np.array([c2, s2]), np.array([-s2, c2])
    for along1, along2, stiffness, e, n in ((p.a, 0.0, p.cf, e1, n1), (-p.b, 0.0, p.cr, e1, n1),
                                           (-p.c, -(p.d + p.e), p.ct, e2, n2)):
        j = jac(along1, along2)
        v = j @ qd
        force += j.T @ (-stiffness * math.atan2(v @ n, v @ e) * n)
    force += j_car.T @ (5e4 * (speed - qd[:2] @ e1) * e1)
    return np.concatenate([qd, np.linalg.solve(mass, force)])


def _inertial_frame_eigenvalues(p: classic.CarTrailer, speed: float) -> np.ndarray:
    s0, h = np.array([0.0, 0.0, 0.0, 0.0, speed, 0.0, 0.0, 0.0]), 1e-6
    cols = [(_inertial_frame_rates(p, speed, s0 + h * e) - _inertial_frame_rates(p, speed, s0 - h * e)) / (2 * h)
            for e in np.eye(8)]
    return np.linalg.eigvals(np.array(cols).T)


@pytest.mark.parametrize("rear_scale", [1.0, 0.8])
def test_classic_model_meets_a_derivation_in_the_grounds_frame(rear_scale):
    """The classic model's trailer rows against Lagrange's equations in the ground's frame, for the
    baseline's equivalent (stable at every speed) and a near-neutral car (snaking from 37.5 m/s):
    each of the classic model's four eigenvalues is one of the ground frame's eight (whose others
    are the position's, the heading's and the held speed's) to 1e-6, on both sides of the
    critical speed."""
    base = ln.classic_equivalent(ln.linearise(ln.combination(25.0)))
    p = base.replace(cr=rear_scale * base.cr)
    for speed in (15.0, 30.0, 45.0, 80.0):
        ground = _inertial_frame_eigenvalues(p, speed)
        for z in classic.eigenvalues(p, speed):
            assert np.min(np.abs(ground - z)) < 1e-6 * abs(z)
    if rear_scale < 1.0:     # the near-neutral car does snake: the check reaches an unstable root too
        assert max(z.real for z in _inertial_frame_eigenvalues(p, 45.0)) > 0.0


def test_time_domain_damping_of_a_single_mode_agrees_with_the_eigenvalue():
    """Stiffened combination at 20 m/s: one articulation mode, so the thesis' D equals its zeta.
    The time domain is the nonlinear monolithic reference at a small impulse."""
    over = stiff_overrides()
    lin = ln.linearise(ln.combination(20.0, over))
    zeta = ln.snaking_mode(ln.modes(lin)).damping_ratio
    m = ln.combination(20.0, over)
    m.driver = m.driver.replace(steering_mode="impulse", steer_amplitude=math.radians(10.0),
                                steer_duration=0.4, steer_start=1.0)
    res = run_monolithic(m, 8.0, 0.005, ["towball.articulation_angle"])
    keep = res.time >= 1.0
    d_time = thesis_damping(res.time[keep], res["towball.articulation_angle"][keep])
    d_linear = ln.linear_thesis_damping(lin, width=0.4)
    assert d_time == pytest.approx(zeta, abs=0.03)
    assert d_linear == pytest.approx(d_time, abs=0.01)


def test_snaking_and_roll_modes_are_told_apart():
    ms = ln.modes(ln.linearise(ln.combination(20.0)))
    snake, roll = ln.snaking_mode(ms), ln.roll_mode(ms)
    assert snake is not roll and snake.lateral and roll.lateral
    assert roll.caravan_roll == max(md.caravan_roll for md in ms if md.lateral and 0.1 < md.frequency_hz < 4)
    # ride modes (pitch/bounce) are mirror-symmetric: never lateral
    assert all(not md.lateral for md in ms if md.vertical > 0.9)
    # with the caravan's roll made stiff the snaking mode is nearly pure articulation
    van = cv.CaravanParameters.baseline()
    stiff_roll = {"caravan.spring_rate": 100 * van.spring_rate,
                  "caravan.tyre_vertical_stiffness": 100 * van.tyre_vertical_stiffness}
    snake = ln.snaking_mode(ln.modes(ln.linearise(ln.combination(20.0, stiff_roll))))
    assert snake.articulation > 0.8 and snake.caravan_roll < 0.1
    # and it is the least stable one, where Appendix F's soft roll makes that the roll branch
    from analysis.stability import eigen_analysis
    assert eigen_analysis(stiff_roll, [20.0])["per_speed"][0]["least_stable_is"] == "snaking"
    assert eigen_analysis({}, [20.0])["per_speed"][0]["least_stable_is"] == "roll"


def test_critical_speed_is_a_bracketed_root_where_the_real_part_crosses_zero():
    over = {"caravan.yaw_inertia": 2156.0, "caravan.hitch_to_cog": 3.35}
    res = ln.critical_speed(lambda v: ln.combination(v, over), 10.0, 60.0)
    vc = res["critical_speed"]
    assert vc is not None and res["kind"] == "oscillatory"
    below = ln.least_stable_mode(ln.modes(ln.linearise(ln.combination(vc - 0.5, over))))
    above = ln.least_stable_mode(ln.modes(ln.linearise(ln.combination(vc + 0.5, over))))
    assert below.eigenvalue.real < 0.0 < above.eigenvalue.real


def test_no_crossing_reports_the_range_searched():
    res = ln.critical_speed(lambda v: ln.combination(v, stiff_overrides()), 10.0, 30.0, n_scan=5)
    assert res["critical_speed"] is None and res["stable_up_to"] == 30.0


def test_stabiliser_and_bad_speed_are_refused_with_a_named_parameter():
    with pytest.raises(ParameterError, match="stabiliser_moment"):
        ln.linearise(ln.combination(20.0, {"towball.stabiliser_moment": 300.0}))
    with pytest.raises(ParameterError, match="speed"):
        ln.combination(0.0)
    with pytest.raises(ParameterError, match="nonsense"):
        ln.combination(20.0, {"caravan.nonsense": 1.0})


def test_damping_evaluators_recover_the_classic_models_eigenvalue():
    """The thesis' amplitude-ratio D and the least-squares fit, applied to the classic model's free
    decay in its snaking mode (exact state-space solution), return that mode's zeta within 1 %."""
    from scipy.linalg import expm
    from analysis.damping import fit_damped_oscillation
    p = ln.classic_equivalent(ln.linearise(ln.combination(20.0)))
    a = classic.state_matrix(p.replace(i2=2000.0), 25.0)
    lam, vec = np.linalg.eig(a)
    k = int(np.argmax([l.real if l.imag > 0 else -np.inf for l in lam]))
    zeta = -lam[k].real / abs(lam[k])
    x0 = np.real(vec[:, k])
    t = np.arange(0.0, 12.0, 0.005)
    step = expm(a * 0.005)
    xs = [x0]
    for _ in t[1:]:
        xs.append(step @ xs[-1])
    theta = np.array(xs)[:, 2]
    assert 0.05 < zeta < 0.5
    assert thesis_damping(t, theta) == pytest.approx(zeta, rel=0.01)
    assert fit_damped_oscillation(t, theta).damping_ratio == pytest.approx(zeta, rel=0.01)


def test_probes_camber_thrust_and_roll_stiffness_move_the_damping_as_explained():
    """docs/validation.md, probes: camber thrust toward the lean (the physical sign) lowers the
    low-speed damping, the reversed sign raises it, a 4x roll stiffness raises it towards the
    rigid-roll car-trailer; each by more than 0.02 at 15 m/s (measured 0.27/0.36/0.45 vs 0.30)."""
    from analysis.fidelity import _with_camber_thrust
    van = cv.CaravanParameters.baseline()

    def d15(make):
        return ln.damping_row(make, [15.0])[0]
    base = d15(lambda v: ln.combination(v))
    physical = d15(lambda v: _with_camber_thrust(ln.combination(v), None, -1.0))
    reversed_ = d15(lambda v: _with_camber_thrust(ln.combination(v), None, 1.0))
    stiff = d15(lambda v: ln.combination(v, {"caravan.spring_rate": 4 * van.spring_rate,
                                              "caravan.tyre_vertical_stiffness": 4 * van.tyre_vertical_stiffness}))
    assert physical < base - 0.02 < base + 0.02 < reversed_
    assert stiff > base + 0.1


@pytest.mark.parametrize("stiffness_factor", [1.0, 20.0])
def test_thesis_printed_yaw_term_acts_as_a_yaw_inertia_growing_with_speed(stiffness_factor):
    """The thesis' printed eq. 2.6/2.8 drive the roll by dv/dt and put M_s h1 u p in the yaw
    equation: below the roll resonance that is a yaw inertia (M_s h1 u)^2/K. The consistent
    model given that inertia must lose stability within 15 % of the thesis' equations' speed,
    through a mode within 0.15 Hz of theirs (both oscillatory), and a stiffer roll (larger K)
    must raise both critical speeds together."""
    from analysis.thesis_program import thesis_added_yaw_inertia, thesis_program
    stiff = thesis_program(stiffness_factor, "consistent")
    van = cv.CaravanParameters.baseline().replace(**{k.split(".", 1)[1]: v for k, v in stiff.items()})
    thesis = ln.critical_speed(lambda v: ln.combination(v, thesis_program(stiffness_factor)), 5.0, 60.0, 12)
    inflated = ln.critical_speed(lambda v: ln.combination(v, dict(stiff, **{
        "caravan.yaw_inertia": van.yaw_inertia + thesis_added_yaw_inertia(van, v)})), 5.0, 60.0, 12)
    assert thesis["kind"] == inflated["kind"] == "oscillatory"
    assert abs(thesis["critical_speed"] - inflated["critical_speed"]) < 0.15 * inflated["critical_speed"]
    assert abs(thesis["frequency_hz"] - inflated["frequency_hz"]) < 0.15
    if stiffness_factor == 1.0:
        assert thesis["critical_speed"] < 20.0     # the thesis' own runs were stable to 36 m/s
    else:
        assert thesis["critical_speed"] > 30.0


def test_the_thesis_program_set_is_what_the_baseline_row_alone_gives():
    """The set thesis-program states the h1 the baseline-only fit finds (within 3 %); out of sample
    its linearised chapter-6 score is over 75 % within ±0.05 with at most one direction wrong (the
    default: under 50 %); and the other realisation of the same group, a 23 times stiffer roll, is
    what its own baseline-only fit finds (within 5 %) and scores over 80 %."""
    from analysis.thesis_program import thesis_low_cog_h1, thesis_program, thesis_program_factor
    from analysis.studies import linear_curve, load_studies, run_studies, score
    from master.ssp_sets import parameter_sets
    the_set = parameter_sets()["thesis-program"]
    base = cv.CaravanParameters.baseline()
    h1 = base.cog_height - the_set["caravan.roll_axis_height"]
    assert the_set["caravan.formulation"] == "thesis"
    assert thesis_low_cog_h1() == pytest.approx(h1, rel=0.03)
    factor = thesis_program_factor()
    assert factor == pytest.approx(23.0, rel=0.05)
    tables = load_studies()
    curve = linear_curve(tables.speeds)
    ours = score(run_studies(curve, dict(the_set), None, tables))
    stiff = score(run_studies(curve, thesis_program(factor), None, tables))
    default = score(run_studies(curve, {}, None, tables))
    assert ours["fraction_within"] > 0.75 and ours["directions"] - ours["directions_right"] <= 1
    assert stiff["fraction_within"] > 0.8
    assert default["fraction_within"] < 0.5


def test_the_roll_and_snaking_modes_are_followed_along_their_branches():
    """Named at 15 m/s by their shapes and followed up in speed: each name stays on one branch
    (named by shares at each speed, the snaking mode jumped from 0.89 Hz to 1.61 Hz at 20 m/s)."""
    speeds = [15.0, 20.0, 25.0, 30.0]
    named = ln.tracked_modes(ln.combination, speeds)
    first = ln.modes(ln.linearise(ln.combination(15.0)))
    assert named[0]["roll"].eigenvalue == ln.roll_mode(first).eigenvalue
    assert named[0]["snaking"].eigenvalue == ln.snaking_mode(first).eigenvalue
    for name in ("roll", "snaking"):
        f = [n[name].frequency_hz for n in named]
        assert max(abs(b - a) for a, b in zip(f, f[1:])) < 0.2, (name, f)
    for v, n in zip(speeds, named):
        assert n["roll"].eigenvalue != n["snaking"].eigenvalue
        # the baseline's least stable mode is the roll branch at every speed (docs/validation.md)
        least = ln.least_stable_mode(ln.modes(ln.linearise(ln.combination(v))))
        assert abs(least.eigenvalue - n["roll"].eigenvalue) < 1e-9, v
    # the shares move along the branches: at 30 m/s the roll branch has the more articulation
    assert named[-1]["roll"].articulation > named[-1]["snaking"].articulation
    # the names do not depend on which speeds are asked: they are given at 15 m/s whatever the list
    for asked in ([25.0, 30.0], [2.0, 25.0]):
        again = ln.tracked_modes(ln.combination, asked)[asked.index(25.0)]
        assert again["named_at"] == 15.0
        assert {k: again[k].eigenvalue for k in ("roll", "snaking")} == \
            {k: named[2][k].eigenvalue for k in ("roll", "snaking")}


def test_a_branch_that_has_no_close_continuation_is_lost_not_handed_on():
    """The mode most like a 3 Hz roll mode among modes near 0.7 Hz is no continuation of it."""
    def mode(f, zeta, art, roll):
        w = 2 * np.pi * f / np.sqrt(1 - zeta ** 2)
        return ln.Mode(complex(-zeta * w, 2 * np.pi * f), f, zeta, art, roll, 0.0, 0.5, 0.5)
    named = {"roll": mode(3.0, 0.2, 0.1, 0.8), "snaking": mode(0.7, 0.2, 0.5, 0.4), "named_at": 15.0}
    near = [mode(0.69, 0.2, 0.5, 0.4), mode(0.72, 0.3, 0.3, 0.6)]
    assert ln._followed(named, near) is None
    named["roll"] = mode(0.73, 0.3, 0.3, 0.6)
    assert ln._followed(named, near)["roll"] is near[1]
