"""`caravan-cosim run`: every scenario writes its files; user mistakes exit 2 with one line."""
import json

import pytest
from fmpy.ssp.ssd import read_ssv

from caravan_cosim.cli import main
from ssp_edit import edited_ssp

REQUIRED = ["towball.articulation_angle", "car.yaw", "caravan.yaw", "car.speed", "caravan.roll",
            "caravan.tyre_load_1", "caravan.tyre_load_2", "driver.steering_wheel_angle"]


@pytest.mark.parametrize("scenario,extra", [
    ("impulse", []), ("step", ["--amplitude", "10"]), ("sine", []), ("straight", []),
    ("steer-pad", ["--final-speed", "6", "--ramp-time", "2"]),
    ("table", ["--table", "examples/lane_change.csv"]),
])
def test_each_scenario_writes_its_results(build_dir, tmp_path, scenario, extra):
    out = tmp_path / scenario
    speed = "5" if scenario == "steer-pad" else "20"
    rc = main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--scenario", scenario, "--speed", speed,
               "--stop-time", "1.5", "--out", str(out), "--quiet"] + extra)
    assert rc == 0
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and all(n in header for n in REQUIRED)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] and summary["scenario"]["name"] == scenario
    assert summary["scenario"]["system"] == "CarCaravan" and summary["scenario"]["applied"] is True
    # the project's own .ssd states OMSimulator's fixed step for OMSimulator: not for this master
    assert summary["algorithm"]["name"] == "adaptive"
    assert summary["end_reason"] == "stop time reached"
    assert summary["statistics"]["macro_steps"] > 0
    assert "towball.articulation_angle" in summary["peaks"]
    # every column's unit, as its FMU declares it
    assert list(summary["units"]) == header
    assert summary["units"]["time"] == "s" and summary["units"]["towball.articulation_angle"] == "rad"
    assert summary["units"]["caravan.lateral_acceleration"] == "m/s2" and summary["units"]["towball.car_fy"] == "N"
    ps = read_ssv(str(out / "run.ssv"))
    values = {p.name: p.value for p in ps.parameters}
    assert float(values["caravan.sprung_mass"]) == pytest.approx(762.1)
    assert float(values["car.initial_speed"]) == pytest.approx(float(speed))
    assert (out / "plots.png").stat().st_size > 1000


def test_animation_is_written_on_request(build_dir, tmp_path):
    rc = main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--scenario", "impulse", "--stop-time", "1.2",
               "--out", str(tmp_path), "--quiet", "--animate"])
    assert rc == 0 and (tmp_path / "animation.gif").stat().st_size > 1000


