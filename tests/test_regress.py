"""`caravan-cosim regress`: golden co-simulation results, band comparison, update, and what it catches."""
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest

from analysis.regress import GOLDEN_DIR, band_check
from caravan_cosim.cli import main

ROOT = Path(__file__).resolve().parent.parent


def test_band_check_allows_the_stated_time_and_value_tolerances():
    t = np.arange(0.0, 5.0, 0.02)
    ref = np.sin(2.0 * t)
    tn = t[5:]                                       # (a shifted signal has no golden before t = 0)
    # within dt the golden is linear between samples: a shift of 0.9 dt stays inside up to the
    # interpolation error (h^2/8 |f''| = 2e-4 for 0.02 s sampling)
    assert band_check(t, ref, tn, np.sin(2.0 * (tn - 0.009)), 0.01, 2e-4)[0] == 0.0   # shifted < dt
    assert band_check(t, ref, tn, np.sin(2.0 * (tn - 0.05)), 0.01, 1e-3)[0] > 0.0     # shifted > dt
    assert band_check(t, ref, t, ref + 0.9e-3, 0.0, 1e-3)[0] == 0.0                  # offset < dv
    worst, when = band_check(t, ref, t, ref + np.where(t > 3.0, 2e-3, 0.0), 0.0, 1e-3)
    assert worst == pytest.approx(1e-3) and when > 3.0


def test_a_run_that_ends_early_fails_by_its_end_and_its_signals_are_checked_up_to_there():
    """Identical to the golden until it stops at 1.5 s of the case's 2 s: the case fails, said once
    (every signal was "inf beyond" before), and no signal is outside its band up to the stop; one
    that left it before then is still named."""
    from analysis.regress import compare_case
    t = np.arange(0.0, 2.0 + 1e-9, 0.02)
    case = {"scenario": {"stop_time": 2.0}, "signals": ["x", "y"], "time_tolerance": 0.01, "value_tolerance": 0.01}
    short = t <= 1.5
    ts = t[short]
    r = compare_case("c", case, ts, {"x": np.sin(ts), "y": np.cos(ts) + np.where(ts > 1.0, 0.5, 0.0)},
                     (t, {"x": np.sin(t), "y": np.cos(t)}), units={"x": "rad", "y": "rad"})
    assert not r.passed and r.note == "ended early, at 1.5 s of 2 s"
    x, y = r.checks
    assert x.passed and x.worst == 0.0
    assert not y.passed and math.isfinite(y.worst) and 1.0 < y.worst_time <= 1.5


def test_regress_is_green_on_a_clean_checkout(build_dir, tmp_path, capsys):
    junit = tmp_path / "ci" / "regress.xml"
    assert main(["regress", "--build", str(build_dir), "--report", str(tmp_path), "--junit", str(junit)]) == 0
    out = capsys.readouterr().out
    from analysis.regress import load_cases
    n = len(load_cases())
    assert n >= 8 and f"{n}/{n} cases inside their bands" in out     # every case, the thesis-program one too
    assert "REGRESSION" not in (tmp_path / "report.md").read_text()
    assert "nan" not in (tmp_path / "report.md").read_text() + out     # the stability checks have no time
    suite = ElementTree.parse(junit).getroot().find("testsuite")
    assert suite.get("tests") == str(n) and suite.get("failures") == "0"
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases] == list(load_cases())
    assert all(c.find("failure") is None and float(c.get("time")) > 0.0 for c in cases)
    said = dict(line.split(": ", 1) for line in cases[0].find("system-out").text.splitlines())
    assert said["towball.car_fy"].startswith("ok, worst 0 N, band +-")
    # the band's half-width said with what it is made of (cases.toml's tolerances)
    assert " N (0.2 % of the golden's range, within +-0.01 s), largest difference at equal times " in said["towball.car_fy"]


def test_a_one_percent_parameter_change_fails_and_the_report_names_the_signals(build_dir, tmp_path, capsys):
    rc = main(["regress", "--build", str(build_dir), "--only", "impulse-30", "--set", "caravan.yaw_inertia=1089.588",
               "--report", str(tmp_path), "--junit", str(tmp_path / "regress.xml")])
    assert rc == 1
    report = (tmp_path / "report.md").read_text()
    assert "| impulse-30 | towball.articulation_angle |" in report and "**REGRESSION**" in report
    assert list(tmp_path.glob("impulse-30__*.png"))
    suite = ElementTree.parse(tmp_path / "regress.xml").getroot().find("testsuite")
    assert suite.get("tests") == "1" and suite.get("failures") == "1"
    failure = suite.find("testcase[@name='impulse-30']/failure")
    bad = [line.split(":")[0] for line in failure.text.splitlines()]
    assert failure.get("message").startswith(f"{len(bad)} of 6 signals outside their bands")
    assert "towball.car_fy" in bad and "beyond +-" in failure.text
    # each line says ours and the band where it is worst, with the unit, and they make its excursion
    import re
    units = {"towball.car_fy": "N", "caravan.roll": "rad", "caravan.lateral_acceleration": "m/s2"}
    for line in failure.text.splitlines():
        m = re.search(r"^(\S+): (\S+)( \S+)? beyond \+-\S+(?: \S+)? \(0.2 % of the golden's range, within "
                      r"\+-0.01 s\) at t = \S+ s "
                      r"\(new (\S+)(?: \S+)?, band (\S+) to (\S+)(?: \S+)?\)$", line)
        assert m, line
        name, worst, unit = m.group(1), float(m.group(2)), m.group(3)
        ours, lo, hi = map(float, m.groups()[3:])
        if name in units:
            assert unit == f" {units[name]}", line
        printed = 5e-4 * abs(worst) + 5e-6 * (abs(ours) + max(abs(lo), abs(hi)))    # 4 and 6 significant digits
        assert max(lo - ours, ours - hi) == pytest.approx(worst, abs=printed), line
    # each signal inside its band is named only in the case's output, not in the failure
    passed = set(_case_signals("impulse-30")) - set(bad)
    assert passed and not any(p in failure.text for p in passed)
    # a later report in the same folder that passes keeps none of these plots beside it
    from analysis.regress import CaseResult, write_report
    (tmp_path / "notes__mine.png").write_bytes(b"")          # not a case's: left alone
    write_report(tmp_path, [CaseResult("impulse-30", True)])
    assert not list(tmp_path.glob("impulse-30__*.png")) and (tmp_path / "notes__mine.png").exists()


def _case_signals(name):
    from analysis.regress import load_cases
    return load_cases()[name]["signals"]


