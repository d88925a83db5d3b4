"""End of a run: a unit that asks to stop, discards or fails; progress callback; clean exit."""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from conftest import oscillator_support

from master.algorithms import AlgorithmSettings, run_cosimulation
from master.system import Connection
from master.units import FmuUnit, StepStatus, Unit


osc = oscillator_support()
REPO = Path(__file__).resolve().parents[1]
RECORDED = osc.RECORDED + [("stopper", "u"), ("stopper", "y"), ("stopper", "tau")]




def system_with_stopper(fmus, **stopper_params):
    system = osc.make_system(fmus)
    st = FmuUnit(fmus["OscillatorStopper"], "stopper")
    st.set_parameters(stopper_params)
    system.units["stopper"] = st
    system.step_order.append("stopper")
    # a unit conversion on the way: u = 2 x1 + 1
    system.connections.append(Connection("mass1", "x1", "stopper", "u", factor=2.0, offset=1.0))
    return system


def test_terminate_request_ends_the_run_cleanly(osc_fmus):
    with system_with_stopper(osc_fmus, t_terminate=0.5, reason="rollover 100% %s") as system:
        res = run_cosimulation(system, AlgorithmSettings("fixed", step=1e-3), 0.0, 1.0, 0.03, RECORDED)
    assert res.completed is False
    assert res.end_reason.startswith("unit 'stopper' asked to terminate in the step from t=0.5 s: ")
    assert "rollover 100% %s" in res.end_reason  # the FMU's log message, verbatim
    # the grid up to the last accepted time, plus a row at that time
    assert np.allclose(res.time[:-1], np.arange(17) * 0.03)
    assert res.time[-1] == 0.5
    assert res.stats["t_end"] == 0.5
    assert res.stats["macro_steps"] == 500
    # the row at the end holds the values at t = 0.5; parameters (not on the bus) are NaN there
    tau = res["stopper.tau"]
    assert np.all(tau[:-1] == 0.1) and np.isnan(tau[-1])
    np.testing.assert_array_equal(res["stopper.u"], 2.0 * res["mass1.x1"] + 1.0)

    # everything up to then is what an uninterrupted run computes, to the last bit
    with system_with_stopper(osc_fmus, t_terminate=0.5, enabled=False) as system:
        full = run_cosimulation(system, AlgorithmSettings("fixed", step=1e-3), 0.0, 1.0, 0.01, RECORDED)
    assert full.completed
    idx = [int(round(t / 0.01)) for t in res.time]
    cols = slice(0, 7)
    assert full.values[idx, cols].tobytes() == res.values[:, cols].tobytes()


@pytest.mark.parametrize("name", ["fixed", "gauss-seidel", "adaptive", "ecco"])
@pytest.mark.parametrize("fail_mode", [0, 1])
def test_every_algorithm_stops_on_request(osc_fmus, name, fail_mode):
    with system_with_stopper(osc_fmus, t_terminate=0.5, fail_mode=fail_mode) as system:
        res = run_cosimulation(system, AlgorithmSettings(name, step=1e-3, rtol=1e-2, atol=1e-2),
                               0.0, 1.0, 0.02, RECORDED)
    assert not res.completed
    assert res.end_reason.startswith("unit 'stopper' asked to terminate in the step from t=")
    t_end = res.time[-1]
    assert 0.45 < t_end <= 0.5 and res.stats["t_end"] == t_end
    assert np.all(np.diff(res.time) > 0)
    assert np.all(np.isfinite(res.values[:, :5]))


