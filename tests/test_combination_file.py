"""--parameters FILE: a combination of one's own described once, in a TOML file."""
import json
from pathlib import Path

import pytest

from analysis.cli_args import read_parameter_file
from caravan_cosim.cli import main
from vehicle_physics.parameters import ParameterError

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "caravan_1200kg.toml"


def test_the_example_reads_as_the_sets_it_stands_for_and_a_set_goes_over_it(tmp_path, capsys):
    values, where = read_parameter_file(EXAMPLE)
    assert where["caravan.hitch_to_axle"] == f"{EXAMPLE} line 10"
    assert values["caravan.sprung_mass"] == 1152.0 and values["caravan.hitch_to_axle"] == 3.6
    sets = [f"--set={k}={v:g}" for k, v in values.items()]
    assert main(["levers", "--parameters", str(EXAMPLE), "--out", str(tmp_path / "file")]) == 0
    assert main(["levers", *sets, "--out", str(tmp_path / "sets")]) == 0
    by_file, by_sets = (json.loads((tmp_path / d / "levers.json").read_text()) for d in ("file", "sets"))
    assert by_file["levers"] == by_sets["levers"] and by_file["combination"] == by_sets["combination"]
    assert by_file["combination"]["caravan_static_ball_load_n"] == pytest.approx(588.6, abs=0.1)   # 60 kg
    # a --set over the file wins
    assert main(["levers", "--parameters", str(EXAMPLE), "--set", "caravan.hitch_to_cog=3.6",
                 "--out", str(tmp_path / "over")]) == 0
    over = json.loads((tmp_path / "over" / "levers.json").read_text())
    assert abs(over["combination"]["caravan_static_ball_load_n"]) < 1e-6       # the CoG over the axle