@pytest.mark.parametrize("args,needle", [
    (["--parameter-set", "nosuchset"], "nosuchset"),
    (["--set", "caravan.no_such_parameter=1"], "no_such_parameter"),
    (["--set", "trailer.sprung_mass=1"], "trailer"),
    (["--speed", "-3"], "speed"),
    (["--step", "-0.01", "--algorithm", "fixed"], "step"),
    (["--tolerance", "0"], "tolerance"),
    (["--scenario", "table", "--table", "no/such/file.csv"], "no/such/file.csv"),
    (["--ssp", "no_such.ssp"], "no_such.ssp"),
    (["--ssp", "examples"], "--ssp examples: a folder, not an .ssp file"),
    (["--set", "caravan.sprung_mass=-5"], "sprung_mass"),
    (["--set", "caravan.hitch_to_cog=40"], "hitch_to_cog"),
    (["--config", "no/such/scenario.toml"], "no/such/scenario.toml"),
    (["--set", "caravan.=5"], "component.parameter=value"),
    (["--set", "caravan.tyre_file=007"], "caravan.tyre_file = '007': no such file"),   # its text, not 7.0
    (["--system", "CarAlone"], "describes the system CarCaravan"),
    (["--algorithm", "fixed", "--step", "0.05", "--output-interval", "0.01"], "--output-interval"),
    (["--table", "examples/lane_change.csv"], "scenario 'table'"),          # read by no other scenario
    (["--algorithm", "fixed", "--tolerance", "0.5"], "--tolerance: the fixed master takes no tolerance"),
    (["--scenario", "straight", "--amplitude", "20"], "--amplitude: not read by the scenario 'straight'"),
    (["--scenario", "steer-pad", "--duration", "1"], "--duration: not read by the scenario 'steer-pad'"),
    (["--radius", "20"], "--radius: not read by the scenario 'impulse'"),
    (["--amplitude", "1000"], "amplitude must be within +-720 deg of steering wheel (two turns), got 1000"),
    (["--scenario", "step", "--amplitude", "-750"], "within +-720 deg of steering wheel (two turns), got -750"),
    (["--set", "caravan.yaw_inertia=2000", "--set", "caravan.yaw_inertia=2100"], "given twice (2000 and 2100)"),
    (["--stop-time", "1e9"], "1e+11 result rows, more than 5,000,000: give a longer --output-interval"),
    (["--stop-time", "40000", "--record", "*"], "result values, more than 150,000,000: record fewer signals"),
    # the scenario starts both vehicles alike; a start of one alone cannot be coupled
    (["--set", "caravan.initial_speed=5"], "towball: the car's ball and the caravan's coupling head start 20 m/s"),
    (["--set", "caravan.initial_hitch_x=50"], "start 50 m apart"),
    # an option and a --set of the parameter it sets ask for two values; neither is dropped unsaid
    (["--amplitude", "30", "--set", "driver.steer_amplitude=0.5"],
     "--amplitude 30 sets driver.steer_amplitude = 0.523599, and --set driver.steer_amplitude = 0.5 says otherwise"),
    (["--scenario", "step", "--set", "driver.steering_mode=sine"], "--scenario 'step' sets driver.steering_mode"),
    (["--speed", "20", "--set", "car.initial_speed=22"], "--speed 20 sets car.initial_speed = 20, and --set"),
])
def test_user_mistakes_exit_2_with_one_line(build_dir, tmp_path, capsys, args, needle):
    if "--ssp" not in args:
        args = ["--ssp", str(build_dir / "CarCaravan.ssp")] + args
    out = tmp_path / "run"
    rc = main(["run", "--out", str(out), "--stop-time", "0.5", "--quiet"] + args)
    err = capsys.readouterr().err.strip()
    assert rc == 2
    *before, line = err.splitlines()
    assert needle in line
    # a value far outside a car or caravan is said before the physics refuses it, and nothing else is
    assert all(b.startswith(f"WARNING caravan_cosim: {needle}") or
               b.startswith(f"WARNING caravan_cosim: caravan.{needle} =") for b in before), before
    assert len(before) == (needle == "hitch_to_cog")
    assert not (out / "results.csv").exists()
    assert not (tmp_path / ".run.part").exists()              # no staging folder left behind


def _replace_in(member, old, new):
    return lambda name, data: data.replace(old, new, 1) if name == member else data