def test_update_then_regress_is_green(build_dir, tmp_path, capsys):
    golden = tmp_path / "golden"
    shutil.copytree(GOLDEN_DIR, golden)
    change = ["--set", "car.yaw_inertia=2700"]
    args = ["regress", "--build", str(build_dir), "--only", "car-alone", "--golden", str(golden)]
    assert main(args + change + ["--update"]) == 0
    out = capsys.readouterr().out
    assert "car-alone  written - updated: changed beyond the tolerances" in out    # it says what moved
    assert "1 golden(s) written, 1 of them changed beyond the tolerances" in out
    # the folder says which model its golden holds
    assert json.loads((golden / "settings.json").read_text()) == {"car-alone": {"car.yaw_inertia": 2700.0}}
    assert main(args + change) == 0
    assert "car-alone  ok\n" in capsys.readouterr().out
    assert main(args) == 1                                                  # the old physics now fails
    out = capsys.readouterr().out               # and is told apart from a regression of the golden's model
    assert ("car-alone  REGRESSION - the golden was written with --set car.yaw_inertia=2700.0, "
            "this run has no --set") in out
    (golden / "car-alone.csv.gz").unlink()
    report = tmp_path / "report"
    assert main(args + ["--only", "car-alone", "--update", "--report", str(report)]) == 0  # named twice: runs once
    out = capsys.readouterr().out
    assert out.count("car-alone  written - new golden") == 1 and "1 golden(s) written, 0 of them" in out
    # the report of an --update says what it wrote, not that a new golden was "inside its bands"
    text = (report / "report.md").read_text()
    assert "- car-alone: new golden" in text and "inside their bands" not in text
    assert "1 golden(s) written, 0 of them changed beyond the old golden's tolerances." in text
    assert not (golden / "settings.json").exists()          # the golden of the model as it is: nothing to note
    assert main(args + ["--update"]) == 0                   # the same model again: said to be the same
    assert "car-alone  written - updated: identical" in capsys.readouterr().out
    # a golden an --update cannot read is what it mends, and it says so
    (golden / "car-alone.csv.gz").write_bytes(b"not gzip")
    assert main(args + ["--update"]) == 0
    assert "car-alone  written - replaced a golden that could not be read (golden " in capsys.readouterr().out


def test_junit_with_update_is_refused(build_dir, capsys):
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone", "--update", "--junit", "x.xml"]) == 2
    assert "--junit reports a check against the goldens" in capsys.readouterr().err


def test_update_with_set_is_refused_for_the_projects_goldens(build_dir, capsys):
    before = {p.name: p.read_bytes() for p in GOLDEN_DIR.iterdir()}
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone", "--update",
                 "--set", "car.yaw_inertia=2700"]) == 2
    out, err = capsys.readouterr()
    assert "--update with --set would write a changed model into the project's goldens" in err
    assert "car-alone" not in out
    assert {p.name: p.read_bytes() for p in GOLDEN_DIR.iterdir()} == before


def test_a_one_sign_change_in_the_physics_is_caught(tmp_path):
    """Copy the project, flip the sign of the caravan tyres' aligning moment in its yaw equation, build
    its FMUs and run a case against the committed goldens: the regression run must fail and name it."""
    for d in ("vehicle_physics", "fmus", "car_fmu", "caravan_fmu", "towball_fmu", "driver_fmu", "master",
              "analysis", "ssp", "regression"):
        shutil.copytree(ROOT / d, tmp_path / d, ignore=shutil.ignore_patterns("__pycache__"))
    src = tmp_path / "vehicle_physics" / "caravan.py"
    text = src.read_text()
    assert text.count("- l_ax * (fy1 + fy2) + mz1 + mz2") == 1
    src.write_text(text.replace("- l_ax * (fy1 + fy2) + mz1 + mz2", "- l_ax * (fy1 + fy2) - mz1 - mz2"))
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    run = lambda *a: subprocess.run([sys.executable, "-m", "caravan_cosim.cli", *a], cwd=tmp_path, env=env,
                                    capture_output=True, text=True, timeout=600)
    assert run("build", "--out", str(tmp_path / "build")).returncode == 0
    proc = run("regress", "--build", str(tmp_path / "build"), "--only", "impulse-20", "--report",
               str(tmp_path / "report"))
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "impulse-20  REGRESSION" in proc.stdout and "caravan.yaw_rate" in proc.stdout


@pytest.mark.parametrize("option,where", [("--junit", "folder"), ("--junit", "unmakeable"),
                                          ("--report", "a file"), ("--report", "unmakeable")])
def test_an_output_path_that_cannot_be_written_is_refused_before_any_case_runs(build_dir, tmp_path, capsys,
                                                                              option, where):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    path = {"folder": tmp_path, "unmakeable": blocker / "sub" / "r.xml", "a file": blocker}[where]
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone", option, str(path)]) == 2
    out, err = capsys.readouterr()
    assert option in err and len(err.strip().splitlines()) == 1
    assert "car-alone" not in out                                  # nothing ran


