"""The caravan's roll axis through the ball (`hitch_roll_model = through-ball`, docs/model.md) in the
co-simulation of the four FMUs: the link sees the drawbar's heading and gives its force in the
drawbar's axes, and the FMUs must meet the monolithic reference, which assembles the same cores."""
import numpy as np
import pytest

from master.algorithms import AlgorithmSettings, run_cosimulation
from master.monolithic import MonolithicSystem, run_monolithic
from master.scenarios import Scenario, scenario_parameters
from master.ssp_system import load_ssp

STOP = 4.0
SIGNAL = "towball.articulation_angle"


def _cosim(build_dir, hitch):
    p = scenario_parameters(Scenario(name="impulse", speed=25.0, stop_time=STOP))
    p["caravan.hitch_roll_model"] = hitch
    loaded = load_ssp(build_dir / "CarCaravan.ssp", "baseline", p)
    try:
        r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=0.01), 0.0, STOP, 0.01,
                             [SIGNAL, "caravan.yaw", "caravan.roll", "car.yaw"])
    finally:
        loaded.system.close()
    assert r.completed, r.end_reason
    return r, loaded.parameters


def test_the_fmus_meet_the_monolithic_reference_through_the_ball(build_dir):
    """10 ms steps against the reference at rtol 1e-7 (the default model's bound in
    test_integrator_choice is 0.4 % of the peak); the articulation is against the drawbar, whose
    heading is the frame's less sin(eps) times the roll, and the run differs from the horizontal
    axis' by far more than that bound."""
    r, applied = _cosim(build_dir, "through-ball")
    ref = run_monolithic(MonolithicSystem.from_parameters(applied), STOP, 0.01, [SIGNAL], rtol=1e-7, atol=1e-9)
    assert ref.completed
    peak = np.max(np.abs(ref[SIGNAL]))
    assert peak > 0.01
    assert np.max(np.abs(r[SIGNAL] - ref[SIGNAL])) < 0.004 * peak
    np.testing.assert_allclose(r[SIGNAL], r["car.yaw"] - r["caravan.yaw"], atol=1e-12)
    horizontal, _ = _cosim(build_dir, "roll-axis")
    assert np.max(np.abs(horizontal[SIGNAL] - r[SIGNAL])) > 0.05 * peak
    assert np.max(np.abs(r["caravan.roll"])) > 0.02


def test_the_linearised_damping_reads_the_same_articulation_as_the_fmus(build_dir):
    """A 20 deg impulse at 20 m/s lifts no wheel, so the co-simulated D and the linearised model's
    agree (measured: 0.146 and 0.145; the default's 0.200 and 0.200). Through the ball both must
    read the articulation against the drawbar: read against the frame's heading, the linearised
    D was 0.18 here."""
    from analysis.damping import thesis_damping
    from analysis.linear import combination, damping_row
    p = scenario_parameters(Scenario(name="impulse", speed=20.0, stop_time=10.0, amplitude_deg=20.0))
    p["caravan.hitch_roll_model"] = "through-ball"
    loaded = load_ssp(build_dir / "CarCaravan.ssp", "baseline", p)
    try:
        r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=0.01), 0.0, 10.0, 0.01, [SIGNAL])
    finally:
        loaded.system.close()
    after = r.time >= 1.0
    d_time = thesis_damping(r.time[after], r[SIGNAL][after])
    (d_linear,) = damping_row(lambda v: combination(v, {"caravan.hitch_roll_model": "through-ball"}), [20.0])
    (d_default,) = damping_row(lambda v: combination(v, {}), [20.0])
    assert d_time == pytest.approx(d_linear, abs=0.005)
    assert d_default - d_linear > 0.03
