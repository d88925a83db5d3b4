"""`caravan-cosim run` never loses a result: staging, interruption by signal, exit codes."""
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from caravan_cosim.cli import main
from caravan_cosim.common import exit_code
from caravan_cosim.run_command import INTERRUPTED_FOLDER


def _summary(out):
    return json.loads((out / "summary.json").read_text())


def test_a_failed_run_leaves_the_earlier_results_readable(build_dir, tmp_path, capsys):
    out = tmp_path / "out"
    ssp = str(build_dir / "CarCaravan.ssp")
    assert main(["run", "--ssp", ssp, "--scenario", "impulse", "--stop-time", "1.5", "--out", str(out), "--quiet"]) == 0
    before = (out / "results.csv").read_text()
    assert main(["run", "--ssp", ssp, "--set", "caravan.roll_inertia=-1", "--out", str(out), "--quiet"]) == 2
    assert (out / "results.csv").read_text() == before and _summary(out)["completed"]
    assert not (tmp_path / ".out.part").exists()


def test_a_roll_over_ends_with_exit_3_and_keeps_the_results(build_dir, tmp_path):
    out = tmp_path / "out"
    rc = main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--scenario", "impulse", "--speed", "40",
               "--stop-time", "4", "--out", str(out), "--quiet"])
    assert rc == 3
    s = _summary(out)
    assert not s["completed"] and "roll-over" in s["end_reason"] and 1.0 < s["end_time"] < 4.0


def test_sigterm_is_told_from_ctrl_c_by_its_exit_code(monkeypatch, capsys):
    """A CI server's timeout sends SIGTERM: the command stops as for Ctrl-C, but exits 143 (128 + 15),
    not 130, so that the caller can tell a timeout from a user's interruption; Ctrl-C stays 130."""
    import os
    import caravan_cosim.cli as cli
    codes = {}
    for sig in (signal.SIGTERM, signal.SIGINT):
        def raising_run(args, sig=sig):
            os.kill(os.getpid(), sig)      # the handler main installs raises KeyboardInterrupt here
            time.sleep(5.0)
            return 0
        monkeypatch.setattr(cli, "run", raising_run)
        codes[sig] = main(["run", "--stop-time", "0.1", "--quiet"])
        assert exit_code(False, False, interrupted=True) == codes[sig]
    assert codes == {signal.SIGTERM: 143, signal.SIGINT: 130}
    assert "interrupted" in capsys.readouterr().err