def test_unknown_case_is_one_line_exit_2(build_dir, capsys):
    assert main(["regress", "--build", str(build_dir), "--only", "nonsense"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "nonsense" in err


def test_a_change_no_unit_accepts_is_one_line_exit_2_not_a_regression(build_dir, tmp_path, capsys):
    golden = tmp_path / "golden"
    assert main(["regress", "--build", str(build_dir), "--only", "impulse-20", "--update", "--golden", str(golden),
                 "--set", "caravan.sprung_mass=-1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "sprung_mass" in err
    assert not golden.exists()                  # no golden written from it


def test_a_check_that_cannot_run_still_writes_its_junit_report(build_dir, tmp_path, capsys):
    """A CI server reads the JUnit file: when the check cannot run (a change no unit accepts, a
    golden missing) each case it was asked for is an error with the reason, not a missing report."""
    junit = tmp_path / "ci" / "regress.xml"
    assert main(["regress", "--build", str(build_dir), "--only", "impulse-20", "car-alone",
                 "--set", "caravan.sprung_mass=-1", "--junit", str(junit)]) == 2
    err = capsys.readouterr().err.strip()
    suite = ElementTree.parse(junit).getroot().find("testsuite")
    assert suite.get("errors") == "2" and [tc.get("name") for tc in suite] == ["impulse-20", "car-alone"]
    assert all(tc.find("error").get("message") in err for tc in suite)
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone", "--golden", str(tmp_path / "none"),
                 "--junit", str(junit)]) == 2
    suite = ElementTree.parse(junit).getroot().find("testsuite")
    assert "no such folder" in suite.find("testcase").find("error").get("message")


def test_a_case_runs_on_its_parameter_set(build_dir):
    """thesis-program-30 names its parameter set: run on the baseline instead it leaves its band
    (the set's caravan rolls less and keeps its wheels down)."""
    from analysis.regress import GOLDEN_DIR, compare_case, golden_path, load_cases, read_golden, run_case
    case = dict(load_cases()["thesis-program-30"])
    golden = read_golden(golden_path("thesis-program-30", case, GOLDEN_DIR))
    t, sig, _ = run_case("thesis-program-30", case, build_dir, {})
    assert compare_case("thesis-program-30", case, t, sig, golden).passed
    case.pop("parameter_set")
    t, sig, _ = run_case("thesis-program-30", case, build_dir, {})
    assert not compare_case("thesis-program-30", case, t, sig, golden).passed


@pytest.mark.parametrize("name, said", [("settings", "taken by the golden folder's settings.json"),
                                        ("../elsewhere", "letters, digits"), ("a b", "letters, digits")])
def test_a_case_name_that_cannot_name_its_golden_is_refused(tmp_path, name, said):
    from analysis.regress import RegressError, load_cases
    cases = tmp_path / "cases.toml"
    cases.write_text(f'["{name}"]\nkind = "stability"\nspeeds = [15.0, 20.0]\n')
    with pytest.raises(RegressError, match=said) as err:
        load_cases(cases)
    assert str(cases) in str(err.value) and repr(name) in str(err.value)
    ok = tmp_path / "ok.toml"
    ok.write_text('["impulse-20.v2"]\nkind = "stability"\nspeeds = [15.0, 20.0]\n'
                  'damping_tolerance = 0.002\nspeed_tolerance = 0.2\n')
    assert list(load_cases(ok)) == ["impulse-20.v2"]


def test_the_cases_are_listed_one_line_each_and_only_takes_commas(build_dir, capsys):
    from analysis.regress import load_cases
    assert main(["regress", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(load_cases())
    said = dict(line.split(None, 1) for line in lines)
    assert said["stabiliser-40"].startswith("impulse, 40 m/s") and "stabiliser_moment=300" in said["stabiliser-40"]
    assert "on CarAlone" in said["car-alone"] and "parameter set thesis-program" in said["thesis-program-30"]
    # "a,b" names the same cases as "a b": an unknown one among them is refused by name before any runs
    assert main(["regress", "--build", str(build_dir), "--only", "impulse-20,nope"]) == 2
    assert "unknown regression case 'nope'" in capsys.readouterr().err
    assert main(["regress", "--build", str(build_dir), "--only", ""]) == 2      # an unset CI variable: no run
    assert "--only names no case" in capsys.readouterr().err


# ----------------------------------------------------------------------------- broken goldens, NaN, output
def _golden_csv(path, rows, header="time,x"):
    import gzip
    with gzip.open(path, "wt") as fh:
        fh.write(header + "\n" + "".join(",".join(str(v) for v in r) + "\n" for r in rows))
    return path


@pytest.mark.parametrize("kind,said", [
    ("nan", "x is nan at line 4 (t = 0.04 s): a golden holds finite numbers"),      # the file's lines
    ("inf", "x is inf at line 2 (t = 0 s)"),
    ("truncated", "cannot read it (Compressed file ended"),
    ("not gzip", "cannot read it (Not a gzipped file"),
    ("short row", "line 3 has 1 values where the header names 2"),
    ("word", "line 3: '0.02,abc' is no row of numbers"),
    ("empty", "holds no samples"),
    ("times", "its times do not increase"),
    ("json", "cannot read it (Expecting"),
    ("json key", "has no zero_damping_speed"),
    ("json nan", "holds a value that is neither a finite number nor null"),
    ("json scalar", "its damping is no list"),
])
def test_a_golden_that_is_broken_or_holds_no_number_is_an_error_naming_it(tmp_path, kind, said):
    """A NaN in a golden made its band NaN, which every value passed (a false pass); a truncated or
    foreign file raised a traceback. Each is a RegressError naming the file and what is wrong."""
    import gzip
    from analysis.regress import RegressError, read_golden
    rows = [(0.02 * i, math.sin(0.02 * i)) for i in range(10)]
    path = tmp_path / ("g.json" if kind.startswith("json") else "g.csv.gz")
    if kind in ("nan", "inf"):
        rows[2 if kind == "nan" else 0] = (rows[2 if kind == "nan" else 0][0], kind)
        _golden_csv(path, rows)
    elif kind == "truncated":
        path.write_bytes(_golden_csv(tmp_path / "whole.csv.gz", rows).read_bytes()[:30])
    elif kind == "not gzip":
        path.write_text("time,x\n0,1\n")
    elif kind == "short row":
        with gzip.open(path, "wt") as fh:
            fh.write("time,x\n0,1\n0.02\n")
    elif kind == "word":
        with gzip.open(path, "wt") as fh:
            fh.write("time,x\n0,1\n0.02,abc\n")
    elif kind == "empty":
        _golden_csv(path, [])
    elif kind == "times":
        _golden_csv(path, [(0.0, 1.0), (0.02, 1.0), (0.02, 2.0)])
    elif kind == "json":
        path.write_text('{"damping": [0.3')
    elif kind == "json key":
        path.write_text('{"damping": [0.3], "reference_damping_speed": 40.0}')
    elif kind == "json scalar":
        path.write_text('{"damping": 0.3, "zero_damping_speed": 43.0, "reference_damping_speed": 40.0}')
    else:
        path.write_text('{"damping": [NaN], "zero_damping_speed": 43.0, "reference_damping_speed": 40.0}')
    with pytest.raises(RegressError) as err:
        read_golden(path)
    assert str(path) in str(err.value) and said in str(err.value)
    # the way to mend it names the case and this folder: never all of the project's goldens
    assert f"regress --update --only g --golden {tmp_path}" in str(err.value)


def test_a_value_of_ours_that_is_not_a_number_is_outside_every_band():
    t = np.arange(0.0, 1.0, 0.02)
    new = np.sin(t)
    new[20] = np.nan
    worst, when = band_check(t, np.sin(t), t, new, 0.01, 1.0)      # a band wide enough for anything else
    assert worst == math.inf and when == pytest.approx(t[20])


def test_a_golden_shorter_than_the_case_is_said_as_such():
    from analysis.regress import RegressError, compare_case
    t = np.arange(0.0, 10.0 + 1e-9, 0.02)
    case = {"signals": ["x"], "time_tolerance": 0.01, "value_tolerance": 0.01}
    with pytest.raises(RegressError, match=r"the golden covers 0 to 1.98 s, the case 0 to 10 s \(caravan-cosim "
                                           r"regress --update --only c\)"):
        compare_case("c", case, t, {"x": np.sin(t)}, (t[:100], {"x": np.sin(t[:100])}))


def test_a_broken_golden_leaves_the_other_cases_checked_and_the_junit_says_which(build_dir, tmp_path, capsys):
    """One unreadable golden made every case an error (or a traceback): now that case alone is an
    ERROR, in its line, the summary and the JUnit (an <error>), the others are checked, exit 2."""
    golden = tmp_path / "golden"
    shutil.copytree(GOLDEN_DIR, golden)
    whole = (golden / "car-alone.csv.gz").read_bytes()
    (golden / "car-alone.csv.gz").write_bytes(whole[: len(whole) // 2])
    junit = tmp_path / "j.xml"
    assert main(["regress", "--build", str(build_dir), "--golden", str(golden), "--only", "car-alone,impulse-20",
                 "--junit", str(junit), "--report", str(tmp_path / "rep")]) == 2
    out = capsys.readouterr().out
    assert f"car-alone   ERROR - golden {golden / 'car-alone.csv.gz'}: cannot read it" in out
    assert "impulse-20  ok" in out
    assert "1/2 cases inside their bands; not checked: car-alone (said above)" in out
    suite = ElementTree.parse(junit).getroot().find("testsuite")
    assert (suite.get("errors"), suite.get("failures"), suite.get("tests")) == ("1", "0", "2")
    cases = {tc.get("name"): tc for tc in suite}
    assert "cannot read it" in cases["car-alone"].find("error").get("message")
    assert cases["impulse-20"].find("error") is None and cases["impulse-20"].find("failure") is None
    assert "Not checked:\n\n- car-alone: golden " in (tmp_path / "rep" / "report.md").read_text()


def test_the_junit_file_is_written_through_a_link(build_dir, tmp_path, capsys):
    """A symbolic link (as to /dev/stdout) was replaced by a file; now it is written through."""
    target = tmp_path / "real" / "j.xml"
    target.parent.mkdir()
    target.write_text("")
    link = tmp_path / "link.xml"
    link.symlink_to(target)
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone", "--junit", str(link)]) == 0
    assert link.is_symlink()
    assert ElementTree.parse(target).getroot().find("testsuite").get("tests") == "1"


def test_a_named_pipe_nobody_reads_is_an_error_at_once_and_one_with_a_reader_gets_the_xml(tmp_path):
    """Opening a FIFO for writing waits for a reader: a --junit pipe nobody reads hung regress after
    its checks (CI waits for ever); it is an OSError naming the cause at once, and a pipe that is read
    gets the whole document."""
    import os
    import threading
    import time
    from analysis.regress import CaseResult, write_junit
    fifo = tmp_path / "junit.fifo"
    os.mkfifo(fifo)
    with pytest.raises(OSError, match="a named pipe that nothing reads"):
        write_junit(fifo, [CaseResult("car-alone", True)])
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo, "rb").read()))
    reader.start()
    for _ in range(200):                 # the reader opens its end, then the writer may
        try:
            write_junit(fifo, [CaseResult("car-alone", True)])
            break
        except OSError:
            time.sleep(0.01)
    reader.join(timeout=10)
    assert got and ElementTree.fromstring(got[0]).find("testsuite").get("tests") == "1"
    import stat
    assert stat.S_ISFIFO(fifo.stat().st_mode)              # written through, not replaced by a file


def test_an_interrupted_check_reports_what_it_checked(build_dir, tmp_path, capsys, monkeypatch):
    """Ctrl-C or SIGTERM in the second case: the first one's verdict was printed as it was made, the
    JUnit holds it and names the rest errors (not run), stderr says which did not run, and no resume
    is promised."""
    import analysis.regress as rg
    real = rg.run_case

    def run_case(name, *a, **k):
        if name != "car-alone":
            raise KeyboardInterrupt
        return real(name, *a, **k)
    monkeypatch.setattr(rg, "run_case", run_case)
    junit = tmp_path / "j.xml"
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone,impulse-20,stability,impulse-20",
                 "--junit", str(junit), "--report", str(tmp_path / "rep")]) == 130
    out, err = capsys.readouterr()
    assert "Interrupted: not run impulse-20, stability." in (tmp_path / "rep" / "report.md").read_text()
    assert "car-alone   ok" in out                          # (padded to the longest name asked for)
    assert "interrupted: 1 case checked, 2 not run (impulse-20, stability)" in err
    assert "resumes" not in err
    suite = ElementTree.parse(junit).getroot().find("testsuite")
    # the cases not run are errors, not skips: a dashboard must not show the interrupted run as green
    assert (suite.get("tests"), suite.get("errors"), suite.get("skipped")) == ("3", "2", "0")
    assert [tc.find("error") is not None for tc in suite] == [False, True, True]
    assert suite[1].find("error").get("type") == "not run"


def test_list_takes_only(capsys):
    assert main(["regress", "--list", "--only", "impulse-30,car-alone"]) == 0
    assert [line.split()[0] for line in capsys.readouterr().out.splitlines()] == ["impulse-30", "car-alone"]
    assert main(["regress", "--list", "--only", "Impulse-30"]) == 2
    assert "unknown regression case 'Impulse-30'" in capsys.readouterr().err


def _car_fmu_of_other_sources(fmu, copy):
    """A copy of the car FMU whose packed script names another digest, as if built from other sources
    (and still runs: pythonfmu's slavemodule.txt names the script as renamed)."""
    import zipfile
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(copy, "w") as zout:
        for info in zin.infolist():
            name, data = info.filename, zin.read(info)
            if name.startswith("resources/car_slave_") and name.count("/") == 1:
                name = "resources/car_slave_0000000000.py"
            if name == "resources/slavemodule.txt":
                data = b"car_slave_0000000000"
            zout.writestr(name, data)


def test_a_build_from_other_sources_is_found(build_dir, tmp_path):
    """The FMU's packed script carries the digest of the sources it was built from: one of other
    sources is found, whatever its file time says (regress, stability, study and report warn)."""
    from fmus.build import stale_fmus
    fmus = tmp_path / "fmus"
    fmus.mkdir()
    shutil.copy2(build_dir / "fmus" / "Car.fmu", fmus / "Car.fmu")
    os.utime(fmus / "Car.fmu", (0, 0))            # its time says nothing: the digests are compared
    assert stale_fmus(fmus) == []
    from caravan_cosim.common import _build_is_stale     # the check that decides regress' rebuild
    assert not _build_is_stale(tmp_path) and not _build_is_stale(build_dir)
    _car_fmu_of_other_sources(build_dir / "fmus" / "Car.fmu", fmus / "Car.fmu")
    os.utime(fmus / "Car.fmu", (0, 0))
    assert stale_fmus(fmus) == ["Car.fmu"]
    assert _build_is_stale(tmp_path)


def test_an_update_makes_no_golden_of_a_run_that_ended_early_or_holds_a_nan(build_dir, tmp_path, capsys,
                                                                             monkeypatch):
    """A golden written from such a run failed every later check (a NaN) or covered part of the case
    only: the case is an ERROR, its golden stays as it was, the other cases are written, exit 2."""
    import analysis.regress as rg
    golden = tmp_path / "golden"
    shutil.copytree(GOLDEN_DIR, golden)
    before = (golden / "impulse-20.csv.gz").read_bytes()
    t = np.arange(0.0, 1.0, 0.02)
    outcome = {"impulse-20": (t, {s: np.where(t > 0.5, np.nan, 0.0) for s in _case_signals("impulse-20")}, "")}
    real = rg.run_case
    monkeypatch.setattr(rg, "run_case", lambda name, *a, **k: outcome[name] if name in outcome else real(name, *a, **k))
    args = ["regress", "--build", str(build_dir), "--golden", str(golden), "--update", "--only", "impulse-20,car-alone"]
    assert main(args) == 2
    out = capsys.readouterr().out
    assert "impulse-20  ERROR - this run's towball.articulation_angle is nan at t = 0.52 s: no golden written" in out
    assert "car-alone   written - updated: " in out      # (the other case is written)
    assert "1 golden(s) written, 0 of them changed beyond the tolerances, 1 not written (impulse-20)" in out
    assert (golden / "impulse-20.csv.gz").read_bytes() == before
    outcome["impulse-20"] = (t, {s: 0.0 * t for s in _case_signals("impulse-20")}, "ended early: a roll-over")
    assert main(args) == 2
    assert "impulse-20  ERROR - ended early: a roll-over: no golden written" in capsys.readouterr().out
    assert (golden / "impulse-20.csv.gz").read_bytes() == before


def test_a_case_whose_run_fails_is_its_error_and_the_others_are_checked(build_dir, capsys, monkeypatch):
    """An FMU that fails to run a case (a broken build, a model bug) aborted the whole check as a user
    mistake, and the JUnit called every case an error, those printed "ok" too; now that case alone is
    an ERROR (exit 2), and a regression elsewhere outranks it (exit 1)."""
    import analysis.regress as rg
    from master.units import MasterError
    real = rg.run_case

    def run_case(name, *a, **k):
        if name == "impulse-20":
            raise MasterError("unit 'caravan' failed to initialise")
        return real(name, *a, **k)
    monkeypatch.setattr(rg, "run_case", run_case)
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone,impulse-20"]) == 2
    out = capsys.readouterr().out
    assert "impulse-20  ERROR - the run failed: unit 'caravan' failed to initialise" in out
    assert "car-alone   ok" in out and "1/2 cases inside their bands; not checked: impulse-20" in out
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone,impulse-20",
                 "--set", "car.yaw_inertia=2700"]) == 1
    assert "0/2 cases inside their bands; regressions: car-alone; not checked: impulse-20" in capsys.readouterr().out


