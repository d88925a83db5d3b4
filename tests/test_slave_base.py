"""fmus/slave_base.py in process (no FMU build): outputs, state snapshots, feedthrough caching."""
import math

import pytest

from caravan_fmu.caravan_slave import CaravanSlave
from towball_fmu.towball_slave import TowballSlave


def _values(slave, *names):
    refs = {v.name: vr for vr, v in slave.vars.items()}
    return slave.get_real([refs[n] for n in names])


def _set(slave, **values):
    """As a host does it: through fmi2SetReal (the variables' setters)."""
    refs = {v.name: vr for vr, v in slave.vars.items()}
    slave.set_real([refs[n] for n in values], list(values.values()))


def _initialised(cls, **settings):
    slave = cls(instance_name="unit")
    for name, value in settings.items():
        setattr(slave, name, value)
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    return slave


class _LinkWithoutDeflectionZ(TowballSlave):
    def update_outputs(self):
        super().update_outputs()
        self._values = {k: v for k, v in self._values.items() if k != "deflection_z"}


def test_an_output_the_unit_did_not_compute_is_an_error_and_nan_never_a_silent_zero():
    slave = _initialised(_LinkWithoutDeflectionZ)
    assert math.isnan(_values(slave, "deflection_z")[0])
    assert any("output 'deflection_z' was not computed" in m.msg for m in slave.log_queue)
    assert not slave.do_step(0.0, 0.01)            # the unit is in error: it discards


def test_saving_a_state_reads_no_variable_and_restoring_it_is_exact():
    slave = _initialised(CaravanSlave, initial_speed=20.0)
    _set(slave, hitch_fy=200.0)
    calls = []
    for var in slave.vars.values():
        getter = var.getter
        var.getter = (lambda g=getter, n=var.name: (calls.append(n), g())[1])
    state = slave._get_fmu_state()
    assert calls == []        # a snapshot of references, not a walk over every getter
    for k in range(5):
        assert slave.do_step(0.01 * k, 0.01)
    first = _values(slave, "yaw", "roll", "tyre_fy_1")
    slave._set_fmu_state(state)
    assert slave.hitch_fy == 200.0
    for k in range(5):
        assert slave.do_step(0.01 * k, 0.01)
    assert _values(slave, "yaw", "roll", "tyre_fy_1") == first and abs(first[0]) > 1e-7


def test_result_outputs_are_computed_once_on_demand_and_from_the_step_inputs():
    slave = _initialised(CaravanSlave, initial_speed=20.0)
    _set(slave, hitch_fy=300.0)
    assert slave.do_step(0.0, 0.01)
    assert "tyre_fy_1" not in slave._values and "yaw" in slave._values   # only the state outputs so far
    fy = _values(slave, "tyre_fy_1")[0]
    _set(slave, hitch_fy=-5000.0)                     # a new input does not change the step's results
    assert _values(slave, "tyre_fy_1")[0] == fy and fy != 0.0


def test_feedthrough_outputs_follow_each_input_change_and_only_then():
    slave = _initialised(TowballSlave)
    assert slave.do_step(0.0, 0.01)       # the link's rest offset is frozen from here on
    updates = []
    original = slave.update_outputs
    slave.update_outputs = lambda: (updates.append(1), original())[1]
    _values(slave, "car_fx", "car_fy", "car_fz")
    _values(slave, "car_fy", "caravan_fy")
    assert updates == [1]                 # once after the step, not once per read
    _set(slave, caravan_hitch_y=0.001)
    fy = _values(slave, "car_fy", "caravan_fy", "car_fx")
    assert len(updates) == 2 and fy[0] != 0.0 and fy[0] == pytest.approx(-fy[1], rel=1e-12)


def test_each_unit_publishes_exactly_the_outputs_its_physics_declares():
    """The output tables live beside the physics (vehicle_physics.*_OUTPUTS); the FMU publishes
    them, and after a step every one of them has a finite value computed by the unit."""
    from car_fmu.car_slave import CarSlave
    from driver_fmu.driver_slave import DriverSlave
    from vehicle_physics import car, caravan, driver, towball
    for cls, declared in ((CarSlave, car.CAR_OUTPUTS), (CaravanSlave, caravan.CARAVAN_OUTPUTS),
                          (TowballSlave, towball.LINK_OUTPUTS), (DriverSlave, driver.DRIVER_OUTPUTS)):
        slave = _initialised(cls)
        published = [v.name for v in slave.vars.values() if v.causality.name == "output"]
        assert published == [name for name, _, _ in declared], cls.__name__
        assert slave.do_step(0.0, 0.01), slave.log_queue[-1:]
        values = _values(slave, *published)
        assert all(math.isfinite(v) for v in values), cls.__name__
        assert not [m for m in slave.log_queue if "not computed" in m.msg], cls.__name__


