"""`caravan-cosim map`: critical speed over a parameter grid, resumable, with one-line errors."""
import csv

import pytest

from analysis import linear as ln
from analysis.stability_map import Axis, point_critical_speed, run_map
from caravan_cosim.cli import main
from vehicle_physics.parameters import ParameterError

X = "caravan.hitch_to_cog=3.2:3.35:2"
Y = "caravan.yaw_inertia=1078.8:2156:3"


def _table(path):
    with path.open() as fh:
        return sorted(tuple(r) for r in csv.reader(fh))


def test_the_map_agrees_with_the_critical_speed_and_trends_the_right_way(tmp_path):
    rows = run_map(Axis.parse(X), Axis.parse(Y), {}, tmp_path, jobs=1)
    assert len(rows) == 6
    one = rows[5]                                   # a_c 3.35 (no ball load), Iz 2156
    direct = ln.critical_speed(lambda v: ln.combination(v, {"caravan.hitch_to_cog": 3.35,
                                                            "caravan.yaw_inertia": 2156.0}), 5.0, 80.0, 16)
    assert one["critical_speed"] == pytest.approx(direct["critical_speed"], abs=0.02)
    # less ball load and more yaw inertia both lower the critical speed (thesis tables 6.5, 6.11)
    v = lambda r: 80.0 if r["critical_speed"] is None else r["critical_speed"]
    assert v(rows[5]) < v(rows[4]) and v(rows[5]) < v(rows[1])


def test_an_interrupted_map_resumes_without_redoing_a_point(tmp_path):
    calls = []

    def counting(args, stop_after=None):
        calls.append(args)
        if stop_after is not None and len(calls) > stop_after:
            raise KeyboardInterrupt
        return point_critical_speed(args)
    with pytest.raises(KeyboardInterrupt):
        run_map(Axis.parse(X), Axis.parse(Y), {}, tmp_path / "a", jobs=1,
                compute=lambda a: counting(a, stop_after=2))
    assert len(calls) == 3                          # two finished and written, the third interrupted
    calls.clear()
    told = []
    run_map(Axis.parse(X), Axis.parse(Y), {}, tmp_path / "a", jobs=1, compute=counting,
            on_resume=lambda *n: told.append(n))
    assert len(calls) == 4                          # only the four not yet written
    assert told == [(2, 6)]                         # and it says so
    run_map(Axis.parse(X), Axis.parse(Y), {}, tmp_path / "b", jobs=1)
    assert _table(tmp_path / "a" / "map.csv") == _table(tmp_path / "b" / "map.csv")


def test_a_different_grid_in_the_same_folder_is_refused(tmp_path):
    run_map(Axis.parse(X), Axis.parse("caravan.yaw_inertia=1000:1100:2"), {}, tmp_path, jobs=1)
    with pytest.raises(ParameterError, match=r"another grid.*it differs in its y axis\)"):
        run_map(Axis.parse(X), Axis.parse(Y), {}, tmp_path, jobs=1)
    # the same axes on another combination: said to be the base, not the grid
    with pytest.raises(ParameterError, match=r"it differs in the combination the axes vary"):
        run_map(Axis.parse(X), Axis.parse("caravan.yaw_inertia=1000:1100:2"), {"caravan.roll_inertia": 800.0},
                tmp_path, jobs=1)


def test_map_command_with_two_processes_writes_csv_and_plot(tmp_path, capsys):
    out = tmp_path / "m"
    assert main(["map", "--x", X, "--y", "caravan.yaw_inertia=1078.8:2156:2", "--out", str(out), "--quiet"]) == 0
    assert len(_table(out / "map.csv")) == 5 and (out / "map.png").stat().st_size > 10_000
    header = (out / "map.csv").read_text().splitlines()[0].split(",")
    assert header == ["x:caravan.hitch_to_cog [m]", "y:caravan.yaw_inertia [kg m2]", "critical_speed [m/s]", "kind",
                      "frequency_hz", "stable_up_to [m/s]", "ball_load_n", "note"]
    said = capsys.readouterr().out
    assert "4 points" in said and "resuming" not in said
    # started again on its --out: all four are there, and the command says it runs none of them
    assert main(["map", "--x", X, "--y", "caravan.yaw_inertia=1078.8:2156:2", "--out", str(out), "--quiet"]) == 0
    assert f"resuming {out}: 4 of 4 points" in capsys.readouterr().out