def test_a_stale_build_is_warned_by_regress(build_dir, tmp_path, caplog, capsys):
    import logging
    stale = tmp_path / "build"
    shutil.copytree(build_dir, stale, ignore=shutil.ignore_patterns("ssp"))
    car = stale / "fmus" / "Car.fmu"
    _car_fmu_of_other_sources(build_dir / "fmus" / "Car.fmu", car)
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        assert main(["regress", "--build", str(stale), "--only", "car-alone", "--junit", str(tmp_path / "j.xml"),
                     "--report", str(tmp_path / "rep")]) == 0
    said = f"{stale} holds FMUs built from other sources than this checkout's (Car.fmu)"
    assert said in caplog.text
    # the CI server's pages say it too, and no golden is written from such a build
    suite = ElementTree.parse(tmp_path / "j.xml").getroot().find("testsuite")
    assert said in suite.find("properties/property[@name='warning']").get("value")
    assert said in (tmp_path / "rep" / "report.md").read_text()
    # the FMUs that run are those packed in the .ssp, current here: an --update may go on
    assert main(["regress", "--build", str(stale), "--only", "car-alone", "--update",
                 "--golden", str(tmp_path / "g")]) == 0
    # what runs is the FMU packed in the .ssp: one of other sources there is found as well
    import zipfile
    _car_fmu_of_other_sources(build_dir / "fmus" / "Car.fmu", tmp_path / "other.fmu")
    shutil.copy2(build_dir / "fmus" / "Car.fmu", stale / "fmus" / "Car.fmu")
    with zipfile.ZipFile(build_dir / "CarAlone.ssp") as zin, zipfile.ZipFile(stale / "CarAlone.ssp", "w") as zout:
        for info in zin.infolist():
            zout.writestr(info, (tmp_path / "other.fmu").read_bytes() if info.filename == "resources/Car.fmu"
                          else zin.read(info))
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        assert main(["regress", "--build", str(stale), "--only", "car-alone"]) == 0
    assert "other sources than this checkout's (CarAlone.ssp: Car.fmu)" in caplog.text
    # and no golden is written from such a build
    before = (tmp_path / "g" / "car-alone.csv.gz").read_bytes()
    capsys.readouterr()
    assert main(["regress", "--build", str(stale), "--only", "car-alone", "--update",
                 "--golden", str(tmp_path / "g")]) == 2
    assert "--update: " in capsys.readouterr().err and (tmp_path / "g" / "car-alone.csv.gz").read_bytes() == before
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        assert main(["regress", "--build", str(build_dir), "--only", "car-alone"]) == 0
    assert "other sources" not in caplog.text