@pytest.mark.parametrize("earlier_complete_run", [False, True])
def test_sigint_stops_between_steps_keeps_the_results_marked_and_exits_130(build_dir, tmp_path,
                                                                            earlier_complete_run):
    out = tmp_path / "out"
    if earlier_complete_run:      # an interruption does not cost the complete run it would replace
        assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--stop-time", "0.5", "--out", str(out),
                     "--quiet"]) == 0
        before = (out / "results.csv").read_bytes()
    proc = subprocess.Popen([sys.executable, "-m", "caravan_cosim.cli", "run", "--ssp", str(build_dir / "CarCaravan.ssp"),
                             "--scenario", "steer-pad", "--speed", "5", "--final-speed", "12", "--stop-time", "600",
                             "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(6.0)                     # FMUs loaded and stepping
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stdout + stderr
    if earlier_complete_run:
        assert _summary(out)["completed"] and (out / "results.csv").read_bytes() == before
        assert "the earlier completed run" in stdout
        out = out / INTERRUPTED_FOLDER
    s = _summary(out)
    assert not s["completed"] and s["end_reason"].startswith("interrupted")
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) > 10 and float(rows[-1].split(",")[0]) < 600.0
    assert "KeyboardInterrupt" not in stderr and "fmi2Fatal" not in stdout + stderr


def test_record_adds_every_matching_output_and_a_pattern_matching_nothing_is_named(build_dir, tmp_path, capsys):
    out = tmp_path / "out"
    ssp = str(build_dir / "CarCaravan.ssp")
    assert main(["run", "--ssp", ssp, "--stop-time", "1.1", "--record", "caravan.tyre_*", "--record",
                 "car.slip_ratio_?", "--out", str(out), "--quiet"]) == 0
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert {f"caravan.tyre_{k}_{i}" for k in ("load", "fx", "fy", "mz") for i in (1, 2)} <= set(header)
    assert {f"car.slip_ratio_{i}" for i in range(1, 5)} <= set(header)
    assert "towball.articulation_angle" in header                  # the default set stays
    assert main(["run", "--ssp", ssp, "--stop-time", "1.1", "--record", "nothing.*", "--out", str(out),
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "nothing.*" in err and "its units: car.*, caravan.*, towball.*, driver.*" in err   # what there is


def test_verbose_logs_the_masters_steps_and_log_fmi_the_fmi_calls(build_dir, tmp_path, caplog):
    import logging
    ssp = str(build_dir / "CarCaravan.ssp")
    args = ["run", "--ssp", ssp, "--stop-time", "0.05", "--algorithm", "adaptive", "--out", str(tmp_path), "--quiet"]
    with caplog.at_level(logging.DEBUG, logger="caravan_cosim"):
        assert main(["-v"] + args) == 0
    assert any("accepted" in r.message and r.name == "caravan_cosim.master" for r in caplog.records)
    assert not any(r.name == "caravan_cosim.fmi" for r in caplog.records)
    caplog.clear()
    with caplog.at_level(logging.DEBUG, logger="caravan_cosim"):
        assert main(["--log-fmi"] + args) == 0
    calls = [r.getMessage() for r in caplog.records if r.name == "caravan_cosim.fmi"]
    assert any("fmi2DoStep(0.0, " in c for c in calls) and any("fmi2Instantiate" in c for c in calls)
    caplog.clear()
    assert main(["-q"] + args) == 0
    assert logging.getLogger("caravan_cosim").level == logging.ERROR
    assert main(args) == 0
    assert logging.getLogger("caravan_cosim").level == logging.WARNING      # each command sets its own level


def test_sigint_during_an_in_process_stability_job_exits_130_and_keeps_the_finished_speeds(build_dir, tmp_path):
    """--jobs 1 runs the impulses in this process: Ctrl-C must stop the running one between two
    steps (never inside an FMU: no fmi2Fatal), keep the speeds already written, exit 130; the
    same command then completes the job."""
    out = tmp_path / "stab"
    cmd = [sys.executable, "-m", "caravan_cosim.cli", "stability", "--ssp", str(build_dir / "CarCaravan.ssp"),
           "--jobs", "1", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    runs = out / "stability_runs.jsonl"
    deadline = time.time() + 120
    # the file's first line stamps the job; one line per finished speed follows
    while time.time() < deadline and not (runs.exists() and runs.read_text().count("\n") >= 2):
        time.sleep(0.2)                 # the first speed is done, the second is running
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stdout + stderr
    assert "Traceback" not in stderr and "fmi2Fatal" not in stdout + stderr and "interrupted" in stderr
    done = runs.read_text().count("\n") - 1
    assert 1 <= done < 4 and not (out / "stability.json").exists()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert (out / "stability.json").exists() and runs.read_text().count("\n") == 5


def test_run_ssp_carries_a_table_scenarios_csv_so_it_runs_after_the_file_is_gone(build_dir, tmp_path):
    import csv
    import shutil as sh
    import numpy as np
    from master.algorithms import AlgorithmSettings, run_cosimulation
    from master.ssp_system import load_ssp
    table = tmp_path / "my_lane_change.csv"
    sh.copy(Path(__file__).resolve().parents[1] / "examples" / "lane_change.csv", table)
    out = tmp_path / "run"
    assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--scenario", "table", "--table", str(table),
                 "--stop-time", "3", "--algorithm", "fixed", "--step", "0.005", "--quiet", "--out", str(out)]) == 0
    table.unlink()                                   # the run's own copy must be the one used
    loaded = load_ssp(out / "run.ssp")
    try:
        assert loaded.parameters["driver"]["steer_table_file"] == ("String", "run_files/my_lane_change.csv")
        r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=0.005), 0.0, 3.0, 0.01,
                             ["driver.steering_wheel_angle", "towball.articulation_angle"])
    finally:
        loaded.system.close()
    rows = list(csv.reader((out / "results.csv").open()))
    col = rows[0].index("towball.articulation_angle")
    original = np.array([float(row[col]) for row in rows[1:]])
    assert np.max(np.abs(r["driver.steering_wheel_angle"])) > 0.05
    # the same run (results.csv holds 10 significant digits)
    assert np.max(np.abs(r["towball.articulation_angle"] - original)) < 1e-8 * np.max(np.abs(original))


def test_a_unit_that_fails_ends_the_run_with_exit_code_4_and_keeps_the_results_so_far(tmp_path):
    """Build the FMUs from a copy of the project whose car lets an exception escape into pythonfmu
    after 0.5 s (what a broken third-party FMU does: fmi2Error or fmi2Fatal), run the impulse: the
    run ends cleanly, the rows up to the failure are written, the summary names the unit, exit 4."""
    import os
    import shutil as sh
    root = Path(__file__).resolve().parents[1]
    for d in ("vehicle_physics", "fmus", "car_fmu", "caravan_fmu", "towball_fmu", "driver_fmu", "master",
              "analysis", "ssp"):
        sh.copytree(root / d, tmp_path / d, ignore=sh.ignore_patterns("__pycache__"))
    script = tmp_path / "car_fmu" / "car_slave.py"
    text = script.read_text()
    anchor = "    def derivatives(self, x, inputs, model):\n"
    assert text.count(anchor) == 1
    script.write_text(text.replace(anchor, anchor + "        if x[cr.X] > 12.5:   # 0.5 s at 25 m/s\n"
                                                    "            raise GeneratorExit('deliberate failure')\n"))
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    cli = lambda *a: subprocess.run([sys.executable, "-m", "caravan_cosim.cli", *a], cwd=tmp_path, env=env,
                                    capture_output=True, text=True, timeout=600)
    assert cli("build", "--out", str(tmp_path / "build")).returncode == 0
    proc = cli("run", "--ssp", str(tmp_path / "build" / "CarCaravan.ssp"), "--algorithm", "fixed", "--step", "0.005",
               "--stop-time", "2", "--quiet", "--out", str(tmp_path / "out"))
    assert proc.returncode == 4, proc.stdout + proc.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert not s["completed"] and "car" in s["end_reason"]
    rows = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert 0.4 < float(rows[-1].split(",")[0]) < 0.6


