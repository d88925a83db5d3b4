"""The levers table ("what would make it safer?"): each quantity moved -/+10 % about a combination."""
import json

import pytest

from analysis import linear as ln
from analysis.levers import (LeverSettings, Lever, describe_levers, lever_settings, lever_table, load_levers,
                            step_note)
from caravan_cosim.cli import main
from vehicle_physics.caravan import caravan_statics

SNAKING = {"caravan.yaw_inertia": 2156.0}     # the thesis' heavy-ended caravan: snakes at 46.8 m/s in ours


def _lever(name):
    return next(lv for lv in load_levers().levers if lv.name == name)


def _statics(overrides):
    return caravan_statics(ln.combination(20.0, overrides).caravan.p)


def test_the_ball_load_lever_reaches_its_load_and_the_drawbar_lever_keeps_it():
    base = _statics({})
    for factor in (0.9, 1.1):
        changed = lever_settings(_lever("ball-load"), factor, {})
        assert set(changed) == {"caravan.hitch_to_cog"}
        assert _statics(changed).nose_load == pytest.approx(factor * base.nose_load, rel=1e-9)
        # a longer drawbar with the CoG in proportion leaves the ball load as it was
        longer = lever_settings(_lever("drawbar"), factor, {})
        assert longer["caravan.hitch_to_axle"] == pytest.approx(factor * 3.35)
        assert _statics(longer).nose_load == pytest.approx(base.nose_load, rel=1e-9)
    # a ball load below practice's least (4 % of the caravan's 7947 N weight, 318 N) is stepped 10 % of
    # that, whatever it is (118.6 N and 11.9 N: -/+31.8 N; 11.9 N's lower side lifting the ball), so that
    # caravans alike get alike steps (it was -/+5.9 N at 11.9 N and -/+0.7 N at 1.4 N, -/+32 N at 0 N)
    for cog, lifts in ((3.30, False), (3.345, True)):
        load = _statics({"caravan.hitch_to_cog": cog}).nose_load
        sides = [_statics(lever_settings(_lever("ball-load"), f, {"caravan.hitch_to_cog": cog})).nose_load
                 for f in (0.9, 1.1)]
        assert sides == pytest.approx([load - 31.79, load + 31.79], abs=0.01) and (sides[0] < 0.0) == lifts
        note = step_note(_lever("ball-load"), 0.1, {"caravan.hitch_to_cog": cog})
        assert "towards practice's least ball load" in note and ("the lower side lifts the ball" in note) == lifts
    assert step_note(_lever("ball-load"), 0.1, {}) is None          # 545.6 N: its own 10 %
    # about another combination the lever moves from that combination's value, not Appendix F's
    heavy = {"caravan.sprung_mass": 1000.0, "caravan.yaw_inertia": 1500.0}
    more = lever_settings(_lever("caravan-mass"), 1.1, heavy)
    assert more["caravan.sprung_mass"] == pytest.approx(1100.0)
    # the mass is added as the caravan's own is spread: every inertia in proportion (radii of gyration held)
    base = ln.combination(20.0, heavy).caravan.p
    for name in ("yaw_inertia", "roll_inertia", "pitch_inertia"):
        assert more[f"caravan.{name}"] == pytest.approx(1.1 * getattr(base, name), rel=1e-12), name


def test_the_levers_move_the_damping_the_way_car_trailer_analyses_say():
    t = lever_table({})
    rows = {r["name"]: r for r in t["levers"]}
    assert set(rows) == {lv.name for lv in load_levers().levers}
    # the classic rules (thesis ch. 6, and every car-trailer analysis): less yaw inertia, more ball load,
    # a longer drawbar and stiffer caravan tyres damp the snaking
    assert rows["yaw-inertia"]["change"][0] > 0.0 > rows["yaw-inertia"]["change"][1]
    assert rows["yaw-inertia"]["safer"] == "lower"
    for name in ("ball-load", "drawbar", "caravan-tyres"):
        assert rows[name]["change"][0] < 0.0 < rows[name]["change"][1], name
        assert rows[name]["safer"] == "higher"
    # the suspension dampers hardly act on a mode whose roll the tyres' vertical damping carries
    assert rows["dampers"]["safer"] == "no effect"
    # ranked by the larger gain, and each row's damping ratio is its own linearisation's
    gains = [r["gain"] for r in t["levers"]]
    assert gains == sorted(gains, reverse=True)
    assert t["critical_speed"] is None and all(r["critical_speed"] == [None, None] for r in t["levers"])
    md = ln.least_stable_mode(ln.modes(ln.linearise(ln.combination(t["speed"], {}))))
    assert t["damping_ratio"] == pytest.approx(md.damping_ratio, rel=1e-12)