def test_a_value_one_side_lacks_is_said_as_such():
    """A stability golden with no zero-damping speed against a run that finds one printed "inf m/s
    beyond"; it says which side has no value."""
    from analysis.regress import compare_case, excess_text
    case = {"kind": "stability", "speeds": [15.0], "damping_tolerance": 0.01, "speed_tolerance": 0.2}
    golden = (None, {"damping": [0.3], "zero_damping_speed": None, "reference_damping_speed": 40.0})
    r = compare_case("s", case, None, {"damping": [0.3], "zero_damping_speed": 43.42, "reference_damping_speed": None},
                     golden, units={"zero_damping_speed": "m/s", "reference_damping_speed": "m/s"})
    bad = {c.name: excess_text(c) for c in r.checks if not c.passed}
    assert bad == {"zero_damping_speed": "the golden has no value, this run 43.42 m/s",
                   "reference_damping_speed": "this run has no value, the golden 40 m/s"}


def test_a_stability_golden_made_at_other_speeds_is_named_as_such_not_compared_by_position(tmp_path):
    """The stability golden holds its speeds: a case whose speeds were changed (15, 20 -> 20, 25) is
    told its golden was made at others, rather than comparing D at 20 m/s with the golden's 15 m/s
    value; a golden without speeds (written before they were kept) is compared by position."""
    from analysis.regress import RegressError, compare_case, read_golden, write_golden
    case = {"kind": "stability", "speeds": [20.0, 25.0], "damping_tolerance": 0.01, "speed_tolerance": 0.2}
    new = {"speeds": [20.0, 25.0], "damping": [0.2, 0.16], "zero_damping_speed": 43.0,
           "reference_damping_speed": 38.0}
    path = tmp_path / "stability.json"
    write_golden(path, None, dict(new, speeds=[15.0, 20.0], damping=[0.3, 0.2]))
    with pytest.raises(RegressError, match=r"the golden was made at 15, 20 m/s, the case runs 20, 25 m/s"):
        compare_case("stability", case, None, new, read_golden(path))
    old = dict(new)
    del old["speeds"]
    write_golden(path, None, old)
    assert compare_case("stability", case, None, new, read_golden(path)).passed
    write_golden(path, None, dict(new, speeds="fast"))
    with pytest.raises(RegressError, match="its speeds are no list of numbers"):
        read_golden(path)


def test_a_set_the_case_has_no_place_for_is_not_recorded_with_its_golden(build_dir, tmp_path, capsys):
    golden = tmp_path / "golden"
    shutil.copytree(GOLDEN_DIR, golden)
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone", "--golden", str(golden), "--update",
                 "--set", "caravan.yaw_inertia=1200"]) == 0
    assert not (golden / "settings.json").exists()          # the car alone has no caravan
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone", "--golden", str(golden)]) == 0
    assert "the golden was written with" not in capsys.readouterr().out


