"""FMU packaging: every FMU passes fmpy's validation, and an FMU carries the project code it runs
(in an isolated interpreter started away from the project, the caravan FMU runs and its physics is
imported from the FMU's own resources, compiled modules included)."""
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

SCRIPT = Path(__file__).parent / "scripts" / "run_fmu_isolated.py"


@pytest.mark.parametrize("name", ["Car", "Caravan", "Towball", "Driver"])
def test_fmpy_validate_is_clean(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


def test_caravan_fmu_runs_from_its_own_resources(fmu_dir, tmp_path):
    proc = subprocess.run([sys.executable, "-I", str(SCRIPT), str(fmu_dir / "Caravan.fmu")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.splitlines()
    assert "in FMU dir: True" in lines and "plain name imported: False" in lines
    # its modules' bytecode comes with it (fmus.build.add_bytecode): nothing to compile per run
    assert "compiled from source: 0" in lines
    load = float(next(l for l in lines if l.startswith("load")).split("[")[1].rstrip("]"))
    assert abs(load - 3700.8) / 3700.8 < 5e-3


def test_fmus_of_two_builds_in_one_process_each_run_their_own_code(fmu_dir, tmp_path):
    """Build the caravan FMU again from a copy of the project whose physics reports the bounce
    1 m off; load both FMUs (and the project's own physics) into this process: each FMU runs
    the code it carries, not whichever `vehicle_physics` was imported first."""
    import shutil
    import vehicle_physics  # noqa: F401  (the plain-named package is in this process already)
    from fmu_harness import FmuHandle
    root = Path(__file__).resolve().parent.parent
    for d in ("vehicle_physics", "fmus", "caravan_fmu"):
        shutil.copytree(root / d, tmp_path / d, ignore=shutil.ignore_patterns("__pycache__"))
    src = tmp_path / "vehicle_physics" / "caravan.py"
    text = src.read_text()
    assert text.count('"bounce": x[Z] - m.s.z_sprung,') == 1
    src.write_text(text.replace('"bounce": x[Z] - m.s.z_sprung,', '"bounce": x[Z] - m.s.z_sprung + 1.0,'))
    subprocess.run([sys.executable, "-m", "fmus.build", "--single", "caravan", "--out", str(tmp_path / "b")],
                   cwd=tmp_path, check=True, capture_output=True, timeout=300)
    handles = [FmuHandle(fmu_dir / "Caravan.fmu", "caravan_a"), FmuHandle(tmp_path / "b" / "Caravan.fmu", "caravan_b")]
    try:
        bounce = []
        for h in handles:
            h.init(initial_speed=20.0)
            assert h.step(0.0, 0.01)
            bounce.append(h.get("bounce")[0])
        assert abs(bounce[0]) < 1e-6 and abs(bounce[1] - 1.0) < 1e-6
    finally:
        for h in handles:
            h.close()
    packed = sorted(n for n in sys.modules if n.startswith("vehicle_physics_") and "." not in n)
    assert len(packed) >= 2


def test_a_second_instance_runs_after_the_first_ones_files_are_gone(fmu_dir):
    """Identical code is shared between instances of one build; the data files are each
    instance's own, so removing the first extraction (as hosts do on free) harms nobody."""
    import shutil
    from fmu_harness import FmuHandle
    speeds = []
    for k in range(2):
        h = FmuHandle(fmu_dir / "Car.fmu", f"car{k}")
        try:
            h.init(initial_speed=20.0)
            assert h.step(0.0, 0.01), h.messages
            speeds.append(h.get("speed")[0])
        finally:
            h.close()
            shutil.rmtree(h.dir)
    assert speeds[0] == speeds[1] and 19.9 < speeds[0] < 20.0


@pytest.mark.parametrize("first, then", [("Towball", "Car"), ("Driver", "Caravan"), ("Car", "Towball")])
def test_any_fmu_loads_after_another_of_its_build_whose_files_are_gone(fmu_dir, first, then):
    """In a fresh process the first FMU's extraction holds the packages all FMUs of the build share;
    a host may delete it on free. Whatever FMU comes first, every module of the packed package is
    loaded with it (a module added later and imported by one unit's script alone fails here): the
    car's checks, which only the car and caravan import, came from a folder that was gone."""
    script = f"""
import shutil, sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from fmu_harness import FmuHandle
h = FmuHandle({str(fmu_dir / (first + ".fmu"))!r}, "first")
h.init()
assert h.step(0.0, 0.01), h.messages
import pathlib
packed = [p for p in pathlib.Path(h.dir, "resources").iterdir() if p.name.startswith("fmus_")]
missing = [m.stem for m in packed[0].glob("*.py")
           if m.stem != "__init__" and f"{{packed[0].name}}.{{m.stem}}" not in sys.modules]
assert not missing, f"packed modules not loaded with the first FMU: {{missing}}"
h.close()
shutil.rmtree(h.dir)
h = FmuHandle({str(fmu_dir / (then + ".fmu"))!r}, "then")
h.init()
assert h.step(0.0, 0.01), h.messages
h.close()
print("ok")
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stderr[-3000:]


def test_every_file_in_the_fmus_and_the_ssp_is_readable_by_everyone(fmu_dir, build_dir):
    # writestr's default mode (0600, no file type) left an FMU that a service extracting it as one
    # user could not read as another; the binaries are also executable
    import stat
    import zipfile
    for archive in [*sorted(fmu_dir.glob("*.fmu")), build_dir / "CarCaravan.ssp"]:
        with zipfile.ZipFile(archive) as z:
            for info in z.infolist():
                if info.is_dir():
                    continue
                mode = info.external_attr >> 16
                assert stat.S_ISREG(mode) and mode & 0o444 == 0o444, (archive.name, info.filename, oct(mode))
                if info.filename.endswith(".so"):
                    assert mode & 0o111 == 0o111, (archive.name, info.filename)


def test_an_ssp_packed_from_files_only_their_owner_may_read_is_readable_by_everyone(fmu_dir, tmp_path):
    # pack_ssp wrote each file with its mode on disk: under a umask of 077 the .ssp's members were 0600
    import shutil
    import stat
    import zipfile
    from master.ssp_sets import SSP_SOURCE_DIR
    from master.ssp_write import pack_ssp
    fmus, sources = tmp_path / "fmus", tmp_path / "ssp"
    shutil.copytree(fmu_dir, fmus)
    shutil.copytree(SSP_SOURCE_DIR, sources)
    for path in [*fmus.rglob("*"), *sources.rglob("*")]:
        if path.is_file():
            path.chmod(0o600)
    out = pack_ssp("CarCaravan", fmus, tmp_path / "private.ssp", sources)
    with zipfile.ZipFile(out) as z:
        modes = {i.filename: i.external_attr >> 16 for i in z.infolist() if not i.is_dir()}
        stored = {i.filename for i in z.infolist() if i.compress_type == zipfile.ZIP_STORED}
    assert all(stat.S_ISREG(m) and m & 0o444 == 0o444 for m in modes.values()), modes
    assert {n for n in modes if n.endswith(".fmu")} == stored          # an FMU is a zip already: stored
