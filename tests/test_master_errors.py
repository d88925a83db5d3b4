"""Bad settings, bad names, bad wiring: clear errors that name the culprit."""
from __future__ import annotations


import pytest

from conftest import oscillator_support

from master.algorithms import AlgorithmSettings, run_cosimulation
from master.system import Connection, PowerBond
from master.units import MasterError, UnknownVariableError


osc = oscillator_support()




@pytest.fixture
def system(osc_fmus):
    s = osc.make_system(osc_fmus)
    yield s
    s.close()


@pytest.mark.parametrize("kwargs,setting", [
    (dict(step=0.0), "step"),
    (dict(step=-1e-3), "step"),
    (dict(step=float("nan")), "step"),
    (dict(rtol=0.0), "rtol"),
    (dict(rtol=-1e-3), "rtol"),
    (dict(atol=-1.0), "atol"),
    (dict(h_min=1e-2, h_max=1e-3), "h_min"),
    (dict(h_min=0.0), "h_min"),
    (dict(h_max=-1.0), "h_max"),
    (dict(name="runge-kutta"), "name"),
    (dict(error_norm="l1"), "error_norm"),
    (dict(error_estimator="magic"), "error_estimator"),
    (dict(safety=0.0), "safety"),
    (dict(safety=1.5), "safety"),
    (dict(r_min=1.5), "r_min"),
    (dict(r_max=0.5), "r_max"),
    (dict(k_i=-0.1), "k_i"),
    (dict(h_initial=-1.0), "h_initial"),
    (dict(init_passes=0), "init_passes"),
    (dict(max_steps=0), "max_steps"),
    (dict(name="adaptive", step=1e-3, h_min=1e-2, h_max=1.0), "step"),
])
def test_bad_settings_raise_value_error_naming_the_setting(kwargs, setting):
    with pytest.raises(ValueError, match=rf"AlgorithmSettings\.{setting}\b"):
        AlgorithmSettings(**kwargs).resolved()


def test_bad_settings_are_rejected_before_anything_runs(system):
    with pytest.raises(ValueError, match="AlgorithmSettings.step"):
        run_cosimulation(system, AlgorithmSettings(step=0.0), 0.0, 1.0, 0.01)
    # the units were not touched: a valid run still works on the same system
    res = run_cosimulation(system, AlgorithmSettings(step=1e-3), 0.0, 0.01, 0.01)
    assert res.completed


@pytest.mark.parametrize("args,name", [((0.0, 1.0, 0.0), "output_interval"),
                                       ((0.0, 1.0, -0.1), "output_interval"),
                                       ((1.0, 1.0, 0.1), "stop_time"),
                                       ((0.0, float("inf"), 0.1), "stop_time")])
def test_bad_time_arguments(system, args, name):
    with pytest.raises(ValueError, match=name):
        run_cosimulation(system, AlgorithmSettings(), *args)


def test_algorithm_aliases():
    # Aliases resolve; the controller defaults are the reference masters' (cosimulation.md):
    # OMSimulator-style safety 0.9 with a PI controller, libcosim ECCO s=0.99, kI=0.15, kP=0.2,
    # step ratios [0.2, 1.5].
    assert AlgorithmSettings("Jacobi").resolved().name == "fixed"
    assert AlgorithmSettings("GS").resolved().name == "gauss-seidel"
    s = AlgorithmSettings("adaptive", step=1e-3).resolved()
    assert (s.safety, s.k_i, s.k_p, s.error_norm) == (0.9, 0.3, 0.4, "max")
    s = AlgorithmSettings("adaptive", step=1e-3, error_estimator="richardson").resolved()
    assert (s.k_i, s.k_p) == (0.15, 0.2)
    s = AlgorithmSettings("ecco", step=1e-3).resolved()
    assert (s.safety, s.k_i, s.k_p, s.r_min, s.r_max, s.error_norm) == (0.99, 0.15, 0.2, 0.2, 1.5, "rms")