def test_each_lever_is_set_beside_the_classic_rigid_roll_car_trailer():
    t = lever_table({})
    rows = {r["name"]: r for r in t["levers"]}
    # the classic model's snaking mode is better damped than ours (no roll to couple with)
    assert t["damping_ratio"] < t["classic_damping_ratio"] < 1.0
    # textbook car-trailer rules hold in it: trailer yaw inertia destabilises, ball load, a longer
    # drawbar, stiffer trailer tyres and a heavier tow car stabilise
    assert rows["yaw-inertia"]["classic_safer"] == "lower"
    for name in ("ball-load", "drawbar", "caravan-tyres", "car-mass"):
        assert rows[name]["classic_change"][0] < 0.0 < rows[name]["classic_change"][1], name
        assert rows[name]["classic_safer"] == "higher", name
    # a quantity it has no place for leaves it as it is (not "no effect" from a computed zero)
    for name in ("roll-inertia", "springs", "dampers", "track", "cog-height"):
        assert rows[name]["classic_safer"] == "not in model" and rows[name]["classic_change"] == [None, None], name
    # the console marks exactly the levers where the two models point opposite ways
    text = describe_levers(t)
    for r in t["levers"]:
        line = next(x for x in text if x.startswith(f"  {r['label']} "))
        opposite = {r["damping_safer"], r["classic_safer"]} == {"lower", "higher"}
        assert ("(classic: the opposite of ours)" in line) == opposite, line
        assert ("| classic: - " in line) == (r["classic_safer"] == "not in model"), line
    assert any("(classic: the opposite of ours)" in x for x in text)    # the tow car's mass (docs/validation.md)
    # a step far below the default still tells a lever the classic model has from one it has not
    tiny = {r["name"]: r for r in lever_table({}, settings=LeverSettings(5e-8, t["speed"], load_levers().levers))
            ["levers"]}
    assert tiny["drawbar"]["classic_safer"] == "higher" and tiny["springs"]["classic_safer"] == "not in model"
    # at walking pace the classic model's mode is all but critically damped: it gives no verdict
    slow = lever_table({}, settings=LeverSettings(0.1, 6.0, load_levers().levers))
    assert all(r["classic_safer"] in ("n/a", "not in model") for r in slow["levers"])


def test_beside_ours_each_lever_has_the_thesis_own_verdict_and_is_marked_where_it_is_the_opposite():
    crit = ln.critical_speed(lambda v: ln.combination(v, SNAKING), 5.0, 80.0, n_scan=16)["critical_speed"]
    base, snaking = lever_table({}), lever_table(SNAKING, crit)
    for t in (base, snaking):
        rows = {r["name"]: r for r in t["levers"]}
        # the thesis' tables (chapter 6) for its caravan at 100 km/h: the classic rules, and the
        # CoG height and the dampers without a clear effect
        assert {n: rows[n]["thesis_safer"] for n in ("ball-load", "drawbar", "yaw-inertia", "roll-inertia",
                                                     "springs", "track", "caravan-tyres", "cog-height", "dampers")} \
            == {"ball-load": "higher", "drawbar": "higher", "yaw-inertia": "lower", "roll-inertia": "lower",
                "springs": "higher", "track": "higher", "caravan-tyres": "higher", "cog-height": "no clear change",
                "dampers": "no clear change"}
        # the caravan's and the car's mass with their inertias are no study of the thesis' (it held them)
        assert rows["caravan-mass"]["thesis_table"] is None and rows["car-tyres"]["thesis_safer"] is None
        text = describe_levers(t)
        assert len({line.index("| thesis") for line in text if "| thesis" in line}) == 1     # one column
        for r in t["levers"]:
            line = next(x for x in text if x.startswith(f"  {r['label']} "))
            opposite = {r["safer"], r["thesis_safer"]} == {"lower", "higher"}
            assert ("the opposite of ours)" in line and "(thesis, table" in line) == opposite, line
    # the baseline's verdicts agree with the thesis' everywhere it has one; the heavy-ended caravan's,
    # ranked by the critical speed where its roll-coupled mode snakes, do not for the springs, the roll
    # inertia and the track (docs/validation.md, the levers)
    assert not any("(thesis, table" in line for line in describe_levers(base))
    marked = {r["name"] for r in snaking["levers"] if {r["safer"], r["thesis_safer"]} == {"lower", "higher"}}
    assert marked == {"springs", "roll-inertia", "track"}


