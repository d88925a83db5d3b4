"""A model-exchange-only FMU (tests/fixtures/me_lag, compiled here) runs as a co-simulation unit:
its integration over the master's steps meets the closed forms of a first-order lag, its state and
time events fall where they should, and in an SSP it couples to other units through every algorithm."""
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest

from master.algorithms import AlgorithmSettings, run_cosimulation
from master.ssp_system import load_ssp
from master.units import open_fmu_unit

from fixture_fmus import build_fixture_fmu, needs_a_c_compiler

pytestmark = needs_a_c_compiler
FIXTURE = Path(__file__).parent / "fixtures" / "me_lag"


@pytest.fixture(scope="module")
def lag_fmu(tmp_path_factory) -> Path:
    return build_fixture_fmu(tmp_path_factory.mktemp("lag"), "me_lag", "Lag", ["lag.c"], "linux64")


def _initialised(fmu, tolerance=1e-9, **values):
    unit = open_fmu_unit(fmu, "lag")
    for name, value in values.items():
        unit.set(name, value)
    unit.setup_experiment(0.0, tolerance=tolerance)
    unit.enter_initialization_mode()
    unit.exit_initialization_mode()
    return unit


def test_the_lag_alone_meets_its_closed_form_with_events_between_the_steps(lag_fmu):
    # u = 1 from x = 0: x = 1 - exp(-t); at t = 2 s (a time event off the 30 ms grid) the offset
    # steps by 1, so x(t) = 2 - (2 - x(2)) exp(-(t - 2)); x crosses 0.5 at ln 2 (a state event)
    unit = _initialised(lag_fmu, u=1.0, t_step=2.0, step_size=1.0)
    try:
        assert type(unit).__name__ == "ModelExchangeUnit" and not unit.feedthrough
        t, h, ys = 0.0, 0.03, []
        for k in range(100):
            assert unit.do_step(t, h) == 0, unit.last_step_message
            t = (k + 1) * h
            ys.append(unit.get("y"))
        times = h * np.arange(1, 101)
        x2 = 1.0 - math.exp(-2.0)
        exact = np.where(times <= 2.0, 1.0 - np.exp(-times), 2.0 - (2.0 - x2) * np.exp(-(times - 2.0)))
        assert np.max(np.abs(np.array(ys) - exact)) < 1e-6
        # located inside its step (the step ends at 0.69 and 0.72 s), not at a step's end
        assert unit.get("crossed_at") == pytest.approx(math.log(2.0), abs=1e-6)
        assert unit.get("crossings") == 1
    finally:
        unit.close()


def test_a_saved_state_restores_the_lag_and_its_announced_time_event(lag_fmu):
    unit = _initialised(lag_fmu, u=1.0, t_step=1.0, step_size=-1.0)
    try:
        assert unit.do_step(0.0, 0.5) == 0
        saved = unit.get_state()
        y_saved = unit.get("y")
        assert unit.do_step(0.5, 1.0) == 0          # past the time event: the offset is taken
        after = unit.get("y")
        unit.set_state(saved)
        assert unit.get("y") == y_saved
        assert unit.do_step(0.5, 1.0) == 0          # the event is announced again and taken again
        assert unit.get("y") == pytest.approx(after, abs=1e-12)
        unit.free_state(saved)
        # x(1.5) with the offset -1 from t = 1: 0 - (0 - x(1)) exp(-0.5)
        assert after == pytest.approx((1.0 - math.exp(-1.0)) * math.exp(-0.5), abs=1e-6)
    finally:
        unit.close()


def _run_alone(unit, h, steps, inputs=None):
    """do_step over `steps` steps of h, `inputs(k)` set before step k; y after each step."""
    ys = []
    for k in range(steps):
        for name, value in (inputs(k) if inputs else {}).items():
            unit.set(name, value)
        assert unit.do_step(k * h, h) == 0, unit.last_step_message
        ys.append(unit.get("y"))
    return np.array(ys)


