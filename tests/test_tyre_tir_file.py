"""The .tir reader: syntax, errors naming file, line and key."""

import warnings
from pathlib import Path

import pytest

from vehicle_physics.tyre import MagicFormulaTyre, TirFormatError, load_tyre, read_tir

DATA = Path(__file__).resolve().parents[1] / "vehicle_physics" / "data" / "tyres"
CARAVAN = DATA / "caravan_165R13_standin.tir"

GOOD = """\
! a comment line
$----------- also a comment
[MDI_HEADER]
FILE_TYPE = 'tir'   $ inline comment
[model]
tyreside = 'LEFT $ not a comment'
PROPERTY_FILE_FORMAT = MF61
[DIMENSION]
unloaded_radius = 0.3$no space before the comment
[VERTICAL]
FNOMIN = 3.7D+03
VERTICAL_STIFFNESS=130000
[SHAPE]
{radial width}
 1.0 0.0
 1.0 0.4
"""


def write(tmp_path, text, name="t.tir"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_parses_sections_comments_strings_and_tables(tmp_path):
    tir = read_tir(write(tmp_path, GOOD))
    assert set(tir.sections) == {"MDI_HEADER", "MODEL", "DIMENSION", "VERTICAL", "SHAPE"}
    assert tir.sections["MODEL"]["TYRESIDE"] == "LEFT $ not a comment"
    assert tir.get("property_file_format") == "MF61"
    assert tir.number("UNLOADED_RADIUS") == 0.3
    assert tir.number("fnomin") == 3700.0
    assert tir.number("VERTICAL_STIFFNESS") == 130000.0
    assert tir.lines["FNOMIN"] == 11
    assert tir.tables["SHAPE"] == [[1.0, 0.0], [1.0, 0.4]]
    assert tir.number("PKY5", 0.0) == 0.0          # absent with default


@pytest.mark.parametrize("bad_line, what", [
    ("PKY1 -14.95", "expected KEY = value"),
    ("= 3", "expected KEY = value"),
    ("PKY1 =", "missing value"),
    ("PKY1 = 1 2", "single value"),
    ("NAME = 'open", "unterminated"),
])
def test_malformed_line_names_file_and_line(tmp_path, bad_line, what):
    text = GOOD.replace("VERTICAL_STIFFNESS=130000", bad_line)
    with pytest.raises(TirFormatError) as err:
        read_tir(write(tmp_path, text, "car.tir"))
    msg = str(err.value)
    assert "car.tir line 12" in msg and what in msg
    assert isinstance(err.value, ValueError)


def test_duplicate_key_names_both_lines(tmp_path):
    text = GOOD.replace("VERTICAL_STIFFNESS=130000", "fnomin = 4000")
    with pytest.raises(TirFormatError, match=r"t.tir line 12: duplicate key FNOMIN.*line 11"):
        read_tir(write(tmp_path, text))


def test_key_before_any_section(tmp_path):
    with pytest.raises(TirFormatError, match="line 1.*before any"):
        read_tir(write(tmp_path, "FNOMIN = 3\n[VERTICAL]\n"))


def test_missing_file_names_path(tmp_path):
    path = tmp_path / "nowhere" / "missing.tir"
    with pytest.raises(TirFormatError, match="missing.tir"):
        read_tir(path)
    with pytest.raises(TirFormatError, match="missing.tir"):
        load_tyre(path)


def test_missing_required_coefficient_names_key_and_file(tmp_path):
    text = "\n".join(l for l in CARAVAN.read_text().splitlines()
                     if not l.startswith("PKY1 "))
    path = write(tmp_path, text, "nopky1.tir")
    with pytest.raises(TirFormatError) as err:
        MagicFormulaTyre.from_tir(path)
    assert "PKY1" in str(err.value) and "nopky1.tir" in str(err.value)


def test_non_numeric_coefficient_names_key_and_line(tmp_path):
    lines = CARAVAN.read_text().splitlines()
    n = next(i for i, l in enumerate(lines) if l.startswith("PDY2 "))
    lines[n] = "PDY2 = abc"
    path = write(tmp_path, "\n".join(lines), "bad.tir")
    with pytest.raises(TirFormatError, match=rf"bad.tir line {n + 1}: PDY2 must be a number"):
        MagicFormulaTyre.from_tir(path)


def test_standin_files_are_complete_mf61():
    for path in DATA.glob("*.tir"):
        tir = read_tir(path)
        assert tir.number("FITTYP") == 61
        assert tir.number("INFLPRES") == tir.number("NOMPRES")
        text = path.read_text()
        assert "STAND-IN" in text and "not public" in text
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            MagicFormulaTyre(tir)      # no warning, no error


def test_load_tyre_chooses_by_extension(tmp_path):
    from vehicle_physics.tyre import TableTyre, write_table_csv
    mf = load_tyre(CARAVAN, scaling={"LKY": 0.8})
    assert isinstance(mf, MagicFormulaTyre)
    assert mf.cornering_stiffness(3700.0) == pytest.approx(
        0.8 * MagicFormulaTyre.from_tir(CARAVAN).cornering_stiffness(3700.0))
    csv = tmp_path / "t.CSV"
    write_table_csv(mf, csv, [2000, 4000], [-2, 0, 2], [0])
    table = load_tyre(csv, mu_x=0.9, cx_per_load=20.0)
    assert isinstance(table, TableTyre)
    assert table.mu_x == 0.9 and table.longitudinal_stiffness(1000.0) == 20000.0
    with pytest.raises(ValueError, match="scaling"):
        load_tyre(csv, scaling={"LKY": 0.8})
    with pytest.raises(ValueError, match="unknown tyre file type"):
        load_tyre(tmp_path / "t.json")


def test_with_values_copies_and_refuses_an_unknown_coefficient():
    tir = read_tir(CARAVAN)
    changed = tir.with_values(pky6=-0.9)
    assert changed.number("PKY6") == -0.9 and tir.number("PKY6") == 0.0
    assert MagicFormulaTyre(changed).forces(3700.0, 0.0, 0.0, 0.02)[1] != 0.0
    with pytest.raises(TirFormatError, match="NOSUCHKEY"):
        tir.with_values(NOSUCHKEY=1.0)
