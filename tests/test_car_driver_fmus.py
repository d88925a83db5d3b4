"""The car and driver FMUs in fmpy: trim, state save/restore, bad input (validation: test_fmu_self_contained.py)."""
from ctypes import c_char_p, c_uint

import pytest
from fmpy import read_model_description


def test_car_parameters_are_described(fmu_dir):
    md = read_model_description(str(fmu_dir / "Car.fmu"))
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    for name in ("sprung_mass", "yaw_inertia", "wheelbase", "front_axle_to_cog", "steering_ratio",
                 "drag_coefficient", "tyre_file"):
        assert name in params and params[name].description, name


def test_car_trims_with_a_nose_load_and_restores_state_exactly(car):
    car.set(hitch_fz=545.6)
    car.init(initial_speed=25.0)
    torque = car.get("trim_drive_torque")[0]
    assert torque > 0.0   # drag needs drive
    car.set(drive_torque=torque)
    loads0 = car.get("wheel_load_3", "wheel_load_4", "hitch_z")
    t, h = 0.0, 0.01
    for _ in range(50):
        assert car.step(t, h)
        t += h
    loads1 = car.get("wheel_load_3", "wheel_load_4", "hitch_z")
    assert loads1 == pytest.approx(loads0, rel=1e-6, abs=1e-7)
    assert abs(car.get("yaw")[0]) < 1e-12 and car.get("speed")[0] == pytest.approx(25.0, rel=1e-6)
    state = car.fmu.getFMUstate()
    runs = []
    for _ in range(2):
        car.fmu.setFMUstate(state)
        car.set(steering_wheel_angle=0.3, drive_torque=torque, hitch_fz=545.6)
        seq = []
        for i in range(10):
            assert car.step(t + i * h, h)
            seq.append(car.get("yaw", "roll", "lateral_acceleration", "slip_angle_1"))
        runs.append(seq)
    assert runs[0] == runs[1] and abs(runs[0][-1][0]) > 1e-5
    car.fmu.freeFMUstate(state)


def test_car_bad_parameter_is_named(car):
    assert car.init_status(front_axle_to_cog=3.0) == 3   # longer than the wheelbase: fmi2Error
    assert not car.step(0.0, 0.01)
    assert any("front_axle_to_cog" in m for m in car.messages)


def test_car_nan_input_is_named(car):
    car.init()
    assert car.step(0.0, 0.01)
    car.set(steering_wheel_angle=float("nan"))
    assert not car.step(0.01, 0.01)
    assert any("steering_wheel_angle" in m for m in car.messages)


def test_driver_impulse_and_speed_control(driver):
    driver.set(steering_mode="impulse", steer_amplitude=1.0, steer_start=0.5, steer_duration=0.4,
               impulse_shape="half-sine", set_speed=20.0, final_set_speed=20.0, speed=20.0)
    driver.init()
    assert driver.get("steering_wheel_angle")[0] == 0.0
    t = 0.0
    peak = 0.0
    while t < 1.2:
        assert driver.step(t, 0.01)
        t += 0.01
        peak = max(peak, driver.get("steering_wheel_angle")[0])
    assert peak == pytest.approx(1.0, rel=1e-3)
    assert driver.get("steering_wheel_angle")[0] == 0.0
    # 0.5 m/s below the set speed: 500 N s/m x 0.5 m/s x wheel radius of drive torque
    driver.set(speed=19.5)
    radius = driver.fmu.getReal([driver.vr["wheel_radius"]])[0]
    assert driver.get("drive_torque")[0] == pytest.approx(500.0 * 0.5 * radius, rel=1e-9)


def test_driver_malformed_table_names_the_line(driver, tmp_path):
    table = tmp_path / "bad.csv"
    table.write_text("time_s,steering_wheel_angle_rad\n0,0\n1,abc\n")
    driver.set(steering_mode="table", steer_table_file=str(table))
    assert driver.init_status() == 3
    assert not driver.step(0.0, 0.01)
    assert any("bad.csv" in m and ":3" in m for m in driver.messages)


def test_driver_state_restore_is_exact(driver):
    driver.set(steering_mode="steer-pad", pad_radius=32.2, speed=10.0, set_speed=10.0)
    driver.init()
    state = driver.fmu.getFMUstate()
    runs = []
    for _ in range(2):
        driver.fmu.setFMUstate(state)
        seq = []
        for i in range(20):
            driver.set(x=10.0 * 0.01 * i, y=0.05 * i, yaw=0.01 * i, speed=10.0)
            assert driver.step(0.01 * i, 0.01)
            seq.append(driver.get("steering_wheel_angle", "drive_torque"))
        runs.append(seq)
    assert runs[0] == runs[1]
    driver.fmu.freeFMUstate(state)


def test_car_sub_step_follows_the_stability_limit_at_long_macro_steps(car):
    """20 ms macro steps are three times the RK4 limit of the wheel-spin / longitudinal-lag
    mode (6.3 ms): the car stays at its trim only because its sub-step is a fraction of it."""
    car.init(initial_speed=25.0, max_substep=0.05)
    car.set(drive_torque=car.get("trim_drive_torque")[0])
    t, h = 0.0, 0.02
    for _ in range(100):
        assert car.step(t, h)
        t += h
    assert car.get("speed")[0] == pytest.approx(25.0, abs=1e-3)
    assert abs(car.get("pitch_rate")[0]) < 1e-6


