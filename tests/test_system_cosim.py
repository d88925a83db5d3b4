"""The car-caravan system in co-simulation: trim, accuracy against the monolithic reference, SSP."""
import math

import numpy as np
import pytest

from master.algorithms import AlgorithmSettings, run_cosimulation
from master.monolithic import MonolithicSystem, run_monolithic
from master.scenarios import Scenario, scenario_parameters
from master.system_description import SYSTEMS
from master.ssp_system import algorithm_settings, load_ssp
from master.ssp_sets import SSP_SOURCE_DIR
from master.ssp_write import write_ssp_sources


def _load(build_dir, scenario, parameter_set="baseline", **extra):
    params = scenario_parameters(scenario)
    params.update(extra)
    return load_ssp(build_dir / f"{scenario.system}.ssp", parameter_set, params)


def test_committed_ssp_sources_match_the_fmus(build_dir, tmp_path):
    """ssp/ (the .ssd files and .ssv parameter sets) is what the build writes from the FMUs."""
    write_ssp_sources(build_dir / "fmus", tmp_path)
    for system in SYSTEMS:
        rel = f"{system}/SystemStructure.ssd"
        assert (tmp_path / rel).read_text() == (SSP_SOURCE_DIR / rel).read_text(), rel
    generated = sorted(f.name for f in (tmp_path / "resources").glob("*.ssv"))
    committed = sorted(f.name for f in (SSP_SOURCE_DIR / "resources").glob("*.ssv"))
    assert generated and generated == committed
    for name in generated:
        assert (tmp_path / "resources" / name).read_text() == (SSP_SOURCE_DIR / "resources" / name).read_text(), name


def test_parameter_set_reaches_the_fmu(build_dir):
    s = Scenario(name="straight", speed=20.0, stop_time=1.0)
    loaded = _load(build_dir, s, "condition3")
    try:
        caravan = loaded.system.units["caravan"]
        assert caravan.get("cog_height") == pytest.approx(1.11)
        assert caravan.get("roll_inertia") == pytest.approx(490.0)
        assert loaded.system.units["car"].get("initial_speed") == pytest.approx(20.0)
    finally:
        loaded.system.close()


def test_straight_running_starts_in_steady_state(build_dir):
    s = Scenario(name="straight", speed=25.0, stop_time=10.0)
    loaded = _load(build_dir, s)
    names = ["car.hitch_z", "caravan.hitch_z", "car.bounce", "caravan.bounce", "car.y", "caravan.y",
             "car.yaw", "caravan.yaw", "towball.articulation_angle", "car.speed", "caravan.tyre_load_1"]
    try:
        r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=5e-3), 0.0, 10.0, 0.1, names)
    finally:
        loaded.system.close()
    assert r.completed
    for n in ("car.hitch_z", "caravan.hitch_z", "car.bounce", "caravan.bounce"):
        assert np.ptp(r[n]) < 1e-4, n
    for n in ("car.y", "caravan.y", "car.yaw", "caravan.yaw", "towball.articulation_angle"):
        assert np.max(np.abs(r[n])) < 1e-9, n
    assert np.ptp(r["car.speed"]) < 1e-6
    assert r["caravan.tyre_load_1"][0] == pytest.approx(3700.8, rel=5e-3)


@pytest.fixture(scope="module")
def impulse_reference(build_dir):
    s = Scenario(name="impulse", speed=25.0, stop_time=10.0)
    loaded = _load(build_dir, s)
    loaded.system.close()
    ref = run_monolithic(MonolithicSystem.from_parameters(loaded.parameters), 10.0, 0.01,
                         ["towball.articulation_angle"], rtol=1e-7, atol=1e-9)
    assert ref.completed
    return s, ref["towball.articulation_angle"]


