"""FmuUnit: loading, names, parameters of every type, state save/restore, logging, clean-up."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from conftest import oscillator_support

from master.units import FmuUnit, MasterError, StepStatus, UnknownVariableError


osc = oscillator_support()




def _start(unit: FmuUnit, t0: float = 0.0):
    unit.setup_experiment(t0, 10.0)
    unit.enter_initialization_mode()
    unit.exit_initialization_mode()


def test_variables_value_references_and_feedthrough(osc_fmus):
    with FmuUnit(osc_fmus["OscillatorMass2"], "mass2") as u:
        assert u.name == "mass2"
        v = u.variable("F")
        assert (v.type, v.causality) == ("Real", "output")
        assert u.variable("x1").causality == "input"
        assert u.variable("kc").causality == "parameter"
        # value references are distinct and match the model description
        vrs = [vi.value_reference for vi in u.variables.values()]
        assert len(set(vrs)) == len(vrs)
        # pythonfmu declares no output dependencies: conservatively feedthrough
        assert u.feedthrough is True
        assert u.can_get_set_state is True
    with FmuUnit(osc_fmus["OscillatorMass1"], "mass1", feedthrough=False) as u:
        assert u.feedthrough is False


def test_set_and_get_parameters_of_every_type(osc_fmus):
    with FmuUnit(osc_fmus["OscillatorStopper"], "stopper") as u:
        u.set_parameters({"t_terminate": 2.5, "fail_mode": 1, "enabled": False,
                          "reason": "100% %s %d"})
        assert u.get("t_terminate") == 2.5
        assert u.get("fail_mode") == 1
        assert u.get("enabled") is False
        assert u.get("reason") == "100% %s %d"
        u.set("enabled", "true")
        assert u.get("enabled") is True
        u.set("fail_mode", 2.0)  # integral float is accepted for an Integer
        assert u.get("fail_mode") == 2


def test_unknown_variable_names_unit_and_variable(osc_fmus):
    with FmuUnit(osc_fmus["OscillatorMass1"], "mass1") as u:
        with pytest.raises(UnknownVariableError) as ei:
            u.set("k_1", 3.0)
        err = ei.value
        assert isinstance(err, MasterError)
        assert (err.unit, err.variable) == ("mass1", "k_1")
        assert "mass1" in str(err) and "'k_1'" in str(err)
        assert "k1" in str(err)  # suggestion
        with pytest.raises(UnknownVariableError, match="mass1.*nothing"):
            u.get("nothing")


def test_bad_values_and_non_settable_variables(osc_fmus):
    with FmuUnit(osc_fmus["OscillatorStopper"], "stopper") as u:
        with pytest.raises(MasterError, match="fail_mode"):
            u.set("fail_mode", 2.5)
        with pytest.raises(MasterError, match="t_terminate"):
            u.set("t_terminate", "soon")
        with pytest.raises(MasterError, match="enabled"):
            u.set("enabled", "maybe")
        with pytest.raises(MasterError, match="'y'.*cannot be set"):
            u.set("y", 1.0)


def test_missing_file_is_a_master_error(tmp_path):
    with pytest.raises(MasterError, match="not found"):
        FmuUnit(tmp_path / "nope.fmu")


def _drive(unit: FmuUnit, inputs: dict, outputs: list[str], t: float, h: float, n: int, k0: int):
    """n steps with time-varying inputs; return outputs after every step (floats)."""
    rows = []
    for i in range(n):
        for name, base in inputs.items():
            unit.set(name, base * np.cos(0.3 * (k0 + i)))
        assert unit.do_step(t + i * h, h, False) == StepStatus.OK
        rows.append([unit.get(o) for o in outputs])
    return rows


@pytest.mark.parametrize("ident,inputs,outputs", [
    ("OscillatorMass1", {"F": 7.0}, ["x1", "v1"]),
    ("OscillatorMass2", {"x1": 0.8, "v1": -2.0}, ["x2", "v2", "F"]),
])
def test_rollback_restores_state_bit_exactly(osc_fmus, ident, inputs, outputs):
    """step, save, step, restore, step again: identical outputs to the last bit."""
    with FmuUnit(osc_fmus[ident], "u") as u:
        _start(u)
        h = 1.37e-3
        _drive(u, inputs, outputs, 0.0, h, 25, 0)
        state = u.get_state()
        first = _drive(u, inputs, outputs, 25 * h, h, 40, 25)
        u.set_state(state)
        second = _drive(u, inputs, outputs, 25 * h, h, 40, 25)
        a, b = np.array(first), np.array(second)
        assert a.tobytes() == b.tobytes()
        # a state can be restored more than once
        u.set_state(state)
        third = _drive(u, inputs, outputs, 25 * h, h, 40, 25)
        assert np.array(third).tobytes() == a.tobytes()
        u.free_state(state)


def test_bind_io_moves_whole_buffers(osc_fmus):
    with FmuUnit(osc_fmus["OscillatorMass2"], "mass2") as u:
        _start(u)
        uin = np.array([0.5, -1.0])
        yout = np.zeros(3)
        x = np.zeros(2)
        u.bind_io(["x1", "v1"], ["x2", "v2", "F"], ["kc", "dc"], uin, yout, x)
        u.set_inputs()
        u.get_outputs()
        u.get_extras()
        kc, dc = osc.PARAMS["kc"], osc.PARAMS["dc"]
        assert yout.tolist() == [0.0, 0.0, kc * (0.0 - 0.5) + dc * (0.0 + 1.0)]
        assert x.tolist() == [kc, dc]
        uin[0] = 0.25  # the bound buffer is read by set_inputs (no copy kept)
        u.set_inputs()
        u.get_outputs()
        assert yout[2] == kc * (0.0 - 0.25) + dc * 1.0
        with pytest.raises(MasterError, match="not an input"):
            u.bind_io(["x2"], [], [], np.zeros(1), np.zeros(0), np.zeros(0))


def test_mixed_type_buffers(osc_fmus):
    with FmuUnit(osc_fmus["OscillatorStopper"], "stopper") as u:
        u.set_parameters({"fail_mode": 1, "enabled": False})
        _start(u)
        x = np.zeros(3)
        u.bind_io([], ["y"], ["fail_mode", "enabled", "tau"], np.zeros(0), np.zeros(1), x)
        u.get_extras()
        assert x.tolist() == [1.0, 0.0, 0.1]


def test_discard_reports_terminate_with_log_message_verbatim(osc_fmus):
    with FmuUnit(osc_fmus["OscillatorStopper"], "stopper") as u:
        u.set_parameters({"t_terminate": 0.25, "reason": "rollover 100% %s %d"})
        _start(u)
        for k in range(5):
            assert u.do_step(k * 0.05, 0.05) == StepStatus.OK
        st = u.do_step(0.25, 0.05)
        assert st == StepStatus.TERMINATE
        assert "rollover 100% %s %d" in u.last_step_message
        assert u.messages[-1].status == 2 and u.messages[-1].category == "logStatusDiscard"
        assert u.step_calls == 6 and u.step_time > 0


def test_close_is_idempotent_and_removes_extracted_files(osc_fmus):
    u = FmuUnit(osc_fmus["OscillatorMass1"], "m")
    tmp = u._tmpdir
    assert os.path.isdir(tmp)
    _start(u)
    u.do_step(0.0, 1e-3)
    u.close()
    u.close()
    u.terminate()
    assert u.freed and not os.path.exists(tmp)
    with pytest.raises(MasterError, match="freed"):
        u.get("x1")


def test_only_this_platform_s_binaries_are_extracted(osc_fmus):
    """An FMU's binaries for other platforms (pythonfmu packs a Windows DLL into each) are not
    written out on a host that never loads them; everything else is, and the unit runs."""
    import zipfile
    import fmpy
    with zipfile.ZipFile(osc_fmus["OscillatorMass1"]) as zf:
        members = [n for n in zf.namelist() if not n.endswith("/")]
    other = [n for n in members if n.startswith("binaries/") and n.split("/")[1] != fmpy.platform]
    assert other and any(n.startswith(f"binaries/{fmpy.platform}/") for n in members)
    with FmuUnit(osc_fmus["OscillatorMass1"], "m") as u:
        extracted = {str(p.relative_to(u._tmpdir)) for p in Path(u._tmpdir).rglob("*") if p.is_file()}
        _start(u)
        assert u.do_step(0.0, 1e-3) == StepStatus.OK
    assert extracted >= set(members) - set(other) and not extracted & set(other)


def test_an_fmu_without_this_platforms_binary_says_which_platforms_it_has(osc_fmus, tmp_path):
    """(Most of OMSimulator's test FMUs carry Windows binaries only; fmpy's error named the scratch
    folder it had unpacked into, gone when the user reads it.)"""
    import zipfile
    import fmpy
    windows_only = tmp_path / "windows_only.fmu"
    with zipfile.ZipFile(osc_fmus["OscillatorMass1"]) as zin, zipfile.ZipFile(windows_only, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith(f"binaries/{fmpy.platform}/"):
                zout.writestr(item, zin.read(item.filename))
    with pytest.raises(MasterError) as err:
        FmuUnit(windows_only)
    said = str(err.value)
    assert said.startswith(f"{windows_only}: no binary for this platform ({fmpy.platform}: binaries/{fmpy.platform}/")
    assert said.endswith("the FMU carries binaries for win64 only") and "cosim_" not in said


def test_unit_cannot_be_initialised_twice(osc_fmus):
    with FmuUnit(osc_fmus["OscillatorMass1"], "m") as u:
        _start(u)
        with pytest.raises(MasterError, match="already been initialised"):
            u.setup_experiment(0.0)


def test_state_needs_handle_state(osc_fmus, monkeypatch):
    with FmuUnit(osc_fmus["OscillatorMass1"], "m") as u:
        monkeypatch.setattr(u, "_can_state", False)
        with pytest.raises(MasterError, match="--handle-state"):
            u.get_state()


def test_mixed_type_inputs_and_outputs(osc_fmus):
    """Integer/Boolean signals travel through float64 buffers (rounded/thresholded)."""
    with FmuUnit(osc_fmus["OscillatorStopper"], "stopper") as u:
        _start(u)
        uin = np.array([0.25, 41.0, 1.0])
        yout = np.zeros(4)
        u.bind_io(["u", "count_in", "flag_in"], ["y", "count_out", "flag_out", "time"], [],
                  uin, yout, np.zeros(0))
        u.set_inputs()
        u.get_outputs()
        assert yout.tolist() == [0.0, 42.0, 0.0, 0.0]
        assert u.get("count_in") == 41 and u.get("flag_in") is True
        uin[1:] = [6.9999999, 0.0]
        u.set_inputs()
        u.get_outputs()
        assert yout[1:3].tolist() == [8.0, 1.0]


def test_a_logged_message_is_read_as_the_printf_format_it_is():
    # FMI 2.0 2.1.5: the message is a format, so an FMU writes a literal '%' as '%%' (the FMUs' binary
    # does so for any message that has one); the master reads it as text and shows one '%'
    from master import fmi_log

    class Unit:
        def __init__(self):
            self.said = []

        def _on_log(self, status, category, message):
            self.said.append((status, category, message))
    unit = Unit()
    env_id = fmi_log.register_log_target(unit)
    try:
        fmi_log._dispatch_log(env_id, b"caravan", 3, b"logStatusError", b"100%% of b'%%x' read")
    finally:
        fmi_log.unregister_log_target(env_id)
    assert unit.said == [(3, "logStatusError", "100% of b'%x' read")]


def test_before_initialisation_the_master_answers_for_the_fmu_and_names_what_has_no_value(fmu_dir):
    """An FMU gives no values before initialization mode (FMI 2.0 4.2.4; ours refuse the read): the
    master answers a read there with what it set, else the start value, and says that a calculated
    output has none yet; from initialization mode on it asks the FMU."""
    unit = FmuUnit(fmu_dir / "Towball.fmu", "towball")
    try:
        start = float(next(v.start for v in unit.variables.values() if v.name == "stiffness_y"))
        assert unit.get("stiffness_y") == start                     # the model description's
        unit.set("stiffness_y", 2.5e5)
        assert unit.get("stiffness_y") == 2.5e5                     # what the master set
        with pytest.raises(MasterError, match=r"'car_fy' \(output\) has no value before initialization mode"):
            unit.get("car_fy")
        unit.setup_experiment(0.0, 1.0)
        assert unit.get("stiffness_y") == 2.5e5
        unit.enter_initialization_mode()
        assert unit.get("stiffness_y") == 2.5e5                     # now the FMU's own answer
        assert unit.get("car_fy") == pytest.approx(0.0, abs=1e-9)   # no motion, no nose load set: no force
    finally:
        unit.close()
