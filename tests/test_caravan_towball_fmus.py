"""The caravan and tow-ball FMUs in fmpy: equilibrium, state save/restore, bad input (validation: test_fmu_self_contained.py)."""
import math

import pytest


def test_every_appendix_f_quantity_is_a_described_parameter(fmu_dir):
    from fmpy import read_model_description
    md = read_model_description(str(fmu_dir / "Caravan.fmu"))
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    for name in ("sprung_mass", "unsprung_mass", "yaw_inertia", "pitch_inertia", "roll_inertia",
                 "cog_height", "hitch_to_axle", "hitch_to_cog", "suspension_track", "tyre_track",
                 "spring_rate", "damping_rate", "tyre_vertical_stiffness", "tyre_free_radius",
                 "lateral_relaxation_length", "cornering_stiffness_scale", "tyre_file"):
        assert name in params and params[name].description
    assert float(params["sprung_mass"].start) == 762.1


@pytest.mark.parametrize("integrator", ["ros34pw2-stiff", "rk4", "ros34pw2", "ros2"])
def test_caravan_runs_in_equilibrium_and_restores_state_exactly(caravan, integrator):
    caravan.init(initial_speed=25.0, integrator=integrator)
    nose = caravan.get("static_nose_load")[0]
    caravan.set(hitch_fz=-nose)
    t, h = 0.0, 0.01
    for _ in range(20):
        assert caravan.step(t, h)
        t += h
    loads = caravan.get("tyre_load_1", "tyre_load_2")
    assert loads[0] == pytest.approx(3700.8, rel=5e-3) and loads[1] == pytest.approx(loads[0], rel=1e-12)
    assert abs(caravan.get("yaw")[0]) < 1e-12
    # Save, run on with a side force, restore, repeat: bit-identical.
    state = caravan.fmu.getFMUstate()
    caravan.set(hitch_fy=300.0)
    names = ("yaw", "roll", "hitch_y", "tyre_fy_1")
    first = []
    for i in range(10):
        assert caravan.step(t + i * h, h)
        first.append(caravan.get(*names))
    caravan.fmu.setFMUstate(state)
    assert abs(caravan.get("yaw")[0]) < 1e-12
    caravan.set(hitch_fy=300.0)   # the saved state holds the inputs of its time too
    second = []
    for i in range(10):
        assert caravan.step(t + i * h, h)
        second.append(caravan.get(*names))
    assert first == second and abs(first[-1][0]) > 1e-6
    # Serialised state too.
    blob = caravan.fmu.serializeFMUstate(state)
    read_back = caravan.fmu.deSerializeFMUstate(blob)
    assert caravan.fmu.serializeFMUstate(read_back) == blob   # a state read back serialises again
    caravan.fmu.setFMUstate(read_back)
    caravan.set(hitch_fy=300.0)
    assert caravan.step(t, h) and caravan.get(*names) == first[0]
    caravan.fmu.freeFMUstate(state)


def test_bad_parameter_is_reported_by_name_and_instance_can_be_freed(caravan):
    assert caravan.init_status(sprung_mass=-5.0) == 3      # fmi2ExitInitializationMode: fmi2Error
    assert not caravan.step(0.0, 0.01)
    assert any("sprung_mass" in m for m in caravan.messages)


def test_fmpys_simulate_fmu_without_logging_reports_a_refused_parameter(fmu_dir):
    # simulate_fmu instantiates with loggingOn = fmi2False: it used to return two rows of zeros in
    # silence; the FMU's binary (fmus/host_shim) passes errors on and fails the call that logged one
    from fmpy import simulate_fmu
    from fmpy.fmi1 import FMICallException
    messages = []

    def logger(component, instance, status, category, message):
        messages.append((status, message.decode()))

    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode failed with status 3"):
        simulate_fmu(str(fmu_dir / "Caravan.fmu"), stop_time=0.1, start_values={"yaw_inertia": -5.0},
                     logger=logger)
    assert any(status == 3 and "parameter 'yaw_inertia' must be > 0" in m for status, m in messages)
    messages.clear()
    rows = simulate_fmu(str(fmu_dir / "Caravan.fmu"), stop_time=0.1, logger=logger)
    assert len(rows) > 2 and messages == []           # a good run: nothing said, every step taken