class DiscardingUnit(Unit):
    """Test double: wraps an FmuUnit and discards (without asking to stop) every
    step longer than h_limit, as an FMU with an internal step limit would."""

    def __init__(self, inner: FmuUnit, h_limit: float, status=StepStatus.DISCARD, message="step too long"):
        self.inner = inner
        self.name = inner.name
        self.h_limit = h_limit
        self.status, self.message = status, message
        self.feedthrough = inner.feedthrough
        self.discards = 0

    @property
    def variables(self):
        return self.inner.variables

    @property
    def can_get_set_state(self):
        return True

    @property
    def step_time(self):
        return self.inner.step_time

    @property
    def step_calls(self):
        return self.inner.step_calls

    def set(self, name, value):
        self.inner.set(name, value)

    def get(self, name):
        return self.inner.get(name)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.inner.setup_experiment(start_time, stop_time, tolerance)

    def enter_initialization_mode(self):
        self.inner.enter_initialization_mode()

    def exit_initialization_mode(self):
        self.inner.exit_initialization_mode()

    def do_step(self, t, h, no_set_state_prior=True):
        if h > self.h_limit:
            self.discards += 1
            return self.status
        return self.inner.do_step(t, h, no_set_state_prior)

    @property
    def last_step_message(self):
        return self.message

    def get_state(self):
        return self.inner.get_state()

    def set_state(self, state):
        self.inner.set_state(state)

    def free_state(self, state):
        self.inner.free_state(state)

    def terminate(self):
        self.inner.terminate()

    def free(self):
        self.inner.free()

    def bind_io(self, inputs, outputs, extras, u, y, x):
        self.inner.bind_io(inputs, outputs, extras, u, y, x)

    def set_inputs(self):
        self.inner.set_inputs()

    def get_outputs(self):
        self.inner.get_outputs()

    def get_extras(self):
        self.inner.get_extras()


def test_discard_ends_a_fixed_step_run(osc_fmus):
    system = osc.make_system(osc_fmus)
    system.units["mass2"] = DiscardingUnit(system.units["mass2"], h_limit=5e-4)
    with system:
        res = run_cosimulation(system, AlgorithmSettings("fixed", step=1e-3), 0.0, 1.0, 0.01, osc.RECORDED)
    assert not res.completed
    assert res.end_reason == "unit 'mass2' discarded the step at t=0 s (h=0.001 s): step too long"
    assert res.time.tolist() == [0.0] and res.stats["macro_steps"] == 0


@pytest.mark.parametrize("status, message, code", [
    (StepStatus.DISCARD, "the car trim failed", 3),     # a discard is the model's stop, whatever it says
    (StepStatus.ERROR, "out of range", 4),              # an error is a unit failure, whatever it says
    (StepStatus.FATAL, "", 4)])
def test_the_exit_code_follows_the_step_status_not_the_units_words(osc_fmus, status, message, code):
    from caravan_cosim.common import exit_code
    system = osc.make_system(osc_fmus)
    system.units["mass2"] = DiscardingUnit(system.units["mass2"], h_limit=5e-4, status=status, message=message)
    with system:
        res = run_cosimulation(system, AlgorithmSettings("fixed", step=1e-3), 0.0, 1.0, 0.01, osc.RECORDED)
    assert not res.completed and res.unit_failed == (code == 4)
    assert exit_code(res.completed, res.unit_failed) == code


class OutputsFailAfter(DiscardingUnit):
    """Test double: steps as the FMU does, but reading its outputs fails (fmi2Error) after `calls` reads."""

    def __init__(self, inner: FmuUnit, calls: int):
        super().__init__(inner, h_limit=1.0)
        self.calls = calls

    def get_outputs(self):
        from master.units import UnitFailure
        self.calls -= 1
        if self.calls < 0:
            raise UnitFailure(self.name, "fmi2GetReal", 3, "out of memory")
        self.inner.get_outputs()


def test_a_unit_failing_outside_its_step_is_a_unit_failure(osc_fmus):
    """An FMI call other than the step failing (the output read after it) ends the run as the unit's
    failure (exit 4), not as the model's stop (3), with the rows up to there."""
    from caravan_cosim.common import exit_code
    system = osc.make_system(osc_fmus)
    system.units["mass2"] = OutputsFailAfter(system.units["mass2"], calls=20)
    with system:
        res = run_cosimulation(system, AlgorithmSettings("fixed", step=1e-3), 0.0, 1.0, 0.01, osc.RECORDED)
    assert not res.completed and res.unit_failed and "fmi2GetReal returned fmi2Error" in res.end_reason
    assert exit_code(res.completed, res.unit_failed) == 4 and len(res.time) > 1


