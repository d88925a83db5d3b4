"""An FMI 3.0 co-simulation FMU (tests/fixtures/cs3_lag, compiled here) runs as a unit: every type it
moves reaches it in its own width and meets the lag's closed form, its state restores bit for bit,
its log reaches the unit as text, and in an SSP it is bound, connected, recorded and stepped by every
algorithm, its discarded steps retried shorter and its wish to end the run obeyed."""
import csv
import math
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fixture_fmus import build_fixture_fmu, needs_a_c_compiler
from master.algorithms import AlgorithmSettings, run_cosimulation
from master.ssp_archive import SspError
from master.ssp_system import load_ssp
from master.unit_interface import MasterError, StepStatus, UnitFailure
from master.units import open_fmu_unit

pytestmark = needs_a_c_compiler
SOURCES = ["lag3.c", "unsupported.c"]
MODEL_DESCRIPTION = Path(__file__).parent / "fixtures" / "cs3_lag" / "modelDescription.xml"


@pytest.fixture(scope="module")
def lag3_fmu(tmp_path_factory) -> Path:
    return build_fixture_fmu(tmp_path_factory.mktemp("lag3"), "cs3_lag", "Lag3", SOURCES, "x86_64-linux")


def _initialised(fmu, **values):
    unit = open_fmu_unit(fmu, "lag")
    for name, value in values.items():
        unit.set(name, value)
    unit.setup_experiment(0.0, 10.0)
    unit.enter_initialization_mode()
    unit.exit_initialization_mode()
    return unit


def test_the_lag_meets_its_closed_form_through_each_type_it_moves(lag3_fmu):
    # gain (Int32) 2, offset (Int64) -1, shape (an enumeration, Int64) 2: y = 2 x - 1 with
    # x = 2 (1 - exp(-t)); threshold (Float32) 0.7 is crossed once, upwards, by y
    unit = _initialised(lag3_fmu, u=1.0, gain=2, offset=-1, shape=2, threshold=0.7, label="first")
    try:
        assert type(unit).__name__ == "Fmi3CoSimulationUnit"
        assert [unit.fmi3_type(n) for n in ("gain", "offset", "shape", "threshold", "crossings")] == \
            ["Int32", "Int64", "Enumeration", "Float32", "UInt16"]
        assert unit.variable("threshold").type == "Real" and unit.variable("crossings").type == "Integer"
        ys = []
        for k in range(20):
            assert unit.do_step(k * 0.1, 0.1) == StepStatus.OK
            ys.append(unit.get("y"))
        t = 0.1 * np.arange(1, 21)
        assert np.max(np.abs(np.array(ys) - (4.0 * (1.0 - np.exp(-t)) - 1.0))) < 1e-12
        assert unit.get("crossings") == 1 and unit.get("above") is True
        assert unit.get("threshold") == pytest.approx(0.7, abs=1e-7) and unit.get("threshold") != 0.7  # float32
        assert unit.get("label") == "first" and unit.get("gain") == 2
    finally:
        unit.close()


def test_a_value_the_fmus_type_cannot_hold_is_refused_by_name(lag3_fmu):
    unit = open_fmu_unit(lag3_fmu, "lag")
    try:
        with pytest.raises(MasterError, match=r"'gain' \(out of the range of the FMU's Int32, -2147483648 to 2147483647\)"):
            unit.set("gain", 2**40)
        with pytest.raises(MasterError, match=r"'weights' \(this master does not set a variable of type Float64 array\)"):
            unit.set("weights", 1.0)
        with pytest.raises(MasterError, match=r"'shape' \(not an integer\)"):
            unit.set("shape", 1.5)
        with pytest.raises(MasterError, match=r"'threshold' \(out of the range of the FMU's Float32, \+-3.403e\+38\)"):
            unit.set("threshold", 1e40)              # (C would store an infinity)
        with pytest.raises(MasterError, match=r"'weights' has type Float64 array, which this master does not read"):
            unit.get("weights")                      # not its start text before initialisation either
        assert unit.get("gain") == 1 and unit.get("threshold") == 0.5   # nothing refused reached the FMU
    finally:
        unit.close()