def test_a_discarded_step_leaves_the_outputs_of_the_last_successful_time(fmu_dir):
    """A side force the caravan alone cannot take rolls it over: the step that rolls it is
    discarded, so what a host reads afterwards is the state at the last successful time (it
    used to be the state past the roll-over limit, with NaN accelerations and tyre forces)."""
    import numpy as np
    from fmpy import simulate_fmu
    rows = simulate_fmu(str(fmu_dir / "Caravan.fmu"), stop_time=2.0, start_values={"hitch_fy": 3000.0},
                        output=["roll", "lateral_acceleration", "tyre_load_2", "tyre_fy_2", "hitch_y"],
                        logger=lambda *a: None)
    last, before = rows[-1], rows[-2]
    assert last["time"] < 1.0                                     # it stopped at the roll-over
    assert all(np.isfinite(last[n]) for n in rows.dtype.names)
    assert all(last[n] == before[n] for n in rows.dtype.names)    # the row of the last successful step
    assert abs(last["roll"]) <= 0.35                              # inside max_roll_angle, never past it


@pytest.mark.parametrize("fmu,start,needle", [
    # the caravan's nose pulled down by 100 kN: it pitches over, it used to run on 1.9 km below ground
    ("Caravan.fmu", {"hitch_fz": 1.0e5}, "caravan pitch angle -2"),
    # the car under 50 kN m of drive torque: it used to turn eleven back-flips in 5 s
    ("Car.fmu", {"drive_torque": 5.0e4}, "car pitch angle 2"),
])
def test_a_vehicle_that_pitches_over_stops_with_the_reason(fmu_dir, fmu, start, needle):
    from fmpy import simulate_fmu
    messages = []
    rows = simulate_fmu(str(fmu_dir / fmu), stop_time=5.0, start_values=start, output=["pitch"],
                        logger=lambda c, i, status, cat, m: messages.append(m.decode()))
    assert rows["time"][-1] < 1.0 and abs(rows["pitch"][-1]) <= 0.35      # stopped, inside the limit
    assert any(needle in m and "exceeds max_pitch_angle (20.1 deg): pitch-over" in m for m in messages)
    with pytest.raises(Exception, match="status 3"):
        simulate_fmu(str(fmu_dir / fmu), stop_time=0.1, start_values={"max_pitch_angle": 0.0},
                     logger=lambda *a: None)


def test_a_hosts_mistake_in_initialisation_mode_is_an_error_at_once_and_still_stands_when_it_leaves(caravan):
    # a rebuild's error there is provisional (a later setting may mend it: a warning until the mode ends);
    # an unknown value reference is the host's mistake: fmi2Error from that call (it was fmi2OK), and no
    # later setting clears it
    caravan.fmu.setupExperiment(startTime=0.0)
    caravan.fmu.enterInitializationMode()
    assert caravan.set_real_status([99999], [1.0]) == 3
    status, values = caravan.get_status("Real", [99999])
    assert status == 3 and values[0] != values[0]                    # and read: an error, NaN
    caravan.set(yaw_inertia=-5.0)                                    # a value it refuses: said, not yet failed
    assert caravan.get_status("Real", [caravan.vr["roll"]])[0] == 0
    assert any("must be > 0" in m for m in caravan.messages)
    caravan.set(yaw_inertia=2000.0)                                  # a rebuild that succeeds
    from fmpy.fmi1 import FMICallException
    with pytest.raises(FMICallException, match="status 3"):
        caravan.fmu.exitInitializationMode()
    assert any("cannot leave initialisation mode" in m and "unknown value reference 99999" in m
               for m in caravan.messages)
    assert not caravan.step(0.0, 0.01)