def test_a_run_that_stops_within_a_time_tolerance_of_the_end_still_fails_and_the_report_says_why(tmp_path):
    """Ending early is the run's note, not a time: a unit that fails 5 ms before the end (inside
    dt) made the case pass; the report lists the failed case with its reason."""
    from analysis.regress import compare_case, write_report
    t = np.arange(0.0, 2.0 + 1e-9, 0.02)
    case = {"scenario": {"stop_time": 2.0}, "signals": ["x"], "time_tolerance": 0.01, "value_tolerance": 0.01}
    ts = np.append(t[:-1], 1.995)                    # its last row 5 ms before the end
    r = compare_case("c", case, ts, {"x": np.sin(ts)}, (t, {"x": np.sin(t)}),
                     note="ended early: unit 'car' failed at t=1.995")
    assert not r.passed and all(c.passed for c in r.checks)
    assert "- c: ended early: unit 'car' failed at t=1.995" in write_report(tmp_path, [r]).read_text()


def test_a_set_of_a_component_no_system_has_is_refused_before_any_run(build_dir, capsys):
    """Each case takes the --set values its own system has a place for; a misspelt component was
    dropped by every time-domain case, and the run passed with nothing changed."""
    assert main(["regress", "--build", str(build_dir), "--only", "impulse-20",
                 "--set", "carvan.yaw_inertia=2000"]) == 2
    out, err = capsys.readouterr()
    assert "no component 'carvan'" in err and "did you mean 'caravan'" in err and len(err.strip().splitlines()) == 1
    assert "impulse-20" not in out


def test_one_quoted_item_of_names_with_a_comma_and_a_space_names_the_cases(capsys):
    assert main(["regress", "--list", "--only", "impulse-20, car-alone"]) == 0
    assert main(["regress", "--list", "--only", "impulse-20 car-alone"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [x.split()[0] for x in lines] == ["impulse-20", "car-alone"] * 2


@pytest.mark.parametrize("change, said", [
    ("time_tolerance = 0.01\n", "[car-alone] time_tolerance: missing (a number >= 0; 0: exact)"),
    ("value_tolerance = 0.002\n", "[car-alone] value_tolerance: missing (a number >= 0; 0: exact)"),
    ("value_tolerance = 0.002\n", "value_tolerance = -0.002\n"),
    ("value_tolerance = 0.002\n", 'value_tolerance = "0.2%"\n')])
def test_a_case_without_usable_tolerances_is_refused_by_name_before_any_run(tmp_path, change, said):
    from analysis.regress import RegressError, load_cases
    text = (ROOT / "regression" / "cases.toml").read_text()
    head, _, tail = text.partition("[car-alone]")
    new = said if said.startswith("value_tolerance") else ""
    path = tmp_path / "cases.toml"
    path.write_text(head + "[car-alone]" + tail.replace(change, new, 1))
    with pytest.raises(RegressError) as exc:
        load_cases(path)
    assert "[car-alone]" in str(exc.value) and ("needed" in str(exc.value) or "missing" in str(exc.value))
    if not new:
        assert said in str(exc.value)


@pytest.mark.parametrize("case, said", [
    # a misspelt setting ran the baseline unsaid, and the case passed
    ('paramater_set = "thesis-program"\n', "[mine] paramater_set: no setting of a scenario case (did you mean "
                                           "'parameter_set'?)"),
    ("value_tolerence = 0.5\n", "[mine] value_tolerence: no setting of a scenario case (did you mean 'value_tolerance'?)"),
    ('kind = "stabilty"\n', "[mine] kind: 'stabilty' is no kind of case (did you mean 'stability'?)"),
    ("", None),                                                     # the case as it is: accepted
])
def test_a_cases_key_that_is_no_setting_is_refused_naming_it(tmp_path, case, said):
    from analysis.regress import RegressError, load_cases
    path = tmp_path / "cases.toml"
    path.write_text('[mine]\nscenario = { name = "impulse", speed = 25.0 }\nsignals = ["car.yaw_rate"]\n'
                    "time_tolerance = 0.01\nvalue_tolerance = 0.002\n" + case)
    if said is None:
        assert list(load_cases(path)) == ["mine"]
        return
    with pytest.raises(RegressError) as exc:
        load_cases(path)
    assert said in str(exc.value) and str(path) in str(exc.value)


def test_an_unquoted_dotted_key_in_a_cases_extra_is_refused_with_the_quotes_it_needs(tmp_path):
    from analysis.regress import RegressError, load_cases
    path = tmp_path / "cases.toml"
    path.write_text('[mine]\nscenario = { name = "impulse", extra = { caravan.yaw_inertia = 1500.0 } }\n'
                    'signals = ["car.yaw_rate"]\ntime_tolerance = 0.01\nvalue_tolerance = 0.002\n')
    with pytest.raises(RegressError, match=r"\[mine\] scenario.extra: .*\(quote each key: TOML reads "
                                           r"caravan.yaw_inertia unquoted as a table"):
        load_cases(path)
    path.write_text(path.read_text().replace("caravan.yaw_inertia", '"caravan.yaw_inertia"'))
    assert load_cases(path)["mine"]["scenario"]["extra"] == {"caravan.yaw_inertia": 1500.0}


def test_a_scenario_field_of_runs_option_name_is_refused_with_the_fields_name(tmp_path, build_dir, capsys):
    """`amplitude` is run's option; the scenario field is amplitude_deg. It was refused with Python's
    words ('Scenario.__init__() got an unexpected keyword argument'), and only once the golden folder
    existed: a new cases folder said 'no goldens' first."""
    own = tmp_path / "own"
    own.mkdir()
    (own / "cases.toml").write_text('[mine]\nscenario = { name = "impulse", speed = 25.0, amplitude = 30.0 }\n'
                                    'signals = ["car.yaw_rate"]\ntime_tolerance = 0.01\nvalue_tolerance = 0.002\n')
    assert main(["regress", "--build", str(build_dir), "--cases", str(own / "cases.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "[mine] scenario.amplitude: no scenario field (did you mean 'amplitude_deg'?)" in err
    assert "Scenario.__init__" not in err and "no goldens" not in err


def test_a_cases_own_parameter_change_is_named_by_the_case_not_as_a_set(build_dir, tmp_path, capsys):
    own = tmp_path / "own"
    (own / "golden").mkdir(parents=True)
    (own / "cases.toml").write_text('[mine]\nscenario = { name = "impulse", speed = 25.0, stop_time = 1.0, '
                                    'extra = { "caravan.yaw_inertai" = 1500.0 } }\nsignals = ["car.yaw_rate"]\n'
                                    "time_tolerance = 0.01\nvalue_tolerance = 0.002\n")
    assert main(["regress", "--build", str(build_dir), "--cases", str(own / "cases.toml"), "--update"]) == 2
    said = capsys.readouterr()
    text = said.out + said.err
    assert "[mine] scenario.extra caravan.yaw_inertai: component 'caravan' has no parameter 'yaw_inertai'" in text
    assert "--set" not in text


def test_a_missing_golden_folder_is_refused_before_any_run(build_dir, tmp_path, capsys):
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone",
                 "--golden", str(tmp_path / "none")]) == 2
    out, err = capsys.readouterr()
    assert "--golden" in err and "no such folder" in err and "car-alone" not in out


def test_a_report_that_cannot_be_written_after_the_runs_leaves_the_junit_and_the_regression_exit(
        build_dir, tmp_path, capsys, monkeypatch):
    """A full disk or a read-only mount after the runs: the report's failure is said, the JUnit is
    still written, and a regression still exits 1 (it exited 2, or 1 with a traceback, without JUnit)."""
    import errno
    import analysis.regress as rg
    monkeypatch.setattr(rg, "run_regression", lambda *a, on_result=None, **k: [
        rg.CaseResult(case="car-alone", passed=False, note="ended early: test")])

    def no_space(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "rep" / "report.md"))
    monkeypatch.setattr(rg, "write_report", no_space)
    junit = tmp_path / "j.xml"
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone", "--report", str(tmp_path / "rep"),
                 "--junit", str(junit)]) == 1
    out, err = capsys.readouterr()
    assert "--report: cannot write" in err and "No space left on device" in err
    assert ElementTree.parse(junit).getroot().find("testsuite").get("failures") == "1"
    assert "--report not written" in out