@pytest.mark.parametrize("edit,needles", [
    (_replace_in("SystemStructure.ssd", b"<ssd:Connections>", b"<ssd:Connections><ssd:Bogus/>"),
     ["broken.ssp", "line"]),                                        # schema violation in the .ssd
    (_replace_in("resources/caravan_baseline.ssv", b"<ssv:Parameters>", b"<ssv:Parameters><oops"),
     ["broken.ssp", "line"]),                                        # malformed XML in an .ssv
    (lambda name, data: None if name.endswith("Towball.fmu") else data, ["Towball.fmu"]),   # missing FMU
    (_replace_in("SystemStructure.ssd", b"<cc:MaxStep>0.02</cc:MaxStep>", b"<cc:MaxStep>soon</cc:MaxStep>"),
     ["broken.ssp", "MaxStep", "soon"]),                            # a step limit that is not a number
])
def test_broken_ssp_is_reported_in_one_line(build_dir, tmp_path, capsys, edit, needles):
    ssp = edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "broken.ssp", edit)
    rc = main(["run", "--ssp", str(ssp), "--out", str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert all(n in err for n in needles)


@pytest.mark.parametrize("where,needle", [
    ("ssv", "must be > 0 kg m2, got -5.0 (set in bad.ssp: resources/caravan_baseline.ssv)"),
    ("set", "must be > 0 kg m2, got -5.0 (set in --set caravan.yaw_inertia)"),
    ("set over the scenario's", "must be > 0 s, got -1.0 (set in --set driver.steer_duration)"),
])
def test_a_value_an_fmu_refuses_is_traced_to_where_it_was_set(build_dir, tmp_path, capsys, where, needle):
    ssp, extra = build_dir / "CarCaravan.ssp", ["--set", "caravan.yaw_inertia=-5"]
    if where == "set over the scenario's":          # a setting the scenario also makes
        extra = ["--set", "driver.steer_duration=-1"]
    if where == "ssv":
        ssp, extra = edited_ssp(ssp, tmp_path / "bad.ssp", _replace_in(
            "resources/caravan_baseline.ssv", b'<ssv:Real value="1078.8"/>', b'<ssv:Real value="-5"/>')), []
    assert main(["run", "--ssp", str(ssp), "--out", str(tmp_path / "r"), "--quiet", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "parameter '" in err and needle in err


def _end_of_last_fmu(ssp):
    """Where the .ssp's last FMU member ends: a writer killed before the zip directory stops there."""
    import zipfile
    with zipfile.ZipFile(ssp) as zf:
        last = max((i for i in zf.infolist() if i.filename.endswith(".fmu")), key=lambda i: i.header_offset)
    head = ssp.read_bytes()[last.header_offset:last.header_offset + 30]
    return (last.header_offset + 30 + int.from_bytes(head[26:28], "little") + int.from_bytes(head[28:30], "little")
            + last.compress_size)


@pytest.mark.parametrize("cut", [100, 5000, "after the last FMU"])
def test_a_cut_off_ssp_is_called_damaged_not_read_as_its_last_fmu(build_dir, tmp_path, capsys, cut):
    # its FMUs are stored, so a zip reader can find the last FMU's own directory in what is left
    data = (build_dir / "CarCaravan.ssp").read_bytes()
    ssp = tmp_path / "cut.ssp"
    ssp.write_bytes(data[:_end_of_last_fmu(build_dir / "CarCaravan.ssp")] if isinstance(cut, str) else data[:-cut])
    rc = main(["run", "--ssp", str(ssp), "--out", str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "cut.ssp: not an intact SSP archive" in err and "SystemStructure.ssd" not in err


def test_reference_option_reports_the_cosimulation_error(build_dir, tmp_path, capsys):
    rc = main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--scenario", "impulse", "--stop-time", "1.5",
               "--out", str(tmp_path), "--quiet", "--reference"])
    assert rc == 0 and (tmp_path / "reference.csv").exists()
    err = json.loads((tmp_path / "summary.json").read_text())["reference"]["errors"]
    e = err["towball.articulation_angle"]
    assert 0.0 < e["relative_to_peak"] < 0.02
    # the console names the worst signal, so that the check is seen where it was asked for
    name, worst = max(((n, v["relative_to_peak"]) for n, v in err.items() if v["relative_to_peak"] is not None),
                      key=lambda nv: nv[1])
    assert (f"against the monolithic reference: largest deviation {100 * worst:.2g} % of its peak ({name})"
            in capsys.readouterr().out)


def test_a_user_mistake_is_one_line_in_a_fresh_process_and_the_fmu_messages_come_with_v(build_dir, tmp_path):
    """What a user's terminal shows (not pytest's captured stream): one line; with -v, the FMUs' own
    messages as well."""
    import subprocess
    import sys
    cmd = [sys.executable, "-m", "caravan_cosim.cli", "run", "--ssp", str(build_dir / "CarCaravan.ssp"),
           "--out", str(tmp_path / "run"), "--stop-time", "0.5", "--quiet", "--set", "caravan.sprung_mass=-5"]
    plain = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert plain.returncode == 2
    assert plain.stderr.strip().splitlines() == ["caravan-cosim: error: caravan: parameter 'sprung_mass' "
                                                 "must be > 0 kg, got -5.0 (set in --set caravan.sprung_mass)"]
    verbose = subprocess.run(cmd[:3] + ["-v"] + cmd[3:], capture_output=True, text=True, timeout=300)
    assert verbose.returncode == 2 and "caravan [logStatusError]" in verbose.stderr


def test_every_command_reads_set_the_same_way():
    """One parser for component.parameter=value (analysis.cli_args): numbers become floats, text stays."""
    from analysis.cli_args import parse_sets
    assert parse_sets(["car.initial_speed=20", "caravan.formulation=thesis"]) == {
        "car.initial_speed": 20.0, "caravan.formulation": "thesis"}
    for bad in ("nodot=1", "car.speed", "car.speed="):
        with pytest.raises(ValueError, match="expected component.parameter=value"):
            parse_sets([bad])
    with pytest.raises(ValueError, match=r"^--set caravan.yaw_inertia is given twice \(2000 and 2100\); give it once$"):
        parse_sets(["caravan.yaw_inertia=2000", "car.initial_speed=20", "caravan.yaw_inertia=2100"])


def test_a_parameter_set_twice_on_the_command_line_is_one_line_and_exit_2(capsys):
    assert main(["stability", "--set", "caravan.yaw_inertia=2000", "--set", "caravan.yaw_inertia=2100",
                 "--out", "/nonexistent-not-created"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "caravan-cosim: error: --set caravan.yaw_inertia is given twice (2000 and 2100); give it once"]


@pytest.mark.parametrize("argv,said", [
    (["run", "--step", "abc"], "caravan-cosim run: error: argument --step: invalid float value: 'abc' "
                               "(options: caravan-cosim run --help)"),
    (["stability", "--no-such", "1"], "caravan-cosim stability: error: unrecognized arguments: --no-such 1 "
                                      "(options: caravan-cosim stability --help)"),
    (["nosuch"], "caravan-cosim: error: argument command: invalid choice: 'nosuch'"),
])
def test_an_option_argparse_refuses_is_one_line_naming_the_command(capsys, argv, said):
    """As every other mistake is one line (it printed argparse's whole usage block first)."""
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith(said), err


def test_run_help_states_each_default_once(capsys):
    """Most of run's defaults come from the scenario and are written in the help itself; an
    appended "(default: None)" would contradict them."""
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: None)" not in text
    assert "(default 25, steer-pad 2)" in text and "master algorithm (default adaptive;" in text and "(default: baseline)" in text


@pytest.mark.parametrize("command", [["run", "--out", "/"], ["run", "--out", ""], ["build", "--out", "{file}"],
                                     ["export-crosscheck", "--out", "{file}"],
                                     ["stability", "--speeds", "25,30", "--out", "{file}"]])
def test_an_output_path_that_cannot_be_a_folder_is_one_line_exit_2(build_dir, tmp_path, capsys, command):
    a_file = tmp_path / "a_file"
    a_file.write_text("kept")
    args = [c.replace("{file}", str(a_file)) for c in command]
    if args[0] in ("run", "stability"):
        args += ["--ssp", str(build_dir / "CarCaravan.ssp")]
    if args[0] == "export-crosscheck":
        args += ["--build", str(build_dir)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "error" in err
    assert a_file.read_text() == "kept"


def test_the_system_is_the_ssps_and_a_table_runs_run_ssp_runs_again_cleanly(build_dir, tmp_path, recwarn):
    import zipfile
    out = tmp_path / "alone"
    assert main(["run", "--ssp", str(build_dir / "CarAlone.ssp"), "--out", str(out), "--stop-time", "0.5",
                 "--quiet"]) == 0
    assert json.loads((out / "summary.json").read_text())["system"] == "CarAlone"
    first, again = tmp_path / "lane", tmp_path / "lane2"
    table = ["--scenario", "table", "--table", "examples/lane_change.csv", "--stop-time", "0.5", "--quiet"]
    assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--out", str(first), *table]) == 0
    assert main(["run", "--ssp", str(first / "run.ssp"), "--out", str(again), *table]) == 0
    with zipfile.ZipFile(again / "run.ssp") as ssp, zipfile.ZipFile(ssp.open("resources/Driver.fmu")) as fmu:
        names = fmu.namelist()
    assert len(names) == len(set(names)) and any(n.endswith("run_files/lane_change.csv") for n in names)
    assert not [w for w in recwarn if "Duplicate name" in str(w.message)]
    # another tool repeats the run to its end: the run's stop time is the system's default experiment
    with zipfile.ZipFile(again / "run.ssp") as ssp:
        assert 'stopTime="0.5"' in ssp.read("SystemStructure.ssd").decode()


def test_a_fixed_step_longer_than_the_result_interval_is_taken_with_results_every_step(build_dir, tmp_path):
    import csv
    out = tmp_path / "coarse"
    assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--out", str(out), "--algorithm", "fixed",
                 "--step", "0.02", "--stop-time", "0.4", "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["algorithm"]["step"] == 0.02
    assert summary["statistics"]["macro_steps"] == 20                      # 0.4 s in steps of 20 ms, not 10
    with open(out / "results.csv") as fh:
        times = [float(row["time"]) for row in csv.DictReader(fh)]
    assert times[1] - times[0] == pytest.approx(0.02) and times[-1] == pytest.approx(0.4)


def test_an_input_after_the_runs_end_is_said(build_dir, tmp_path, caplog):
    assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--out", str(tmp_path / "r"),
                 "--start", "20", "--stop-time", "0.2", "--quiet"]) == 0
    assert any("no steering input" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize("args,said", [
    (["--speed", "100"], "speeds are in m/s: 100 m/s is 360 km/h"),             # km/h meant?
    (["--algorithm", "fixed", "--step", "0.05"], "longer than CarCaravan.ssp's MaxStep (0.02 s)"),
    (["--ssp", "{build}/CarAlone.ssp", "--parameter-set", "condition3"],
     "the parameter set condition3 changes only caravan, which CarAlone.ssp does not have"),
])
def test_settings_that_are_likely_mistakes_are_said_before_the_run(build_dir, tmp_path, caplog, args, said):
    args = [a.replace("{build}", str(build_dir)) for a in args]
    ssp = [] if "--ssp" in args else ["--ssp", str(build_dir / "CarCaravan.ssp")]
    assert main(["run", *ssp, "--out", str(tmp_path / "r"), "--stop-time", "0.1", "--quiet", *args]) == 0
    assert any(said in r.getMessage() for r in caplog.records)


def test_a_value_the_ssp_binds_that_the_scenario_replaces_is_said(build_dir, tmp_path, caplog):
    # an .ssp made for 30 m/s runs the impulse scenario at its default 25 m/s: said, not silent
    ssp = edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "fast.ssp", _replace_in(
        "resources/driver_baseline.ssv", b'<ssv:Parameter name="set_speed"><ssv:Real value="25.0"/>',
        b'<ssv:Parameter name="set_speed"><ssv:Real value="30.0"/>'))
    assert main(["run", "--ssp", str(ssp), "--out", str(tmp_path / "r"), "--stop-time", "0.1", "--quiet"]) == 0
    said = [r.getMessage() for r in caplog.records if "replaced values" in r.getMessage()]
    assert said == ["the impulse scenario replaced values fast.ssp binds: driver.set_speed 30 -> 25 (its options, "
                    "or --set component.parameter=value, choose them)"]
    caplog.clear()                                   # the project's own .ssp binds the FMUs' defaults: nothing
    assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--out", str(tmp_path / "r2"),
                 "--stop-time", "0.1", "--quiet"]) == 0
    assert not any("replaced values" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize("parameters,needle", [
    ('"caravan.nonexist" = 1', "[parameters] caravan.nonexist: component 'caravan' has no parameter"),
    ('"caravan.yaw_inerta" = 1', "has no parameter 'yaw_inerta' (did you mean 'yaw_inertia'?)"),   # as --set says
    ('caravan = { sprung_mass = 700 }', "[parameters] caravan: expected"),
    # TOML's true is no number: it would run as a yaw inertia of 1 kg m2
    ('"caravan.yaw_inertia" = true', "[parameters] caravan.yaw_inertia=true: not a valid Real"),
])
def test_a_config_files_parameter_mistake_names_the_file(build_dir, tmp_path, capsys, parameters, needle):
    config = tmp_path / "scenario.toml"
    config.write_text(f'name = "straight"\nstop_time = 0.2\n[parameters]\n{parameters}\n')
    assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--config", str(config),
                 "--out", str(tmp_path / "r"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "scenario.toml" in err and needle in err


@pytest.mark.parametrize("settings,needle", [
    ('name = "steer-pad"\namplitude_deg = 30.0', "the scenario 'steer-pad' does not read amplitude_deg"),
    ('radius = 40.0', "the scenario 'impulse' does not read radius"),         # impulse: the default scenario
    ('start = 2.0', "start (did you mean start_time?); the settings are name, speed,"),
    ('name = "impulsee"\namplitude_deg = 30.0', "unknown scenario 'impulsee' (choose from impulse,"),
    ('name = ["impulse"]', "unknown scenario ['impulse']"),
    ('speed = true', "scenario setting 'speed' must be a finite number, got True"),
    ('amplitude_deg = "large"', "scenario setting 'amplitude_deg' must be a finite number, got 'large'"),
    ('amplitude_deg = 30.0\n[parameters]\n"driver.steer_amplitude" = 0.5',
     "amplitude_deg = 30 sets driver.steer_amplitude = 0.523599, and "),
])
def test_a_config_files_scenario_mistake_names_the_file_and_the_setting(build_dir, tmp_path, capsys,
                                                                       settings, needle):
    config = tmp_path / "scenario.toml"
    config.write_text("stop_time = 0.2\n" + settings + "\n")     # (a [parameters] table comes last)
    assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--config", str(config),
                 "--out", str(tmp_path / "r"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "scenario.toml: " in err and needle in err


def test_a_scenario_setting_and_a_parameter_setting_contradict_only_where_both_are_given_and_differ():
    from master.scenarios import Scenario, contradicting_settings
    thirty = Scenario(amplitude_deg=30.0)
    assert contradicting_settings(thirty, {"amplitude_deg"}, {"driver.steer_amplitude": 0.5}) == [
        ("amplitude_deg", "driver.steer_amplitude", pytest.approx(0.5235987755982988, rel=1e-15), 0.5)]
    # the same value twice is no contradiction; nor a parameter whose field the user did not give
    assert contradicting_settings(thirty, {"amplitude_deg"}, {"driver.steer_amplitude": 0.5235987755982988}) == []
    assert contradicting_settings(thirty, {"speed"}, {"driver.steer_amplitude": 0.5}) == []
    # the speed gives the end of the ramp only where no final speed is given: a ramp to 25 m/s is meant
    assert contradicting_settings(Scenario(speed=20.0), {"speed"}, {"driver.final_set_speed": 25.0}) == []
    # a car alone has no caravan whose start speed the speed would set
    assert contradicting_settings(Scenario(speed=20.0, system="CarAlone"), {"speed"},
                                  {"caravan.initial_speed": 22.0}) == []
    assert [c[1] for c in contradicting_settings(Scenario(speed=20.0), {"speed"},
                                                 {"caravan.initial_speed": 22.0})] == ["caravan.initial_speed"]


def test_a_setting_the_final_scenario_does_not_read_is_refused_wherever_it_was_given():
    from master.scenarios import Scenario, ScenarioError, scenario_parameters
    with pytest.raises(ScenarioError, match=r"'straight' does not read amplitude_deg \(= 30"):
        scenario_parameters(Scenario(name="straight", amplitude_deg=30.0))
    # the defaults of settings it does not read are no mistake; the steer-pad starts at 2 m/s
    assert scenario_parameters(Scenario(name="steer-pad"))["car.initial_speed"] == 2.0
    assert scenario_parameters(Scenario(name="straight"))["car.initial_speed"] == 25.0


def test_a_run_in_a_fresh_process_ends_with_everything_written_and_nothing_left(build_dir, tmp_path):
    """The command skips the interpreter's teardown after a run (caravan_cosim.cli.entry): its results,
    summary and plot are complete, its last line is printed, the exit code is the run's, and the
    FMUs' extracted folders are gone; a user mistake still exits 2 with its line."""
    import os
    import subprocess
    import sys
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch)}
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "caravan_cosim.cli", "run", "--ssp", str(build_dir / "CarCaravan.ssp"),
           "--out", str(out), "--stop-time", "2", "--quiet"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1].startswith("completed: stop time reached")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] and summary["end_time"] == pytest.approx(2.0)
    assert len((out / "results.csv").read_text().splitlines()) == 202     # header and 0..2 s every 10 ms
    assert (out / "plots.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert list(scratch.iterdir()) == []
    stopped = subprocess.run(cmd + ["--set", "caravan.max_roll_angle=0.001", "--amplitude", "90"],
                             capture_output=True, text=True, timeout=300, env=env)
    assert stopped.returncode == 3 and "stopped early" in stopped.stdout
    bad = subprocess.run(cmd + ["--step", "-1"], capture_output=True, text=True, timeout=300, env=env)
    assert bad.returncode == 2 and bad.stderr.strip() == "caravan-cosim: error: --step must be > 0, got -1.0"
    assert list(scratch.iterdir()) == []


def test_a_stop_after_a_step_beyond_the_coupling_limit_says_the_coupling_diverged(build_dir, tmp_path):
    """A fixed 30 ms step (the .ssd's MaxStep is 20 ms, the coupling's limit 22.9 ms) ends in a
    'pitch-over' at 3.3 s with accelerations of hundreds of g: the line and the summary say that the
    coupling most likely diverged; a stop at a step within the limit says nothing of the kind."""
    args = ["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--algorithm", "fixed", "--quiet"]
    assert main(args + ["--step", "0.03", "--output-interval", "0.03", "--out", str(tmp_path / "a")]) == 3
    reason = json.loads((tmp_path / "a" / "summary.json").read_text())["end_reason"]
    assert "most likely the co-simulation's coupling diverged" in reason and "MaxStep 20 ms" in reason
    assert main(args + ["--step", "0.01", "--out", str(tmp_path / "b"), "--stop-time", "3",
                        "--set", "caravan.max_roll_angle=0.001"]) == 3
    assert "coupling diverged" not in json.loads((tmp_path / "b" / "summary.json").read_text())["end_reason"]


def test_out_naming_a_file_is_refused_before_the_run(tmp_path, capsys):
    target = tmp_path / "notes.txt"
    target.write_text("mine")
    assert main(["run", "--out", str(target), "--quiet"]) == 2
    assert "a file, not a folder for the results" in capsys.readouterr().err
    assert target.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_a_link_value_the_physics_refuses_is_said_by_the_fmu_not_by_the_link_check(tmp_path, capsys):
    """The link check (analysis.link_guard) linearises a changed link; a stiffness it cannot take is
    left to the FMU, whose refusal is the one line the user gets."""
    assert main(["run", "--set", "towball.stiffness_y=-5", "--out", str(tmp_path / "r"), "--stop-time", "1",
                 "--quiet"]) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        "caravan-cosim: error: towball: parameter 'stiffness_y' must be > 0 N/m, got -5.0 "
        "(set in --set towball.stiffness_y)")