def _impulse_error(build_dir, s, ref, settings_of, **extra):
    loaded = _load(build_dir, s, **extra)
    try:
        settings = settings_of(loaded.system)
        r = run_cosimulation(loaded.system, settings, 0.0, 10.0, 0.01, ["towball.articulation_angle"])
    finally:
        loaded.system.close()
    assert r.completed
    err = np.max(np.abs(r["towball.articulation_angle"] - ref)) / np.max(np.abs(ref))
    return err, r.stats["macro_steps"]


HELD_INPUTS = {"car.input_extrapolation": 0.0, "caravan.input_extrapolation": 0.0}


def test_adaptive_master_error_follows_its_tolerance(build_dir, impulse_reference):
    """Impulse at 25 m/s against the monolithic reference: the adaptive master's articulation
    error (in percent of its peak) stays below its tolerance and falls with it, and it
    measures the defect the receivers make: with the vehicles extrapolating their inputs it
    uses the second-order estimate, with held inputs the zero-order-hold one."""
    s, ref = impulse_reference
    err_10, steps_10 = _impulse_error(build_dir, s, ref, lambda sys: algorithm_settings(sys, "adaptive", tolerance=0.1))
    err_1, steps_1 = _impulse_error(build_dir, s, ref, lambda sys: algorithm_settings(sys, "adaptive", tolerance=0.01))
    assert err_1 < 0.01 and err_10 < 0.1
    assert err_1 < err_10 and steps_1 >= steps_10
    loaded = _load(build_dir, s)
    try:
        assert algorithm_settings(loaded.system, "adaptive").error_estimator == "extrapolated"
    finally:
        loaded.system.close()
    loaded = _load(build_dir, s, **HELD_INPUTS)
    try:
        assert algorithm_settings(loaded.system, "adaptive", applied=loaded.parameters).error_estimator == "zoh"
    finally:
        loaded.system.close()


@pytest.mark.parametrize("extra, order", [({}, 2), (HELD_INPUTS, 1)], ids=["extrapolated", "held"])
def test_fixed_step_error_falls_with_the_coupling_order(build_dir, impulse_reference, extra, order):
    """Halving a fixed step divides the error by 2**order: inputs extrapolated linearly from the
    last two communication points make the coupling second order, held inputs first order."""
    s, ref = impulse_reference
    errs = [_impulse_error(build_dir, s, ref, lambda sys, h=h: AlgorithmSettings("fixed", step=h), **extra)[0]
            for h in (1e-2, 5e-3)]
    assert 0.8 * 2 ** order < errs[0] / errs[1] < 1.25 * 2 ** order


def _understeer_gradient(build_dir, system):
    """Steer-pad (DRIV2) on 32.2 m while the speed rises 5 -> 12 m/s over 20 s: slope of the
    road-wheel steer (steering-wheel angle / ratio) less the kinematic steer l/R = l r / u, over
    lateral acceleration [rad per m/s^2] (SAE J266: the driver's radius drifts by about a metre over
    the ramp, which the raw slope of the steer would count as understeer, by 30 %)."""
    s = Scenario(name="steer-pad", speed=5.0, final_speed=12.0, ramp_time=20.0, stop_time=22.0, system=system)
    params = scenario_parameters(s)
    if system == "CarAlone":
        params = {k: v for k, v in params.items() if k.split(".")[0] in ("car", "driver")}
    loaded = load_ssp(build_dir / f"{system}.ssp", "baseline", params)
    try:
        r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=5e-3), 0.0, 22.0, 0.1,
                             ["driver.steering_wheel_angle", "car.lateral_acceleration", "driver.radial_error",
                              "car.yaw_rate", "car.speed"])
        ratio = loaded.system.units["car"].get("steering_ratio")
        wheelbase = loaded.system.units["car"].get("wheelbase")
    finally:
        loaded.system.close()
    assert r.completed
    keep = (r.time > 6.0) & (r.time < 21.0)
    assert np.max(np.abs(r["driver.radial_error"][keep])) < 1.0   # the driver holds the circle
    kinematic = wheelbase * r["car.yaw_rate"][keep] / r["car.speed"][keep]
    steer = r["driver.steering_wheel_angle"][keep] / ratio - kinematic
    return np.polyfit(r["car.lateral_acceleration"][keep], steer, 1)[0]