def test_junit_to_dev_stdout_of_a_command_whose_output_goes_to_a_file_stays_whole(build_dir, tmp_path):
    """/dev/stdout opened again starts at the file's beginning: the XML overwrote the lines printed
    before it and they overwrote it. Written through stdout, both stand, in order."""
    out = tmp_path / "out.txt"
    with open(out, "wb") as fh:
        rc = subprocess.run([sys.executable, "-m", "caravan_cosim.cli", "regress", "--build", str(build_dir),
                             "--only", "car-alone", "--junit", "/dev/stdout"], cwd=str(ROOT), stdout=fh,
                            stderr=subprocess.PIPE, timeout=300).returncode
    assert rc == 0
    text = out.read_text()
    assert text.splitlines()[0].startswith("car-alone") and "1/1 cases inside their bands" in text
    xml = text[text.index("<?xml"):]
    xml = xml[:xml.index("</testsuites>") + len("</testsuites>")]
    assert ElementTree.fromstring(xml.encode()).find("testsuite").get("tests") == "1"


def test_a_stale_default_build_is_rebuilt_before_the_check(tmp_path, capsys, monkeypatch):
    import caravan_cosim.regress_command as cli
    built = []
    monkeypatch.setattr(cli, "_build_is_stale", lambda d: True)
    monkeypatch.setattr(cli, "build", lambda out, quiet=False: built.append(out))
    monkeypatch.chdir(tmp_path)
    (tmp_path / "build").mkdir()
    (tmp_path / "build" / "CarCaravan.ssp").write_text("")
    # stops after the build, at the missing golden folder: no case runs
    assert main(["regress", "--only", "car-alone", "--golden", str(tmp_path / "none")]) == 2
    assert built == [cli.DEFAULT_BUILD] and "rebuilding it" in capsys.readouterr().err


def test_an_interruption_before_any_verdict_rewrites_the_report(build_dir, tmp_path, capsys, monkeypatch):
    import analysis.regress as rg
    rep = tmp_path / "rep"
    rep.mkdir()
    (rep / "report.md").write_text("# Regression report\n\n1/1 cases inside their bands.\n")   # another run's

    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(rg, "run_case", interrupted)
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone", "--report", str(rep)]) == 130
    text = (rep / "report.md").read_text()
    assert "0/0 cases inside their bands" in text and "Interrupted: not run car-alone." in text


def test_a_result_file_gets_the_mode_a_plain_write_gives_not_its_temporary_files(tmp_path):
    """Written through a temporary file of its own (mkstemp: 0600), the JUnit must still be readable by
    the CI user that uploads it, as a file opened plainly would be (the umask's mode)."""
    from analysis.regress import CaseResult, write_junit
    umask = os.umask(0o022)
    try:
        path = write_junit(tmp_path / "r.xml", [CaseResult(case="car-alone", passed=True)])
    finally:
        os.umask(umask)
    assert (path.stat().st_mode & 0o777) == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["r.xml"]          # no temporary file left


def test_a_full_temporary_folder_in_one_case_is_that_cases_error_and_the_others_are_checked(
        build_dir, tmp_path, capsys, monkeypatch):
    import errno
    import analysis.regress as rg
    real = rg.run_case

    def run_case(name, *a, **k):
        if name == "impulse-20":
            raise OSError(errno.ENOSPC, "No space left on device", "/tmp/fmu_x")
        return real(name, *a, **k)
    monkeypatch.setattr(rg, "run_case", run_case)
    junit = tmp_path / "j.xml"
    assert main(["regress", "--build", str(build_dir), "--only", "impulse-20", "car-alone", "--junit", str(junit)]) == 2
    out = capsys.readouterr().out
    assert "impulse-20  ERROR - the run failed: [Errno 28] No space left on device" in out and "car-alone   ok" in out
    suite = ElementTree.parse(junit).getroot().find("testsuite")
    assert (suite.get("errors"), suite.get("failures")) == ("1", "0")


def test_a_stability_case_outside_its_bands_counts_values_not_signals(tmp_path):
    """The stability case checks numbers (D per speed, the two speeds), not time signals: its JUnit
    failure says how many of those values left their bands."""
    from analysis.regress import compare_case, read_golden, write_golden, write_junit
    case = {"kind": "stability", "speeds": [20.0, 25.0], "damping_tolerance": 0.01, "speed_tolerance": 0.2}
    golden = {"speeds": [20.0, 25.0], "damping": [0.2, 0.16], "zero_damping_speed": 43.0,
              "reference_damping_speed": 38.0}
    write_golden(tmp_path / "stability.json", None, golden)
    result = compare_case("stability", case, None, dict(golden, damping=[0.25, 0.16]),
                          read_golden(tmp_path / "stability.json"))
    assert not result.passed
    write_junit(tmp_path / "regress.xml", [result])
    failure = ElementTree.parse(tmp_path / "regress.xml").getroot().find("testsuite/testcase/failure")
    assert failure.get("message") == f"1 of {len(result.checks)} values outside their bands"
    assert failure.text.startswith("damping at 20 m/s:")


def test_verbose_regress_says_every_checks_band_and_margin(build_dir, capsys):
    """`-v regress` lists each check inside its band with its band and difference, as the JUnit's
    system-out does; without -v only the verdict (and the checks outside their bands) are printed."""
    from analysis.regress import load_cases
    signals = load_cases()["car-alone"]["signals"]
    assert main(["regress", "--build", str(build_dir), "--only", "car-alone"]) == 0
    quiet = capsys.readouterr().out
    assert main(["-v", "regress", "--build", str(build_dir), "--only", "car-alone"]) == 0
    verbose = capsys.readouterr().out
    for sig in signals:
        assert f"{sig}: ok, worst 0" not in quiet
        assert f"    {sig}: ok, worst 0" in verbose and "band +-" in verbose