def test_an_indicator_that_sits_at_zero_is_no_event(lag_fmu):
    # z = u - threshold = 0 exactly, held: its domain (z > 0) never changes, so no event and no hang
    unit = _initialised(lag_fmu, u=0.5, watch_input=1.0, hysteresis=0.0)
    try:
        _run_alone(unit, 0.1, 5)
        assert unit.get("crossings") == 0
    finally:
        unit.close()


def test_a_crossing_the_new_input_makes_is_an_event_at_the_steps_start(lag_fmu):
    # the indicator watches the input: nothing within a step can cross it, only the master's input
    unit = _initialised(lag_fmu, u=0.0, watch_input=1.0)
    try:
        _run_alone(unit, 0.1, 6, inputs=lambda k: {"u": 1.0 if k >= 3 else 0.0})
        assert unit.get("crossings") == 1 and unit.get("crossed_at") == pytest.approx(0.3, abs=1e-12)
    finally:
        unit.close()


def test_a_state_event_is_taken_past_the_crossing_without_the_fmus_hysteresis(lag_fmu):
    # no hysteresis: a root found on the old side would show the FMU no crossing
    unit = _initialised(lag_fmu, u=1.0, hysteresis=0.0)
    try:
        _run_alone(unit, 0.03, 40)
        assert unit.get("crossings") == 1
        assert unit.get("crossed_at") == pytest.approx(math.log(2.0), abs=1e-6)
    finally:
        unit.close()


@pytest.mark.parametrize("t_step, repeat", [
    (float(np.nextafter(np.nextafter(10 * 0.03, 1.0), 1.0)), 0.0),   # two roundings after a step's end
    (0.45, 1.0),                        # an FMU that keeps announcing the time event it has taken
])
def test_time_events_at_a_steps_end_or_repeated_are_taken_once(lag_fmu, t_step, repeat):
    unit = _initialised(lag_fmu, u=1.0, t_step=t_step, step_size=1.0, repeat_time_event=repeat)
    try:
        ys = _run_alone(unit, 0.03, 40)
        times = 0.03 * np.arange(1, 41)
        x_step = 1.0 - math.exp(-t_step)
        exact = np.where(times < t_step - 1e-9, 1.0 - np.exp(-times),
                         2.0 - (2.0 - x_step) * np.exp(-(times - t_step)))
        assert np.max(np.abs(ys - exact)) < 1e-6
    finally:
        unit.close()


def test_a_derivative_that_is_not_a_number_ends_the_step_saying_so(lag_fmu):
    """T = 0 mid-run makes der(x) infinite: LSODA then reports itself running where it stands, for
    ever; the step ends with an error naming the unit instead (in a thread, so that a hang fails)."""
    import threading
    unit = _initialised(lag_fmu, u=1.0)
    assert unit.do_step(0.0, 0.1) == 0
    unit.set("T", 0.0)
    done = []
    worker = threading.Thread(target=lambda: done.append(unit.do_step(0.1, 0.1)), daemon=True)
    worker.start()
    worker.join(60.0)
    # (a hung instance is left as it is: freeing it under the thread would crash the process)
    assert not worker.is_alive(), "do_step did not return"
    try:
        assert done == [3] and "unit 'lag': its states are not finite or do not advance" in unit.last_step_message
    finally:
        unit.close()


def test_a_rollback_restores_the_clock_a_discrete_inputs_event_iteration_runs_at(lag_fmu):
    """The adaptive master restores a state and sets the inputs again; with a discrete input that is
    an event iteration, which ran at the rejected step's end: the time event in between (t = 1 s,
    the offset -1) was taken as past and dropped, y(1.5) 0.777 instead of the closed form's 0.383."""
    unit = open_fmu_unit(lag_fmu, "lag")
    try:
        for name, value in (("u", 1.0), ("t_step", 1.0), ("step_size", -1.0), ("threshold", 5.0)):
            unit.set(name, value)
        u, y = np.array([1.0, 1.0]), np.zeros(1)
        unit.bind_io(["u", "gain"], ["y"], [], u, y, np.zeros(0))
        unit.setup_experiment(0.0, tolerance=1e-9)
        unit.enter_initialization_mode()
        unit.set_inputs()
        unit.exit_initialization_mode()
        unit.set_inputs()
        assert unit.do_step(0.0, 0.5) == 0
        saved = unit.get_state()
        unit.set_inputs()
        assert unit.do_step(0.5, 1.0) == 0          # the try the master rejects
        unit.set_state(saved)
        unit.set_inputs()
        assert unit.do_step(0.5, 1.0) == 0
        unit.free_state(saved)
        assert unit.get("y") == pytest.approx((1.0 - math.exp(-1.0)) * math.exp(-0.5), abs=1e-6)
    finally:
        unit.close()