def test_a_verdict_against_towing_practice_is_marked_and_summed_up():
    # load low and off the ends, a heavy car: where this model's roll-coupled caravan answers otherwise
    # (a higher CoG raises the 2156 kg m2 caravan's crossing), an owner must not act on the verdict
    crit = ln.critical_speed(lambda v: ln.combination(v, SNAKING), 5.0, 80.0, n_scan=16)["critical_speed"]
    t = lever_table(SNAKING, crit)
    rows = {r["name"]: r for r in t["levers"]}
    assert rows["cog-height"]["safer"] == "higher" and rows["cog-height"]["against_practice"]
    for name in ("ball-load", "drawbar", "yaw-inertia", "caravan-tyres"):     # the classic rules hold
        assert not rows[name]["against_practice"], name
    against = {r["name"] for r in t["levers"] if r["against_practice"]}
    text = describe_levers(t)
    for r in t["levers"]:
        line = next(x for x in text if x.startswith(f"  {r['label']} "))
        assert ("AGAINST TOWING PRACTICE" in line) == (r["name"] in against), line
    assert text[-1].startswith(f"  {len(against)} verdict") and "against towing practice" in text[-1]


def test_a_levers_critical_speed_is_the_one_a_full_search_finds():
    settings = LeverSettings(0.1, 27.78, (Lever("yaw-inertia", "caravan yaw inertia", ("caravan.yaw_inertia",)),))
    crit = ln.critical_speed(lambda v: ln.combination(v, SNAKING), 5.0, 80.0, n_scan=16)["critical_speed"]
    row = lever_table(SNAKING, crit, settings)["levers"][0]
    lower, higher = row["critical_speed"]
    assert higher < crit < lower           # more yaw inertia snakes earlier
    for factor, found in zip((0.9, 1.1), (lower, higher)):
        over = {"caravan.yaw_inertia": 2156.0 * factor}
        full = ln.critical_speed(lambda v: ln.combination(v, over), 5.0, 80.0, n_scan=16)["critical_speed"]
        assert found == pytest.approx(full, abs=0.1)


def test_where_the_combination_snakes_the_verdict_follows_the_critical_speed():
    # the mode least stable at 100 km/h is not the one that snakes at 46.8 m/s: a wider caravan track
    # damps the first a little and lowers the speed where the second goes unstable
    crit = ln.critical_speed(lambda v: ln.combination(v, SNAKING), 5.0, 80.0, n_scan=16)["critical_speed"]
    t = lever_table(SNAKING, crit)
    assert t["verdict_from"] == "critical_speed"
    rows = {r["name"]: r for r in t["levers"]}
    track = rows["track"]
    assert track["change"][1] > 0.0 and track["critical_speed"][1] < crit < track["critical_speed"][0]
    assert track["safer"] == "lower" and track["damping_disagrees"]
    assert any("caravan track" in line and "safer lower" in line
               and line.endswith("(zeta at 27.8 m/s points the other way)") for line in describe_levers(t))
    # the classic model's column stays in line whatever remarks a row carries
    bars = {line.index("| classic") for line in describe_levers(t) if "| classic" in line}
    assert len(bars) == 1
    # each verdict names the side whose crossing is higher, and the rows are ranked by that gain
    for r in t["levers"]:
        low, high = r["critical_speed"]
        if r["safer"] in ("lower", "higher"):
            assert (low > high) == (r["safer"] == "lower"), r["name"]
    gains = [r["gain"] for r in t["levers"]]
    assert gains == sorted(gains, reverse=True)
    assert rows["dampers"]["safer"] == "no effect"