def test_substep_fraction_above_the_limit_is_refused_by_name(car):
    assert car.init_status(substep_stability_fraction=1.5) == 3
    assert not car.step(0.0, 0.01)
    assert any("substep_stability_fraction" in m and "<= 1.0" in m for m in car.messages)


@pytest.mark.parametrize("unit", ["car", "caravan", "towball", "driver"])
def test_a_hosts_bad_value_reference_is_a_logged_error_not_a_fatal_one(unit, request):
    # pythonfmu makes any Python exception in a get/set call fmi2Fatal (an unusable instance);
    # a host's unknown value reference or wrong type is the unit's error instead: logged by
    # name, the call fmi2Error (fmus/host_shim), NaN/0/"" read, the next step discarded, and the
    # instance still answers
    h = request.getfixturevalue(unit)
    h.init()
    assert h.step(0.0, 0.01)
    real_vr = next(v.valueReference for v in h.md.modelVariables if v.type == "Real")
    status, values = h.get_status("Real", [real_vr, 99999])
    assert status == 3 and values[1] != values[1]                    # NaN, never a made-up value
    assert h.get_status("Integer", [99999]) == (3, [0]) and h.get_status("String", [99999]) == (3, [b""])
    assert h.set_real_status([99999], [1.0]) == 3
    assert h.get_status("Integer", [real_vr]) == (3, [0])            # a Real read as an Integer
    output = next(v for v in h.md.modelVariables if v.type == "Real" and v.causality == "output")
    assert h.set_real_status([output.valueReference], [1.0]) == 3    # an output is no host's to set
    assert any(f"'{output.name}' is a variable of causality output, which a host cannot set" in m
               for m in h.messages)
    assert not any("'NoneType' object is not callable" in m for m in h.messages)   # no missing setter called
    assert any("unknown value reference 99999" in m for m in h.messages)
    real_name = next(v.name for v in h.md.modelVariables if v.valueReference == real_vr)
    assert any(f"fmi2GetInteger: value reference {real_vr} is '{real_name}', a Real, not an Integer" in m
               for m in h.messages)
    assert not any("Fatal" in m for m in h.messages)
    assert not h.step(0.01, 0.01)                                    # discarded, with the cause
    status, values = h.get_status("Real", [real_vr])
    assert status == 0 and all(v == v for v in values)              # still alive: the known variable reads


@pytest.mark.parametrize("unit", ["car", "caravan", "towball", "driver"])
def test_a_parameter_set_after_initialisation_is_refused_not_ignored(unit, request):
    # every parameter is fixed (FMI 2.0 2.2.7, 4.2.4): a set in step mode was fmi2OK and read back the
    # new value, while the run went on with the old one
    h = request.getfixturevalue(unit)
    h.init()
    assert h.step(0.0, 0.01)
    param = next(v for v in h.md.modelVariables if v.causality == "parameter" and v.type == "Real")
    before = h.fmu.getReal([param.valueReference])[0]
    assert h.set_real_status([param.valueReference], [2.0 * before + 1.0]) == 3          # fmi2Error
    assert any(f"'{param.name}' is a fixed parameter" in m for m in h.messages)
    assert h.fmu.getReal([param.valueReference])[0] == before                          # not taken
    text = next((v for v in h.md.modelVariables if v.causality == "parameter" and v.type == "String"), None)
    if text is not None:
        vr = (c_uint * 1)(text.valueReference)
        assert h.fmu.dll.fmi2SetString(h.fmu.component, vr, 1, (c_char_p * 1)(b"bogus")) == 3
    # after fmi2Reset the parameters are the host's to set again
    h.fmu.reset()
    assert h.set_real_status([param.valueReference], [before]) == 0


@pytest.mark.parametrize("unit", ["car", "caravan", "towball", "driver"])
def test_the_start_values_are_the_fmus_own_values_to_the_last_bit(unit, request):
    # a host that applies the start values (and the .ssv files, copied from them) runs the FMU's own
    # defaults: pythonfmu wrote 16 digits (1.047197551196598 for 1.0471975511965976); read from
    # initialization mode on (before it an FMU has no values to give, FMI 2.0 4.2.4)
    h = request.getfixturevalue(unit)
    reals = [v for v in h.md.modelVariables if v.type == "Real" and v.start is not None]
    h.fmu.setupExperiment(startTime=0.0)
    h.fmu.enterInitializationMode()
    held = h.fmu.getReal([v.valueReference for v in reals])
    assert [float(v.start) for v in reals] == held


def test_a_host_asking_for_model_exchange_gets_no_instance(fmu_dir, tmp_path):
    # the FMUs declare co-simulation only (FMI 2.0 2.1.5): pythonfmu instantiated one anyway
    import ctypes
    from pathlib import Path
    from fmpy import extract
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    md = read_model_description(str(fmu_dir / "Towball.fmu"))
    root = Path(extract(str(fmu_dir / "Towball.fmu"), unzipdir=str(tmp_path)))
    lib = ctypes.CDLL(str(root / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"))
    lib.fmi2Instantiate.restype = ctypes.c_void_p
    said = []
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: said.append(msg.decode()))
    uri = (root / "resources").as_uri().encode()
    for fmu_type, expected in ((0, None), (1, "instance")):        # fmi2ModelExchange, fmi2CoSimulation
        c = lib.fmi2Instantiate(b"towball", fmu_type, md.guid.encode(), uri, ctypes.byref(callbacks), 0, 0)
        assert (c is None) == (expected is None)
        if c is not None:
            lib.fmi2FreeInstance(ctypes.c_void_p(c))
    assert any("co-simulation only" in m and "fmuType 0" in m for m in said)