def _cascade_ssp(lag_fmu, tmp_path, implementation="", gain_from_crossings=False):
    """Two lags in series, a -> b, a driven by a constant input: b follows 1 - exp(-t) (1 + t)."""
    attr = f' implementation="{implementation}"' if implementation else ""
    ssd = ('<?xml version="1.0" encoding="UTF-8"?>'
           '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
           'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
           'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="Lags">'
           '<ssd:System name="Lags"><ssd:Elements>'
           f'<ssd:Component name="a" source="resources/Lag.fmu"{attr}>'
           '<ssd:Connectors><ssd:Connector name="y" kind="output"/></ssd:Connectors>'
           '<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" '
           'name="inline"><ssv:Parameters><ssv:Parameter name="u"><ssv:Real value="1"/></ssv:Parameter>'
           '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
           '</ssd:ParameterBindings></ssd:Component>'
           f'<ssd:Component name="b" source="resources/Lag.fmu"{attr}>'
           '<ssd:Connectors><ssd:Connector name="u" kind="input"/><ssd:Connector name="y" kind="output"/>'
           '</ssd:Connectors></ssd:Component>'
           '</ssd:Elements><ssd:Connections>'
           '<ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>'
           + ('<ssd:Connection startElement="a" startConnector="crossings" endElement="b" endConnector="gain"/>'
              if gain_from_crossings else '') +
           '</ssd:Connections></ssd:System>'
           '<ssd:DefaultExperiment startTime="0" stopTime="4"/></ssd:SystemStructureDescription>')
    ssp = tmp_path / f"Lags{implementation}{int(gain_from_crossings)}.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        zf.write(lag_fmu, "resources/Lag.fmu")
    return ssp


def _cascade_error(ssp, settings, interval=0.01, a_within=1e-5):
    loaded = load_ssp(ssp, "baseline")
    try:
        r = run_cosimulation(loaded.system, settings, 0.0, 4.0, interval, ["a.y", "b.y"])
    finally:
        loaded.system.close()
    assert r.completed
    t = np.asarray(r.time)
    assert np.max(np.abs(np.asarray(r["a.y"]) - (1.0 - np.exp(-t)))) < a_within
    return np.max(np.abs(np.asarray(r["b.y"]) - (1.0 - np.exp(-t) * (1.0 + t))))


def test_two_lags_in_an_ssp_couple_with_the_zero_order_holds_first_order_error(lag_fmu, tmp_path):
    ssp = _cascade_ssp(lag_fmu, tmp_path)
    # b sees a's output held over each step: an error of about h/2 times a's rate (at most 1/s)
    coarse = _cascade_error(ssp, AlgorithmSettings("fixed", step=0.01))
    fine = _cascade_error(ssp, AlgorithmSettings("fixed", step=0.005))
    assert 1e-4 < coarse < 0.01 / 2
    assert coarse / fine == pytest.approx(2.0, rel=0.15)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "adaptive"])
def test_two_lags_run_through_the_other_algorithms(lag_fmu, tmp_path, algorithm):
    ssp = _cascade_ssp(lag_fmu, tmp_path, "ModelExchange")
    settings = (AlgorithmSettings("gauss-seidel", step=0.01) if algorithm == "gauss-seidel"
                else AlgorithmSettings("adaptive", step=0.01, rtol=1e-2, h_max=0.05))
    # Gauss-Seidel: b takes a's output at the step's end, so its error is of the same order as the
    # Jacobi hold's; adaptive: steps chosen to its tolerance, with rollbacks through saved states, and
    # rows interpolated linearly between its steps (up to 50 ms: h^2/8 |y''| <= 3e-4)
    a_within = 1e-5 if algorithm == "gauss-seidel" else 3e-4
    assert _cascade_error(ssp, settings, a_within=a_within) < 5e-3


