"""The coupling's stability: the linearised macro-step map of the units (analysis.coupling) against
the monolithic model and against the co-simulation itself."""
import json

import numpy as np
import pytest

from analysis import coupling as cp
from master.algorithms import AlgorithmSettings, run_cosimulation
from master.scenarios import Scenario, scenario_parameters
from master.ssp_system import load_ssp
from master.system_description import SYSTEMS


@pytest.fixture(scope="module")
def model():
    return cp.coupling_model(25.0)


def test_the_units_parts_assemble_the_monolithic_jacobian(model):
    """blockdiag(A) + blockdiag(B) G, each unit linearised alone and its inputs routed through the
    link and the driver, is the Jacobian of the assembled system."""
    a = cp.assembled(model)
    assert np.max(np.abs(a - model.monolithic)) < 1e-9 * np.max(np.abs(model.monolithic))


def _eigenvalue_error(model, h, extrapolate):
    """Largest relative distance of the monolithic model's six least damped oscillatory eigenvalues
    from the nearest log(mu)/h of the map at step h."""
    lam = np.linalg.eigvals(model.monolithic)
    lam = sorted((x for x in lam if x.imag > 0.5), key=lambda x: -x.real)[:6]
    mu = np.linalg.eigvals(cp.step_map(model, h, extrapolate))
    rates = np.log(mu[np.abs(mu) > 1e-6].astype(complex)) / h
    return max(np.min(np.abs(rates - x)) / abs(x) for x in lam)


def test_a_short_step_has_the_monolithic_models_eigenvalues_to_the_couplings_order(model):
    """The map's eigenvalues approach exp(lambda h) of the monolithic model's as h -> 0, with the
    coupling's order: halving a 2 ms step cuts the error about 4x with the vehicles' inputs
    extrapolated linearly (second order), about 2x with them held (first order)."""
    for extrapolate, (lo, hi) in ((True, (3.0, 5.0)), (False, (1.6, 2.6))):
        e2, e1 = _eigenvalue_error(model, 2e-3, extrapolate), _eigenvalue_error(model, 1e-3, extrapolate)
        assert lo < e2 / e1 < hi, (extrapolate, e2, e1)
    assert _eigenvalue_error(model, 1e-3, True) < 1e-3


def test_a_combination_past_its_critical_speed_is_not_the_couplings_fault():
    """Where the combination itself snakes (no ball load, the 2156 kg m2 caravan, at 50 m/s), a
    short step still counts as stable: its growth is the monolithic model's, not the coupling's,
    and the coupling's own limit is where it is for the baseline."""
    past = cp.coupling_model(50.0, {"caravan.hitch_to_cog": 3.35, "caravan.yaw_inertia": 2156.0})
    assert past.monolithic_rate > 0.3
    short = cp.coupling_stability(past, 2e-3)
    assert short.stable and short.growth_rate == pytest.approx(past.monolithic_rate, abs=0.02)
    assert not cp.coupling_stability(past, 0.04).stable
    assert 0.02 < cp.step_limit(past) < 0.03


def _diverges(build_dir, h, held=False):
    s = Scenario(name="impulse", speed=25.0, stop_time=10.0)
    extra = {"car.input_extrapolation": 0.0, "caravan.input_extrapolation": 0.0} if held else {}
    loaded = load_ssp(build_dir / "CarCaravan.ssp", "baseline", {**scenario_parameters(s), **extra})
    try:
        r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=h), 0.0, 10.0, h,
                             ["towball.articulation_angle"])
    finally:
        loaded.system.close()
    return not r.completed


@pytest.mark.parametrize("held", [False, True])
def test_the_predicted_step_limit_is_where_the_cosimulation_diverges(build_dir, model, held):
    """Below the map's limit the 60-degree impulse at 25 m/s runs its 10 s; at 1.3 times it the
    co-simulation of the FMUs diverges (within 10 s: the growth rate there is over 1/s). Linear
    extrapolation of the inputs (the vehicles' default) more than doubles the limit of held ones;
    the system's stated step limit (its .ssd's MaxStep) lies inside the extrapolated one."""
    limit = cp.step_limit(model, extrapolate=not held)
    assert limit is not None and limit > 0.0
    assert cp.coupling_stability(model, 1.3 * limit, extrapolate=not held).growth_rate > 1.0
    assert not _diverges(build_dir, round(0.85 * limit, 4), held)
    assert _diverges(build_dir, round(1.3 * limit, 4), held)
    if not held:
        assert SYSTEMS["CarCaravan"].max_step < limit
        assert limit > 2.0 * cp.step_limit(model, extrapolate=False)


def test_the_explicit_link_sets_the_step_limit(model):
    """Taken exactly along the step, the link's forces in all three directions leave no limit up to
    100 ms; its lateral and vertical forces each hold the limit near where it is when left explicit
    alone, and together take it past 50 ms; a stiffer lateral link lowers it."""
    base = cp.step_limit(model)
    assert cp.step_limit(model, exact=cp.link_channels("xyz")) is None
    assert cp.step_limit(model, exact=cp.link_channels("yz")) > 2.0 * base
    for alone in ("y", "z"):
        rest = cp.link_channels("xyz".replace(alone, ""))
        assert cp.step_limit(model, exact=rest) < 1.1 * base, alone
    stiff = cp.coupling_model(25.0, {"towball.stiffness_y": 2e5})
    assert cp.step_limit(stiff) < 0.7 * base


