"""A vehicle or driver data file a user has broken is a user's mistake: one line naming the file
(and the line, where TOML says one), exit 2, no traceback, whether the data is read as the
command line loads (the driver's impulse), as the physics loads (an analysis) or in a build."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("master", "caravan_cosim", "vehicle_physics", "fmus", "analysis",
            "car_fmu", "caravan_fmu", "towball_fmu", "driver_fmu")


@pytest.fixture
def project_copy(tmp_path):
    """The project's packages copied, so that a data file can be broken without touching the checkout."""
    copy = tmp_path / "project"
    for name in PACKAGES:
        shutil.copytree(ROOT / name, copy / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "ssp", copy / "ssp")
    return copy


def _command(copy: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(copy)}
    return subprocess.run([sys.executable, "-m", "caravan_cosim.cli", *args], cwd=str(copy), env=env,
                          capture_output=True, text=True, timeout=300)


def _break_first_value(path: Path) -> int:
    """Make the first `key = value` line of a TOML file malformed; return its line number."""
    lines = path.read_text().splitlines(keepends=True)
    n = next(i for i, line in enumerate(lines) if "=" in line and not line.lstrip().startswith("#"))
    lines[n] = lines[n].replace("=", "= =", 1)
    path.write_text("".join(lines))
    return n + 1


def _said_in_one_line(proc, *words: str, program: str = "caravan-cosim") -> None:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith(f"{program}: error:")]
    assert len(errors) == 1, proc.stderr
    for word in words:
        assert word in errors[0], errors[0]


def test_a_malformed_driver_file_is_named_with_its_line(project_copy, tmp_path):
    data = project_copy / "vehicle_physics" / "data" / "driver_f4.toml"
    line = _break_first_value(data)
    proc = _command(project_copy, "run", "--stop-time", "0.1", "--out", str(tmp_path / "out"))
    _said_in_one_line(proc, str(data), f"line {line}")
    assert not (tmp_path / "out").exists()


def test_a_driver_fact_that_is_no_number_is_named(project_copy, tmp_path):
    data = project_copy / "vehicle_physics" / "data" / "driver_f4.toml"
    text = data.read_text()
    assert "\nsteer_start = " in text
    data.write_text("\n".join('steer_start = "one"' if line.startswith("steer_start =") else line
                              for line in text.splitlines()) + "\n")
    proc = _command(project_copy, "run", "--stop-time", "0.1", "--out", str(tmp_path / "out"))
    _said_in_one_line(proc, str(data), "'steer_start' must be a number")


def test_a_malformed_car_file_is_named_by_an_analysis_and_by_the_build(project_copy, tmp_path):
    data = project_copy / "vehicle_physics" / "data" / "car_sierra.toml"
    line = _break_first_value(data)
    analysis = _command(project_copy, "levers", "--out", str(tmp_path / "levers"))
    _said_in_one_line(analysis, str(data), f"line {line}")
    build = _command(project_copy, "build", "--out", str(tmp_path / "build"))
    _said_in_one_line(build, str(data), f"line {line}")       # the source's path, not a build's copy
    assert not (tmp_path / "build" / "fmus").exists() or not any((tmp_path / "build" / "fmus").glob("*.fmu"))


ANALYSIS_MAINS = ("calibration", "coupling", "fidelity", "studies", "sweep", "validation_page")


@pytest.mark.parametrize("data_file", ["driver_f4.toml", "car_sierra.toml"])
def test_the_analysis_modules_name_a_broken_data_file_in_one_line(project_copy, data_file):
    """`python -m analysis.<module>` read the data files in its imports, before its main(), and printed
    a traceback (exit 1) for a broken one."""
    data = project_copy / "vehicle_physics" / "data" / data_file
    line = _break_first_value(data)
    env = {**os.environ, "PYTHONPATH": str(project_copy)}
    for module in ANALYSIS_MAINS:
        assert (project_copy / "analysis" / f"{module}.py").read_text().count('__name__ == "__main__"') == 1
        proc = subprocess.run([sys.executable, "-m", f"analysis.{module}", "--help"], cwd=str(project_copy),
                              env=env, capture_output=True, text=True, timeout=300)
        _said_in_one_line(proc, str(data), f"line {line}", program=f"python -m analysis.{module}")


def test_the_build_module_names_a_broken_numerics_file_too(project_copy, tmp_path):
    data = project_copy / "vehicle_physics" / "data" / "numerics.toml"
    line = _break_first_value(data)
    env = {**os.environ, "PYTHONPATH": str(project_copy)}
    proc = subprocess.run([sys.executable, "-m", "fmus.build", "--out", str(tmp_path / "fmus")], cwd=str(project_copy),
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith("fmus.build: error: ") and str(data) in proc.stderr and f"line {line}" in proc.stderr


def test_every_toml_reader_says_a_missing_unreadable_or_malformed_file_alike(tmp_path):
    """master.toml_file.read_toml, behind the parameter sets, the scenario files, the driver's facts and
    the regression cases: the caller's error class, the file named, TOML's line and column kept."""
    from master.toml_file import read_toml

    class Refused(ValueError):
        pass
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nspeed = = 3\n')
    with pytest.raises(Refused, match=r"bad.toml: malformed TOML: .*line 2"):
        read_toml(bad, Refused, "scenario file")
    with pytest.raises(Refused, match=r"^scenario file not found: .*none.toml$"):
        read_toml(tmp_path / "none.toml", Refused, "scenario file")
    with pytest.raises(Refused, match=r"^cannot read scenario file .*: Is a directory$"):
        read_toml(tmp_path, Refused, "scenario file")
    binary = tmp_path / "binary.toml"          # a file that is no text (a spreadsheet saved as .toml)
    binary.write_bytes(b'name = "x"\n\xff\xfe\n')
    with pytest.raises(Refused, match=r"binary.toml: not a UTF-8 text file \(byte 11 is b'\\xff'\); a scenario file"):
        read_toml(binary, Refused, "scenario file")
    (tmp_path / "good.toml").write_text('[a]\nb = 1\n')
    assert read_toml(tmp_path / "good.toml", Refused, "x") == {"a": {"b": 1}}