def test_the_fmu_refuses_what_fmi3_forbids_and_the_unit_says_so(lag3_fmu):
    unit = _initialised(lag3_fmu)
    try:
        with pytest.raises(UnitFailure, match=r"unit 'lag': fmi3SetFloat64 returned fmi3Error: "
                                              r"fmi3SetFloat64 of a variable that cannot be set now"):
            unit.set("T", 3.0)                       # a fixed parameter after initialisation
    finally:
        unit.close()


def test_a_saved_state_restores_the_lag_bit_for_bit(lag3_fmu):
    unit = _initialised(lag3_fmu, u=1.0)
    try:
        assert unit.do_step(0.0, 0.5) == StepStatus.OK
        saved = unit.get_state()
        assert unit.do_step(0.5, 0.5) == StepStatus.OK
        after = (unit.get("y"), unit.get("crossings"))
        unit.set_state(saved)
        assert unit.get("y") == 1.0 - math.exp(-0.5)
        assert unit.do_step(0.5, 0.5) == StepStatus.OK          # from the restored time, as the FMU checks
        assert (unit.get("y"), unit.get("crossings")) == after
        unit.free_state(saved)
    finally:
        unit.close()


def test_the_fmus_message_reaches_its_unit_as_text_not_as_a_format(lag3_fmu):
    # FMI 2.0's message is a printf format, whose '%%' is read as '%'; FMI 3.0's is the text itself
    with pytest.raises(UnitFailure, match=r"unit 'lag': fmi3EnterInitializationMode returned fmi3Error: "
                                          r"asked to fail: 100%% sure \(FMI 3.0: the text itself\)$"):
        _initialised(lag3_fmu, fail_initialisation=True)


def _lags_ssp(fmu: Path, tmp_path: Path, a_extra: str = "", name: str = "Lags3", implementation: str = "") -> Path:
    """Two FMI 3.0 lags in series, a -> b, bound by SSP 1.0 types: a's gain (Int32) 2 from an Integer,
    its threshold (Float32) from a Real, b's shape (an enumeration) by its item's name, b's label (a
    String). b follows 2 x_b with x_b = 2 (1 - exp(-t) (1 + t))."""
    def parameters(*items):
        return ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet '
                'version="1.0" name="inline"><ssv:Parameters>' + "".join(items) +
                '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
                '</ssd:ParameterBindings>')

    def parameter(pname, kind, value):
        return f'<ssv:Parameter name="{pname}"><ssv:{kind} value="{value}"/></ssv:Parameter>'
    asked = f' implementation="{implementation}"' if implementation else ""
    ssd = ('<?xml version="1.0" encoding="UTF-8"?>'
           '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
           'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
           f'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="{name}">'
           f'<ssd:System name="{name}"><ssd:Elements>'
           f'<ssd:Component name="a" source="resources/Lag3.fmu"{asked}>'
           '<ssd:Connectors><ssd:Connector name="y" kind="output"/></ssd:Connectors>'
           + parameters(parameter("u", "Real", 1), parameter("gain", "Integer", 2),
                        parameter("threshold", "Real", 1.5), a_extra) +
           '</ssd:Component>'
           f'<ssd:Component name="b" source="resources/Lag3.fmu"{asked}>'
           '<ssd:Connectors><ssd:Connector name="u" kind="input"/><ssd:Connector name="y" kind="output"/>'
           '</ssd:Connectors>'
           + parameters(parameter("shape", "Enumeration", "doubled"), parameter("label", "String", "second")) +
           '</ssd:Component>'
           '</ssd:Elements><ssd:Connections>'
           '<ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>'
           '</ssd:Connections></ssd:System>'
           '<ssd:DefaultExperiment startTime="0" stopTime="4"/></ssd:SystemStructureDescription>')
    ssp = tmp_path / f"{name}.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        zf.write(fmu, "resources/Lag3.fmu")
    return ssp


def _run(ssp, settings, recorded=("a.y", "b.y", "a.crossings", "a.above")):
    loaded = load_ssp(ssp, "baseline")
    try:
        assert loaded.system.units["b"].get("label") == "second"
        return run_cosimulation(loaded.system, settings, 0.0, 4.0, 0.01, list(recorded))
    finally:
        loaded.system.close()


