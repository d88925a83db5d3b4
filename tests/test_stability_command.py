"""`caravan-cosim stability`: the thesis' speed sweep beside the eigenvalues, as a command."""
import json

import numpy as np
import pytest

from caravan_cosim.cli import main

KEYS = {"speeds", "damping", "frequency_hz", "zero_damping_speed", "reference_damping_speed", "damping_at_80kmh",
        "eigen", "notes", "levers"}


def _run(build_dir, out, *extra):
    return main(["stability", "--ssp", str(build_dir / "CarCaravan.ssp"), "--out", str(out), *extra])


def test_baseline_stability_table_and_plot(build_dir, tmp_path, capsys):
    out = tmp_path / "stab"
    assert _run(build_dir, out) == 0
    r = json.loads((out / "stability.json").read_text())
    assert KEYS <= set(r)
    d = r["damping"]
    assert all(x is not None for x in d) and d == sorted(d, reverse=True)        # falls with speed
    assert all(0.5 < f < 1.0 for f in r["frequency_hz"])                         # the 0.7 Hz snaking
    assert 30.0 < r["zero_damping_speed"] < 50.0
    assert r["reference_damping_speed"] < r["zero_damping_speed"]
    # v_zd, v_0.05 and D80 (at 22.2 m/s) lie on one straight line
    slope = 0.05 / (r["reference_damping_speed"] - r["zero_damping_speed"])
    assert r["damping_at_80kmh"] == pytest.approx(slope * (80 / 3.6 - r["zero_damping_speed"]), rel=1e-9)
    assert d[3] < r["damping_at_80kmh"] < d[0]
    # what the combination weighs, as its runs applied it: Appendix F's 810.1 kg and 545.6 N
    assert r["combination"]["caravan_static_ball_load_n"] == pytest.approx(545.6, abs=0.1)
    eig = r["eigen"]
    # the default combination has no lateral mode crossing zero in the searched range (a finding:
    # the thesis' diverges at 40 m/s, docs/validation.md); said as such, not invented
    assert eig["critical_speed"] is None and eig["stable_up_to"] == 80.0
    assert len(eig["per_speed"]) == 4
    least = [e["least_stable"] for e in eig["per_speed"]]
    assert all(0.0 < m["damping_ratio"] < 0.3 for m in least)
    # the oscillation the runs show is the roll branch's, not the well damped 'snaking' branch
    # (both are roll-coupled here): each speed says which named mode is the least stable one
    for e in eig["per_speed"]:
        assert e["least_stable_is"] == "roll" and e["roll"] == e["least_stable"]
        assert e["snaking"]["damping_ratio"] > 0.5
    assert "least_stable_is" in eig["modes_note"]
    assert (out / "stability.png").stat().st_size > 10_000
    text = capsys.readouterr().out
    assert "zero-damping speed" in text and "no lateral mode crosses zero up to 80 m/s" in text
    # the fit's 43 m/s lies past the highest test speed: said so, in the JSON and where it is printed
    assert r["zero_damping_speed_extrapolated"] is True and "extrapolated" in text
    assert r["rolled_over_at"] == [] and r["wheel_lift_at"] == [25.0, 30.0]     # docs/validation.md, finding 3
    assert "large amplitude: the impulse lifted a caravan wheel at " in text
    assert "caravan 810.1 kg, static ball load 545.6 N" in text.splitlines()[0]
    # the two answers reconciled where the fit's number is read: the line's zero is no critical speed
    assert "its zero-damping speed (no critical speed: no mode's damping reaches zero below 80 m/s; extrapolated" in text
    assert "known disagreement" in text and "finding 1" in text      # said where the answer is read
    # each speed's line holds both measures: the impulse's D and the least stable mode's zeta
    for v, m in zip(r["speeds"], least):
        line = next(x for x in text.splitlines() if x.strip().startswith(f"{v:.1f} m/s"))
        assert f"least stable mode zeta {m['damping_ratio']:.3f}" in line
    # the 60 deg impulse lifts a caravan wheel at 30 m/s but not at 15 (docs/validation.md, finding 3):
    # said beside the D it affects, and only where a wheel left the road
    loads, off = r["least_caravan_tyre_load_n"], r["caravan_wheel_off_s"]
    assert loads[0] > 1000.0 and off[0] == 0.0 and r["notes"][0] is None
    assert loads[3] == 0.0 and off[3] > 0.5 and "left the road" in r["notes"][3]
    assert all((note is not None) == (o > 0.0) for note, o in zip(r["notes"], off))
    assert "left the road" in text