def test_sides_that_raise_the_crossing_alike_are_told_apart_by_zeta(monkeypatch):
    # both sides beyond the searched range (no crossing either way) tie on the critical speed
    import analysis.levers as lv
    crit = 46.8
    monkeypatch.setattr(lv, "_critical_near", lambda *args, **kwargs: None)
    settings = LeverSettings(0.1, 27.78, (Lever("yaw-inertia", "caravan yaw inertia", ("caravan.yaw_inertia",)),))
    row = lever_table(SNAKING, crit, settings)["levers"][0]
    assert row["critical_speed"] == [None, None] and row["critical_speed_change"][0] == row["critical_speed_change"][1]
    assert row["change"][0] > 0.0 > row["change"][1] and row["safer"] == "lower" and not row["damping_disagrees"]


def test_a_ball_load_at_zero_is_stepped_by_practices_least_load_and_says_why():
    """A relative step of no load is no load (and of an uplift it would read backwards), so it was no
    lever where it matters most: the step is then 10 % of practice's least ball load (4 % of the
    caravan's weight, 318 N) either side, which says more load is safer, with the loading rule."""
    rows = {r["name"]: r for r in lever_table({"caravan.hitch_to_cog": 3.35})["levers"]}
    ball = rows["ball-load"]
    assert ball["safer"] == "higher" and ball["change"][0] < 0.0 < ball["change"][1]
    assert ball["step_note"].startswith("-/+32 N: 10 % of practice's least ball load, 318 N")
    assert "the ball carries nothing" in ball["step_note"] and "move load forward" in ball["step_note"]
    assert rows["yaw-inertia"]["safer"] == "lower"                    # the others stand
    # a tail-heavy caravan: said as such, with the loading rule that helps
    heavy = {r["name"]: r for r in lever_table({"caravan.hitch_to_cog": 3.45})["levers"]}["ball-load"]
    assert heavy["safer"] == "higher" and "-237 N (tail-heavy" in heavy["step_note"]
    line = next(x for x in describe_levers(lever_table({"caravan.hitch_to_cog": 3.35})) if "static ball load" in x)
    assert "(step -/+32 N: 10 % of practice's least ball load" in line


def test_a_side_whose_least_stable_mode_is_another_says_so(tmp_path, capsys):
    # the thesis-program set's lower CoG (-10 %) makes a 1.40 Hz roll mode the least stable at 100 km/h,
    # where the base's is the 0.7 Hz snaking mode: zeta there is worse either way, the crossing higher
    assert main(["levers", "--parameter-set", "thesis-program", "--out", str(tmp_path)]) == 0
    t = json.loads((tmp_path / "levers.json").read_text())
    row = next(r for r in t["levers"] if r["name"] == "cog-height")
    assert row["other_mode"] == [True, False] and row["frequency_hz"][0] > 1.5 * t["frequency_hz"]
    assert row["damping_worse_either_way"] and row["safer"] == "lower"
    line = next(x for x in capsys.readouterr().out.splitlines() if "caravan CoG height" in x)
    assert "(zeta at 27.8 m/s is worse either way)" in line and "(at -10 % a 1.40 Hz mode is the least stable)" in line


def test_a_malformed_lever_file_names_the_lever(tmp_path):
    bad = tmp_path / "levers.toml"
    bad.write_text('step = 0.1\nspeed = 27.78\n[[lever]]\nname = "odd"\nlabel = "x"\n'
                   'scale = ["caravan.spring_rate"]\ntarget = "nose_load"\n')
    with pytest.raises(ValueError, match="lever 1 \\(odd\\)"):
        load_levers(bad)