@pytest.mark.parametrize("command", [["stability"], ["levers"], ["study", "mass", "--method", "eigen"],
                                     ["map", "--x", "caravan.yaw_inertia=1000:1100:2",
                                      "--y", "caravan.hitch_to_cog=3.1:3.2:2"],
                                     ["report", "--method", "eigen"], ["run"], ["build"]])
def test_an_output_folder_that_is_a_file_is_said_alike_by_every_command(tmp_path, capsys, command):
    taken = tmp_path / "taken"
    taken.write_text("mine")
    assert main([*command, "--out", str(taken)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"caravan-cosim: error: --out {taken}: a file, not a folder for the results"
    assert taken.read_text() == "mine"


@pytest.mark.parametrize("refused", ["car", "caravan"])
def test_a_parameter_both_vehicles_have_is_refused_naming_the_component_that_has_the_bad_value(
        tmp_path, capsys, refused):
    """max_substep is the car's and the caravan's: the eigenvalue commands' refusal names the
    component (as the FMUs' does) and so the --set that gave it, not neither of the two."""
    good = "caravan" if refused == "car" else "car"
    assert main(["levers", "--set", f"{refused}.max_substep=-1", "--set", f"{good}.max_substep=0.01"]) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        f"caravan-cosim: error: {refused}: parameter 'max_substep' must be > 0 s, got -1.0 "
        f"(set in --set {refused}.max_substep)")


def test_a_mistyped_name_is_answered_with_the_names_meant():
    from master.suggest import close_names
    known = ["sprung_mass", "unsprung_mass", "spring_rate", "yaw_inertia", "roll_inertia"]
    assert close_names("sprung_mas", known) == ["sprung_mass"]            # a slip of a letter: that one
    assert close_names("yaw_inertai", known) == ["yaw_inertia"]
    assert close_names("mass", known) == ["sprung_mass", "unsprung_mass"]  # a part of a name: those holding it
    assert close_names("colour", known) == []
    # names equally like the one typed are all said, not one of them at random; a short part says none
    loads = ["tyre_load_1", "tyre_load_2", "tyre_load_3", "tyre_load_4"]
    assert close_names("tyre_load", loads) == loads[:3]
    assert close_names("a", known) == []


def test_a_car_too_heavy_for_its_tyres_is_told_which_setting_made_the_load(capsys):
    """A sprung mass given in grams: the refusal blamed 'tyre_vertical_stiffness', which the user never
    set, and said nothing of where the load came from; now it lists what makes the load and names the
    one of them the user set."""
    assert main(["levers", "--set", "car.sprung_mass=1546600"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "the static front tyre load" in err and "'sprung_mass'" in err
    assert err.endswith("(set in --set car.sprung_mass)")


def test_a_fault_of_the_tool_exits_70_with_its_traceback_not_1(monkeypatch, capsys):
    """1 is regress' "a regression": a bug (an exception no check names) must not pass for one."""
    import caravan_cosim.cli as cli

    def broken(args):
        raise KeyError("time_tolerance")
    monkeypatch.setitem(cli.ANALYSIS_COMMANDS, "levers", broken)
    assert main(["levers"]) == cli.INTERNAL_ERROR == 70
    err = capsys.readouterr().err
    assert "Traceback" in err and "KeyError: 'time_tolerance'" in err and "internal error in 'levers'" in err


def test_a_full_or_read_only_file_system_is_a_user_error_not_a_traceback(monkeypatch, capsys):
    import errno
    import caravan_cosim.cli as cli

    def read_only(args):
        raise OSError(errno.EROFS, "Read-only file system", "/mnt/ro/report.md")
    monkeypatch.setitem(cli.ANALYSIS_COMMANDS, "levers", read_only)
    assert main(["levers"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "caravan-cosim: error: cannot use /mnt/ro/report.md: Read-only file system"


def test_the_scenarios_defaults_are_the_drivers_data_file_values():
    """The thesis' impulse, the steer-pad circle, the speed ramp and the towing speed are stated once,
    in the driver's data file (its FMU's defaults): the scenario that sets the driver takes them from
    there, so the two cannot drift apart (they were written in both, and in the analyses)."""
    import math
    from master.scenarios import IMPULSE_AMPLITUDE_DEG, TOWING_SPEED, Scenario, scenario_parameters
    from vehicle_physics.driver import DriverParameters
    d = DriverParameters()
    impulse = scenario_parameters(Scenario())
    assert impulse["driver.steer_amplitude"] == d.steer_amplitude and IMPULSE_AMPLITUDE_DEG == 60.0
    assert (impulse["driver.steer_start"], impulse["driver.steer_duration"]) == (d.steer_start, d.steer_duration)
    pad = scenario_parameters(Scenario(name="steer-pad"))
    assert pad["driver.pad_radius"] == d.pad_radius and pad["driver.speed_ramp_duration"] == d.speed_ramp_duration
    assert TOWING_SPEED == d.set_speed and math.isclose(Scenario().resolved().speed, d.set_speed)


def test_the_vehicles_start_speed_is_the_drivers_towing_speed():
    """The FMUs' default start speed and the driver's set speed are one towing speed: a vehicle
    trimmed at another speed than the driver holds would start with a speed step."""
    from fmus.fmu_settings import vehicle_start_parameters
    from master.scenarios import TOWING_SPEED
    (start,) = [v for n, v, *_ in vehicle_start_parameters("") if n == "initial_speed"]
    assert start == TOWING_SPEED