def test_unknown_variable_in_a_connection(system):
    system.connections.append(Connection("mass1", "x_1", "mass2", "x1"))
    with pytest.raises(UnknownVariableError) as ei:
        run_cosimulation(system, AlgorithmSettings(), 0.0, 1.0, 0.1)
    assert (ei.value.unit, ei.value.variable) == ("mass1", "x_1")
    assert "unit 'mass1' has no variable 'x_1'" in str(ei.value)


def test_unknown_unit_in_a_connection(system):
    system.connections.append(Connection("trailer", "x", "mass2", "x1"))
    with pytest.raises(MasterError, match="no unit named 'trailer'"):
        run_cosimulation(system, AlgorithmSettings(), 0.0, 1.0, 0.1)


@pytest.mark.parametrize("recorded,unit,var", [([("mass2", "Fc")], "mass2", "Fc"),
                                               (["mass1.xx"], "mass1", "xx")])
def test_unknown_recorded_variable(system, recorded, unit, var):
    with pytest.raises(UnknownVariableError) as ei:
        run_cosimulation(system, AlgorithmSettings(), 0.0, 1.0, 0.1, recorded)
    assert (ei.value.unit, ei.value.variable) == (unit, var)


def test_unknown_recorded_unit(system):
    with pytest.raises(MasterError, match="no unit named 'car'"):
        run_cosimulation(system, AlgorithmSettings(), 0.0, 1.0, 0.1, [("car", "x")])


def test_connection_must_go_from_output_to_input(system):
    system.connections.append(Connection("mass1", "x1", "mass2", "x2"))
    with pytest.raises(MasterError, match=r"target 'mass2.x2' is not an input"):
        system.validate()
    system.connections[-1] = Connection("mass1", "k1", "mass2", "kc")
    with pytest.raises(MasterError, match=r"source 'mass1.k1' is not an output"):
        system.validate()


def test_an_input_cannot_have_two_sources(system):
    system.connections.append(Connection("mass2", "x2", "mass2", "x1"))
    with pytest.raises(MasterError, match=r"input 'mass2.x1' is the target of two connections"):
        system.validate()


def test_step_order_must_list_every_unit(system):
    system.step_order = ["mass1"]
    with pytest.raises(MasterError, match="missing: \\['mass2'\\]"):
        system.validate()


def test_power_bond_checks(system):
    system.power_bonds = [PowerBond("mass1", "x1", "v1", "mass2", "F", "v1")]
    with pytest.raises(MasterError, match="power bond .*'x1'.*'v1'"):
        system.validate()
    with pytest.raises(ValueError, match="as many force as velocity"):
        PowerBond("a", ("f1", "f2"), "v", "b", "f", "v")


def test_ecco_needs_power_bonds(osc_fmus):
    with osc.make_system(osc_fmus, power_bond=False) as s:
        with pytest.raises(MasterError, match="PowerBond.*these need none: fixed, gauss-seidel, adaptive$"):
            run_cosimulation(s, AlgorithmSettings("ecco"), 0.0, 1.0, 0.1)


def test_adaptive_needs_state_handling(system, monkeypatch):
    monkeypatch.setattr(system.units["mass2"], "_can_state", False)
    # the way out named from the registry: every algorithm that does not roll back, ecco too
    with pytest.raises(MasterError, match="unit 'mass2' cannot get/set its state.*no rollback: fixed, gauss-seidel, ecco$"):
        run_cosimulation(system, AlgorithmSettings("adaptive"), 0.0, 1.0, 0.1)


def test_units_are_single_use(system):
    run_cosimulation(system, AlgorithmSettings(), 0.0, 0.01, 0.01)
    with pytest.raises(MasterError, match="already been initialised"):
        run_cosimulation(system, AlgorithmSettings(), 0.0, 0.01, 0.01)


def test_connection_factor_must_be_finite():
    with pytest.raises(ValueError, match="factor"):
        Connection("a", "x", "b", "y", factor=float("nan"))


def test_variable_step_needs_fmus_that_allow_it(system, monkeypatch):
    monkeypatch.setattr(system.units["mass1"], "can_handle_variable_step", False)
    with pytest.raises(MasterError, match="unit 'mass1' has canHandleVariableCommunicationStepSize=false"):
        run_cosimulation(system, AlgorithmSettings("ecco"), 0.0, 1.0, 0.1)
