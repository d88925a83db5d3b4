"""The master algorithms against the exact solution of the two-mass oscillator.

The oscillator is split into two FMUs (displacement-force coupling) that
integrate exactly for inputs held constant over a step, so every deviation
from the monolithic solution (matrix exponential of the 4x4 system) is
coupling error.  With zero-order-hold inputs the coupling defect over a step
is O(h) in the inputs and O(h**2) in the states, which accumulates to a
first-order global error for Jacobi and Gauss-Seidel alike: halving h should
halve the error (measured order in [0.8, 1.3]; the upper bound leaves room
for the pre-asymptotic range, the lower one would catch a zero-order bug
such as an input one step late everywhere).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import oscillator_support

from master.algorithms import AlgorithmSettings, output_grid, run_cosimulation


osc = oscillator_support()

#: a more strongly damped variant: a transient that dies out, where step-size control pays off
DAMPED = dict(d1=1.0, d2=1.0, dc=2.0)




def run(fmus, settings, stop=4.0, dt=0.02, params=None, order=("mass1", "mass2"), **kw):
    system = osc.make_system(fmus, params, order=order)
    try:
        res = run_cosimulation(system, settings, 0.0, stop, dt, osc.RECORDED, **kw)
    finally:
        system.close()
    assert res.completed, res.end_reason
    assert res.end_reason == "stop time reached"
    return res


def state_error(res, params=None) -> float:
    """Max over the output grid and the four states of |co-simulation - exact|."""
    p = dict(osc.PARAMS, **(params or {}))
    exact = osc.exact_solution(res.time, p)
    return float(np.max(np.abs(res.values[:, :4] - exact)))


def orders(errors, steps):
    e, h = np.asarray(errors), np.asarray(steps, dtype=float)
    return np.log(e[:-1] / e[1:]) / np.log(h[:-1] / h[1:])


# ---------------------------------------------------------------------------
# fixed step: first order
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name,order", [("fixed", ("mass1", "mass2")),
                                        ("gauss-seidel", ("mass1", "mass2")),
                                        ("gauss-seidel", ("mass2", "mass1"))])
def test_fixed_step_algorithms_converge_at_first_order(osc_fmus, name, order):
    steps = [4e-3, 2e-3, 1e-3, 5e-4]
    errs = []
    for h in steps:
        res = run(osc_fmus, AlgorithmSettings(name, step=h), order=order)
        assert res.stats["macro_steps"] == round(4.0 / h)
        errs.append(state_error(res))
    p = orders(errs, steps)
    assert np.all((p > 0.8) & (p < 1.3)), (errs, p)
    assert errs[-1] < 0.05


def test_gauss_seidel_beats_jacobi_on_this_problem(osc_fmus):
    """GS uses the fresh x1, v1 in mass 2: same order, smaller constant (measured 0.58x)."""
    ej = state_error(run(osc_fmus, AlgorithmSettings("fixed", step=1e-3)))
    eg = state_error(run(osc_fmus, AlgorithmSettings("gauss-seidel", step=1e-3)))
    assert eg < 0.8 * ej


@pytest.mark.parametrize("name,order", [("fixed", ("mass1", "mass2")),
                                        ("gauss-seidel", ("mass2", "mass1")),
                                        ("adaptive", ("mass1", "mass2")),
                                        ("ecco", ("mass1", "mass2"))])
def test_recorded_signals_are_consistent(osc_fmus, name, order):
    """Outputs are propagated in step order: the feedthrough force F recorded at
    a communication point is the one of the recorded states, even when the
    feedthrough unit is stepped first (Gauss-Seidel fix-up pass)."""
    res = run(osc_fmus, AlgorithmSettings(name, step=1e-3, rtol=1e-2, atol=1e-2), stop=1.0,
              order=order)
    f_from_states = osc.coupling_force(res.values[:, :4])
    np.testing.assert_allclose(res["mass2.F"], f_from_states, rtol=0, atol=1e-12)


def test_initial_values_are_propagated(osc_fmus):
    res = run(osc_fmus, AlgorithmSettings("fixed", step=1e-3), stop=0.1)
    p = osc.PARAMS
    assert res.time[0] == 0.0
    assert res.values[0, :4].tolist() == [p["x1_start"], p["v1_start"], p["x2_start"], p["v2_start"]]
    assert res["mass2.F"][0] == p["kc"] * (p["x2_start"] - p["x1_start"])


def test_init_hook_runs_in_initialization_mode(osc_fmus):
    def hook(system):
        system.units["mass1"].set("x1_start", 0.5)

    res = run(osc_fmus, AlgorithmSettings("fixed", step=1e-3), stop=0.1, init_hook=hook)
    assert res["mass1.x1"][0] == 0.5
    assert res["mass2.F"][0] == -osc.PARAMS["kc"] * 0.5


# ---------------------------------------------------------------------------
# adaptive
# ---------------------------------------------------------------------------

def test_adaptive_zoh_meets_its_tolerance(osc_fmus):
    """ZOH-defect control (rtol = atol = tol): the global state error stays
    below 5 x tol (measured 2.9 x for tol = 1e-2 and 1e-3 over 2 s; 3.3 x
    over 5 s), and it is proportional to the tolerance (first order in the
    mean step).  Note: this estimator bounds the per-step change of the
    coupling signals, which makes the error proportional to tol but picks
    steps about as efficiently as a well-chosen fixed step (no savings here);
    step doubling is the efficient one (next test)."""
    tols = [1e-2, 1e-3]
    errs, nsteps = [], []
    for tol in tols:
        res = run(osc_fmus, AlgorithmSettings("adaptive", step=1e-3, rtol=tol, atol=tol), stop=2.0)
        e = state_error(res)
        assert e <= 5 * tol, (tol, e)
        assert res.stats["forced_accepts"] == 0
        assert res.stats["error_max"] <= 1.0
        assert res.stats["h_max"] > 5 * res.stats["h_min"]  # the step does adapt
        errs.append(e)
        nsteps.append(res.stats["macro_steps"])
    ratio = errs[0] / errs[1]
    assert 7 < ratio < 14, errs
    # order in terms of the mean step T/N
    p = math.log(errs[0] / errs[1]) / math.log(nsteps[1] / nsteps[0])
    assert 0.8 < p < 1.3, (errs, nsteps)


def test_adaptive_richardson_uses_fewer_steps_than_fixed(osc_fmus):
    """Step doubling equidistributes the local error: on a decaying transient it
    needs far fewer macro steps than the fixed-step master for the same error
    (measured: 759 against ~3500, error 0.047), and fewer doStep calls even
    though every macro step costs three (2292 calls; a fixed run with 2400
    has error 0.068).  Its tolerance is per step: the global error is not a
    fixed multiple of it (~ sqrt(tol) for this first-order coupling)."""
    T, dt = 8.0, 0.05
    res = run(osc_fmus, AlgorithmSettings("adaptive", step=1e-3, rtol=1e-3, atol=1e-3,
                                          error_estimator="richardson"),
              stop=T, dt=dt, params=DAMPED)
    e_adapt = state_error(res, DAMPED)
    calls = res.stats["dostep_calls"]["mass1"]
    n_adapt = res.stats["macro_steps"]
    assert calls >= 3 * n_adapt  # three unit steps per macro step (+ retries)
    # fixed step with at least as many doStep calls per unit as the adaptive run
    h_fixed = dt / math.ceil(dt / (T / calls))
    ref = run(osc_fmus, AlgorithmSettings("fixed", step=h_fixed), stop=T, dt=dt, params=DAMPED)
    assert ref.stats["dostep_calls"]["mass1"] >= calls
    e_fixed = state_error(ref, DAMPED)
    assert e_adapt < e_fixed, (e_adapt, e_fixed)
    # and for the same error the fixed-step master needs > 3x the macro steps:
    # first order, so N_fixed(e_adapt) = N_ref * e_fixed / e_adapt
    n_fixed_same_error = ref.stats["macro_steps"] * e_fixed / e_adapt
    assert n_fixed_same_error > 3 * n_adapt, (n_fixed_same_error, n_adapt)


def test_adaptive_never_loops_forever(osc_fmus):
    """An unreachable tolerance ends at h_min with forced accepts, not a hang."""
    res = run(osc_fmus, AlgorithmSettings("adaptive", step=1e-3, rtol=1e-12, atol=1e-14,
                                          h_min=1e-4), stop=0.05)
    st = res.stats
    assert st["forced_accepts"] == st["macro_steps"] > 0   # every step at h_min, accepted anyway
    assert res.step_sizes.min() >= 1e-4 * (1 - 1e-6)
    assert st["error_max"] > 1.0                            # ... and reported as out of tolerance
    assert st["rejected_steps"] < 10                        # only while shrinking from 1e-3 to h_min


def test_adaptive_is_deterministic_with_rollbacks(osc_fmus):
    s = AlgorithmSettings("adaptive", step=5e-2, rtol=1e-2, atol=1e-2)  # first steps get rejected
    a = run(osc_fmus, s, stop=0.5)
    b = run(osc_fmus, s, stop=0.5)
    assert a.stats["rejected_steps"] > 0
    assert a.values.tobytes() == b.values.tobytes()
    assert a.step_sizes.tobytes() == b.step_sizes.tobytes()


# ---------------------------------------------------------------------------
# ECCO
# ---------------------------------------------------------------------------

def test_ecco_controls_the_step_from_the_power_residual(osc_fmus):
    tols = [1e-2, 1e-3, 1e-4]
    errs, nsteps = [], []
    for tol in tols:
        res = run(osc_fmus, AlgorithmSettings("ecco", step=1e-3, rtol=tol, atol=tol), stop=5.0)
        assert res.stats["rejected_steps"] == 0  # ECCO never rolls back
        assert res.stats["h_max"] > 2 * res.stats["h_min"]
        errs.append(state_error(res))
        nsteps.append(res.stats["macro_steps"])
    assert errs[0] > errs[1] > errs[2]
    assert nsteps[0] < nsteps[1] < nsteps[2]
    # still first order in the mean step
    p = orders(errs, 5.0 / np.array(nsteps))
    assert np.all((p > 0.8) & (p < 1.3)), (errs, nsteps, p)


# ---------------------------------------------------------------------------
# output grid
# ---------------------------------------------------------------------------

# error bounds: fixed/GS first order, ~45 h over 1 s here; adaptive 5 x tol; ECCO measured ~0.05
@pytest.mark.parametrize("name,h,bound", [("fixed", 1e-3, 0.06), ("fixed", 3e-3, 0.18),
                                          ("gauss-seidel", 7e-3, 0.42),
                                          ("adaptive", 1e-3, 5e-3), ("ecco", 1e-3, 0.07)])
@pytest.mark.parametrize("stop,dt", [(1.0, 0.02), (1.01, 0.03)])
def test_output_grid_is_independent_of_the_step(osc_fmus, name, h, bound, stop, dt):
    res = run(osc_fmus, AlgorithmSettings(name, step=h, rtol=1e-3, atol=1e-3), stop=stop, dt=dt)
    grid = output_grid(0.0, stop, dt)
    assert np.array_equal(res.time, grid)
    assert res.time[-1] == stop
    # the values at the output times are the solution at those times
    assert state_error(res) < bound


def test_output_grid_definition():
    assert output_grid(0.0, 1.0, 0.25).tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]
    g = output_grid(0.0, 1.0, 0.3)
    assert np.allclose(g, [0.0, 0.3, 0.6, 0.9, 1.0]) and g[-1] == 1.0
    g = output_grid(0.0, 1.0, 0.1)
    assert len(g) == 11 and g[-1] == 1.0


def test_a_result_table_too_large_to_hold_is_refused_before_the_run():
    # 1e9 s at 10 ms would allocate hundreds of GB; the units are not even initialised
    with pytest.raises(ValueError, match="result rows, more than 5,000,000: give a longer output_interval"):
        run_cosimulation(None, "fixed", 0.0, 1e9, 0.01)


def test_output_interval_does_not_change_the_solution(osc_fmus):
    """With a step that divides both intervals the macro steps are the same, and
    the values at common output times agree to the last bit."""
    fine = run(osc_fmus, AlgorithmSettings("fixed", step=1e-3), stop=1.0, dt=0.01)
    coarse = run(osc_fmus, AlgorithmSettings("fixed", step=1e-3), stop=1.0, dt=0.05)
    idx = [int(round(t / 0.01)) for t in coarse.time]
    assert np.allclose(fine.time[idx], coarse.time)
    assert fine.values[idx].tobytes() == coarse.values.tobytes()


def test_landing_on_output_times_shortens_fixed_steps(osc_fmus):
    res = run(osc_fmus, AlgorithmSettings("fixed", step=3e-3), stop=0.1, dt=0.01)
    # step ends: the fixed grid 0.003 k (k = 1..33) and the output times 0.01 j
    # (j = 1..10), of which 0.03, 0.06, 0.09 coincide: 40 steps; the grid is kept
    # (0.009 -> 0.010 -> 0.012: the step after a landing resumes the grid)
    h = res.step_sizes
    assert res.stats["macro_steps"] == 40 == len(h)
    assert math.isclose(h.sum(), 0.1, rel_tol=1e-12)
    assert h.max() <= 3e-3 * (1 + 1e-9)
    assert math.isclose(h.min(), 1e-3, rel_tol=1e-6)
    assert h[:3].tolist() == [3e-3, 3e-3, 3e-3]  # exactly the nominal step on the grid


@pytest.mark.parametrize("name,tol", [("adaptive", 0.3), ("ecco", 1e-2)])
def test_a_variable_step_is_not_held_to_the_output_grid(osc_fmus, name, tol):
    # h_max 0.05 with results every 0.01 s: the steps go past output times (held to the grid they
    # would be at most 0.01 s), the output interval does not change them, and a row between two
    # communication points lies on the straight line between them
    s = AlgorithmSettings(name, step=1e-3, rtol=tol, atol=tol, h_max=0.05)
    res = run(osc_fmus, s, stop=2.0, dt=0.01, params=DAMPED)
    coarse = run(osc_fmus, s, stop=2.0, dt=0.1, params=DAMPED)
    h = res.step_sizes
    assert h.max() > 0.015 and math.isclose(h.sum(), 2.0, rel_tol=1e-12)
    assert np.array_equal(res.time, output_grid(0.0, 2.0, 0.01))
    assert h.tobytes() == coarse.step_sizes.tobytes()
    # three rows inside one step are on one line (the rows are 0.01 s apart)
    nodes = np.concatenate([[0.0], np.cumsum(h)])
    step_of = np.searchsorted(nodes, res.time, side="left")
    off_node = ~np.isclose(res.time[:, None], nodes[None, :], rtol=0, atol=1e-12).any(axis=1)
    checked = 0
    for j in range(1, len(res.time) - 1):
        if off_node[j - 1:j + 2].all() and step_of[j - 1] == step_of[j] == step_of[j + 1]:
            np.testing.assert_allclose(res.values[j + 1] - res.values[j], res.values[j] - res.values[j - 1],
                                       rtol=0, atol=1e-12)
            checked += np.abs(res.values[j + 1, :4] - res.values[j, :4]).max() > 1e-6   # not held
    assert checked > 5
    # rows that do not lie inside one step are not on a line (the solution bends)
    j = np.flatnonzero(step_of[1:-1] != step_of[2:])[0] + 1
    assert np.any(np.abs(res.values[j + 1] - 2 * res.values[j] + res.values[j - 1]) > 1e-9)


def test_a_variable_step_stopped_between_its_rows_ends_at_the_row_it_was_stopped_at(osc_fmus):
    system = osc.make_system(osc_fmus, DAMPED, order=("mass1", "mass2"))
    try:
        res = run_cosimulation(system, AlgorithmSettings("ecco", step=1e-3, rtol=1e-2, atol=1e-2, h_max=0.05),
                               0.0, 2.0, 0.01, osc.RECORDED, progress=lambda t, stop: bool(t < 1.95 - 1e-9))
    finally:
        system.close()
    assert not res.completed and "t=1.95 s" in res.end_reason
    assert res.step_sizes.max() > 0.015                      # steps spanning several rows
    assert res.time[-1] == pytest.approx(1.95, abs=1e-12)    # no row past the one the callback named
    np.testing.assert_allclose(np.diff(res.time), 0.01, atol=1e-12)


def test_a_variable_step_without_a_limit_is_bounded_by_the_output_interval(osc_fmus):
    # nothing else would keep it within the coupling's stability
    res = run(osc_fmus, AlgorithmSettings("adaptive", step=1e-3, rtol=1e-1, atol=1e-1), stop=2.0, dt=0.02,
              params=DAMPED)
    assert res.step_sizes.max() <= 0.02 * (1 + 1e-9)
    assert res.stats["settings"]["h_max"] == 0.02


def test_statistics(osc_fmus):
    res = run(osc_fmus, AlgorithmSettings("fixed", step=1e-3), stop=0.5)
    st = res.stats
    assert st["algorithm"] == "fixed"
    assert st["macro_steps"] == 500 and st["rejected_steps"] == 0
    assert st["h_min"] == st["h_max"] == st["h_last"] == 1e-3
    assert st["dostep_calls"] == {"mass1": 500, "mass2": 500}
    assert 0 < st["dostep_time"]["mass1"] < st["wall_time_total"]
    assert 0 < st["dostep_time_total"] < st["wall_time_total"]
    assert st["wall_time_per_step"] == pytest.approx(st["wall_time_total"] / 500)
    assert st["output_rows"] == len(res.time) == 26
    assert res.names == ["mass1.x1", "mass1.v1", "mass2.x2", "mass2.v2", "mass2.F"]
    np.testing.assert_array_equal(res["mass1.x1"], res.values[:, 0])
    with pytest.raises(KeyError, match="not recorded"):
        res["mass1.F"]

    res = run(osc_fmus, AlgorithmSettings("adaptive", step=5e-2, rtol=1e-2, atol=1e-2), stop=0.5)
    st = res.stats
    assert st["rejected_steps"] > 0
    assert st["dostep_calls"]["mass1"] == st["macro_steps"] + st["rejected_steps"]
    assert 0 < st["error_max"] <= 1.0
    assert st["h_min"] <= st["h_last"] <= st["h_max"]
    assert math.isclose(res.step_sizes.sum(), 0.5, rel_tol=1e-12)


def test_default_recording_is_every_output(osc_fmus):
    with osc.make_system(osc_fmus) as system:
        res = run_cosimulation(system, "fixed", 0.0, 0.01, 0.01)
    assert res.names == ["mass1.x1", "mass1.v1", "mass2.x2", "mass2.v2", "mass2.F"]


def test_ecco_bond_components_and_averaging(osc_fmus):
    """P = F.v summed over a bond's components, RMS over bonds: a bond listed
    twice gives the same step sequence, and so does a bond with its component
    duplicated (powers doubled) when atol is doubled too (exact scaling)."""
    from master.system import PowerBond

    def steps(bonds, atol):
        system = osc.make_system(osc_fmus)
        system.power_bonds = bonds
        with system:
            res = run_cosimulation(system, AlgorithmSettings("ecco", step=1e-3, rtol=1e-3, atol=atol),
                                   0.0, 1.0, 0.05, osc.RECORDED)
        assert res.completed
        return res.step_sizes

    one = PowerBond("mass1", "F", "v1", "mass2", "F", "v1")
    ref = steps([one], 1e-3)
    assert len(ref) > 20 and ref.max() > 1.5 * ref.min()
    assert steps([one, one], 1e-3).tobytes() == ref.tobytes()
    dup = PowerBond("mass1", ("F", "F"), ("v1", "v1"), "mass2", ("F", "F"), ("v1", "v1"))
    assert steps([dup], 2e-3).tobytes() == ref.tobytes()


def test_feedthrough_flag_only_saves_calls(osc_fmus):
    """Declaring mass 1 state-only (feedthrough=False) must not change results."""
    for name in ("fixed", "gauss-seidel"):
        res = {}
        for ft in (False, True):
            system = osc.make_system(osc_fmus, mass1_feedthrough=ft)
            with system:
                res[ft] = run_cosimulation(system, AlgorithmSettings(name, step=1e-3), 0.0, 0.5, 0.01,
                                           osc.RECORDED)
        assert res[False].values.tobytes() == res[True].values.tobytes()


# ---------------------------------------------------------------------------
# the registry: an algorithm is one Strategy class and one registration
# ---------------------------------------------------------------------------

def test_a_registered_strategy_runs_with_its_declared_defaults(osc_fmus):
    """A new fixed-step Jacobi variant that steps twice per macro step: registered, it is selectable
    by name and alias, takes its declared defaults, and halves the fixed step's coupling error."""
    from master.algorithms.fixed import Fixed
    from master.algorithms.registry import register, strategy_class, unregister

    class TwoHalfSteps(Fixed):
        name = "two-half-steps"
        aliases = ("halves",)
        default_safety = 0.5

        def step(self, t, h, truncated):
            np.copyto(self.bus.Bs, self.bus.B)
            self.step_jacobi(t, 0.5 * h)
            self.step_jacobi(t + 0.5 * h, 0.5 * h)
            return 0

    register(TwoHalfSteps)
    try:
        assert strategy_class("HALVES") is TwoHalfSteps
        assert AlgorithmSettings("halves", step=0.01).resolved().safety == 0.5
        e_half = state_error(run(osc_fmus, AlgorithmSettings("two-half-steps", step=0.02)))
        e_fixed = state_error(run(osc_fmus, AlgorithmSettings("fixed", step=0.02)))
        e_fine = state_error(run(osc_fmus, AlgorithmSettings("fixed", step=0.01)))
        assert e_half == pytest.approx(e_fine, rel=0.05) and e_half < 0.7 * e_fixed
        with pytest.raises(ValueError, match="taken by 'fixed'"):
            register(type("Clash", (Fixed,), {"name": "other", "aliases": ("jacobi",)}))
    finally:
        unregister("two-half-steps")
    with pytest.raises(ValueError, match="unknown algorithm 'halves'"):
        AlgorithmSettings("halves").resolved()