def test_doubled_yaw_inertia_snakes_and_both_measures_are_reported(build_dir, tmp_path):
    out = tmp_path / "stab"
    assert _run(build_dir, out, "--set", "caravan.yaw_inertia=2156") == 0
    r = json.loads((out / "stability.json").read_text())
    eig = r["eigen"]
    assert eig["kind"] == "oscillatory" and 30.0 < eig["critical_speed"] < 60.0
    # the curve the plot draws: every speed linearised at, the test speeds' least stable modes among
    # them, and the damping ratio changing sign across the critical speed
    curve = eig["curve"]
    assert curve["speeds"][0] == 5.0 and curve["speeds"][-1] > eig["critical_speed"] + 5.0
    for e in eig["per_speed"]:
        i = curve["speeds"].index(e["speed"])
        assert curve["damping_ratio"][i] == e["least_stable"]["damping_ratio"]
    zs = dict(zip(curve["speeds"], curve["damping_ratio"]))
    assert min(z for v, z in zs.items() if v < eig["critical_speed"] - 0.5) > 0.0
    assert max(z for v, z in zs.items() if v > eig["critical_speed"] + 0.5) < 0.0
    assert 25.0 < r["zero_damping_speed"] < 45.0
    assert r["damping"][0] < 0.25                                                 # less than the baseline's


def test_a_stabiliser_on_a_combination_that_snakes_says_the_swing_it_holds(build_dir, tmp_path, capsys):
    """No ball load snakes from 37 m/s: a 50 N m stabiliser holds swings up to its limit cycle, the
    smaller the further above that speed (the 60 deg impulse itself rolls this caravan over there)."""
    out = tmp_path / "held"
    over = ["--set", "caravan.hitch_to_cog=3.35", "--set", "towball.stabiliser_moment=50"]
    _run(build_dir, out, "--speeds", "40,45", *over)
    r = json.loads((out / "stability.json").read_text())
    eig = r["eigen"]
    assert 35.0 < eig["without_stabiliser"]["critical_speed"] < 40.0
    held = [e["limit_cycle_amplitude_deg"] for e in eig["per_speed"]]
    assert held[0] > 2.0 * held[1] and 1.5 < held[1] < 2.5
    text = capsys.readouterr().out
    assert f"holds swings below {held[1]:.1f} deg" in text and "snakes from" in text


def test_stabiliser_is_its_describing_function_and_unmeasurable_speeds_say_why(build_dir, tmp_path):
    out = tmp_path / "stab"
    assert _run(build_dir, out, "--speeds", "15,20,30", "--set", "towball.stabiliser_moment=300") == 0
    r = json.loads((out / "stability.json").read_text())
    eig = r["eigen"]
    assert "describing function" in eig["note"] and eig["critical_speed"] is None
    assert eig["without_stabiliser"]["critical_speed"] is None           # the baseline does not snake
    for e in eig["per_speed"]:
        # the friction adds damping at every speed, and with a stable base nothing grows at any swing
        assert e["least_stable"]["damping_ratio"] > e["least_stable_without_stabiliser"]["damping_ratio"]
        assert e["limit_cycle_amplitude_deg"] is None and 0.5 < e["swing_deg"] < 10.0
    assert r["levers"] is None and not (out / "levers.png").exists()      # no linearisation, no levers
    for d, note, off in zip(r["damping"], r["notes"], r["caravan_wheel_off_s"]):
        assert note is not None if d is None else (note is not None) == (off > 0.0)   # why no D, or wheel lift
    assert any(d is None for d in r["damping"])           # 20 m/s: damped out in under three peaks
    assert "fewer than three oscillation peaks" in " ".join(n for n in r["notes"] if n)


