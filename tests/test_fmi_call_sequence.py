"""FMI 2.0's call sequence and its arguments, as a conforming host relies on them (fmus/host_shim).

Each FMU refuses with fmi2Error and a message a call out of the state machine of FMI 2.0 4.2.4, a
step past the stop time it was set up with, a step size that is not a positive finite number, and a
stop time before the start; the FMU itself is left as it was, so a correct call afterwards works.
"""
import math

import pytest

from fmu_harness import FmuHandle
from fmpy.fmi1 import FMICallException


def _status(call, *args):
    try:
        call(*args)
        return 0
    except FMICallException as exc:
        return exc.status


@pytest.fixture
def towball(fmu_dir):
    h = FmuHandle(fmu_dir / "Towball.fmu", "towball")
    yield h
    h.fmu.freeInstance()


def test_calls_out_of_the_state_machine_are_errors_with_a_message(towball):
    f = towball.fmu
    # a step before initialisation: it logged a Python traceback and returned fmi2Discard
    assert _status(f.doStep, 0.0, 0.01) == 3
    assert "fmi2DoStep called in instantiated" in towball.messages[-1]
    assert "Traceback" not in "".join(towball.messages)
    assert _status(f.exitInitializationMode) == 3                  # without entering it
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    assert _status(f.enterInitializationMode) == 3                 # twice
    assert _status(f.setupExperiment, None, 0.0) == 3              # too late for it
    f.exitInitializationMode()
    assert _status(f.doStep, 0.0, 0.01) == 0                       # the FMU was left as it was
    f.terminate()
    assert _status(f.doStep, 0.01, 0.01) == 3                      # after fmi2Terminate
    assert "terminated (after fmi2Terminate)" in towball.messages[-1]
    f.reset()                                                      # back to the start: all of it again
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    assert _status(f.doStep, 0.0, 0.01) == 0


def test_values_are_read_from_initialization_mode_on_not_before(towball):
    """Before fmi2EnterInitializationMode an FMU has no values to give (FMI 2.0 4.2.4): a read of an
    output answered fmi2OK with 0.0 there, which a host would take for the link's force. Refused now,
    with the reason; from initialization mode on (and after fmi2Terminate) reads work."""
    f = towball.fmu
    force, stiffness = towball.vr["car_fy"], towball.vr["stiffness_y"]
    assert _status(f.getReal, [force]) == 3
    assert "fmi2GetReal called in instantiated" in towball.messages[-1]
    assert "start values are the model description's" in towball.messages[-1]
    assert _status(f.getBoolean, [force]) == 3                     # every type's read alike
    assert "fmi2GetBoolean called in instantiated" in towball.messages[-1]
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    assert f.getReal([stiffness])[0] > 0.0                         # the parameter as set
    f.exitInitializationMode()
    assert _status(f.doStep, 0.0, 0.01) == 0
    assert math.isfinite(f.getReal([force])[0])
    f.terminate()
    assert math.isfinite(f.getReal([force])[0])                    # a terminated FMU still gives its values


def test_a_step_past_the_stop_time_and_a_stop_before_the_start_are_errors(towball):
    f = towball.fmu
    assert _status(f.setupExperiment, None, 1.0, 0.0) == 3        # stop 0 before start 1
    assert "the stop time 0 s lies before the start time 1 s" in towball.messages[-1]
    f.setupExperiment(startTime=0.0, stopTime=0.02)
    f.enterInitializationMode()
    f.exitInitializationMode()
    assert _status(f.doStep, 0.0, 0.01) == 0
    assert _status(f.doStep, 0.01, 0.01) == 0                      # up to the stop time
    assert _status(f.doStep, 0.02, 0.01) == 3
    assert "goes past the stop time 0.02 s" in towball.messages[-1]


@pytest.mark.parametrize("h", [0.0, -0.01, math.nan, math.inf])
def test_a_step_size_that_is_no_positive_finite_number_is_an_error_not_a_discard(towball, h):
    """It was fmi2Discard, which also set fmi2Terminated: every later step was discarded."""
    f = towball.fmu
    towball.init()
    assert _status(f.doStep, 0.0, h) == 3
    assert "must be finite, the step size > 0" in towball.messages[-1]
    assert not f.getBooleanStatus(3)                               # fmi2Terminated: not asked to end
    assert _status(f.doStep, 0.0, 0.01) == 0


@pytest.mark.parametrize("file_name", ["Car.fmu", "Caravan.fmu", "Towball.fmu", "Driver.fmu"])
def test_every_declared_parameter_bound_is_a_value_the_fmu_takes(fmu_dir, file_name):
    """FMI 2.0 2.2.7: min and max are inclusive. A strictly positive quantity was declared min="0" and
    refused at 0 (62 of 98 declared bounds): a design-of-experiments tool that stays inside them failed.
    Each parameter alone at each bound it declares initialises."""
    h = FmuHandle(fmu_dir / file_name, "bounds")
    try:
        bounds = [(v, b) for v in h.md.modelVariables if v.causality == "parameter" and v.type == "Real"
                  for b in (v.min, v.max) if b is not None]
        assert bounds                                     # (each FMU declares some)
        for v, b in bounds:
            h.fmu.reset()
            h.fmu.setupExperiment(startTime=0.0)
            h.fmu.enterInitializationMode()
            h.fmu.setReal([v.valueReference], [float(b)])
            assert _status(h.fmu.exitInitializationMode) == 0, (v.name, b, h.messages[-1:])
    finally:
        h.fmu.freeInstance()


def test_a_state_taken_in_initialisation_mode_returns_there(towball):
    """fmi2SetFMUstate put the instance in step mode whatever the state's: a host that saved and
    restored a state in initialisation mode was then refused fmi2ExitInitializationMode. A state
    comes back with the mode it was taken in; one taken in step mode brings step mode back."""
    f = towball.fmu
    f.setupExperiment(startTime=0.0, stopTime=1.0)
    f.enterInitializationMode()
    early = f.getFMUstate()
    f.setFMUstate(early)
    f.exitInitializationMode()                                       # still in initialisation mode
    assert _status(f.doStep, 0.0, 0.01) == 0
    stepping = f.getFMUstate()
    f.terminate()
    f.setFMUstate(stepping)                                          # a rollback past the end: steps again
    assert _status(f.doStep, 0.01, 0.01) == 0
    assert _status(f.doStep, 0.02, 1.0) == 3                         # and the stop time came back with it
    f.freeFMUstate(early)
    f.freeFMUstate(stepping)