def test_no_message_carries_a_percent_sign_a_printf_host_would_read(fmu_dir):
    # some hosts pass the message to printf as its format: an instance named with '%' crashed one
    from fmu_harness import FmuHandle
    h = FmuHandle(fmu_dir / "Caravan.fmu", "van%s%n")
    try:
        assert h.init_status(yaw_inertia=-5.0) == 3
        assert not h.step(0.0, 0.01)
        assert len(h.messages) >= 3 and not any("%" in m for m in h.messages)
        assert any("cannot leave initialisation mode: parameter 'yaw_inertia'" in m for m in h.messages)
    finally:
        h.close()


def test_after_a_refused_initialisation_a_reset_and_a_good_value_run(caravan):
    assert caravan.init_status(yaw_inertia=-5.0) == 3
    caravan.fmu.reset()                                   # back to the instantiated state (fmus/host_shim)
    assert caravan.init_status(yaw_inertia=1078.8) == 0
    assert caravan.step(0.0, 0.01)


def test_missing_tyre_file_is_reported(caravan):
    assert caravan.init_status(tyre_file="tyres/no_such_tyre.tir") == 3
    assert not caravan.step(0.0, 0.01)
    assert any("no_such_tyre.tir" in m for m in caravan.messages)


def test_a_tyre_file_that_disagrees_with_the_tyre_parameters_is_warned_once_as_initialisation_ends(
        caravan, tmp_path):
    """A tyre file stating another free radius than the caravan's tyre_free_radius: the wheel runs on
    the parameter, the file's radius enters the Magic Formula's moment arms; said once, in the
    model-warning category the master shows (the stand-in file agrees: nothing said)."""
    from master.units import MODEL_WARNING_CATEGORY
    from vehicle_physics.parameters import data_file
    assert MODEL_WARNING_CATEGORY in [getattr(c, "name", c) for c in caravan.md.logCategories]
    text = data_file("tyres/caravan_165R13_standin.tir").read_text()
    other = tmp_path / "other.tir"
    other.write_text(text.replace("UNLOADED_RADIUS          = 0.300", "UNLOADED_RADIUS          = 0.313"))
    assert caravan.init_status(tyre_file=str(other)) == 0 and caravan.step(0.0, 0.01)
    said = [(m, c) for m, c in zip(caravan.messages, caravan.categories) if "UNLOADED_RADIUS" in m]
    assert len(said) == 1 and said[0][1] == MODEL_WARNING_CATEGORY
    assert "'tyre_free_radius' is still the baseline's 0.3 m" in said[0][0]
    assert "states UNLOADED_RADIUS 0.313 m" in said[0][0]


def test_the_stand_in_tyre_files_agree_with_the_vehicles_tyre_parameters(caravan):
    assert caravan.init_status() == 0 and caravan.step(0.0, 0.01)
    assert not [m for m in caravan.messages if "states" in m]


def test_nan_input_is_reported_by_name(caravan):
    caravan.init()
    assert caravan.step(0.0, 0.01)
    caravan.set(hitch_fy=float("nan"))
    assert not caravan.step(0.01, 0.01)
    assert any("hitch_fy" in m for m in caravan.messages)


def test_towball_forces_follow_the_deflection(towball):
    towball.init(static_nose_load=545.6, car_hitch_x=1.0, caravan_hitch_x=1.0)
    assert towball.get("caravan_fz")[0] == pytest.approx(-545.6)
    assert towball.get("car_fz")[0] == pytest.approx(545.6)
    assert towball.step(0.0, 0.001)
    # Car ball 1 cm to the right of the coupling head, caravan yawed 0.1 rad.
    towball.set(car_hitch_y=0.01, caravan_yaw=0.1, car_yaw=0.1)
    k = towball.fmu.getReal([towball.vr["stiffness_y"]])[0]
    assert k == towball.fmu.getReal([towball.vr["stiffness_x"]])[0]
    fy = towball.get("caravan_fy")[0]
    fx = towball.get("caravan_fx")[0]
    # In caravan axes the 1 cm Y offset has components (0.01 sin 0.1, 0.01 cos 0.1).
    assert fx == pytest.approx(k * 0.01 * math.sin(0.1), rel=1e-9)
    assert fy == pytest.approx(k * 0.01 * math.cos(0.1), rel=1e-9)
    # Equal and opposite in the inertial frame: same yaw, so opposite in car axes too.
    assert towball.get("car_fy")[0] == pytest.approx(-fy, rel=1e-12)
    assert towball.get("articulation_angle")[0] == pytest.approx(0.0, abs=1e-15)