@pytest.mark.parametrize("args,needle", [
    (["--speeds", "15"], "at least two speeds"),
    (["--speeds", "15,0"], "must be a finite number > 0 m/s, got 0"),
    (["--speeds", "-15,20"], "must be a finite number > 0 m/s, got -15"),   # not argparse's "expected one argument"
    (["--speeds", "inf,20"], "must be a finite number > 0 m/s, got inf"),
    (["--speeds", "20,20"], "given twice"),
    (["--set", "towball.stabiliser_moment=-1"], "stabiliser_moment"),     # checked by the FMU only
    (["--set", "caravan.tyre_file=tyre.txt"], "caravan.tyre_file = 'tyre.txt': no such file in"),
    (["--set", "driver.nonexist=1"], "nonexist"),
    (["--speeds", "15,fast"], "--speeds"),
    (["--speeds", "15,,20"], "an empty item (two commas together, or one at an end)"),
    (["--set", "caravan.nonsense=3"], "--set caravan.nonsense: component 'caravan' has no parameter 'nonsense'"),
    (["--set", "caravan.sprung_mas=700"], "(did you mean 'sprung_mass'?)"),
    (["--set", "caravan.roll_inertia=-3"], "roll_inertia"),
    (["--parameter-set", "nope"], "parameter set"),
    (["--target-g", "3"], "--target-g"),
    (["--amplitude", "0"], "--amplitude"),
])
def test_bad_input_is_one_line_exit_2_and_keeps_earlier_results(build_dir, tmp_path, capsys, args, needle):
    out = tmp_path / "stab"
    out.mkdir()
    (out / "stability.json").write_text('{"earlier": true}')
    assert _run(build_dir, out, *args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err
    assert json.loads((out / "stability.json").read_text()) == {"earlier": True}


def test_a_speed_the_trim_cannot_reach_is_one_line_on_the_cluster_too(build_dir, tmp_path, capsys):
    """150 m/s is beyond the car's trim: the command says so in one line, exit 2 (it was a traceback),
    a speed finished before stays in the job's record, and the dask workers neither log the failure
    nor pass the FMUs' messages on (those come only with -v, as in this process)."""
    out = tmp_path / "stab"
    assert _run(build_dir, out, "--speeds", "15,150", "--jobs", "1") == 2      # in order: 15 m/s first
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("caravan-cosim: error: car: car trim at 150.0 m/s failed")
    done = [json.loads(line) for line in (out / "stability_runs.jsonl").read_text().splitlines()]
    assert [d["speed"] for d in done if "speed" in d] == [15.0]
    assert _run(build_dir, tmp_path / "on_dask", "--speeds", "15,150", "--jobs", "2") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("caravan-cosim: error: car: car trim at 150.0 m/s failed")
    assert [line for line in err[:-1] if "km/h" not in line] == []     # only the m/s hint besides it


def test_an_fmu_setting_goes_to_the_time_domain_runs(build_dir, tmp_path):
    """max_roll_angle is the caravan FMU's, not the physics cores': the job takes it (the linearised
    part refused it as an unknown parameter), and its runs stop where it says."""
    out = tmp_path / "stab"
    mine = tmp_path / "mine.toml"              # from a combination file as from --set (run takes both)
    mine.write_text("[caravan]\nmax_roll_angle = 0.1\n")
    # both speeds roll it past 0.1 rad: nothing measured, the job ended by the model (exit 3)
    assert _run(build_dir, out, "--speeds", "25,30", "--jobs", "1", "--parameters", str(mine)) == 3
    result = json.loads((out / "stability.json").read_text())
    assert result["overrides"] == {"caravan.max_roll_angle": 0.1}
    # 30 m/s rolls the caravan 10 deg (docs/validation.md): past 0.1 rad the run stops, a roll-over by
    # that limit, which the result names beside the speeds (no D there)
    assert any("max_roll_angle" in (n or "") for n in result["notes"])
    assert 30.0 in result["rolled_over_at"]
    assert result["rolled_over_at"] == [v for v, n in zip(result["speeds"], result["notes"]) if "max_roll_angle" in (n or "")]


def test_an_interrupted_stability_job_resumes_without_redoing_a_speed(build_dir, tmp_path, monkeypatch):
    import analysis.sweep as sw
    from analysis.stability import run_stability, write_stability
    calls = []
    real = sw.run_point

    def counting(ssp, speed, *a, **k):
        calls.append(speed)
        return real(ssp, speed, *a, **k)
    monkeypatch.setattr(sw, "run_point", counting)
    ssp, speeds = build_dir / "CarCaravan.ssp", [15.0, 20.0, 25.0]
    first = run_stability(ssp, speeds, jobs=1, out_dir=tmp_path)
    assert sorted(calls) == speeds
    runs = tmp_path / "stability_runs.jsonl"
    lines = runs.read_text().splitlines()
    runs.write_text("\n".join(lines[:2]) + "\n" + lines[2][:20])      # one run kept, one cut short
    calls.clear()
    told, bar = [], []
    again = run_stability(ssp, speeds, jobs=1, out_dir=tmp_path, on_resume=lambda *n: told.append(n),
                          progress=lambda *n: bar.append(n))
    assert len(calls) == 2                                            # the kept one is not run again
    assert told == [(1, 3)]                                           # and it says so
    assert bar == [(2, 3), (3, 3)]                                    # the bar counts it as finished
    assert again["damping"] == first["damping"] and again["zero_damping_speed"] == first["zero_damping_speed"]
    assert again["notes"] == first["notes"] and again["frequency_hz"] == first["frequency_hz"]   # all kept
    calls.clear()
    write_stability(tmp_path, again)
    written = (tmp_path / "stability.json").read_text()
    said = []
    run_stability(ssp, speeds, jobs=1, out_dir=tmp_path, overrides={"caravan.yaw_inertia": 1100.0},
                  on_set_aside=said.append)
    assert len(calls) == 3                                            # other settings: nothing reused
    # and the command is told under which names the first job's files now wait
    assert len(said) == 1 and "stability.json" not in said[0]
    assert {n.split(".")[0] for n in said[0]} == {"stability_runs", "stability", "levers"}
    assert all((tmp_path / n).exists() for n in said[0])
    # nor is the first job's stability.json left beside the other job's runs (as if it were theirs)
    assert not any((tmp_path / name).exists() for name in ("stability.json", "stability.png", "levers.png"))
    # the first job's runs were put aside, not overwritten: started again, it runs nothing, and so
    # does the second after it
    calls.clear()
    assert run_stability(ssp, speeds, jobs=1, out_dir=tmp_path)["damping"] == first["damping"]
    assert (tmp_path / "stability.json").read_text() == written       # its results came back with its runs
    run_stability(ssp, speeds, jobs=1, out_dir=tmp_path, overrides={"caravan.yaw_inertia": 1100.0})
    assert calls == []
    assert len(list(tmp_path.glob("stability_runs*.jsonl"))) == 2


def test_a_small_impulse_keeps_the_wheels_down_and_meets_the_linearised_model(build_dir, tmp_path):
    """At 20 deg no caravan wheel leaves the road, and the co-simulation's D is the linearised
    combination's (its D does not depend on the amplitude); at 60 deg the wheel lift at 30 m/s
    moves it (docs/validation.md, finding 3)."""
    from analysis.linear import combination, damping_row
    out = tmp_path / "small"
    assert _run(build_dir, out, "--speeds", "20,30", "--amplitude", "20") == 0
    r = json.loads((out / "stability.json").read_text())
    assert r["impulse_deg"] == [20.0, 20.0] and r["caravan_wheel_off_s"] == [0.0, 0.0]
    linear = damping_row(lambda v: combination(v), [20.0, 30.0])
    for d, d_lin in zip(r["damping"], linear):
        assert abs(d - d_lin) < 0.005


def test_the_thesis_program_set_snakes_near_40_ms_and_its_runs_meet_its_linearisation(build_dir, tmp_path):
    """--parameter-set thesis-program (the thesis' printed equations, the sprung CoG near the roll
    axis): with a 20 deg impulse the co-simulated D is the linearised D within 0.01, it stays
    within 0.05 of the thesis' 0.43/0.28 at 15 and 20 m/s, and the eigenvalues find the thesis'
    snaking between 36 and 44 m/s (docs/validation.md, "What the thesis' program computed")."""
    out = tmp_path / "thesis"
    assert _run(build_dir, out, "--speeds", "15,20", "--amplitude", "20", "--parameter-set", "thesis-program") == 0
    r = json.loads((out / "stability.json").read_text())
    assert r["parameter_set"] == "thesis-program" and r["caravan_wheel_off_s"] == [0.0, 0.0]
    from analysis.linear import combination, damping_row
    from master.ssp_sets import parameter_sets
    the_set = dict(parameter_sets()["thesis-program"])
    linear = damping_row(lambda v: combination(v, the_set), [15.0, 20.0])
    for d, d_lin, thesis in zip(r["damping"], linear, (0.43, 0.28)):
        assert abs(d - d_lin) < 0.01 and abs(d - thesis) < 0.05
    crit = r["eigen"]["critical_speed"]
    assert crit is not None and 36.0 < crit < 44.0 and r["eigen"]["kind"] == "oscillatory"


def test_another_ssps_values_drive_the_eigenvalues_too_and_a_broken_one_keeps_the_journal(build_dir, tmp_path):
    from ssp_edit import edited_ssp

    def no_ball_load(name, data):
        if name == "resources/caravan_baseline.ssv":
            return data.replace(b'name="hitch_to_cog"><ssv:Real value="3.12"/>',
                                b'name="hitch_to_cog"><ssv:Real value="3.35"/>')
        return data
    ssp = edited_ssp(build_dir / "CarCaravan.ssp", tmp_path / "noload.ssp", no_ball_load)
    out = tmp_path / "stab"
    assert main(["stability", "--ssp", str(ssp), "--out", str(out), "--speeds", "25,30", "--jobs", "1"]) == 0
    r = json.loads((out / "stability.json").read_text())
    # the eigenvalues are of the .ssp's caravan (no ball load: snakes at 37 m/s), not of the built-in set's
    assert r["eigen"]["kind"] == "oscillatory" and 30.0 < r["eigen"]["critical_speed"] < 45.0
    journal = (out / "stability_runs.jsonl").read_text()
    bad = tmp_path / "notzip.ssp"
    bad.write_text("not a zip")
    assert main(["stability", "--ssp", str(bad), "--out", str(out), "--speeds", "25,30", "--jobs", "1"]) == 2
    assert (out / "stability_runs.jsonl").read_text() == journal
    assert json.loads((out / "stability.json").read_text()) == r


def test_the_eigen_search_reaches_the_highest_test_speed():
    """A test speed beyond the default search range (80 m/s) is searched too: 'stable up to' never
    stops short of a speed the analysis was asked about, and the curve covers it."""
    from analysis.stability import eigen_analysis
    e = eigen_analysis({}, [20.0, 95.0])
    assert e["critical_speed"] is None and e["stable_up_to"] == 95.0
    assert max(e["curve"]["speeds"]) == 95.0 and e["per_speed"][1]["least_stable"]["damping_ratio"] > 0.0


def test_the_plot_shows_the_critical_speed_and_the_thesis_row_of_the_same_caravan(tmp_path, monkeypatch):
    # with the 2156 kg m2 caravan the crossing lay at 46.8 m/s, past the plot's right edge, and only the
    # thesis' default row was drawn where the thesis has this caravan's own (table 6.5)
    import master.results
    from analysis.stability import plot_stability
    from analysis.studies import thesis_case
    drawn = {}
    monkeypatch.setattr(master.results, "save_figure", lambda fig, path: drawn.update(
        texts=[t.get_text() for ax in fig.axes for t in ax.texts],
        labels=[line.get_label() for ax in fig.axes for line in ax.lines],
        zeta=[list(line.get_ydata()) for ax in fig.axes for line in ax.lines if "ζ" in line.get_label()],
        xlim=fig.axes[0].get_xlim()))
    result = {"speeds": [15.0, 20.0, 25.0, 30.0], "damping": [0.21, 0.125, 0.069, 0.063],
              "zero_damping_speed": 34.2, "parameter_set": "baseline", "overrides": {"caravan.yaw_inertia": 2156.0},
              "eigen": {"critical_speed": 46.8, "kind": "oscillatory",
                        "curve": {"speeds": [15.0, 30.0, 40.0, 45.0, 50.0],
                                  "damping_ratio": [0.16, 0.06, 1.0, 0.004, -0.01],
                                  "frequency_hz": [0.7, 0.6, 0.0, 0.58, 0.58]}}}
    plot_stability(tmp_path / "p.png", result, "")
    # the non-oscillatory least stable mode at 40 m/s (zeta 1 by definition) is a gap, not a jump to 1
    (zeta,) = drawn["zeta"]
    assert np.isnan(zeta[2]) and zeta[:2] == [0.16, 0.06] and zeta[3:] == [0.004, -0.01]
    assert drawn["xlim"][1] > 46.8 and "critical 46.8 m/s (oscillatory)" in drawn["texts"]
    assert "thesis, caravan yaw inertia 2156 (table 6.5/6.6)" in drawn["labels"]
    assert "thesis: unstable" in drawn["texts"]                     # its 30 m/s entry
    assert thesis_case({"caravan.yaw_inertia": 2157.0}) is None and thesis_case({}) is None


def _rezipped(ssp, out, change_fmu=None, change_member=None):
    """A copy of an .ssp written anew; `change_fmu(name, xml)` edits an FMU's modelDescription.xml,
    `change_member(name, data)` any other member of the .ssp."""
    import io
    import zipfile
    with zipfile.ZipFile(ssp) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename.endswith(".fmu") and change_fmu:
                buf = io.BytesIO()
                with zipfile.ZipFile(io.BytesIO(data)) as fin, zipfile.ZipFile(buf, "w") as fout:
                    for inner in fin.infolist():
                        d = fin.read(inner)
                        fout.writestr(inner.filename, change_fmu(inner.filename, d) if inner.filename ==
                                      "modelDescription.xml" else d)
                data = buf.getvalue()
            elif change_member:
                data = change_member(info.filename, data)
            zout.writestr(info.filename, data)
    return out


def test_a_rebuild_of_the_same_sources_is_the_same_job_and_a_change_is_another(build_dir, tmp_path):
    """The runs file's stamp held the .ssp's size and time, so a rebuild of the same code lost the
    resume; now it holds what the .ssp runs: every build gives the FMUs a new GUID and time, and
    neither counts, while a changed parameter file or FMU member does."""
    import re
    from master.ssp_archive import ssp_identity
    ssp = build_dir / "CarCaravan.ssp"
    fresh = lambda name, xml: re.sub(rb'guid="[^"]*"', b'guid="{00000000-0000-0000-0000-000000000001}"',
                                     re.sub(rb'generationDateAndTime="[^"]*"', b'generationDateAndTime="2030-01-01"', xml))
    rebuilt = _rezipped(ssp, tmp_path / "rebuilt.ssp", change_fmu=fresh)
    assert rebuilt.read_bytes() != ssp.read_bytes() and ssp_identity(rebuilt) == ssp_identity(ssp)
    other_value = _rezipped(ssp, tmp_path / "value.ssp", change_member=lambda name, data: data.replace(
        b'name="yaw_inertia"><ssv:Real value="1078.8"', b'name="yaw_inertia"><ssv:Real value="1100"')
        if name == "resources/caravan_baseline.ssv" else data)
    assert other_value.read_bytes() != ssp.read_bytes() and ssp_identity(other_value) != ssp_identity(ssp)
    other_start = _rezipped(ssp, tmp_path / "start.ssp", change_fmu=lambda name, xml: xml.replace(
        b'start="1078.8"', b'start="1100.0"', 1))
    assert ssp_identity(other_start) != ssp_identity(ssp)


def test_the_car_alone_is_told_that_the_job_needs_a_caravan_and_where_its_own_tests_are(build_dir, tmp_path, capsys):
    """It was "recorded variable 'towball.articulation_angle': no unit named 'towball'"."""
    out = tmp_path / "stab"
    assert main(["stability", "--ssp", str(build_dir / "CarAlone.ssp"), "--out", str(out), "--jobs", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "CarAlone.ssp has no caravan and no towball" in err and "study car-alone" in err
    assert not (out / "stability.json").exists()


def test_a_job_whose_every_run_rolls_over_exits_3_not_as_if_it_had_measured(build_dir, tmp_path, capsys):
    """At 80 and 100 m/s the 60-degree impulse rolls the combination over: no speed gives a D, and the
    command exits 3 (ended early by the model) with a line saying so; the eigenvalues are still written."""
    out = tmp_path / "stab"
    assert _run(build_dir, out, "--speeds", "80,100", "--jobs", "1") == 3
    captured = capsys.readouterr()
    assert "no speed gave a damping: the runs ended early" in captured.err
    r = json.loads((out / "stability.json").read_text())
    assert r["damping"] == [None, None] and r["rolled_over_at"] == r["ended_early_at"] == [80.0, 100.0]
    assert r["eigen"]["per_speed"] is not None


def _described(**changes):
    from analysis.stability import describe
    least = {"frequency_hz": 0.6, "damping_ratio": 0.15, "real_part": -0.57}
    result = {"speeds": [15.0, 20.0, 25.0, 30.0], "damping": [0.30, 0.20, 0.136, 0.146],
              "frequency_hz": [0.7] * 4, "notes": [None] * 4, "rolled_over_at": [], "wheel_lift_at": [30.0],
              "zero_damping_speed": 54.9, "zero_damping_speed_extrapolated": True,
              "reference_damping_speed": 44.0, "damping_at_80kmh": 0.2,
              "eigen": {"per_speed": [{"speed": v, "least_stable": dict(least)} for v in (15.0, 20.0, 25.0, 30.0)],
                        "critical_speed": None, "stable_up_to": 80.0}}
    result.update(changes)
    return describe(result)


def test_a_fit_that_reaches_zero_where_no_mode_does_is_said_as_the_lines_not_as_a_critical_speed():
    """A 1500 kg design: no mode crosses zero up to 80 m/s, and the line through its D reaches zero at
    35.3 m/s, printed as its 'zero-damping speed' as if it were the combination's; where a mode does
    cross, the fit keeps the thesis' words."""
    lines = _described(zero_damping_speed=35.3)
    fit = next(x for x in lines if x.startswith("thesis' measure: "))
    assert fit.startswith("thesis' measure: the straight line through D reaches zero at 35.3 m/s, its zero-damping "
                          "speed (no critical speed: no mode's damping reaches zero below 80 m/s; extrapolated")
    eigen = {"per_speed": [{"speed": 30.0, "least_stable": {"frequency_hz": 0.6, "damping_ratio": 0.05,
                                                            "real_part": -0.2}}],
             "critical_speed": 36.0, "kind": "oscillatory", "frequency_hz": 0.6, "stable_up_to": None}
    crossing = next(x for x in _described(zero_damping_speed=35.3, eigen=eigen) if x.startswith("thesis' measure: "))
    assert crossing.startswith("thesis' measure: zero-damping speed 35.3 m/s (straight-line fit; extrapolated")
    assert "no critical speed" not in crossing
    # inside the speeds measured, where nothing more is to be said: the fit alone, no empty '; '
    inside = next(x for x in _described(zero_damping_speed=29.0, zero_damping_speed_extrapolated=False, eigen=eigen)
                  if x.startswith("thesis' measure: "))
    assert inside.startswith("thesis' measure: zero-damping speed 29.0 m/s (straight-line fit), D = 0.05 at")


def test_the_thesis_rows_are_drawn_for_the_thesis_caravans_only(tmp_path, monkeypatch):
    """The thesis' default row beside a design of one's own was read as that design's."""
    import master.results
    from analysis.stability import plot_stability
    drawn = []
    monkeypatch.setattr(master.results, "save_figure", lambda fig, path: drawn.append(
        [line.get_label() for ax in fig.axes for line in ax.lines]))
    base = {"speeds": [15.0, 20.0, 25.0, 30.0], "damping": [0.3, 0.2, 0.16, 0.14], "zero_damping_speed": 43.0,
            "parameter_set": "baseline", "eigen": {}}
    for overrides in ({}, {"caravan.yaw_inertia": 2156.0}, {"caravan.sprung_mass": 1452.0}):
        plot_stability(tmp_path / "p.png", dict(base, overrides=overrides), "")
    for parameter_set in ("thesis-program", "unloaded"):          # the unloaded caravan is another one
        plot_stability(tmp_path / "p.png", dict(base, overrides={}, parameter_set=parameter_set), "")
    default = "thesis, default caravan (table 6.3)"
    assert [default in labels for labels in drawn] == [True, True, False, True, False]
    assert not any(label.startswith("thesis") for label in drawn[2] + drawn[4])


def test_the_eigenvalues_verdict_comes_before_the_fit_and_a_d_that_rises_is_said_to_be_no_trend():
    """A heavier caravan's 30 m/s D rose above its 25 m/s one through a wheel lift, and the straight
    line through it gave a zero-damping speed 12 m/s above the baseline's, printed first; now the
    eigenvalues' verdict is read first, and the rise is named with its cause."""
    lines = _described()
    eig = next(i for i, x in enumerate(lines) if x.startswith("eigenvalues: "))
    fit = next(i for i, x in enumerate(lines) if "reaches zero at 54.9 m/s" in x)
    assert eig < fit and lines[fit].startswith("thesis' measure: ")
    assert ("D does not fall with speed: 0.136 at 25 m/s, 0.146 at 30 m/s (a caravan wheel left the road "
            "there)") in lines[fit + 1]
    falling = _described(damping=[0.30, 0.20, 0.16, 0.14])
    assert not any("does not fall" in x for x in falling)


def test_a_swing_that_grows_below_the_critical_speed_is_said_as_a_large_amplitude_instability():
    """The 2156 kg m2 caravan's 20-degree impulse grows at 40 m/s (D -0.019) where its least stable
    mode is still damped (critical speed 46.8 m/s): the critical speed is no limit for that swing, and
    a line through D that does not fall gives no zero-damping speed although the swing grows."""
    from analysis.damping import damping_regression
    from analysis.stability import _with_growing_swings
    eigen = {"per_speed": [{"speed": v, "least_stable": {"frequency_hz": 0.58, "damping_ratio": z,
                                                          "real_part": -z}} for v, z in ((40.0, 0.018), (50.0, -0.007))],
             "critical_speed": 46.8, "kind": "oscillatory", "frequency_hz": 0.58, "stable_up_to": None}
    fit = damping_regression([40.0, 50.0], [-0.019, -0.001])
    fit["note"] = _with_growing_swings(fit["note"], [40.0, 50.0])
    lines = _described(speeds=[40.0, 50.0], damping=[-0.019, -0.001], frequency_hz=[0.55, 0.52], notes=[None] * 2,
                       wheel_lift_at=[50.0], swing_grows_at=[40.0, 50.0], zero_damping_speed=None,
                       regression_note=fit["note"], eigen=eigen)
    said = next(x for x in lines if "swing grew" in x)
    # 50 m/s is above the critical speed, where the eigenvalues say so themselves
    assert ("(D < 0) at 40 m/s, where the linearised combination is damped (least stable mode zeta 0.018; its "
            "critical speed is 46.8 m/s)") in said
    assert any("oscillatory instability from 46.8 m/s (168 km/h, 0.58 Hz)" in x for x in lines)
    assert fit["zero_damping_speed"] is None
    assert fit["note"].startswith("D is below zero (the swing grows) at 40, 50 m/s: the combination is unstable there")
    # a damped swing is no such case, nor is a growing one above the critical speed, nor one where the
    # mode is all but neutral (zeta 0.004 at 45 m/s: a few peaks' D scatters by more than that)
    assert not any("swing grew" in x for x in _described(swing_grows_at=[]))
    assert not any("swing grew" in x for x in _described(speeds=[50.0], damping=[-0.001], frequency_hz=[0.5],
                                                          notes=[None], swing_grows_at=[50.0], eigen=eigen))
    neutral = dict(eigen, per_speed=[{"speed": 45.0, "least_stable": {"frequency_hz": 0.58, "damping_ratio": 0.004,
                                                                      "real_part": -0.01}}])
    assert not any("swing grew" in x for x in _described(speeds=[45.0], damping=[-0.013], frequency_hz=[0.57],
                                                          notes=[None], swing_grows_at=[45.0], eigen=neutral))
    # under a friction stabiliser the eigen columns are its describing function's, no linearisation
    friction = dict(eigen, without_stabiliser={"critical_speed": None, "stable_up_to": 80.0})
    assert not any("swing grew" in x for x in _described(speeds=[40.0], damping=[-0.019], frequency_hz=[0.55],
                                                          notes=[None], swing_grows_at=[40.0], eigen=friction))
    # a line through a D that rises from above zero keeps its own words
    rising = damping_regression([20.0, 25.0], [0.1, 0.2])["note"]
    assert rising == "damping does not fall with speed: no zero-damping speed"
    assert _with_growing_swings(rising, []) == rising


def test_a_non_oscillatory_least_stable_mode_is_said_as_such_not_as_zeta_one():
    """At 120 m/s the least stable lateral mode can be a real root: "zeta 1.000, 0.00 Hz" read as the
    best damped there is; it is printed with its real part."""
    real = [{"speed": v, "least_stable": {"frequency_hz": 0.0, "damping_ratio": 1.0, "real_part": -0.012}}
            for v in (15.0, 20.0, 25.0, 30.0)]
    lines = _described(eigen={"per_speed": real, "critical_speed": None, "stable_up_to": 80.0})
    row = next(x for x in lines if x.strip().startswith("30.0 m/s"))
    assert "least stable mode non-oscillatory, real part -0.012 1/s" in row and "zeta 1.000" not in row


def test_an_impulse_sized_for_a_lateral_acceleration_says_what_it_reached():
    """--target-g 0.4 sizes each speed's impulse from a first run; the peak the sized run reaches is
    printed beside the angle (it was only in stability.json, up to 9 % off the target)."""
    lines = _described(target_g=0.4, impulse_deg=[123.0, 85.0, 67.0, 46.0],
                       peak_caravan_lateral_acceleration_g=[0.365, 0.378, 0.433, 0.377])
    row = next(x for x in lines if x.strip().startswith("25.0 m/s"))
    assert "impulse 67 deg for 0.43 g" in row
    assert not any(" g" in x for x in _described() if x.strip().startswith("25.0 m/s"))   # not sized: not said


def test_a_least_stable_mode_on_another_branch_than_at_the_speed_before_is_said_so():
    """On thesis-program the least stable mode is the roll branch at 1.41 Hz up to 20 m/s and the
    snaking branch at 0.81 Hz from 25 m/s: its zeta rose with speed with no word that it was another
    mode's."""
    entries = [{"speed": v, "least_stable": {"frequency_hz": f, "damping_ratio": z, "real_part": -0.5},
                "least_stable_is": b}
               for v, f, z, b in ((15.0, 1.36, 0.131, "roll"), (20.0, 1.41, 0.137, "roll"),
                                  (25.0, 0.81, 0.188, "snaking"), (30.0, 0.78, 0.12, "snaking"))]
    lines = _described(eigen={"per_speed": entries, "critical_speed": None, "stable_up_to": 80.0})
    rows = {x.strip()[:8]: x for x in lines if " m/s  D " in x}
    assert "(snaking branch; the roll branch at 20 m/s)" in rows["25.0 m/s"]
    assert "branch" not in rows["20.0 m/s"] and "branch" not in rows["30.0 m/s"]


def test_the_plot_marks_where_the_least_stable_mode_changes_branch(tmp_path, monkeypatch):
    """The zeta curve is one line through two modes on thesis-program (roll to 20 m/s, snaking from
    25 m/s); the plot marks the change between the two speeds, as the console's line says it."""
    import master.results
    from analysis.stability import plot_stability
    drawn = {}
    monkeypatch.setattr(master.results, "save_figure", lambda fig, path: drawn.update(
        texts=[t.get_text() for ax in fig.axes for t in ax.texts],
        vlines=[line.get_xdata()[0] for ax in fig.axes for line in ax.lines if line.get_linestyle() == ":"]))
    entries = [{"speed": v, "least_stable": {"frequency_hz": 1.0, "damping_ratio": 0.1, "real_part": -0.5},
                "least_stable_is": b} for v, b in ((15.0, "roll"), (20.0, "roll"), (25.0, "snaking"),
                                                   (30.0, "snaking"))]
    result = {"speeds": [15.0, 20.0, 25.0, 30.0], "damping": [0.45, 0.27, 0.19, 0.12], "parameter_set": "x",
              "eigen": {"per_speed": entries, "critical_speed": None,
                        "curve": {"speeds": [15.0, 20.0, 21.0, 22.0, 25.0, 30.0],
                                  "damping_ratio": [0.13, 0.14, 0.15, 0.17, 0.19, 0.12],
                                  "frequency_hz": [1.36, 1.41, 1.42, 0.83, 0.81, 0.78]}}}
    plot_stability(tmp_path / "p.png", result, "")
    assert [t for t in drawn["texts"] if "branch" in t] == ["roll → snaking branch"]
    assert 21.5 in drawn["vlines"]          # where the curve's frequency jumps, between 21 and 22 m/s
    entries[2]["least_stable_is"] = entries[3]["least_stable_is"] = "roll"     # one branch: no mark
    plot_stability(tmp_path / "p.png", result, "")
    assert not [t for t in drawn["texts"] if "branch" in t]