def test_an_interruption_during_the_automatic_build_still_writes_the_junit(tmp_path, capsys, monkeypatch):
    """Ctrl-C or SIGTERM while regress builds the missing default build: every case asked for is a
    JUnit error ("not run"), the report says so, and the exit is the interruption's."""
    import caravan_cosim.regress_command as rc

    def build(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(rc, "DEFAULT_BUILD", tmp_path / "no-build")
    monkeypatch.setattr(rc, "build", build)
    junit = tmp_path / "j.xml"
    assert main(["regress", "--only", "car-alone,impulse-20", "--junit", str(junit),
                 "--report", str(tmp_path / "rep")]) == 130
    err = capsys.readouterr().err
    assert "interrupted while the FMUs were built: 2 not run (car-alone, impulse-20)" in err
    suite = ElementTree.parse(junit).getroot().find("testsuite")
    assert (suite.get("tests"), suite.get("errors"), suite.get("failures")) == ("2", "2", "0")
    assert all(tc.find("error").get("type") == "not run" for tc in suite)
    assert "while the FMUs were built" in suite[0].find("error").get("message")
    assert "Interrupted: not run car-alone, impulse-20." in (tmp_path / "rep" / "report.md").read_text()


def test_a_cases_file_of_ones_own_keeps_its_goldens_beside_it(build_dir, tmp_path, capsys):
    """--cases: a CI of one's own caravans regresses them as the project's cases are; the goldens go
    to golden/ beside the file, a missing one says the command with --cases, and a change of 2 % in
    the caravan's yaw inertia is a regression there too."""
    cases = tmp_path / "mine" / "cases.toml"
    cases.parent.mkdir()
    cases.write_text('[my-impulse]\nscenario = { name = "impulse", speed = 20.0, stop_time = 3.0 }\n'
                     'signals = ["towball.articulation_angle", "caravan.yaw_rate"]\n'
                     'time_tolerance = 0.01\nvalue_tolerance = 0.002\n')
    run = ["regress", "--build", str(build_dir), "--cases", str(cases)]
    assert main([*run, "--list"]) == 0
    assert capsys.readouterr().out.split()[0] == "my-impulse"
    assert main(run) == 2                                          # no goldens yet: said, nothing run
    assert f"no goldens beside --cases {cases}" in capsys.readouterr().err
    assert main([*run, "--update"]) == 0
    assert sorted(p.name for p in (cases.parent / "golden").iterdir()) == ["my-impulse.csv.gz"]
    assert main(run) == 0
    assert main([*run, "--set", "caravan.yaw_inertia=1100"]) == 1
    (cases.parent / "golden" / "my-impulse.csv.gz").unlink()
    assert main(run) == 2
    assert (f"create it with caravan-cosim regress --update --only my-impulse --cases {cases})"
            in capsys.readouterr().out)
    assert main(["regress", "--cases", str(tmp_path / "none.toml")]) == 2


def test_a_case_on_a_system_of_ones_own_is_written_checked_and_catches_a_change(build_dir, tmp_path, capsys,
                                                                                monkeypatch):
    """A cases file may name an .ssp beside it (`ssp`): our caravan behind a tow vehicle made
    elsewhere, its lane change as the case's settings, run with the case's `step` to its stop time.
    Its golden is written, checked green, and a change of the tow vehicle's path is a regression."""
    import zipfile
    from test_any_ssp import _foreign_system_ssp
    (tmp_path / "made").mkdir()
    made = _foreign_system_ssp(build_dir / "fmus", tmp_path / "made")
    ssp = tmp_path / "Foreign.ssp"            # with a DefaultExperiment: the case runs to its stop time
    with zipfile.ZipFile(made) as zin, zipfile.ZipFile(ssp, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "SystemStructure.ssd":
                data = data.replace(b"</ssd:System></ssd:SystemStructureDescription>",
                                    b'</ssd:System><ssd:DefaultExperiment stopTime="6.0"/>'
                                    b"</ssd:SystemStructureDescription>")
            zout.writestr(item, data)
    cases = tmp_path / "cases.toml"
    cases.write_text('[lane-change]\nssp = "Foreign.ssp"\nstep = 0.005\n'
                     'scenario = { extra = { "trailer.initial_speed" = 25.0, '
                     '"tow.amplitude" = 0.1, "tow.period" = 4.0 } }\n'
                     'signals = ["link.articulation_angle", "trailer.yaw_rate", "trailer.roll"]\n'
                     'time_tolerance = 0.01\nvalue_tolerance = 0.002\n')
    args = ["regress", "--build", str(build_dir), "--cases", str(cases), "--golden", str(tmp_path / "golden")]
    assert main(args + ["--list"]) == 0
    assert "lane-change" in capsys.readouterr().out.split("Foreign.ssp")[0]
    assert main(args + ["--update"]) == 0
    assert "lane-change  written - new golden" in capsys.readouterr().out
    assert main(args) == 0
    assert "lane-change  ok" in capsys.readouterr().out
    # its FMUs are in its .ssp: without --build, in a folder with no build, none is made
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    assert main(args[:1] + args[3:]) == 0
    said = capsys.readouterr()
    assert "lane-change  ok" in said.out and "building" not in said.err
    assert main(args[:1] + args[3:] + ["--only", "lane-change", "lane-change"]) == 0     # (named twice)
    assert "building" not in capsys.readouterr().err
    assert not any((tmp_path / "elsewhere").iterdir())
    assert main(args + ["--set", "tow.amplitude=0.105"]) == 1          # the path 5 % wider
    assert "lane-change  REGRESSION" in capsys.readouterr().out
    # the golden holds a lane change: the caravan swings (a case that moves nothing would catch nothing)
    from analysis.regress import read_golden
    t, golden = read_golden(tmp_path / "golden" / "lane-change.csv.gz", cases)
    assert t[-1] == pytest.approx(6.0) and np.max(np.abs(golden["link.articulation_angle"])) > 1e-3
    ssp.unlink()
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "[lane-change] ssp: no such file" in err
    # the key `ssp` is resolved into is not a setting of the file's (it would skip the check above)
    cases.write_text(cases.read_text().replace('ssp = "Foreign.ssp"', 'ssp_path = "Foreign.ssp"'))
    assert main(args) == 2
    assert "[lane-change] ssp_path: no case setting" in capsys.readouterr().err


def test_a_cases_own_tyre_file_is_found_beside_the_cases_file(tmp_path):
    from analysis.regress import RegressError, load_cases
    from vehicle_physics.parameters import data_file
    (tmp_path / "mytyre.tir").write_text(data_file("tyres/caravan_165R13_standin.tir").read_text())
    path = tmp_path / "cases.toml"
    case = ('[mine]\nscenario = { name = "impulse", extra = { "caravan.tyre_file" = "%s" } }\n'
            'signals = ["car.yaw_rate"]\ntime_tolerance = 0.01\nvalue_tolerance = 0.002\n')
    path.write_text(case % "mytyre.tir")
    assert load_cases(path)["mine"]["scenario"]["extra"]["caravan.tyre_file"] == str((tmp_path / "mytyre.tir").resolve())
    path.write_text(case % "tyres/caravan_165R13_standin.tir")            # a built-in one, as it is
    assert load_cases(path)["mine"]["scenario"]["extra"]["caravan.tyre_file"] == "tyres/caravan_165R13_standin.tir"
    path.write_text(case % "gone.tir")
    with pytest.raises(RegressError, match=r"\[mine\] scenario.extra: caravan.tyre_file = 'gone.tir': no such file"):
        load_cases(path)