def test_the_stability_command_writes_the_levers(build_dir, tmp_path, capsys):
    # two speeds in this process: what the levers add to the command (its runs: test_stability_command)
    out = tmp_path / "stab"
    assert main(["stability", "--ssp", str(build_dir / "CarCaravan.ssp"), "--out", str(out),
                 "--speeds", "20,25", "--jobs", "1", "--set", "caravan.yaw_inertia=2156"]) == 0
    r = json.loads((out / "stability.json").read_text())
    lv = r["levers"]
    assert lv["critical_speed"] == r["eigen"]["critical_speed"]
    assert all(len(row["critical_speed"]) == 2 and None not in row["critical_speed"] for row in lv["levers"])
    assert (out / "levers.png").stat().st_size > 10_000
    text = capsys.readouterr().out
    assert "levers at 27.8 m/s" in text and "critical speed" in text


def test_a_levers_speed_that_reads_as_km_h_is_said(tmp_path, caplog):
    assert main(["levers", "--speed", "80", "--out", str(tmp_path)]) == 0
    assert any("speeds are in m/s: 80 m/s is 288 km/h" in r.getMessage() for r in caplog.records)


def test_the_levers_command_alone(tmp_path, capsys):
    out = tmp_path / "lv"
    assert main(["levers", "--set", "caravan.yaw_inertia=2156", "--speed", "22.2", "--out", str(out)]) == 0
    t = json.loads((out / "levers.json").read_text())
    assert t["speed"] == 22.2 and t["step"] == load_levers().step
    assert t["overrides"] == {"caravan.yaw_inertia": 2156.0}
    assert 40.0 < t["critical_speed"] < 55.0
    assert t["stable_up_to"] is None and t["searched_up_to"] == 80.0     # not "stable up to" an unstable one
    assert (out / "levers.png").stat().st_size > 10_000
    # a bad value, a stabiliser (no linearisation), an unknown parameter: one line, exit 2, files kept
    for args, needle in ((["--step", "0.7"], "--step"), (["--speed", "-1"], "--speed"),
                         (["--speed", "1"], "--speed must be >= 5 m/s"),          # below the linear analysis
                         (["--speed", "130"], "--speed 130: car trim at 130.0 m/s failed"),   # no trim there
                         (["--set", "towball.stabiliser_moment=300"], "stabiliser"),
                         (["--set", "caravan.mass=3"], "mass"),
                         (["--set", "caravan.max_roll_angle=0.6"],                # the FMU's, not the physics'
                          "--set caravan.max_roll_angle: a setting of the caravan FMU"),
                         (["--set", "towball.stiffness_x=-1"], "stiffness_x")):
        capsys.readouterr()
        assert main(["levers", "--out", str(out), *args]) == 2
        err = capsys.readouterr().err.strip()
        assert needle in err and len(err.splitlines()) == 1
    assert json.loads((out / "levers.json").read_text()) == t


def test_a_lever_the_combination_cannot_take_is_said_and_the_others_stand():
    # a roll axis at 1.2 m: the CoG 10 % lower would sit below it
    t = lever_table({"caravan.roll_axis_height": 1.2})
    rows = {r["name"]: r for r in t["levers"]}
    assert rows["cog-height"]["safer"] == "n/a" and "roll_axis_height" in rows["cog-height"]["note"]
    assert t["levers"][-1]["name"] == "cog-height"                        # ranked last
    assert all(len(r["change"]) == 2 for n, r in rows.items() if n != "cog-height")


def test_a_small_step_is_said_as_given_and_its_changes_are_not_called_no_effect():
    """A step of 0.1 % moves zeta a hundredth as much as 10 %: the no-effect threshold scales with
    the step (it called every lever 'no effect'), the header says 0.1 % (it said 0 %) and the
    changes carry the digits that show them; each side stays the one the 10 % step names."""
    small = LeverSettings(0.001, 27.78, tuple(lv for lv in load_levers().levers
                                              if lv.name in ("drawbar", "yaw-inertia", "dampers")))
    t = lever_table({}, settings=small)
    rows = {r["name"]: r for r in t["levers"]}
    assert rows["drawbar"]["safer"] == "higher" and rows["yaw-inertia"]["safer"] == "lower"
    assert rows["dampers"]["safer"] == "no effect"
    lines = describe_levers(t)
    assert "each quantity -/+0.1 %" in lines[0]
    drawbar = next(line for line in lines if line.lstrip().startswith("ball-to-axle length"))
    lo, hi = rows["drawbar"]["change"]
    assert f"zeta {lo:+.5f} / {hi:+.5f}" in drawbar and abs(lo) >= 1e-5      # five decimals, not -0.000