def test_stabiliser_moment_opposes_articulation_rate(towball):
    towball.init(stabiliser_moment=300.0, static_nose_load=500.0)
    assert towball.step(0.0, 0.001)
    towball.set(car_yaw_rate=0.2, caravan_yaw_rate=0.0)
    car_mz, caravan_mz = towball.get("car_mz", "caravan_mz")
    assert car_mz == pytest.approx(-300.0, rel=1e-6)
    assert caravan_mz == pytest.approx(300.0, rel=1e-6)


def test_malformed_tyre_file_names_the_line(caravan, tmp_path):
    from vehicle_physics.parameters import data_file
    lines = data_file("tyres/caravan_165R13_standin.tir").read_text().splitlines()
    bad_line = next(i for i, l in enumerate(lines) if l.strip().startswith("PKY1"))
    lines[bad_line] = "PKY1 = not-a-number"
    bad = tmp_path / "broken.tir"
    bad.write_text("\n".join(lines) + "\n")
    assert caravan.init_status(tyre_file=str(bad)) == 3
    assert not caravan.step(0.0, 0.01)
    msg = next(m for m in caravan.messages if "broken.tir" in m)
    assert f"line {bad_line + 1}" in msg and "internal error" not in msg


def test_caravan_alone_with_its_default_inputs_carries_its_nose_load(caravan):
    """The hitch_fz input starts at the static nose load (not 0): the caravan FMU run on its own
    with nothing connected stays level on its wheels."""
    caravan.init(initial_speed=20.0)
    assert caravan.get("hitch_fz")[0] == pytest.approx(-caravan.get("static_nose_load")[0], rel=1e-12)
    t, h = 0.0, 0.01
    for _ in range(100):
        assert caravan.step(t, h)
        t += h
    assert abs(caravan.get("bounce")[0]) < 1e-6 and abs(caravan.get("pitch")[0]) < 1e-6



def test_a_serialised_state_restores_into_a_fresh_instance_exactly(caravan, fmu_dir):
    """The default integrator's frozen stiff modes, hand-over load and sub-steps travel with a
    serialised state: a second instance, trimmed at another speed and another ball load (other
    stiff modes, another tyre load and so another RK4 hand-over load), continues bit for bit as
    the first."""
    from fmu_harness import FmuHandle
    other = FmuHandle(fmu_dir / "Caravan.fmu", "caravan_b")
    try:
        caravan.init(initial_speed=25.0)
        other.init(initial_speed=18.0, hitch_to_cog=2.9)   # static tyre load 3.4 instead of 3.7 kN
        nose = caravan.get("static_nose_load")[0]
        t, h = 0.0, 0.01
        caravan.set(hitch_fz=-nose, hitch_fy=400.0)
        for _ in range(30):
            assert caravan.step(t, h)
            t += h
        state = caravan.fmu.getFMUstate()
        blob = caravan.fmu.serializeFMUstate(state)
        other.fmu.setFMUstate(other.fmu.deSerializeFMUstate(blob))
        # the state carries the parameters it was built from (FMI: a state holds every variable)
        assert other.get("hitch_to_cog", "static_nose_load") == caravan.get("hitch_to_cog", "static_nose_load")
        names = ("yaw", "roll", "tyre_load_1", "tyre_fy_2")
        runs = []
        for unit in (caravan, other):
            # a hard kick: the right tyre unloads (1 kN up at the nose pitches it 13 deg; the 2.5 kN
            # this test once used pitched it 32 deg, past max_pitch_angle)
            unit.set(hitch_fz=-nose - 1000.0, hitch_fy=-900.0)
            out = []
            for i in range(40):
                assert unit.step(t + i * h, h)
                out.append(unit.get(*names))
            runs.append(out)
        assert runs[0] == runs[1]
        assert min(row[2] for row in runs[0]) < 0.6 * 3700.8   # the RK4 hand-over was exercised
        caravan.fmu.freeFMUstate(state)
    finally:
        other.close()