def test_the_coupling_command(capsys):
    assert cp.main(["--steps", "0.01,0.03"]) == 0
    out = capsys.readouterr().out
    assert "| 30 ms |" in out and "unstable" in out and "step limit" in out
    for bad in ("0.01,-1", "1e-300", "5"):
        assert cp.main(["--steps", bad]) == 2
        assert "--steps must be between" in capsys.readouterr().err
    assert cp.main(["--steps", "x"]) == 2 and "--steps: expected" in capsys.readouterr().err


def test_a_step_taken_again_with_interpolated_inputs_buys_no_wall_time(model):
    """Taking each step twice from its start (the inputs interpolated to the first pass's end values)
    more than doubles the limit, but not per pass: two passes at the new limit step the units as
    often per simulated second as one pass at the old. A third pass lowers the limit again: at
    such steps the iteration does not converge."""
    one, two, three = (cp.step_limit(model, passes=k) for k in (1, 2, 3))
    assert two > 2.0 * one
    assert two / 2.0 < 1.1 * one
    assert three < two


def _applied(**towball):
    import dataclasses
    from vehicle_physics import car, caravan, towball as tb
    out = {}
    for comp, cls in (("car", car.CarParameters), ("caravan", caravan.CaravanParameters),
                      ("towball", tb.TowballParameters)):
        base = cls.baseline()
        out[comp] = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    out["towball"].update(towball)
    return out


def test_the_link_limit_of_an_applied_parameter_set():
    base = cp.link_limit(_applied())                                 # the baseline: inside MaxStep
    assert base > 0.02
    assert cp.link_limit(_applied(stabiliser_moment=300.0)) == base  # friction: left out
    assert cp.link_limit({"car": {}, "driver": {}}) is None           # the car alone, another system
    with pytest.raises(ValueError, match="no such input channel: caravan.hitch_fq"):
        cp.step_map(cp.coupling_model(25.0), 0.01, exact=frozenset({("caravan", "hitch_fq")}))
    stiff = cp.link_limit(_applied(stiffness_y=2e5))
    # the same limit as the analysis finds, to its bisection's tolerance (2e-4 s)
    assert stiff == pytest.approx(cp.step_limit(cp.coupling_model(25.0, {"towball.stiffness_y": 2e5})), abs=2e-4)
    assert 0.012 < stiff < 0.016


def test_a_stiffer_link_caps_a_runs_steps_at_its_own_limit(build_dir, tmp_path, caplog):
    """With the link twice as stiff (limit 13.9 ms, under the .ssd's 20 ms) ECCO, which cannot reject a
    step, let the link ring (the link's lateral force 250 % of its peak off a 5 ms run) before its steps
    were capped at 0.9 of the computed limit; now it follows the 5 ms run."""
    import csv
    from caravan_cosim.cli import main
    stiff = [a for d in "xyz" for a in ("--set", f"towball.stiffness_{d}=2e5")]
    base = ["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--quiet", *stiff]
    assert main(base + ["--algorithm", "ecco", "--out", str(tmp_path / "ecco")]) == 0
    assert "steps are capped at 12.5 ms" in caplog.text
    stats = json.loads((tmp_path / "ecco" / "summary.json").read_text())["statistics"]
    assert stats["h_max"] <= 0.9 * 0.0139 + 1e-4
    assert main(base + ["--algorithm", "fixed", "--step", "0.005", "--out", str(tmp_path / "fixed")]) == 0

    def column(run, name):
        rows = list(csv.reader((tmp_path / run / "results.csv").open()))
        return np.array([float(r[rows[0].index(name)]) for r in rows[1:]])
    for name, tol in (("towball.articulation_angle", 0.01), ("towball.car_fy", 0.2)):
        ref = column("fixed", name)
        assert np.max(np.abs(column("ecco", name) - ref)) < tol * np.max(np.abs(ref)), name


def test_a_studys_run_steps_within_a_stiff_links_limit(build_dir):
    """The studies' fixed 10 ms step is past the limit of a link of 1e6 N/m (4.5 ms): such a case is
    run with a whole number of shorter steps per result interval, and its D is the oscillation's."""
    from analysis.sweep import run_point
    stiff = {f"towball.stiffness_{d}": 1e6 for d in "xyz"}
    point = run_point(build_dir / "CarCaravan.ssp", 25.0, overrides=stiff)
    assert point.completed and point.damping is not None
    baseline = run_point(build_dir / "CarCaravan.ssp", 25.0)
    assert point.damping == pytest.approx(baseline.damping, abs=0.03)


def test_only_a_changed_link_is_analysed(build_dir):
    """Whether the link differs from its FMU's defaults is read from the loaded system; the baseline
    (and a parameter set or setting that leaves the link) imports no linear analysis in a run."""
    import subprocess
    import sys
    from analysis.link_guard import link_changed
    from master.ssp_system import load_ssp
    for settings, changed in (({}, False), ({"towball.stabiliser_moment": 300.0}, False),
                              ({"caravan.sprung_mass": 900.0}, False), ({"towball.damping_y": 800.0}, True)):
        loaded = load_ssp(build_dir / "CarCaravan.ssp", "baseline", settings)
        try:
            assert link_changed(loaded) == changed, settings
        finally:
            loaded.system.close()
    probe = ("import sys, runpy; sys.argv = ['caravan-cosim', 'run', '--ssp', sys.argv[1], '--out', sys.argv[2], "
             "'--stop-time', '0.5', '--quiet']\n"
             "from caravan_cosim.cli import main\nassert main(sys.argv[1:]) == 0\n"
             "print('scipy' in sys.modules, 'analysis.coupling' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", probe, str(build_dir / "CarCaravan.ssp"), str(build_dir / "probe")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "False False"