def test_a_ctrl_c_while_the_fmus_load_is_held_until_they_are_loaded_then_they_are_freed(build_dir, monkeypatch):
    # pythonfmu makes a KeyboardInterrupt inside an FMU's Python fmi2Fatal: load_ssp holds the signal
    # while it instantiates and sets up the units, frees them, and only then raises it
    import os
    import master.units as mu
    from master.interrupts import deferred_interrupts, stop_requested
    from master.ssp_system import load_ssp
    made, original = [], mu.FmuUnit.__init__

    def instantiate(self, *args, **kwargs):
        original(self, *args, **kwargs)
        made.append(self)
        if len(made) == 1:
            os.kill(os.getpid(), signal.SIGINT)
    monkeypatch.setattr(mu.FmuUnit, "__init__", instantiate)
    with deferred_interrupts():
        with pytest.raises(KeyboardInterrupt):
            load_ssp(build_dir / "CarCaravan.ssp")
    assert len(made) == 4                                   # every unit made, none interrupted
    assert all(u._state == mu._FREED for u in made)         # and all freed
    assert not stop_requested()                             # raised once, not again by a later run



def test_a_ctrl_c_while_the_units_are_freed_waits_until_all_are(build_dir, monkeypatch):
    import os
    import master.units as mu
    from master.interrupts import deferred_interrupts
    from master.ssp_system import load_ssp
    original = mu.FmuUnit.free
    calls = []

    def free(self):
        calls.append(self)
        if len(calls) == 1:
            os.kill(os.getpid(), signal.SIGINT)
        original(self)
    with deferred_interrupts():
        loaded = load_ssp(build_dir / "CarCaravan.ssp")
        monkeypatch.setattr(mu.FmuUnit, "free", free)
        with pytest.raises(KeyboardInterrupt):
            loaded.system.close()
    assert all(u._state == mu._FREED for u in loaded.system.units.values())


def test_a_signal_held_while_fmu_calls_fail_is_still_an_interrupt():
    import os
    from master.interrupts import deferred_interrupts, fmu_calls, stop_requested
    with deferred_interrupts():
        with pytest.raises(KeyboardInterrupt):
            with fmu_calls():
                os.kill(os.getpid(), signal.SIGINT)
                raise ValueError("a unit failed meanwhile")
    assert not stop_requested()


def test_ctrl_c_on_a_terminal_stops_a_dask_study_without_worker_tracebacks(build_dir, tmp_path):
    """A terminal's Ctrl-C reaches the whole process group: the dask workers ignore it (they each
    printed a KeyboardInterrupt traceback), the command stops them, keeps its finished rows, exits 130."""
    import os
    out = tmp_path / "study"
    cmd = [sys.executable, "-m", "caravan_cosim.cli", "study", "damping-rate", "--method", "time", "--jobs", "2",
           "--ssp", str(build_dir / "CarCaravan.ssp"), "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)          # a process group of its own, as a terminal's
    rows = out / "study.csv"
    deadline = time.time() + 120
    while time.time() < deadline and not (rows.exists() and rows.read_text().count("\n") >= 2):
        time.sleep(0.2)                 # the workers are up and a case is done
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the study finished before the interrupt reached it")
    assert proc.returncode == 130, stdout + stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert "interrupted" in stderr and rows.read_text().count("\n") >= 2


def test_a_ctrl_c_while_a_results_files_are_written_waits_until_all_are(tmp_path):
    """stability.json, stability.png and levers.png are one result: a signal while they are written is
    raised once the last is in place (an interrupted job left a new stability.json beside an old
    levers.png)."""
    import os
    from master.interrupts import deferred_interrupts, uninterrupted
    written = []
    with deferred_interrupts():
        with pytest.raises(KeyboardInterrupt):
            with uninterrupted():
                for name in ("stability.json", "stability.png", "levers.png"):
                    if name == "stability.png":
                        os.kill(os.getpid(), signal.SIGINT)      # Ctrl-C between two of the files
                        time.sleep(0.05)
                    (tmp_path / name).write_text("new")
                    written.append(name)
    assert written == ["stability.json", "stability.png", "levers.png"]