@pytest.mark.parametrize("fmu", ["Car.fmu", "Caravan.fmu", "Towball.fmu", "Driver.fmu"])
def test_every_output_is_calculated_and_an_initial_unknown(fmu_dir, fmu):
    """An output at t = 0 follows the parameters and inputs (the car's initial_speed, the caravan's
    ball load): it is initial="calculated", without a start, and listed in InitialUnknowns in the
    order of Outputs (FMI 2.0); declared "exact" with the default trim's value, a tool that starts
    from start values began from the wrong ones."""
    import zipfile
    from xml.etree import ElementTree
    with zipfile.ZipFile(fmu_dir / fmu) as zf:
        root = ElementTree.fromstring(zf.read("modelDescription.xml"))
    variables = list(root.iter("ScalarVariable"))
    outputs = [str(i) for i, v in enumerate(variables, start=1) if v.get("causality") == "output"]
    assert outputs and all(variables[int(i) - 1].get("initial") == "calculated"
                           and variables[int(i) - 1].find("Real").get("start") is None for i in outputs)
    listed = [u.get("index") for u in root.iterfind("ModelStructure/Outputs/Unknown")]
    initial = [u.get("index") for u in root.iterfind("ModelStructure/InitialUnknowns/Unknown")]
    assert listed == outputs and initial == outputs


@pytest.mark.parametrize("module,slave_name,physics", [("caravan_fmu.caravan_slave", "CaravanSlave", "caravan"),
                                                       ("car_fmu.car_slave", "CarSlave", "car")])
def test_an_angle_past_90_degrees_in_one_step_is_a_divergence_not_a_roll_over(module, slave_name, physics):
    """The roll-over and pitch-over limits (20 deg) are checked after every step: an angle beyond
    90 deg one step later is an integration that blew up (it read '8990338 deg ... roll-over' with a
    1.8 kg m2 caravan). A limit set above 90 deg is the user's: past it is a roll-over."""
    import importlib
    import types
    import numpy as np
    slave = getattr(importlib.import_module(module), slave_name)
    states = importlib.import_module(f"vehicle_physics.{physics}")
    limits = types.SimpleNamespace(max_roll_angle=0.35, max_pitch_angle=0.35)
    for index, event in ((states.ROLL, "roll-over"), (states.PITCH, "pitch-over")):
        x = np.zeros(max(states.ROLL, states.PITCH) + 1)
        x[index] = math.radians(25.0)
        assert f"deg): {event}, run stopped" in slave.check_state(limits, x, None)
        x[index] = -math.radians(100.0)
        said = slave.check_state(limits, x, None)
        assert "-100 deg" in said and f"diverged, not a {event}" in said
        x[index] = math.radians(10.0)
        assert slave.check_state(limits, x, None) is None
    x = np.zeros(max(states.ROLL, states.PITCH) + 1)
    x[states.ROLL] = math.radians(100.0)
    wide = types.SimpleNamespace(max_roll_angle=math.radians(95.0), max_pitch_angle=0.35)
    assert "roll-over, run stopped" in slave.check_state(wide, x, None)


