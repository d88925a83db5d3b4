"""The .tir reader: syntax, errors naming file, line and key."""

import warnings
from pathlib import Path

import pytest

from vehicle_physics.parameters import ParameterError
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


def _edited(tmp_path, name, key, value):
    lines = CARAVAN.read_text().splitlines()
    n = next(i for i, l in enumerate(lines) if l.split("=")[0].strip() == key)
    lines[n] = f"{key} = {value}"
    return write(tmp_path, "\n".join(lines), name), n + 1


def test_non_si_units_are_refused_naming_the_key_and_line(tmp_path):
    path, line = _edited(tmp_path, "mm.tir", "LENGTH", "'mm'")
    with pytest.raises(TirFormatError, match=rf"mm.tir line {line}: \[UNITS\] LENGTH = 'mm'"):
        MagicFormulaTyre.from_tir(path)
    path, _ = _edited(tmp_path, "deg.tir", "ANGLE", "'degrees'")
    with pytest.raises(TirFormatError, match="ANGLE"):
        MagicFormulaTyre.from_tir(path)


def test_tyreside_puts_the_file_tyre_on_its_own_side(tmp_path):
    """A file measured on a right wheel is used there, its mirror image on the left: with a ply-steer
    offset (PHY1) the free-rolling side force of each wheel then keeps the file's sign on its side."""
    from vehicle_physics.tyre import mounted_pair
    left_file = MagicFormulaTyre(read_tir(CARAVAN).with_values(PHY1=0.004))
    right_path, _ = _edited(tmp_path, "right.tir", "TYRESIDE", "'RIGHT'")
    right_file = MagicFormulaTyre(read_tir(right_path).with_values(PHY1=0.004))
    fy_file = left_file.forces(3700.0, 0.0, 0.0, 0.0)[1]
    assert abs(fy_file) > 1.0
    r, l = mounted_pair(left_file)
    assert l is left_file and r.forces(3700.0, 0.0, 0.0, 0.0)[1] == pytest.approx(-fy_file)
    r, l = mounted_pair(right_file)
    assert r is right_file and l.forces(3700.0, 0.0, 0.0, 0.0)[1] == pytest.approx(-fy_file)
    bad, line = _edited(tmp_path, "up.tir", "TYRESIDE", "'UP'")
    with pytest.raises(TirFormatError, match=f"up.tir line {line}: TYRESIDE"):
        MagicFormulaTyre.from_tir(bad)


def test_make_tyre_applies_the_scales_to_either_file_kind(tmp_path):
    from vehicle_physics.tyre import TyreScales, make_tyre, write_table_csv
    base = make_tyre(str(CARAVAN))
    soft = make_tyre(str(CARAVAN), TyreScales(cornering_stiffness=0.8))
    assert soft.cornering_stiffness(3700.0) == pytest.approx(0.8 * base.cornering_stiffness(3700.0))
    # the aligning moment is the pneumatic trail's part (scaled) plus the residual moment (not)
    mz = {k: make_tyre(str(CARAVAN), TyreScales(aligning_moment=k)).forces(3700.0, 0.0, 0.02, 0.0)[2]
          for k in (0.0, 0.5, 1.0)}
    assert mz[1.0] - mz[0.0] > 10.0
    assert mz[0.5] - mz[0.0] == pytest.approx(0.5 * (mz[1.0] - mz[0.0]), rel=1e-9)
    csv = tmp_path / "t.csv"
    write_table_csv(base, csv, [2000.0, 4000.0], [-4.0, 0.0, 4.0], [0.0])
    table = make_tyre(str(csv), TyreScales(cornering_stiffness=0.5))
    assert table.forces(3000.0, 0.0, 0.02, 0.0)[1] == pytest.approx(
        0.5 * make_tyre(str(csv)).forces(3000.0, 0.0, 0.02, 0.0)[1])
    with pytest.raises(ParameterError, match="'aligning_moment_scale' .* applies to .tir tyres only"):
        make_tyre(str(csv), TyreScales(aligning_moment=0.5))