def _b_error(r) -> float:
    t = np.asarray(r.time)
    assert np.max(np.abs(np.asarray(r["a.y"]) - 2.0 * (1.0 - np.exp(-t)))) < 1e-9 + 2e-3 * (r.step_sizes.max() > 0.011)
    return float(np.max(np.abs(np.asarray(r["b.y"]) - 4.0 * (1.0 - np.exp(-t) * (1.0 + t)))))


def test_two_fmi3_lags_in_an_ssp_are_bound_coupled_and_recorded(lag3_fmu, tmp_path):
    ssp = _lags_ssp(lag3_fmu, tmp_path)
    coarse = _run(ssp, AlgorithmSettings("fixed", step=0.01))
    fine = _run(ssp, AlgorithmSettings("fixed", step=0.005))
    assert coarse.completed and fine.completed
    # b sees a's output held over each step: an error first order in the step, a's rate at most 2/s
    e_coarse, e_fine = _b_error(coarse), _b_error(fine)
    assert 1e-4 < e_coarse < 2 * 0.01 and e_coarse / e_fine == pytest.approx(2.0, rel=0.15)
    # a's UInt16 and Boolean outputs as numbers: a's y = 2 (1 - exp(-t)) crosses 1.5 at ln 4
    t, crossings, above = np.asarray(coarse.time), coarse["a.crossings"], coarse["a.above"]
    assert crossings[-1] == 1.0 and set(np.unique(above)) == {0.0, 1.0}
    assert t[np.argmax(above > 0)] == pytest.approx(math.log(4.0), abs=0.01)


def test_a_discarded_step_is_retried_shorter_by_the_adaptive_master(lag3_fmu, tmp_path):
    # a discards every step over 15 ms (fmi3Discard, no wish to end): the adaptive master rolls back
    # through the saved states and goes on with shorter steps
    ssp = _lags_ssp(lag3_fmu, tmp_path, '<ssv:Parameter name="max_step"><ssv:Real value="0.015"/></ssv:Parameter>',
                    name="Discarding")
    r = _run(ssp, AlgorithmSettings("adaptive", step=0.01, rtol=1e-2, atol=1e-3, h_max=0.05))
    assert r.completed
    assert r.stats["discard_retries"] >= 1 and r.step_sizes.max() <= 0.015 + 1e-12
    assert _b_error(r) < 2e-2


@pytest.mark.parametrize("with_ok", [False, True])
def test_the_fmus_wish_to_end_the_run_ends_it_where_it_says(lag3_fmu, tmp_path, with_ok):
    # terminateSimulation ends the run whether the step says fmi3Discard (its end not reached) or fmi3OK
    ssp = _lags_ssp(lag3_fmu, tmp_path, '<ssv:Parameter name="stop_after"><ssv:Real value="1.234"/></ssv:Parameter>'
                    + ('<ssv:Parameter name="stop_ok"><ssv:Boolean value="true"/></ssv:Parameter>' if with_ok else ""),
                    name=f"Stopping{int(with_ok)}")
    r = _run(ssp, AlgorithmSettings("fixed", step=0.01))
    assert not r.completed and not r.unit_failed
    assert "unit 'a' asked to terminate" in r.end_reason and "stop_after reached" in r.end_reason
    assert 1.22 <= float(np.asarray(r.time)[-1]) <= 1.24


def test_caravan_cosim_run_runs_the_fmi3_system_from_the_command_line(lag3_fmu, tmp_path):
    from caravan_cosim.cli import main
    out = tmp_path / "out"
    assert main(["run", "--ssp", str(_lags_ssp(lag3_fmu, tmp_path)), "--out", str(out)]) == 0
    with open(out / "results.csv") as f:
        last = list(csv.DictReader(f))[-1]
    assert float(last["time"]) == pytest.approx(4.0)
    assert float(last["b.y"]) == pytest.approx(4.0 * (1.0 - math.exp(-4.0) * 5.0), abs=2e-2)
    assert float(last["a.crossings"]) == 1.0