def test_adaptive_retries_a_discarded_step_with_a_smaller_one(osc_fmus):
    system = osc.make_system(osc_fmus)
    wrapped = DiscardingUnit(system.units["mass2"], h_limit=2e-3)
    system.units["mass2"] = wrapped
    with system:
        res = run_cosimulation(system, AlgorithmSettings("adaptive", step=1e-2, rtol=1e-1, atol=1e-1),
                               0.0, 0.5, 0.05, osc.RECORDED)
    assert res.completed, res.end_reason
    assert wrapped.discards > 0
    assert res.stats["discard_retries"] == wrapped.discards
    assert res.step_sizes.max() <= 2e-3


def test_progress_callback_sees_output_times_and_can_stop(osc_fmus):
    seen = []

    def progress(t, stop):
        seen.append((t, stop))
        return False if t >= 0.1 else None

    with osc.make_system(osc_fmus) as system:
        res = run_cosimulation(system, AlgorithmSettings("fixed", step=1e-3), 0.0, 1.0, 0.02,
                               osc.RECORDED, progress)
    assert [round(t, 12) for t, _ in seen] == [0.0, 0.02, 0.04, 0.06, 0.08, 0.1]
    assert all(stop == 1.0 for _, stop in seen)
    assert not res.completed
    assert res.end_reason == "stopped by the progress callback at t=0.1 s"
    assert res.time[-1] == pytest.approx(0.1)


def _run_subprocess(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=str(REPO),
                          capture_output=True, text=True, timeout=300)


def test_fatal_unit_ends_run_and_process_survives(osc_fmus):
    """An exception escaping the FMU's do_step (fmi2Fatal): the run ends with the
    reason, the broken instance is never called again (pythonfmu would segfault
    later), further FMUs can be loaded, and the process exits cleanly.
    In a subprocess so that a crash cannot take the test session down."""
    fmus = {k: str(v) for k, v in osc_fmus.items()}
    code = f"""
        import json, sys, importlib.util
        sys.path.insert(0, {str(REPO)!r})
        spec = importlib.util.spec_from_file_location("s", {str(Path(osc.__file__))!r})
        S = importlib.util.module_from_spec(spec); spec.loader.exec_module(S)
        from master import AlgorithmSettings, Connection, FmuUnit, run_cosimulation
        fmus = {fmus!r}
        out = []
        for name in ["fixed", "adaptive", "fixed"]:
            system = S.make_system(fmus)
            st = FmuUnit(fmus["OscillatorStopper"], "stopper")
            st.set_parameters({{"t_terminate": 0.2, "fail_mode": 2}})
            system.units["stopper"] = st
            system.step_order.append("stopper")
            system.connections.append(Connection("mass1", "x1", "stopper", "u"))
            r = run_cosimulation(system, AlgorithmSettings(name, step=1e-3, rtol=1e-2, atol=1e-2),
                                 0.0, 1.0, 0.05)
            system.close()
            system.close()
            out.append([r.completed, r.end_reason, float(r.time[-1])])
        print(json.dumps(out))
    """
    proc = _run_subprocess(code)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    for completed, reason, t_end in out:
        assert completed is False
        assert reason.startswith("unit 'stopper' failed (fmi2Fatal) at t=")
        assert "deliberate uncaught exception" in reason
        assert 0.15 < t_end <= 0.2


def test_process_exits_cleanly_with_units_left_open(osc_fmus):
    """Regression for pythonfmu's double free at process exit (master.units docstring)."""
    fmus = {k: str(v) for k, v in osc_fmus.items()}
    code = f"""
        import sys, importlib.util
        sys.path.insert(0, {str(REPO)!r})
        spec = importlib.util.spec_from_file_location("s", {str(Path(osc.__file__))!r})
        S = importlib.util.module_from_spec(spec); spec.loader.exec_module(S)
        from master import AlgorithmSettings, run_cosimulation
        fmus = {fmus!r}
        keep = []
        for name in ["adaptive", "fixed", "ecco", "gauss-seidel"]:
            system = S.make_system(fmus)
            run_cosimulation(system, AlgorithmSettings(name, step=1e-3, rtol=1e-2, atol=1e-2), 0, 0.5, 0.01)
            keep.append(system)          # deliberately not closed
        print("ok")
    """
    for _ in range(2):
        proc = _run_subprocess(code)
        assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
        assert proc.stdout.strip().endswith("ok")
