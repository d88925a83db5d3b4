"""The vehicles' internal integrator (`integrator` = ros34pw2-stiff | rk4 | ros2 | ros34pw2) in the
full co-simulation.

Measured (benchmarks/bench_integrators.py, 10 s impulse at 25 m/s, fixed 10 ms): the articulation
angle deviates from the monolithic reference by 0.11 % of its peak with ros34pw2-stiff, rk4 and
ros34pw2 (the coupling error dominates), 1.5 % with ros2. The bounds below are about 3x those.
"""
import numpy as np
import pytest

from master.algorithms import AlgorithmSettings, run_cosimulation
from master.monolithic import MonolithicSystem, run_monolithic
from master.scenarios import Scenario, scenario_parameters
from master.ssp_system import algorithm_settings, load_ssp
from vehicle_physics import caravan as cv
from vehicle_physics.parameters import ParameterError

STOP = 4.0
SIGNAL = "towball.articulation_angle"


def _run(build_dir, integrator, settings_of, speed=25.0, **extra):
    p = scenario_parameters(Scenario(name="impulse", speed=speed, stop_time=STOP))
    p.update({"car.integrator": integrator, "caravan.integrator": integrator, **extra})
    loaded = load_ssp(build_dir / "CarCaravan.ssp", "baseline", p)
    try:
        r = run_cosimulation(loaded.system, settings_of(loaded), 0.0, STOP, 0.01, [SIGNAL])
    finally:
        loaded.system.close()
    assert r.completed, r.end_reason
    return r, loaded


@pytest.fixture(scope="module")
def reference(build_dir):
    _, loaded = _run(build_dir, "rk4", lambda ld: AlgorithmSettings("fixed", step=0.01))
    return run_monolithic(MonolithicSystem.from_parameters(loaded.parameters), STOP, 0.01, [SIGNAL])[SIGNAL]


@pytest.mark.parametrize("integrator,bound", [("ros34pw2-stiff", 0.004), ("rk4", 0.004), ("ros34pw2", 0.004),
                                              ("ros2", 0.05)])
def test_each_integrator_meets_the_monolithic_reference_at_10_ms(build_dir, reference, integrator, bound):
    r, _ = _run(build_dir, integrator, lambda ld: AlgorithmSettings("fixed", step=0.01))
    peak = np.max(np.abs(reference))
    assert peak > 0.01
    assert np.max(np.abs(r[SIGNAL] - reference)) < bound * peak


def test_the_stiff_mode_scheme_needs_rk4_while_a_wheel_is_off_the_road(build_dir):
    """At 30 m/s the impulse lifts the caravan's right wheel (from 1.9 s in the reference). Stepping
    through that with the trim's stiff modes alone (unloaded_tyre_fraction 0) leaves the reference;
    handing those steps to RK4 (the default 0.6) keeps rk4's accuracy."""
    fixed = lambda ld: AlgorithmSettings("fixed", step=0.01)
    errors = {}
    for fraction in (0.0, 0.6):
        extra = {"car.unloaded_tyre_fraction": fraction, "caravan.unloaded_tyre_fraction": fraction}
        r, loaded = _run(build_dir, "ros34pw2-stiff", fixed, speed=30.0, **extra)
        ref = run_monolithic(MonolithicSystem.from_parameters(loaded.parameters), STOP, 0.01, [SIGNAL])[SIGNAL]
        errors[fraction] = np.max(np.abs(r[SIGNAL] - ref)) / np.max(np.abs(ref))
    assert errors[0.6] < 0.004
    assert errors[0.0] > 3.0 * errors[0.6], errors


def test_the_stiff_mode_scheme_is_rk4_where_one_stable_rk4_substep_covers_the_step(build_dir):
    """At 2 ms both vehicles' RK4 takes one sub-step (its stable one is 3.8 ms): ros34pw2-stiff
    then steps with RK4, bit for bit; at 10 ms it does not."""
    runs = {(integ, h): _run(build_dir, integ, lambda ld, h=h: AlgorithmSettings("fixed", step=h))[0][SIGNAL]
            for integ in ("ros34pw2-stiff", "rk4") for h in (0.002, 0.01)}
    assert np.array_equal(runs["ros34pw2-stiff", 0.002], runs["rk4", 0.002])
    assert not np.array_equal(runs["ros34pw2-stiff", 0.01], runs["rk4", 0.01])


@pytest.mark.parametrize("integrator", ["ros34pw2-stiff", "ros34pw2"])
def test_a_rosenbrock_run_with_rollbacks_is_reproducible(build_dir, integrator):
    """Adaptive runs restore states after rejected steps; two such runs agree bit for bit. (That a
    restore is exact, also after serialising, is test_caravan_towball_fmus' state test, per integrator.)"""
    settings = lambda ld: algorithm_settings(ld.system, "adaptive", 0.001, None, applied=ld.parameters)
    a, _ = _run(build_dir, integrator, settings)
    b, _ = _run(build_dir, integrator, settings)
    assert a.stats["rejected_steps"] > 0
    assert np.array_equal(a[SIGNAL], b[SIGNAL])


def test_an_unknown_integrator_is_named():
    with pytest.raises(ParameterError, match="'integrator' must be one of rk4, ros2, ros34pw2"):
        cv.CaravanModel(cv.CaravanParameters.baseline().replace(integrator="euler"))
