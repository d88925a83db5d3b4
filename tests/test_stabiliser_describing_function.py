"""The friction stabiliser's describing function (analysis/stabiliser.py) against its limits and the
time domain.

The references: the first harmonic of a Coulomb moment (4 M / (pi A w)) and of a linear one (its
slope); the linearised combination with the link's exact regularised friction integrated in time
(which harmonic balance only approximates); and the co-simulated FMUs. The case is the caravan with
no ball load at 45 m/s, which snakes without a stabiliser (critical speed 37 m/s, docs/validation.md)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from analysis import linear as ln
from analysis import stabiliser as st
from vehicle_physics import car as cr
from vehicle_physics import caravan as cv
from vehicle_physics import towball as tb
from vehicle_physics.parameters import ParameterError

UNLOADED = {"caravan.hitch_to_cog": 3.35}      # the ball-load study's 0 N case
SPEED = 45.0
MOMENT = 50.0                                   # N m: a weak stabiliser, so its limit cycle is small


def test_equivalent_damping_is_coulombs_first_harmonic_and_the_slope_in_the_linear_range():
    a, w = 0.05, 3.5
    coulomb = 4.0 * 300.0 / (math.pi * a * w)
    assert st.equivalent_damping(300.0, a * w * 1e-5, a, w) == pytest.approx(coulomb, rel=1e-4)
    assert st.equivalent_damping(300.0, a * w * 1e3, a, w) == pytest.approx(300.0 / (a * w * 1e3), rel=1e-6)
    # between the two: below both, and falling with the swing (a friction damps small swings most)
    s = a * w
    c = st.equivalent_damping(300.0, s, a, w)
    assert c < min(coulomb, 300.0 / s)
    assert st.equivalent_damping(300.0, 0.005, 0.02, w) > st.equivalent_damping(300.0, 0.005, 0.04, w)
    with pytest.raises(ParameterError, match="amplitude"):
        st.equivalent_damping(300.0, 0.005, 0.0, w)


def test_the_articulation_damper_acts_through_the_articulation_rate_alone():
    m = ln.combination(25.0)
    a0 = ln.linearise_with_articulation_damper(m, 0.0)
    a1 = ln.linearise_with_articulation_damper(m, 500.0)
    a2 = ln.linearise_with_articulation_damper(m, 1000.0)
    d1, d2 = a1.a - a0.a, a2.a - a0.a
    assert np.allclose(d2, 2.0 * d1, rtol=1e-5, atol=1e-9 * np.abs(d2).max())       # linear in c
    u, s, vt = np.linalg.svd(d1)
    assert s[1] < 1e-8 * s[0]                                                     # one channel
    rate = np.zeros(len(a0.x0))      # car yaw rate - caravan yaw rate
    rate[cr.YAW_RATE], rate[a0.n_car + cv.YAW_RATE] = 1.0, -1.0
    assert abs(abs(vt[0] @ rate) / np.linalg.norm(rate) - 1.0) < 1e-9
    # its gain is the link's own law: the moment a rate of 1e-4 rad/s draws from the stand-in is c times it
    rest = tb.LinkKinematics(*([0.0] * 7), 1e-4, *([0.0] * 8))
    moment = tb.link_forces(rest, a1.assembly.m.link, (0.0, 0.0, 0.0), 0.0)
    assert moment.caravan_mz == pytest.approx(500.0 * 1e-4, rel=1e-6) and moment.car_mz == -moment.caravan_mz
    # and it damps: the least stable mode's damping ratio rises with it
    z = [ln.least_stable_mode(ln.modes(x)).damping_ratio for x in (a0, a1, a2)]
    assert z[0] < z[1] < z[2]
    with pytest.raises(ParameterError, match="stabiliser_moment"):     # the friction itself: refused
        ln.linearise(ln.combination(25.0, {"towball.stabiliser_moment": 300.0}))
    with pytest.raises(ParameterError, match="articulation damping"):
        ln.linearise_with_articulation_damper(m, -1.0)


def test_the_critical_damping_puts_the_least_stable_mode_on_the_imaginary_axis():
    c_crit, md = st.critical_articulation_damping(UNLOADED, SPEED)
    assert 100.0 < c_crit < 3000.0 and md.frequency_hz == pytest.approx(0.58, abs=0.05)
    assert abs(md.eigenvalue.real) < 1e-3
    assert st.mode_with_damper(UNLOADED, SPEED, 0.8 * c_crit).eigenvalue.real > 0.0
    assert st.mode_with_damper(UNLOADED, SPEED, 1.25 * c_crit).eigenvalue.real < 0.0
    assert st.critical_articulation_damping(None, 25.0) is None        # the baseline: nothing to hold


def _quasi_linear_peak(amplitude: float, c_crit: float) -> tuple[float, float]:
    """(largest articulation [rad] over the first and over the last 4 s of 20 s) of the linearised
    combination with the link's own friction moment M tanh(rate / s) in the time domain, started in
    the shape of the critical mode with an articulation swing of `amplitude`."""
    m = ln.combination(SPEED, UNLOADED)
    lin0 = ln.linearise_with_articulation_damper(m, 0.0)
    c = 300.0
    lin = ln.linearise_with_articulation_damper(m, c)
    nc = lin0.n_car
    rate_row = np.zeros(len(lin0.x0))            # car yaw rate - caravan yaw rate
    rate_row[cr.YAW_RATE], rate_row[nc + cv.YAW_RATE] = 1.0, -1.0
    # A(c) - A(0) = c q rate_row^T: q is what a unit moment of the link's friction does to the state
    q = (lin.a - lin0.a) @ rate_row / (c * (rate_row @ rate_row))
    smoothing = m.link.stabiliser_smoothing_rate

    def rates(t, x):
        return lin0.a @ x + q * MOMENT * math.tanh((rate_row @ x) / smoothing)

    lam, vec = np.linalg.eig(ln.linearise_with_articulation_damper(m, c_crit).a)
    k = int(np.argmin(np.abs(lam.real) + 1e3 * (np.abs(lam.imag) < 1.0)))     # the pair on the axis
    art = lambda x: x[cr.YAW] - x[nc + cv.YAW]
    shape = vec[:, k] / art(vec[:, k])                                        # articulation 1, real
    sol = solve_ivp(rates, (0.0, 20.0), np.real(shape) * amplitude, method="LSODA", rtol=1e-7, atol=1e-10,
                    max_step=0.01, t_eval=np.arange(0.0, 20.0, 0.01))
    a = np.abs([art(sol.y[:, i]) for i in range(sol.y.shape[1])])
    return float(a[sol.t < 4.0].max()), float(a[sol.t > 16.0].max())


def test_a_swing_below_the_limit_cycle_decays_and_one_above_grows_with_the_links_own_friction():
    r = st.stabiliser_modes({**UNLOADED, "towball.stabiliser_moment": MOMENT}, SPEED, math.radians(1.0))
    a_star = r.limit_cycle_amplitude
    # harmonic balance: in proportion to the moment (Coulomb range), about 2 deg for 50 N m here
    assert math.radians(1.0) < a_star < math.radians(4.0)
    again = st.limit_cycle_amplitude(2 * MOMENT, 0.005, r.critical_damping, 2 * math.pi * 0.58)
    assert again == pytest.approx(2 * st.limit_cycle_amplitude(MOMENT, 0.005, r.critical_damping,
                                                              2 * math.pi * 0.58), rel=1e-3)
    # at 1 deg, below A*, the equivalent damper exceeds c_crit: the mode there decays
    assert r.equivalent_damping > r.critical_damping and not r.grows
    first, last = _quasi_linear_peak(0.8 * a_star, r.critical_damping)
    assert last < 0.5 * first                                    # held: the friction wins
    first, last = _quasi_linear_peak(1.25 * a_star, r.critical_damping)
    assert last > 1.3 * first                                    # let go: the snaking wins


def test_the_fmus_stabiliser_holds_a_small_swing_and_lets_a_large_one_grow(build_dir):
    """The co-simulated FMUs, the 60 deg impulse scaled down: a swing under 0.4 A* dies out, one over
    1.2 A* grows to the tyres' own limit cycle (the nonlinear vehicles let go earlier than A*: between
    swings of 1.45 and 1.8 deg against 1.98, docs/validation.md)."""
    from analysis.sweep import _impulse_run
    a_star = st.stabiliser_modes({**UNLOADED, "towball.stabiliser_moment": MOMENT}, SPEED,
                                 math.radians(1.0)).limit_cycle_amplitude
    over = {**UNLOADED, "towball.stabiliser_moment": MOMENT}
    peaks = []
    for steer_deg in (10.0, 28.0):
        r, _, _ = _impulse_run(build_dir / "CarCaravan.ssp", SPEED, "baseline", over, steer_deg, 20.0, 0.01,
                               ["towball.articulation_angle"])
        assert r.completed
        a = np.abs(r["towball.articulation_angle"])
        peaks.append((a[(r.time > 1.0) & (r.time < 4.0)].max(), a[r.time > 16.0].max()))
    (small_first, small_last), (large_first, large_last) = peaks
    assert small_first < 0.4 * a_star and small_last < 0.02 * small_first
    assert large_first > 1.2 * a_star and large_last > 1.5 * a_star