def test_a_binding_the_fmi3_type_cannot_hold_names_the_parameter_and_where_it_was_given(lag3_fmu, tmp_path):
    ssp = _lags_ssp(lag3_fmu, tmp_path, '<ssv:Parameter name="offset"><ssv:Real value="1"/></ssv:Parameter>',
                    name="Mistyped")
    with pytest.raises(SspError, match=r"parameter 'offset' is given as Real, but 'a.offset' is a Integer"):
        load_ssp(ssp, "baseline")
    wide = _lags_ssp(lag3_fmu, tmp_path, "", name="Wide")
    with pytest.raises(SspError, match=r"^Wide.ssp: SystemStructure.ssd: parameter 'gain' of component 'a': invalid "
                                       r"value 3000000000 for Integer variable 'gain' \(out of the range of the FMU's Int32"):
        load_ssp(_rewritten(wide, '<ssv:Integer value="2"/>', '<ssv:Integer value="3000000000"/>'), "baseline")
    with pytest.raises(SspError, match=r"^--set a.gain: parameter 'gain' of component 'a': invalid value 3000000000"):
        load_ssp(wide, "baseline", {"a.gain": 3e9})


def _rewritten(ssp: Path, before: str, after: str) -> Path:
    with zipfile.ZipFile(ssp) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    text = members["SystemStructure.ssd"].decode()
    assert before in text
    members["SystemStructure.ssd"] = text.replace(before, after).encode()
    with zipfile.ZipFile(ssp, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return ssp


@pytest.mark.parametrize("implementation", ["CoSimulation", "ModelExchange"])
def test_inputs_of_several_fmi3_types_are_moved_each_in_its_own(lag3_fmu, tmp_path, implementation):
    """b's inputs are a Float64 (a's y), an Int16 (a's UInt16 crossing count as its bias) and a Boolean
    (a's 'above' as its enable): one call per type. b stays at 0 until it sees a above its threshold, at
    the communication point t_c after ln 4, then follows T x' = y_a + 1 - x from there:
    x_b = 3 (1 - exp(-(t - t_c))) - 2 (t - t_c) exp(-t). Through model exchange the two discrete inputs
    are set in event mode (the FMU refuses them in continuous-time mode, as FMI 3.0 does)."""
    ssp = _lags_ssp(lag3_fmu, tmp_path, name=f"Mixed{implementation}", implementation=implementation)
    ssp = _rewritten(ssp, '<ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>',
                     '<ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>'
                     '<ssd:Connection startElement="a" startConnector="crossings" endElement="b" endConnector="bias"/>'
                     '<ssd:Connection startElement="a" startConnector="above" endElement="b" endConnector="enable"/>')
    ssp = _rewritten(ssp, '<ssv:Parameter name="shape"><ssv:Enumeration value="doubled"/></ssv:Parameter>', "")
    r = _run(ssp, AlgorithmSettings("fixed", step=0.01), recorded=("a.y", "b.y"))
    assert r.completed
    t, yb = np.asarray(r.time), np.asarray(r["b.y"])
    t_c = math.ceil(math.log(4.0) / 0.01) * 0.01
    assert np.max(np.abs(yb[t < t_c - 1e-9])) == 0.0
    after = t >= t_c - 1e-9
    exact = 3.0 * (1.0 - np.exp(-(t[after] - t_c))) - 2.0 * (t[after] - t_c) * np.exp(-t[after])
    assert np.max(np.abs(yb[after] - exact)) < 5e-3


def _fmu_with(tmp_path: Path, fmu: Path, description: str, name: str, binary_folder: str = "x86_64-linux") -> Path:
    out = tmp_path / name
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        dst.writestr("modelDescription.xml", description)
        dst.writestr(f"binaries/{binary_folder}/Lag3.so", src.read("binaries/x86_64-linux/Lag3.so"))
    return out


def test_an_fmu_of_another_fmi_version_or_interface_is_refused_in_one_line(lag3_fmu, tmp_path):
    text = MODEL_DESCRIPTION.read_text()
    without_cs = re.sub(r"\s*<CoSimulation[^>]*/>", "", text)
    me_only = _fmu_with(tmp_path, lag3_fmu, without_cs, "me.fmu")
    unit = open_fmu_unit(me_only)                       # model exchange, as the only interface it has
    assert type(unit).__name__ == "Fmi3ModelExchangeUnit"
    unit.close()
    with pytest.raises(MasterError, match=r"the FMU does not support co-simulation"):
        open_fmu_unit(me_only, implementation="CoSimulation")       # asked for, not given another
    se_only = _fmu_with(tmp_path, lag3_fmu, re.sub(r"<ModelExchange ", "<ScheduledExecution ", without_cs), "se.fmu")
    with pytest.raises(MasterError, match=r"an FMI 3.0 FMU runs here through co-simulation or model exchange; it "
                                          r"offers scheduled execution only$"):
        open_fmu_unit(se_only)
    fmi1 = _fmu_with(tmp_path, lag3_fmu, '<?xml version="1.0"?><fmiModelDescription fmiVersion="1.0" '
                     'modelName="Old" modelIdentifier="Old" guid="{x}" numberOfContinuousStates="0" '
                     'numberOfEventIndicators="0"><ModelVariables/></fmiModelDescription>', "fmi1.fmu")
    with pytest.raises(MasterError, match=r"FMI version '1.0' \(this master runs FMI 2.0 and FMI 3.0 FMUs\)"):
        open_fmu_unit(fmi1)
    # FMI 3.0 names a platform's binaries by its tuple: FMI 2.0's folder name is not found
    old_folder = _fmu_with(tmp_path, lag3_fmu, text, "old_folder.fmu", binary_folder="linux64")
    with pytest.raises(MasterError, match=r"no binary for this platform \(x86_64-linux: binaries/x86_64-linux/"
                                          r"Lag3.so\); the FMU carries binaries for linux64 only"):
        open_fmu_unit(old_folder)


def _as_ssp_2_0(ssp: Path, out: Path, version: str = "2.0") -> Path:
    """The lags' .ssp written with SSP 2.0's types for FMI 3.0 variables: Float64 connectors, the input
    bound by a Float64, the gain by an Int32, the threshold by a Float32."""
    with zipfile.ZipFile(ssp) as zf:
        ssd, fmu = zf.read("SystemStructure.ssd").decode(), zf.read("resources/Lag3.fmu")
    head, _, body = ssd.partition("?>")            # (the XML declaration's own version stays)
    ssd = head + "?>" + body.replace('version="1.0"', f'version="{version}"')
    for before, after in (('<ssv:Parameter name="u"><ssv:Real value="1"/>', '<ssv:Parameter name="u"><ssv:Float64 value="1"/>'),
                          ('<ssv:Integer value="2"/>', '<ssv:Int32 value="2"/>'),
                          ('<ssv:Real value="1.5"/>', '<ssv:Float32 value="1.5"/>')):
        assert before in ssd
        ssd = ssd.replace(before, after)
    ssd = ssd.replace('kind="output"/>', 'kind="output"><ssc:Float64/></ssd:Connector>')
    ssd = ssd.replace('kind="input"/>', 'kind="input"><ssc:Float64/></ssd:Connector>')
    with zipfile.ZipFile(out, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        zf.writestr("resources/Lag3.fmu", fmu)
    return out


def test_an_ssp_2_0_with_fmi3_types_runs_as_its_ssp_1_0_twin(lag3_fmu, tmp_path):
    """SSP 2.0 types connectors and values by FMI 3.0's types (ssc:Float64, ssv:Int32, ...), read here
    as SSP 1.0's (Real, Integer), as OMSimulator reads them; an SSP 1.0 file may not hold them."""
    twin = _lags_ssp(lag3_fmu, tmp_path)
    newer = _as_ssp_2_0(twin, tmp_path / "Lags2.ssp")
    settings = AlgorithmSettings("fixed", step=0.01)
    a, b = _run(twin, settings), _run(newer, settings)
    assert b.completed and np.array_equal(a.values, b.values)
    loaded = load_ssp(newer, "baseline")
    try:
        assert loaded.parameters["a"]["gain"] == ("Integer", 2) and loaded.parameters["a"]["threshold"][0] == "Real"
    finally:
        loaded.system.close()
    with pytest.raises(SspError, match=r"validate SystemStructure.ssd:\s+ERROR \(line 1, column 0\): Element .*Float64': This element is not expected"):
        load_ssp(_as_ssp_2_0(twin, tmp_path / "Lags1.ssp", version="1.0"), "baseline")


def test_the_lag_through_model_exchange_takes_its_time_state_and_step_events_inside_the_steps(lag3_fmu):
    """Integrated by the unit: x = 2 (1 - exp(-t)) until the time event at 2 s (off the 30 ms grid),
    then x = 3 - (3 - x(2)) exp(-(t - 2)); y crosses 1.5 at ln 4, a state event inside the step
    from 1.38 to 1.41 s, which the FMU counts (and times) only in its event mode; at the first
    integrator step completed from 2.5 s on it asks for a step event. It refuses its time and states
    set outside continuous-time mode, as FMI 3.0 does."""
    unit = open_fmu_unit(lag3_fmu, "lag", implementation="ModelExchange")
    try:
        assert type(unit).__name__ == "Fmi3ModelExchangeUnit"
        for name, value in dict(u=1.0, gain=2, threshold=1.5, step_time=2.0, jump=1.0, step_event_at=2.5).items():
            unit.set(name, value)
        unit.setup_experiment(0.0, 4.0, tolerance=1e-9)
        unit.enter_initialization_mode()
        unit.exit_initialization_mode()
        h, ys, counts = 0.03, [], []
        for k in range(100):
            assert unit.do_step(k * h, h) == StepStatus.OK, unit.last_step_message
            ys.append(unit.get("y"))
            counts.append(unit.get("crossings"))
        t = h * np.arange(1, 101)
        x2 = 2.0 * (1.0 - math.exp(-2.0))
        exact = np.where(t <= 2.0, 2.0 * (1.0 - np.exp(-t)), 3.0 - (3.0 - x2) * np.exp(-(t - 2.0)))
        assert np.max(np.abs(np.array(ys) - exact)) < 1e-6
        first = int(np.argmax(np.array(counts) > 0))
        assert counts[-1] == 1 and t[first - 1] < math.log(4.0) < t[first]     # counted in its own step
        assert unit.get("crossed_at") == pytest.approx(math.log(4.0), abs=1e-6)   # where it crossed
        # fmi3CompletedIntegratorStep after every integrator step: the step event at the first from 2.5 s
        assert 2.5 <= unit.get("step_event_taken_at") < 2.5 + h and unit.get("completed_steps") >= 100
        saved = unit.get_state()                                               # and its state restores
        assert unit.do_step(3.0, 0.5) == StepStatus.OK
        after = unit.get("y")
        unit.set_state(saved)
        assert unit.do_step(3.0, 0.5) == StepStatus.OK and unit.get("y") == pytest.approx(after, abs=1e-12)
        unit.free_state(saved)
    finally:
        unit.close()


def test_the_same_fmu_through_either_interface_gives_the_same_run(lag3_fmu, tmp_path):
    settings = AlgorithmSettings("adaptive", step=0.01, rtol=1e-2, atol=1e-3, h_max=0.05)
    cs = _run(_lags_ssp(lag3_fmu, tmp_path, name="ViaCS"), settings)
    me = _run(_lags_ssp(lag3_fmu, tmp_path, name="ViaME", implementation="ModelExchange"), settings)
    assert cs.completed and me.completed
    assert np.max(np.abs(np.asarray(cs["b.y"]) - np.asarray(me["b.y"]))) < 1e-5 * np.ptp(np.asarray(cs["b.y"]))
    assert cs["a.crossings"][-1] == me["a.crossings"][-1] == 1.0


def test_a_schema_error_in_an_ssp_2_0_file_says_its_fmi3_types_were_read_as_ssp_1_0s(lag3_fmu, tmp_path):
    """The schema's message names the SSP 1.0 types the FMI 3.0 ones were checked as: said so beside it.
    A value element without its value (which the schema lets pass) is named, not a TypeError."""
    newer = _as_ssp_2_0(_lags_ssp(lag3_fmu, tmp_path), tmp_path / "Broken2.ssp")
    broken = _rewritten(newer, 'kind="input"><ssc:Float64/>', 'kind="input"><ssc:Float64 bogus="1"/>')
    with pytest.raises(SspError) as exc:
        load_ssp(broken, "baseline")
    said = " ".join(str(exc.value).split())
    assert "The attribute 'bogus' is not allowed" in said
    assert "FMI 3.0 type(s) checked as SSP 1.0's: Float64 and Float32 as Real, Int8 to UInt64 as Integer" in said
    valueless = _rewritten(_as_ssp_2_0(_lags_ssp(lag3_fmu, tmp_path), tmp_path / "NoValue.ssp"),
                           '<ssv:Int32 value="2"/>', '<ssv:Int32/>')
    with pytest.raises(SspError, match=r"^NoValue.ssp: SystemStructure.ssd: parameter 'gain' has no value$"):
        load_ssp(valueless, "baseline")