def test_a_verdict_close_to_no_effect_shows_its_ground_and_says_so():
    """The baseline caravan's mass moves zeta by about +0.0012 either way: 'safer either way', just over
    the 0.001 taken as no effect, printed +0.001 / +0.001 beside changes of 0.0007 called 'no effect'.
    A change under twice the threshold gets a fourth digit and a remark; a clear one neither."""
    t = lever_table({})
    rows = {r["name"]: r for r in t["levers"]}
    lines = describe_levers(t)
    mass = next(line for line in lines if line.lstrip().startswith(rows["caravan-mass"]["label"]))
    lo, hi = rows["caravan-mass"]["change"]
    assert max(abs(lo), abs(hi)) < 0.002 and rows["caravan-mass"]["safer"] != "no effect"
    assert f"zeta {lo:+.4f} / {hi:+.4f}" in mass and "(close to no effect: under 0.002 either way)" in mass
    drawbar = next(line for line in lines if line.lstrip().startswith(rows["drawbar"]["label"]))
    lo, hi = rows["drawbar"]["change"]
    assert f"zeta {lo:+.3f} / {hi:+.3f}" in drawbar and "close to no effect" not in drawbar


def test_a_car_that_cannot_run_straight_fast_is_searched_as_far_as_it_runs(tmp_path, capsys):
    """Drag coefficient 6: the trim fails from 40 m/s. The levers at 100 km/h stand, and the search
    says where it ended (it blamed --speed, which was not given, and produced nothing)."""
    out = tmp_path / "lv"
    assert main(["levers", "--set", "car.drag_coefficient=6", "--out", str(out)]) == 0
    said = capsys.readouterr().out.splitlines()
    assert said[0].startswith("caravan 810.1 kg, static ball load")         # what is analysed, first
    first = said[1]
    assert first.startswith("no steady straight running at 40 m/s") and "stable up to 35 m/s" in first
    t = json.loads((out / "levers.json").read_text())
    assert t["critical_speed"] is None and t["stable_up_to"] == 35.0 and len(t["levers"]) > 5
    assert main(["levers", "--set", "car.drag_coefficient=25", "--out", str(out)]) == 2
    assert "the levers' speed 27.78 m/s: car trim at 27.78 m/s failed" in capsys.readouterr().err


def test_a_verdict_names_the_safer_side_unless_both_are_clearly_worse():
    from analysis.levers import _verdict
    assert _verdict([-0.0014, 0.0004], 0.001) == "higher"      # one side worse, the other within noise
    assert _verdict([0.0004, -0.0014], 0.001) == "lower"
    assert _verdict([-0.002, -0.0015], 0.001) == "worse either way"
    assert _verdict([0.0005, -0.0003], 0.001) == "no effect"
    assert _verdict([0.003, 0.002], 0.001) == "lower"          # both better: the larger gain
    assert _verdict([0.0012, 0.0011], 0.001) == "either way"   # both better alike: neither side is