@pytest.mark.parametrize("text,needle", [
    ("[caravan]\nsprung_mass = 1152.0\nyaw_inertai = 1800\n",
     "line 3: caravan.yaw_inertai: component 'caravan' has no parameter 'yaw_inertai' (did you mean 'yaw_inertia'?)"),
    ('"caravan.sprung_mass" = 1152\n"carvan.sprung_mass" = 1\n', "line 2: carvan.sprung_mass: not component.parameter"),
    ("caravan.yaw_inertai = 1\n", "line 1: caravan.yaw_inertai: component 'caravan' has no"),      # a dotted key
    ("car = { wheelbase = 2.6, trak = 1.5 }\n", "line 1: car.trak: component 'car' has no parameter"),  # inline
    ("[caravan]\nsprung_mass = \n", "Invalid value (at line 2"),
    ("[caravan]\nsprung_mass = [1, 2]\n", "line 2: parameter 'sprung_mass' must be a number, got [1, 2]"),
    ("[caravan]\nsprung_mass = true\n", "line 2: parameter 'sprung_mass' must be a number, got True"),
    ('[caravan]\nyaw_inertia = "3600"\n',
     "line 2: parameter 'yaw_inertia' must be a number, got '3600' (a number in quotes is a text: write it without them)"),
    ("[caravan]\nformulation = 3\n", "line 2: parameter 'formulation' must be a text, got 3"),
    ("[caravan]\nsprung_mass = -5\n", "line 2: parameter 'sprung_mass' must be > 0 kg, got -5.0"),
    ("[car]\nsteering_ratio = 0\n", "line 2: parameter 'steering_ratio' must be > 0, got 0.0"),   # no unit "1"
    ("[caravan]\nsprung_mass = nan\n", "line 2: parameter 'sprung_mass' must be finite"),
    ("[caravan]\nsprung_mass = 1" + "0" * 400 + "\n", "line 2: parameter 'sprung_mass' must be finite"),
    ('"caravan.sprung_mass" = 1000\n[caravan]\nsprung_mass = 1152\n', "lines 1 and 3: caravan.sprung_mass is given twice"),
    ("[caravan.tyre]\nx = 1\n", "tables nest one level only"),
    ('[caravan]\n"caravan.sprung_mass" = 1\n', "the dotted form belongs before any table"),
    ("[caravan]\nmax_roll_angle = 0.5\n", "line 2: caravan.max_roll_angle: a setting of the caravan FMU"),
    ("[carvan]\nsprung_mass = 1000\n", "(did you mean 'caravan'?)"),
    ("# only a comment\n", "the file sets no parameter"),
])
def test_a_bad_file_names_itself_and_the_line(tmp_path, capsys, text, needle):
    path = tmp_path / "mine.toml"
    path.write_text(text)
    with pytest.raises(ParameterError, match="mine.toml"):
        read_parameter_file(path)
    assert main(["levers", "--parameters", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and str(path) in err
    assert not (tmp_path / "o").exists()


def test_a_missing_file_is_one_line(tmp_path, capsys):
    assert main(["stability", "--parameters", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "none.toml: No such file" in capsys.readouterr().err


def test_a_file_value_a_study_or_map_takes_is_named_by_its_line(tmp_path, capsys):
    """What is wrong with a file's value is said with the file's line, not as a --set; a map's axis
    moves a file's value of it (as a parameter set's)."""
    assert main(["study", "towball-load", "--method", "eigen", "--parameters", str(EXAMPLE),
                 "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert f"{EXAMPLE} line 11: caravan.hitch_to_cog: the towball-load study sets it" in err and "--set" not in err
    assert main(["map", "--x", "caravan.hitch_to_cog=3.3:3.5:2", "--y", "caravan.yaw_inertia=1500:2100:2",
                 "--parameters", str(EXAMPLE), "--out", str(tmp_path / "m"), "--quiet"]) == 0
    path = tmp_path / "a.toml"
    path.write_text("[caravan]\nhitch_to_axle = 3600\n")
    assert main(["levers", "--parameters", str(path), "--out", str(tmp_path / "l")]) == 2     # refused by physics
    err = capsys.readouterr().err
    assert f"{path} line 2: caravan.hitch_to_axle = 3600 m is outside" in err and "a value in mm?" in err


def test_a_file_with_a_byte_order_mark_reads_as_without(tmp_path):
    path = tmp_path / "notepad.toml"
    path.write_bytes("\ufeff[caravan]\nsprung_mass = 1000\n".encode("utf-8"))
    assert read_parameter_file(path)[0] == {"caravan.sprung_mass": 1000.0}


def test_a_refused_value_says_where_it_was_given(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    path.write_text('[caravan]\nformulation = "thesiss"\n')
    assert main(["levers", "--parameters", str(path), "--out", str(tmp_path / "l")]) == 2
    assert f"got 'thesiss' (set in {path} line 2: caravan.formulation)" in capsys.readouterr().err
    assert main(["levers", "--set", "caravan.sprung_mass=-5", "--out", str(tmp_path / "l")]) == 2
    assert "must be > 0 kg, got -5.0 (set in --set caravan.sprung_mass)" in capsys.readouterr().err


def test_run_takes_the_file_and_the_fmus_own_settings_in_it(build_dir, tmp_path, capsys):
    from fmpy.ssp.ssd import read_ssv
    path = tmp_path / "mine.toml"
    path.write_text(EXAMPLE.read_text() + "max_roll_angle = 0.5\n")      # a setting of the caravan FMU
    assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--parameters", str(path),
                 "--set", "caravan.yaw_inertia=1700", "--stop-time", "0.5", "--out", str(tmp_path / "r"),
                 "--quiet"]) == 0
    applied = {p.name: p.value for p in read_ssv(str(tmp_path / "r" / "run.ssv")).parameters}
    assert float(applied["caravan.sprung_mass"]) == 1152.0 and float(applied["caravan.max_roll_angle"]) == 0.5
    assert float(applied["caravan.yaw_inertia"]) == 1700.0                # --set over the file
    path.write_text("[caravan]\nmax_roll_angle = -0.5\n")
    assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--parameters", str(path),
                 "--stop-time", "0.5", "--out", str(tmp_path / "r2"), "--quiet"]) == 2
    assert f"{path} line 2" in capsys.readouterr().err                    # the FMU's refusal, placed


def test_a_runs_plot_title_names_the_changes_of_its_parameter_file(build_dir, tmp_path, monkeypatch):
    # the file's 1200 kg caravan ran under a title that said only "baseline"
    import master.plot_worker
    from caravan_cosim.cli import main
    titles = []
    monkeypatch.setattr(master.plot_worker.PlotWorker, "start", lambda self, path, t, n, v, title: titles.append(title))
    path = tmp_path / "mine.toml"
    path.write_text("[caravan]\nyaw_inertia = 1500\n")
    assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--parameters", str(path),
                 "--set", "caravan.cog_height=1.2", "--stop-time", "0.05", "--out", str(tmp_path / "r"), "--quiet"]) == 0
    assert titles and "caravan.yaw_inertia=1500" in titles[0] and "caravan.cog_height=1.2" in titles[0]


def test_a_tyre_file_beside_the_parameter_file_or_in_the_working_folder_is_found(tmp_path, capsys, monkeypatch):
    """A relative tyre file is the user's, beside the file that names it (or in the working folder for
    --set), not one inside the installed package; a built-in name still means the built-in file. A
    stiffer copy of the stand-in moves the answer, so the file read is the user's."""
    import re
    import shutil
    from vehicle_physics.parameters import data_file
    stand_in = data_file("tyres/caravan_165R13_standin.tir")
    text = stand_in.read_text()
    lky = re.search(r"^LKY\s*=\s*([0-9.eE+-]+)", text, re.M)
    stiffer = re.sub(r"^LKY\s*=\s*[0-9.eE+-]+", f"LKY = {1.3 * float(lky[1]) if lky else 1.3}", text, flags=re.M) \
        if lky else text.replace("[SCALING_COEFFICIENTS]", "[SCALING_COEFFICIENTS]\nLKY = 1.3", 1)
    mine = tmp_path / "design"
    mine.mkdir()
    (mine / "mytyre.tir").write_text(stiffer)
    (mine / "own.toml").write_text('[caravan]\ntyre_file = "mytyre.tir"\n')
    values, _ = read_parameter_file(mine / "own.toml")
    assert values["caravan.tyre_file"] == str((mine / "mytyre.tir").resolve())
    assert main(["levers", "--parameters", str(mine / "own.toml"), "--out", str(tmp_path / "f")]) == 0
    assert main(["levers", "--set", "caravan.cornering_stiffness_scale=1.3", "--out", str(tmp_path / "s")]) == 0
    assert main(["levers", "--out", str(tmp_path / "b")]) == 0
    own, scaled, base = (json.loads((tmp_path / d / "levers.json").read_text())["damping_ratio"] for d in "fsb")
    assert own == pytest.approx(scaled, rel=1e-9) and own != pytest.approx(base, rel=1e-3)
    monkeypatch.chdir(mine)                                     # --set: the working folder's
    assert main(["levers", "--set", "caravan.tyre_file=mytyre.tir", "--out", str(tmp_path / "w")]) == 0
    assert json.loads((tmp_path / "w" / "levers.json").read_text())["damping_ratio"] == pytest.approx(own, rel=1e-9)
    values, _ = read_parameter_file(_written(tmp_path / "builtin.toml", 'caravan.tyre_file = "tyres/caravan_165R13_standin.tir"\n'))
    assert values["caravan.tyre_file"] == "tyres/caravan_165R13_standin.tir"
    capsys.readouterr()
    shutil.copy(mine / "own.toml", tmp_path / "elsewhere.toml")   # its tyre file is not beside it
    assert main(["levers", "--parameters", str(tmp_path / "elsewhere.toml"), "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "elsewhere.toml line 2: caravan.tyre_file = 'mytyre.tir': no such file in" in err
    assert main(["levers", "--set", "caravan.tyre_file=12", "--out", str(tmp_path / "n")]) == 2
    assert "caravan.tyre_file = '12': no such file" in capsys.readouterr().err     # as typed, not 12.0
    for given in (str(tmp_path / "gone.tir"), "~nosuchuser-here/t.tir"):   # absolute, or no one's home: named too
        (mine / "gone.toml").write_text(f'[caravan]\ntyre_file = "{given}"\n')
        assert main(["levers", "--parameters", str(mine / "gone.toml"), "--out", str(tmp_path / "g")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"gone.toml line 2: caravan.tyre_file = '{given}': no such file" in err
    (mine / "tyre.txt").write_text("not a tyre\n")                 # found, and read as what it is
    (mine / "txt.toml").write_text('[caravan]\ntyre_file = "tyre.txt"\n')
    assert main(["levers", "--parameters", str(mine / "txt.toml"), "--out", str(tmp_path / "t")]) == 2
    assert "unknown tyre file type '.txt'" in capsys.readouterr().err


def _written(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_a_run_configs_tyre_file_is_found_beside_the_config_and_goes_with_the_run(build_dir, tmp_path):
    from fmpy.ssp.ssd import read_ssv
    from vehicle_physics.parameters import data_file
    design = tmp_path / "design"
    design.mkdir()
    (design / "mytyre.tir").write_text(data_file("tyres/caravan_165R13_standin.tir").read_text())
    (design / "run.toml").write_text('name = "straight"\nspeed = 20.0\nstop_time = 0.3\n'
                                     '[parameters]\n"caravan.tyre_file" = "mytyre.tir"\n')
    assert main(["run", "--ssp", str(build_dir / "CarCaravan.ssp"), "--config", str(design / "run.toml"),
                 "--out", str(tmp_path / "r"), "--quiet"]) == 0
    applied = {p.name: p.value for p in read_ssv(str(tmp_path / "r" / "run.ssv")).parameters}
    assert applied["caravan.tyre_file"] == str((design / "mytyre.tir").resolve())