def test_a_caravan_that_rolls_over_asks_to_end_the_run_and_a_rollback_takes_that_back(fmu_dir):
    """A discarded step is one the unit cannot take at any step size: fmi2Terminated says so (FMI 2.0
    4.2.3), so that a master ends at the last successful time instead of retrying smaller steps; a
    state set again takes it back (fmus/host_shim)."""
    from ctypes import byref, c_int
    from tests.fmu_harness import FmuHandle
    h = FmuHandle(fmu_dir / "Caravan.fmu", "caravan")
    try:
        h.init(hitch_fy=3000.0)
        terminated = c_int(-1)

        def asks_to_end():
            assert h.fmu.dll.fmi2GetBooleanStatus(h.fmu.component, 3, byref(terminated)) == 0
            return bool(terminated.value)
        t, state = 0.0, None
        while h.step(t, 0.01):
            state = h.fmu.getFMUstate()
            t += 0.01
            assert not asks_to_end() and t < 2.0
        assert asks_to_end() and any("roll-over" in m for m in h.messages)
        h.fmu.setFMUstate(state)
        assert not asks_to_end()
        # bytes that are no state of this FMU, with printf conversions in them: the host's mistake. pythonfmu
        # makes an exception in reading them fmi2Fatal and releases the instance's Python objects (freeing
        # it then crashed the process later, in a garbage collection): the unit reads them into a state
        # that fmi2SetFMUstate refuses, with the reason, and the instance goes on
        bad = b"%x%s%n\xff\xfe" * 4
        from ctypes import c_char, c_size_t, c_void_p
        out = c_void_p()
        assert h.fmu.dll.fmi2DeSerializeFMUstate(h.fmu.component, (c_char * len(bad)).from_buffer_copy(bad),
                                                 c_size_t(len(bad)), byref(out)) == 0
        assert h.fmu.dll.fmi2SetFMUstate(h.fmu.component, out) == 3
        assert any("the serialised state cannot be read (UnicodeDecodeError" in m for m in h.messages)
        assert h.fmu.dll.fmi2FreeFMUstate(h.fmu.component, byref(out)) == 0
        h.fmu.setFMUstate(state)                                       # a good state: it steps on
        assert h.step(t, 0.01) or any("roll-over" in m for m in h.messages[-2:])
    finally:
        h.close()


def test_a_value_refused_when_the_unit_leaves_initialisation_is_an_error_of_that_call(caravan):
    # set after the last rebuild (an input set between enter and exit, as fmpy's simulate_fmu does), the
    # refusal comes from the rebuild inside fmi2ExitInitializationMode: it stands, so that call fails
    from fmpy.fmi1 import FMICallException
    caravan.fmu.setupExperiment(startTime=0.0)
    caravan.fmu.enterInitializationMode()
    caravan.get("roll")                                  # a rebuild with good values
    caravan.set(yaw_inertia=-5.0)                        # then one it refuses, and no read before the exit
    with pytest.raises(FMICallException, match="status 3"):
        caravan.fmu.exitInitializationMode()
    assert any("must be > 0" in m for m in caravan.messages)


def test_a_state_of_another_unit_is_refused_before_any_of_it_is_applied(fmu_dir):
    # the car's state given to the caravan: refused with the reason, the caravan's own state untouched,
    # and, as for any error, no step until a good state is set again
    from tests.fmu_harness import FmuHandle
    car, van = FmuHandle(fmu_dir / "Car.fmu", "car"), FmuHandle(fmu_dir / "Caravan.fmu", "caravan")
    try:
        car.init()
        van.init()
        assert van.step(0.0, 0.01)
        good = van.fmu.getFMUstate()
        roll_before = van.get("roll")
        data = car.fmu.serializeFMUstate(car.fmu.getFMUstate())
        foreign = van.fmu.deSerializeFMUstate(data)
        from fmpy.fmi1 import FMICallException
        with pytest.raises(FMICallException, match="status 3"):
            van.fmu.setFMUstate(foreign)
        assert any("the state is not one of this unit's" in m for m in van.messages)
        assert van.get("roll") == roll_before
        assert not van.step(0.01, 0.01)                  # the error stands ...
        van.fmu.setFMUstate(good)                        # ... until a good state is set
        assert van.step(0.01, 0.01)
        # a serialised state of its own reads back and restores as before
        mine = van.fmu.deSerializeFMUstate(van.fmu.serializeFMUstate(good))
        van.fmu.setFMUstate(mine)
        assert van.step(0.01, 0.01)
    finally:
        car.close()
        van.close()