def test_a_discrete_input_is_set_in_event_mode(lag_fmu, tmp_path):
    """b's Integer input gain is a's crossing count (0, then 1 from ln 2 s): the FMU refuses a
    discrete input set in continuous-time mode, as FMI 2.0 forbids it, so the run shows it is set in
    event mode; b stays at 0 until it sees the crossing at the next communication point t_c, then
    follows x_b = 1 - exp(-(t - t_c)) - (t - t_c) exp(-t) (a's output held over each step: O(h))."""
    loaded = load_ssp(_cascade_ssp(lag_fmu, tmp_path, gain_from_crossings=True), "baseline")
    try:
        r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=0.01), 0.0, 4.0, 0.01, ["b.y"])
    finally:
        loaded.system.close()
    assert r.completed
    t = np.asarray(r.time)
    t_c = math.ceil(math.log(2.0) / 0.01) * 0.01
    exact = np.where(t < t_c, 0.0, 1.0 - np.exp(-(t - t_c)) - (t - t_c) * np.exp(-t))
    assert np.max(np.abs(np.asarray(r["b.y"]) - exact)) < 5e-3
    assert np.max(np.asarray(r["b.y"])[t < t_c - 1e-9]) == 0.0


def test_a_model_exchange_fmu_asked_for_as_co_simulation_is_refused_by_name(lag_fmu, tmp_path):
    from master.ssp_archive import SspError
    with pytest.raises(SspError, match=r"component 'a': resources/Lag.fmu: the FMU does not support co-simulation"):
        load_ssp(_cascade_ssp(lag_fmu, tmp_path, "CoSimulation"), "baseline")


def test_the_fmus_error_at_initialisation_is_one_error_naming_it(lag_fmu):
    from master.unit_interface import UnitFailure
    with pytest.raises(UnitFailure, match=r"unit 'lag': fmi2ExitInitializationMode returned fmi2Error: T must be > 0"):
        _initialised(lag_fmu, T=0.0)


def test_caravan_cosim_run_runs_the_model_exchange_system_from_the_command_line(lag_fmu, tmp_path, capsys):
    from caravan_cosim.cli import main
    out = tmp_path / "out"
    assert main(["run", "--ssp", str(_cascade_ssp(lag_fmu, tmp_path)), "--out", str(out)]) == 0
    import csv
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    last = rows[-1]
    assert float(last["time"]) == pytest.approx(4.0)
    assert float(last["b.y"]) == pytest.approx(1.0 - math.exp(-4.0) * 5.0, abs=5e-3)
    assert float(last["a.crossings"]) == 1.0


@pytest.mark.parametrize("not_needed", [False, True])
def test_completed_integrator_step_is_called_unless_the_fmu_says_it_needs_none(tmp_path, not_needed):
    """fmi2CompletedIntegratorStep after every integrator step, except where the model description
    says completedIntegratorStepNotNeeded (fmpy reads it as needsCompletedIntegratorStep; the attribute
    itself it does not keep, so the unit called it always)."""
    text = (FIXTURE / "modelDescription.xml").read_text()
    if not_needed:
        text = text.replace('<ModelExchange modelIdentifier="Lag"',
                            '<ModelExchange modelIdentifier="Lag" completedIntegratorStepNotNeeded="true"')
    fmu = build_fixture_fmu(tmp_path, "me_lag", "Lag", ["lag.c"], "linux64", model_description=text)
    unit = _initialised(fmu, u=1.0)
    try:
        _run_alone(unit, 0.1, 10)
        assert (unit.get("completed_steps") == 0) == not_needed and (not_needed or unit.get("completed_steps") >= 10)
    finally:
        unit.close()