def _counting_derivatives(slave) -> list:
    calls = []
    original = slave.derivatives
    slave.derivatives = lambda *a: (calls.append(1), original(*a))[1]
    return calls


def test_a_step_too_long_for_one_call_is_refused_before_any_work_and_the_unit_keeps_its_state():
    """A host's 10^6 s step would integrate for hours in one call it cannot interrupt; the unit
    refuses a step of more than MAX_SUBSTEPS_PER_STEP sub-steps at once, naming the step and the longest it takes, and the state stays that of t."""
    from fmus.stepping import MAX_SUBSTEPS_PER_STEP
    slave = _initialised(CaravanSlave, initial_speed=20.0)
    before = slave._x.copy()
    calls = _counting_derivatives(slave)
    h = 1.01 * MAX_SUBSTEPS_PER_STEP * slave._h_sub     # just over (not 10^6 s: were it taken, this test would hang)
    assert not slave.do_step(0.0, h)
    said = slave.log_queue[-1].msg
    assert calls == [] and f"{h:.6g} s" in said and str(MAX_SUBSTEPS_PER_STEP) in said and "at most" in said
    assert (slave._x == before).all() and slave._time == 0.0


def test_a_long_step_that_rolls_over_early_ends_there_not_after_the_whole_step():
    """A long step is watched every WATCH_EVERY sub-steps: a roll-over in its first seconds ends
    the step there (the derivative calls counted), saying when it was found; the step is discarded."""
    slave = _initialised(CaravanSlave, initial_speed=20.0, max_roll_angle=0.03)
    _set(slave, hitch_fy=2000.0)
    calls = _counting_derivatives(slave)
    h = 1000.0
    assert not slave.do_step(0.0, h)
    said = slave.log_queue[-1].msg
    assert "roll-over" in said and "within the step from t=0 s" in said
    whole = 4 * h / slave._h_sub                       # four derivative calls a sub-step (ROS34PW2)
    assert 0 < len(calls) < 0.02 * whole
    assert slave._time == 0.0


def test_a_long_step_watched_in_parts_gives_the_one_call_result():
    """The parts are the same equal sub-steps as one call over the step: the states agree to
    rounding (each part's sub-step is recomputed from its length)."""
    from car_fmu.car_slave import CarSlave
    from fmus import stepping
    states = []
    for watch_every in (stepping.WATCH_EVERY, 10**9):
        slave = _initialised(CarSlave, initial_speed=20.0)
        _set(slave, steering_wheel_angle=0.3)
        old, stepping.WATCH_EVERY = stepping.WATCH_EVERY, watch_every
        try:
            assert slave.do_step(0.0, 12.0)             # 600 sub-steps of 20 ms: three parts
        finally:
            stepping.WATCH_EVERY = old
        states.append(slave._x.copy())
    parted, whole = states
    assert abs(whole[1]) > 10.0                        # the car has turned off its straight line
    assert parted == pytest.approx(whole, rel=1e-11, abs=1e-12)


def test_a_value_reference_of_another_type_is_the_hosts_mistake_said_in_one_line():
    """fmi2GetReal of a String (or fmi2SetString of a Real) names the variable and both types; no
    traceback, which is kept for the unit's own bugs."""
    from driver_fmu.driver_slave import DriverSlave
    slave = _initialised(DriverSlave)
    refs = {v.name: vr for vr, v in slave.vars.items()}
    assert math.isnan(slave.get_real([refs["steering_mode"]])[0])
    said = slave.log_queue[-1].msg
    assert said == (f"unit: fmi2GetReal: value reference {refs['steering_mode']} is 'steering_mode', a String, "
                    "not a Real")
    assert not slave.do_step(0.0, 0.01)                # the host's error stands: the step discards
    fresh = DriverSlave(instance_name="unit")          # before initialisation, where a parameter is set
    fresh.set_string([refs["set_speed"]], ["fast"])
    assert fresh.log_queue[-1].msg.endswith(f"value reference {refs['set_speed']} is 'set_speed', a Real, "
                                            "not a String")
    assert not any("Traceback" in m.msg for m in [*slave.log_queue, *fresh.log_queue])