@pytest.mark.parametrize("args,needle", [
    (["--x", "caravan.yaw_inertia=1:2", "--y", Y], "start:stop:count"),
    (["--x", "caravan.yaw_inertia=a:2:3", "--y", X], "must be numbers"),
    (["--x", "caravan.yaw_inertia=500:900:1", "--y", X], "count >= 2"),
    (["--x", "caravan.yaw_inertia=-5:900:3", "--y", X], "yaw_inertia"),
    (["--x", "caravan.nonsense=1:2:3", "--y", X], "nonsense"),
    (["--x", Y, "--y", Y], "both name"),
    (["--x", X, "--y", Y, "--set", "towball.stabiliser_moment=300"], "stabiliser_moment"),
    (["--x", "towball.stiffness_x=-1:2:2", "--y", Y], "stiffness_x"),          # the link's record is checked
    (["--x", "driver.speed_gain=1:2:2", "--y", Y], "holds the steering fixed"),
    (["--x", "caravan.yaw_inertia=500:900:100000", "--y", X], "at most 200"),
    (["--x", "caravan.hitch_to_cogg=3:3.3:2", "--y", Y], "--x caravan.hitch_to_cogg: "),      # names the axis
    (["--x", X, "--y", "towball.stabiliser_moment=0:300:2"], "stabiliser_moment' must be 0"),
    (["--x", X, "--y", Y, "--set", "caravan.hitch_to_cog=3.0"], "--set caravan.hitch_to_cog: it is the map's --x"),
])
def test_bad_grids_are_one_line_exit_2(tmp_path, capsys, args, needle):
    assert main(["map", "--out", str(tmp_path / "m"), "--quiet", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err
    assert not (tmp_path / "m" / "map.csv").exists()                  # refused before any point


def test_a_point_whose_car_cannot_run_straight_fast_is_stable_only_as_far_as_it_runs(tmp_path, capsys):
    """A drag coefficient of 6: the car's trim fails from 40 m/s, so the search ends at 35 m/s with a
    note, and the map completes (it was a traceback that no rerun got past); the file is in grid order."""
    from caravan_cosim.cli import main
    rows = run_map(Axis.parse("car.drag_coefficient=0.3:6:2"), Axis.parse("caravan.yaw_inertia=1000:1100:2"),
                   {}, tmp_path / "m", jobs=1)
    slow = [r for r in rows if r["x"] == 6.0]
    assert len(slow) == 2 and all(r["critical_speed"] is None and r["stable_up_to"] == 35.0
                                  and "no steady straight running at 40 m/s" in r["note"] for r in slow)
    assert all(r["stable_up_to"] == 80.0 and not r["note"] for r in rows if r["x"] == 0.3)
    lines = (tmp_path / "m" / "map.csv").read_text().splitlines()
    assert [line.split(",")[:2] for line in lines[1:]] == [["0.3", "1000.0"], ["6.0", "1000.0"],
                                                           ["0.3", "1100.0"], ["6.0", "1100.0"]]
    assert main(["map", "--x", "car.drag_coefficient=0.3:6:2", "--y", "caravan.yaw_inertia=1000:1100:2",
                 "--jobs", "1", "--out", str(tmp_path / "cli")]) == 0
    assert "2 stable only as far as the car runs straight (35 m/s; map.csv says why)" in capsys.readouterr().out


def test_a_tail_heavy_point_is_computed_and_said_and_the_weighbridge_figures_follow_the_statics():
    """A CoG behind the axle pulls the ball up: the point is still analysed, its note says so; the
    combination's figures are the thesis' (545.6 N on the ball of the 810.1 kg caravan)."""
    from analysis.stability import combination_summary
    base = combination_summary({})
    assert base["caravan_static_ball_load_n"] == pytest.approx(545.6, abs=0.1)
    assert base["caravan_total_mass_kg"] == pytest.approx(810.1)
    # the car's mass is what its four tyres carry, trimmed alone (no ball load)
    from vehicle_physics import car as cr
    p = cr.CarParameters()
    x0, _ = cr.car_initial_state(cr.CarModel(p), 1.0)
    assert sum(cr.car_tyre_loads(x0, p)) / p.gravity == pytest.approx(base["car_total_mass_kg"], rel=1e-6)
    # moments about the axle: a CoG 0.15 m behind it lifts the ball by M g 0.15 / L
    behind = combination_summary({"caravan.hitch_to_cog": 3.5})
    assert behind["caravan_static_ball_load_n"] == pytest.approx(-810.1 * 9.81 * 0.15 / 3.35, rel=1e-6)
    row = point_critical_speed(({}, "caravan.hitch_to_cog", 3.5, "caravan.yaw_inertia", 1078.8))
    assert row["note"].startswith("tail-heavy") and row["critical_speed"] is not None
    assert row["ball_load_n"] == pytest.approx(behind["caravan_static_ball_load_n"])
    front = point_critical_speed(({}, "caravan.hitch_to_cog", 3.1, "caravan.yaw_inertia", 1078.8))
    assert not (front["note"] or "").startswith("tail-heavy")


def test_a_long_title_is_wrapped_to_the_figure(tmp_path, monkeypatch):
    """A map of many --set changes titles its plot in lines that fit (the title ran off both edges)."""
    import matplotlib.axes
    titles = []
    real = matplotlib.axes.Axes.set_title
    monkeypatch.setattr(matplotlib.axes.Axes, "set_title", lambda ax, text, *a, **k: (titles.append(text),
                                                                                       real(ax, text, *a, **k))[1])
    labels = []
    real_x = matplotlib.axes.Axes.set_xlabel
    monkeypatch.setattr(matplotlib.axes.Axes, "set_xlabel", lambda ax, text, *a, **k: (labels.append(text),
                                                                                         real_x(ax, text, *a, **k))[1])
    from analysis.stability_map import plot_map
    title = "critical speed, parameter set baseline" + "".join(f", caravan.p{i}=1234.5" for i in range(8))
    x, y = Axis.parse(X), Axis.parse(Y)
    rows = [point_critical_speed(({}, x.parameter, xv, y.parameter, yv)) for yv in y.values for xv in x.values]
    plot_map(tmp_path / "map.png", x, y, rows, title)
    lines = titles[-1].split("\n")
    assert len(lines) > 1 and all(len(line) <= 80 for line in lines) and " ".join(lines) == title
    assert labels[-1] == "caravan.hitch_to_cog [m]"                  # the axis with its record's unit
    assert (tmp_path / "map.png").stat().st_size > 10_000

def test_a_small_map_writes_each_points_own_answer_and_marks_every_point(tmp_path, monkeypatch):
    """On a 2 x 2 grid nearly all of the picture is interpolation: each computed point is marked and
    its critical speed (or '>80', stable as far as searched) written beside it, so that a colour between
    the points is not read as a computed answer."""
    import matplotlib.axes
    written = []
    real = matplotlib.axes.Axes.annotate
    monkeypatch.setattr(matplotlib.axes.Axes, "annotate", lambda ax, text, *a, **k: (written.append(text),
                                                                                     real(ax, text, *a, **k))[1])
    from analysis.stability_map import plot_map
    x, y = Axis.parse("caravan.hitch_to_cog=3.12:3.35:2"), Axis.parse("caravan.yaw_inertia=1078.8:2156:2")
    rows = [point_critical_speed(({}, x.parameter, xv, y.parameter, yv)) for yv in y.values for xv in x.values]
    plot_map(tmp_path / "map.png", x, y, rows)
    expected = [f"{r['critical_speed']:.1f}" if r["critical_speed"] is not None else f">{r['stable_up_to']:.0f}"
                for r in rows]
    assert written == expected
    assert ">80" in expected and any(r["critical_speed"] is not None for r in rows)   # both kinds shown
    # the CoG over the axle (3.35 m) carries nothing on the ball: 0 N, not a rounding's 1e-12 N
    assert [r["ball_load_n"] for r in rows if r["x"] == 3.35] == [0.0, 0.0]
    assert all(r["note"] is None or "tail-heavy" not in r["note"] for r in rows)


def test_a_row_cut_short_by_an_interruption_costs_that_point_only(tmp_path):
    """A kill during a write leaves half a row without its line end: the next run computes that point
    again on a line of its own (it used to glue its row onto the cut one, and lose it too when that
    run was interrupted as well)."""
    calls = []

    def counting(limit):
        def compute(args):
            if len(calls) >= limit:
                raise KeyboardInterrupt
            calls.append(args)
            return point_critical_speed(args)
        return compute
    out = tmp_path / "a"
    with pytest.raises(KeyboardInterrupt):
        run_map(Axis.parse(X), Axis.parse(Y), {}, out, jobs=1, compute=counting(3))
    path = out / "map.csv"
    text = path.read_text().splitlines(keepends=True)
    path.write_text("".join(text[:-1]) + text[-1][:15])          # the third row cut mid-way
    calls.clear()
    with pytest.raises(KeyboardInterrupt):                         # the cut point again, then stopped
        run_map(Axis.parse(X), Axis.parse(Y), {}, out, jobs=1, compute=counting(1))
    calls.clear()
    run_map(Axis.parse(X), Axis.parse(Y), {}, out, jobs=1, compute=counting(99))
    assert len(calls) == 3                                        # only the three never done


def test_the_map_counts_tail_heavy_points_apart_and_warns_of_an_axis_in_millimetres(tmp_path, capsys):
    assert main(["map", "--x", "caravan.hitch_to_cog=3.2:3.45:2", "--y", "caravan.yaw_inertia=1000:1100:2",
                 "--jobs", "1", "--quiet", "--out", str(tmp_path / "m")]) == 0
    said = capsys.readouterr().out
    assert "2 tail-heavy (a ball load below zero; map.csv)" in said
    assert "stable only as far as" not in said             # a tail-heavy note is no short reach
    assert main(["map", "--x", "caravan.hitch_to_axle=3000:4000:2", "--y", "caravan.yaw_inertia=1000:1100:2",
                 "--quiet", "--out", str(tmp_path / "mm")]) == 2
    err = capsys.readouterr().err
    assert "--x: caravan.hitch_to_axle = 3000 m is outside" in err and "a value in mm?" in err
    assert main(["map", "--x", "caravan.hitch_to_cogg=3:3.1:2", "--y", "caravan.yaw_inertia=1000:1100:2",
                 "--quiet", "--out", str(tmp_path / "t")]) == 2
    assert "--x caravan.hitch_to_cogg: component 'caravan' has no parameter" in capsys.readouterr().err


def test_a_speed_line_is_labelled_half_way_along_its_longest_piece_not_at_a_corner():
    """matplotlib's own label place can be the end of a short line in a corner of the axes, where the
    label is cut (the 3 x 3 map's '100 km/h'); the label goes half-way along the line instead."""
    import numpy as np
    from analysis.stability_map import _middle_of_longest
    short = np.array([[0.0, 0.0], [0.1, 0.0]])
    bent = np.array([[0.0, 1.0], [3.0, 1.0], [3.0, 2.0]])        # 4 long: half-way is 2 along the first leg
    assert _middle_of_longest([short, bent]) == pytest.approx((2.0, 1.0))
    assert _middle_of_longest([np.array([[1.0, 1.0], [1.0, 3.0]])]) == pytest.approx((1.0, 2.0))


def test_the_star_marks_the_combination_of_the_parameter_file_not_the_built_in_one(tmp_path, monkeypatch):
    """A file's own value of an axis' parameter is moved by the axis like any, but it is the
    designer's combination: the star stands there (it stood at Appendix F's values, in another
    colour of the map than the file's caravan)."""
    import analysis.stability_map as sm
    marks = []
    monkeypatch.setattr(sm, "plot_map", lambda path, x, y, rows, title="", mark=None: marks.append(mark))
    own = tmp_path / "mine.toml"
    own.write_text("[caravan]\nhitch_to_cog = 3.2\nyaw_inertia = 1500.0\nroll_inertia = 800.0\n")
    assert main(["map", "--parameters", str(own), "--x", "caravan.hitch_to_cog=3.1:3.3:2",
                 "--y", "caravan.yaw_inertia=1000:2000:2", "--jobs", "1", "--quiet", "--out", str(tmp_path / "m")]) == 0
    assert marks == [(3.2, 1500.0)]
    marks.clear()
    assert main(["map", "--x", "caravan.hitch_to_cog=3.1:3.3:2", "--y", "caravan.roll_inertia=500:900:2",
                 "--jobs", "1", "--quiet", "--out", str(tmp_path / "b")]) == 0
    from vehicle_physics.caravan import CaravanParameters
    assert marks == [(CaravanParameters().hitch_to_cog, CaravanParameters().roll_inertia)]
