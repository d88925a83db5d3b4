"""--parameters FILE: a combination of one's own described once, in a TOML file."""
import json
from pathlib import Path

import pytest

from analysis.cli_args import read_parameter_file
from master.cli import main
from vehicle_physics.parameters import ParameterError

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "caravan_1200kg.toml"


def test_the_example_reads_as_the_sets_it_stands_for_and_a_set_goes_over_it(tmp_path, capsys):
    values = read_parameter_file(EXAMPLE)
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
    ("[caravan]\nsprung_mass = 1152.0\nyaw_inertai = 1800\n", "line 3: component 'caravan' has no parameter "
                                                              "'yaw_inertai' (did you mean 'yaw_inertia'?)"),
    ('"caravan.sprung_mass" = 1152\n"carvan.sprung_mass" = 1\n', "line 2: 'carvan.sprung_mass' is not component"),
    ("[caravan]\nsprung_mass = \n", "Invalid value (at line 2"),
    ("[caravan]\nsprung_mass = [1, 2]\n", "line 2: caravan.sprung_mass must be a number or a text"),
    ("[caravan]\nsprung_mass = true\n", "must be a number or a text, got True"),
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