def test_car_understeers_and_less_so_with_the_caravan(build_dir):
    """Thesis §6.4 / fig. 6.38: the car alone understeers; the caravan's nose load on the ball
    unloads the front axle and the combination understeers less."""
    alone = _understeer_gradient(build_dir, "CarAlone")
    combined = _understeer_gradient(build_dir, "CarCaravan")
    print(f"understeer gradient: {math.degrees(alone) * 9.81:.2f} deg/g alone, "
          f"{math.degrees(combined) * 9.81:.2f} deg/g with the caravan")
    assert alone > 0.0
    assert combined < 0.95 * alone


def test_interface_document_matches_the_fmus(build_dir):
    from fmus.interface_doc import interface_markdown
    from pathlib import Path
    doc = Path(__file__).resolve().parent.parent / "docs" / "interface.md"
    assert interface_markdown(build_dir / "fmus") == doc.read_text()


def test_variable_steps_stay_within_the_systems_coupling_limit(build_dir, impulse_reference):
    """With results only every 50 ms nothing but the system's stated step limit (its .ssd's
    MaxStep, 20 ms) holds ECCO, which cannot reject a step, inside the coupling's stability:
    without it the link rings and the articulation is off by over 20 % of its peak."""
    s, ref = impulse_reference
    loaded = _load(build_dir, s)
    try:
        assert loaded.system.max_step == pytest.approx(SYSTEMS["CarCaravan"].max_step)
        settings = algorithm_settings(loaded.system, "ecco")
        assert settings.h_max == loaded.system.max_step
        # an initial step beyond the limit starts at it; a fixed step is the user's to choose
        assert algorithm_settings(loaded.system, "adaptive", step=0.05).step == loaded.system.max_step
        fixed = algorithm_settings(loaded.system, "fixed", step=0.03)
        assert fixed.step == 0.03 and fixed.h_max is None
        r = run_cosimulation(loaded.system, settings, 0.0, 10.0, 0.05, ["towball.articulation_angle"])
    finally:
        loaded.system.close()
    assert r.completed and r.stats["h_max"] <= loaded.system.max_step + 1e-12
    err = np.max(np.abs(r["towball.articulation_angle"] - ref[::5])) / np.max(np.abs(ref))
    assert err < 0.01


def test_the_drivers_knowledge_of_the_car_follows_a_changed_car_unless_set_itself(build_dir):
    """The steer-pad feed-forward assumes the car's wheelbase and steering ratio, the speed controller
    the car's tyre radius: a car changed with --set takes the driver's model of it along (it kept
    the Sierra's 2.61 m); a driver's value set as well is the user's."""
    s = Scenario(name="steer-pad", speed=5.0, stop_time=1.0)
    loaded = load_ssp(build_dir / "CarCaravan.ssp", "baseline", {"car.wheelbase": 2.8, "car.steering_ratio": 16.0},
                      scenario_parameters(s))
    try:
        driver = loaded.system.units["driver"]
        assert driver.get("pad_feedforward_wheelbase") == 2.8 and driver.get("pad_feedforward_ratio") == 16.0
        assert driver.get("wheel_radius") == pytest.approx(0.298)            # the car's radius not changed
    finally:
        loaded.system.close()
    loaded = load_ssp(build_dir / "CarAlone.ssp", "baseline",
                      {"car.tyre_free_radius": 0.31, "driver.wheel_radius": 0.3, "car.wheelbase": 2.7})
    try:
        driver = loaded.system.units["driver"]
        assert driver.get("wheel_radius") == pytest.approx(0.3) and driver.get("pad_feedforward_wheelbase") == 2.7
        # the user's own change, not a scenario's: nothing said of settings skipped or bindings replaced
        assert loaded.skipped_settings == () and loaded.replaced_bindings == ()
    finally:
        loaded.system.close()
