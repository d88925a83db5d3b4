"""A model-exchange-only FMU (tests/fixtures/me_lag, compiled here) runs as a co-simulation unit:
its integration over the master's steps meets the closed forms of a first-order lag, its state and
time events fall where they should, and in an SSP it couples to other units through every algorithm."""
import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from master.algorithms import AlgorithmSettings, run_cosimulation
from master.ssp_system import load_ssp
from master.units import open_fmu_unit

CC = shutil.which("cc") or shutil.which("gcc")
FIXTURE = Path(__file__).parent / "fixtures" / "me_lag"
pytestmark = pytest.mark.skipif(not CC or not sys.platform.startswith("linux"),
                                reason="the model-exchange FMU is compiled here, on Linux with a C compiler")


@pytest.fixture(scope="module")
def lag_fmu(tmp_path_factory) -> Path:
    import fmpy
    root = tmp_path_factory.mktemp("lag")
    (root / "binaries" / "linux64").mkdir(parents=True)
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([CC, "-shared", "-fPIC", "-O1", "-I", str(headers), "-o",
                    str(root / "binaries" / "linux64" / "Lag.so"), str(FIXTURE / "lag.c")],
                   check=True, capture_output=True, timeout=120)
    fmu = root.parent / "Lag.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.write(FIXTURE / "modelDescription.xml", "modelDescription.xml")
        zf.write(root / "binaries" / "linux64" / "Lag.so", "binaries/linux64/Lag.so")
    return fmu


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


def _cascade_ssp(lag_fmu, tmp_path, implementation=""):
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
           '</ssd:Connections></ssd:System>'
           '<ssd:DefaultExperiment startTime="0" stopTime="4"/></ssd:SystemStructureDescription>')
    ssp = tmp_path / f"Lags{implementation}.ssp"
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