def test_a_mass_set_alone_is_said_to_hold_the_inertias_the_mass_lever_moves_with_it(tmp_path, caplog):
    """The mass lever moves the caravan's inertias with its mass; a --set of the mass alone (as a map
    axis already said) answers another question, a heavier and more compact body: warned, naming the
    lever; with an inertia set beside it the user has chosen them, and nothing is said."""
    import logging
    from caravan_cosim.cli import main
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        assert main(["levers", "--set", "caravan.sprung_mass=1100", "--out", str(tmp_path / "a")]) == 0
    said = [r.getMessage() for r in caplog.records if "moves it alone" in r.getMessage()]
    assert len(said) == 1 and said[0].startswith("--set caravan.sprung_mass moves it alone, with caravan.yaw_inertia")
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        assert main(["levers", "--set", "caravan.sprung_mass=1100", "--set", "caravan.yaw_inertia=1400",
                     "--out", str(tmp_path / "b")]) == 0
    assert not any("moves it alone" in r.getMessage() for r in caplog.records)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):     # a value that is refused: its one line only
        assert main(["levers", "--set", "caravan.sprung_mass=1100kg", "--out", str(tmp_path / "c")]) == 2
    assert not caplog.records


def test_the_levers_critical_speed_is_said_in_km_h_and_hz_as_the_stability_job_says_it(tmp_path, capsys):
    from caravan_cosim.cli import main
    assert main(["levers", "--set", "caravan.yaw_inertia=2156", "--out", str(tmp_path / "l")]) == 0
    found = ln.critical_speed_of({"caravan.yaw_inertia": 2156.0})
    crit = found["critical_speed"]
    assert (f"critical speed {crit:.1f} m/s ({3.6 * crit:.0f} km/h, {found['frequency_hz']:.2f} Hz)"
            in capsys.readouterr().out)


def test_the_note_an_answer_is_read_with_fits_the_parameter_set(tmp_path, capsys):
    """The known disagreement is Appendix F's caravan's (no crossing where the thesis snakes); the set
    thesis-program finds one, and is read as what it stands for instead."""
    from analysis.linear import KNOWN_DISAGREEMENT, _READ_AS
    from master.ssp_sets import parameter_sets
    assert set(_READ_AS) <= set(parameter_sets())               # each names a set that exists
    assert main(["levers", "--parameter-set", "thesis-program", "--out", str(tmp_path / "t")]) == 0
    text = capsys.readouterr().out
    assert _READ_AS["thesis-program"] in text and KNOWN_DISAGREEMENT not in text
    assert main(["levers", "--parameter-set", "condition2", "--out", str(tmp_path / "c")]) == 0
    assert KNOWN_DISAGREEMENT in capsys.readouterr().out


@pytest.mark.parametrize("hitch_to_cog,said", [
    (3.05, "above the 4-7 % of the caravan's weight practice asks for: move load back"),   # about 8 %
    (3.12, None),                                              # Appendix F: 545.6 N, 5.3 %
    (3.30, "below the 4-7 % of the caravan's weight practice asks for: move load forward"),
])
def test_a_ball_load_outside_practice_either_way_is_said(hitch_to_cog, said):
    from analysis.stability import combination_summary, describe_combination
    c = combination_summary({"caravan.hitch_to_cog": hitch_to_cog})
    line = describe_combination(c)
    share = c["ball_load_share_of_caravan_weight"]
    assert (share > 0.07 or share < 0.04) == (said is not None)
    assert ("against towing practice" in line) == (said is not None) and (said is None or said in line)


def test_a_set_over_a_files_combination_is_warned_as_moved_alone_though_the_file_sets_the_rest(tmp_path, caplog):
    """The file sets the caravan's CoG, a --set moves its axle: against the file's combination the axle
    moves alone (the ball load doubled here), which was not said because the file sets hitch_to_cog."""
    import logging
    from caravan_cosim.cli import main
    own = tmp_path / "own.toml"
    own.write_text("[caravan]\nhitch_to_cog = 3.5\nhitch_to_axle = 3.7\n")
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        assert main(["levers", "--parameters", str(own), "--out", str(tmp_path / "f")]) == 0
    assert not any("moves it alone" in r.getMessage() for r in caplog.records)      # the file sets both
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="caravan_cosim"):
        assert main(["levers", "--parameters", str(own), "--set", "caravan.hitch_to_axle=3.9",
                     "--out", str(tmp_path / "s")]) == 0
    said = [r.getMessage() for r in caplog.records if "moves it alone" in r.getMessage()]
    assert len(said) == 1 and said[0].startswith("--set caravan.hitch_to_axle moves it alone, with caravan.hitch_to_cog")
