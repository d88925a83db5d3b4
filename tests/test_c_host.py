"""The FMUs in a plain C host: no Python in the process, no environment set up for it.

tests/c_host/fmi2_cs_host.c is a minimal FMI 2.0 co-simulation importer
(dlopen, instantiate, setup, initialise, 1 s of 10 ms steps, getReal after
every step, terminate, free, dlclose). It runs in a subprocess whose
environment holds only PATH, so neither a venv nor PYTHONPATH/PYTHONHOME can
help the FMU: what it needs it must find itself (fmus/host_shim).
"""
from __future__ import annotations

import math
import os
import platform
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

HOST_SOURCE = Path(__file__).parent / "c_host" / "fmi2_cs_host.c"
CC = shutil.which("cc") or shutil.which("gcc")

pytestmark = pytest.mark.skipif(platform.system() != "Linux" or CC is None,
                                reason="the C-host binary is built on Linux with a C compiler")


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    exe = tmp_path_factory.mktemp("c_host") / "fmi2_cs_host"
    subprocess.run([CC, "-O2", "-Wall", "-o", str(exe), str(HOST_SOURCE), "-ldl", "-lm"], check=True)
    return exe


def _extract(fmu: Path, dest: Path):
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    root = ET.parse(dest / "modelDescription.xml").getroot()
    model = root.find("CoSimulation").get("modelIdentifier")
    outputs = {v.get("name"): int(v.get("valueReference")) for v in root.iter("ScalarVariable")
               if v.get("causality") == "output"}
    return root.get("guid"), model, outputs


def _run(c_host, directory: Path, guid: str, model: str, vrs, stop=1.0, step=0.01, env_path="/usr/bin:/bin",
         uri_prefix=None, encode=False, instances=1, state_saves=0, unknown_state=False, logger=True):
    env = {"PATH": env_path, **({"FMU_URI_PREFIX": uri_prefix} if uri_prefix is not None else {}),
           **({"FMU_URI_ENCODE": "1"} if encode else {}), **({"FMU_INSTANCES": "2"} if instances == 2 else {}),
           **({"FMU_STATE_SAVES": str(state_saves)} if state_saves else {}),
           **({"FMU_STATE_UNKNOWN": "1"} if unknown_state else {}), **({} if logger else {"FMU_NO_LOGGER": "1"})}
    return subprocess.run([str(c_host), str(directory), model, guid, str(stop), str(step), *map(str, vrs)],
                          env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("file_name", ["Car.fmu", "Caravan.fmu", "Towball.fmu", "Driver.fmu"])
def test_each_fmu_runs_a_second_in_a_c_host(c_host, fmu_dir, tmp_path, file_name):
    guid, model, outputs = _extract(fmu_dir / file_name, tmp_path / "fmu")
    proc = _run(c_host, tmp_path / "fmu", guid, model, outputs.values())
    assert proc.returncode == 0, proc.stderr[-3000:]          # every call fmi2OK, clean unload and exit
    values = {int(k): float(v) for k, v in (item.split("=") for item in
                                            (line.split()[1] for line in proc.stdout.splitlines()))}
    assert set(values) == set(outputs.values())
    assert all(math.isfinite(v) for v in values.values())
    if file_name == "Car.fmu":   # no drive torque connected: it coasts down from 25 m/s, straight
        assert 24.0 < values[outputs["speed"]] < 25.0 and abs(values[outputs["yaw"]]) < 1e-9
    if file_name == "Caravan.fmu":   # its input defaults carry the nose load: it stays on its wheels
        assert values[outputs["bounce"]] == pytest.approx(0.0, abs=5e-3)


def test_two_instances_of_one_fmu_in_one_c_process_keep_their_own_settings_and_state(c_host, fmu_dir, tmp_path):
    """One Python in the process serves both: the first (steered, heavier) and the second (its
    defaults) step in turn and each ends exactly where it ends alone."""
    guid, model, outputs = _extract(fmu_dir / "Car.fmu", tmp_path / "fmu")
    root = ET.parse(tmp_path / "fmu" / "modelDescription.xml").getroot()
    vr = {v.get("name"): int(v.get("valueReference")) for v in root.iter("ScalarVariable")}
    read = [outputs["yaw_rate"], outputs["speed"]]
    settings = [f"{vr['steering_wheel_angle']}=0.2", f"{vr['sprung_mass']}=1500"]

    def values(proc):
        assert proc.returncode == 0, proc.stderr[-3000:]
        return dict(line.split()[1].split("=") for line in proc.stdout.splitlines())
    both = values(_run(c_host, tmp_path / "fmu", guid, model, [*read, *settings], instances=2))
    alone_set = values(_run(c_host, tmp_path / "fmu", guid, model, [*read, *settings]))
    alone_default = values(_run(c_host, tmp_path / "fmu", guid, model, read))
    assert float(alone_set[str(read[0])]) > 0.01 and abs(float(alone_default[str(read[0])])) < 1e-9
    assert {k: v for k, v in both.items() if ":" not in k} == alone_set            # to the last digit
    assert {k.split(":")[1]: v for k, v in both.items() if ":" in k} == alone_default


@pytest.mark.parametrize("unknown_state", [False, True])
def test_a_state_updated_in_place_holds_the_latest_save_and_the_old_one_is_released(c_host, fmu_dir, tmp_path,
                                                                                     unknown_state):
    """FMI 2.0 lets a host pass a state it got before to fmi2GetFMUstate. pythonfmu's binary then
    made a new state and dropped the old one unreleased: 50 000 such saves grew the host by about
    29 MB. Through the shim the old one is released (the growth stays within a few MB), and the
    state restored is the one of the last save, a step after the first. A first pointer that is no
    state of the FMU's (a host's uninitialised variable) is left alone, not released: no crash."""
    guid, model, outputs = _extract(fmu_dir / "Car.fmu", tmp_path / "fmu")
    root = ET.parse(tmp_path / "fmu" / "modelDescription.xml").getroot()
    steer = next(int(v.get("valueReference")) for v in root.iter("ScalarVariable")
                 if v.get("name") == "steering_wheel_angle")
    read = [outputs["yaw_rate"], outputs["speed"]]
    proc = _run(c_host, tmp_path / "fmu", guid, model, [*read, f"{steer}=0.2"], stop=0.5, state_saves=50000,
                unknown_state=unknown_state)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.splitlines()
    first = [line.split()[1] for line in lines if not line.startswith("#")]
    saved = [line.split()[2] for line in lines if line.startswith("# saved")]
    restored = [line.split()[2] for line in lines if line.startswith("# restored")]
    before, after = (int(v) for v in next(line for line in lines if line.startswith("# rss")).split()[2:])
    assert restored == saved and saved != first            # the latest save, not the first one
    assert after - before < 5000, f"{after - before} kB for 50 000 saves in place"


def test_a_c_host_without_the_python_named_in_the_fmu_gets_a_message_not_a_crash(c_host, fmu_dir, tmp_path):
    guid, model, outputs = _extract(fmu_dir / "Towball.fmu", tmp_path / "fmu")
    host_file = tmp_path / "fmu" / "resources" / "python_host.txt"
    host_file.write_text("home=/nonexistent\nlibrary=/nonexistent/libpython3.11.so.1.0\n"
                         "library=libpython-not-there.so\n")
    proc = _run(c_host, tmp_path / "fmu", guid, model, list(outputs.values())[:1])
    assert proc.returncode == 5                              # fmi2Instantiate returned NULL
    assert "needs Python" in proc.stderr and "libpython-not-there.so" in proc.stderr


def test_on_another_machine_the_fmu_takes_the_home_of_the_python_it_finds(c_host, fmu_dir, tmp_path):
    # python_host.txt names the building machine's paths; where its home is not there but a libpython
    # is, Python given that home would end the host's process ("No module named 'encodings'") from
    # Py_InitializeEx: the library's own installation is the home instead (fmus/host_shim)
    guid, model, outputs = _extract(fmu_dir / "Towball.fmu", tmp_path / "fmu")
    host_file = tmp_path / "fmu" / "resources" / "python_host.txt"
    lines = host_file.read_text().splitlines()
    host_file.write_text("\n".join("home=/nonexistent/python" if x.startswith("home=") else x for x in lines) + "\n")
    proc = _run(c_host, tmp_path / "fmu", guid, model, list(outputs.values())[:1])
    assert proc.returncode == 0, proc.stderr[-3000:]
    # a library with no standard library anywhere near it: a message and NULL, not the process' end
    import sysconfig
    libdir = Path(sysconfig.get_config_var("LIBDIR"))
    library = libdir / sysconfig.get_config_var("INSTSONAME")
    if not library.is_file():
        pytest.skip(f"this Python has no shared library to copy ({library})")
    alone = tmp_path / "elsewhere" / "lib"
    alone.mkdir(parents=True)
    shutil.copy(library, alone / library.name)
    host_file.write_text(f"home=/nonexistent/python\nlibrary={alone / library.name}\n")
    proc = _run(c_host, tmp_path / "fmu", guid, model, list(outputs.values())[:1])
    assert proc.returncode == 5, proc.stderr[-3000:]                 # fmi2Instantiate returned NULL
    assert "has no standard library in /nonexistent/python" in proc.stderr
    assert str(tmp_path / "elsewhere") in proc.stderr                 # where it looked beside the library


def test_a_host_with_another_fmus_guid_gets_a_message_not_this_fmu(c_host, fmu_dir, tmp_path):
    guid, model, outputs = _extract(fmu_dir / "Towball.fmu", tmp_path / "fmu")
    other = "{00000000-0000-0000-0000-000000000000}"
    proc = _run(c_host, tmp_path / "fmu", other, model, list(outputs.values())[:1])
    assert proc.returncode == 5, proc.stderr[-3000:]                 # fmi2Instantiate returned NULL
    assert f"GUID {other} is not this FMU's ({guid} in its modelDescription.xml)" in proc.stderr


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind")
def test_the_exit_of_a_c_host_touches_no_freed_memory(c_host, fmu_dir, tmp_path):
    # pythonfmu's binary releases its interpreter state from a library destructor that runs after
    # its static destructors have freed it; in a C host that aborted the process now and then after
    # all work was done ("free(): corrupted unsorted chunks", exit code 134). The shim releases it
    # first (fmus/host_shim); valgrind sees the use after free every time it happens.
    guid, model, outputs = _extract(fmu_dir / "Towball.fmu", tmp_path / "fmu")
    proc = subprocess.run(["valgrind", "--error-exitcode=0", str(c_host), str(tmp_path / "fmu"), model, guid,
                           "0.02", "0.01", *map(str, list(outputs.values())[:2])],
                          env={"PATH": "/usr/bin:/bin"}, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ERROR SUMMARY" in proc.stderr                      # valgrind ran it
    assert "finalizePythonInterpreter" not in proc.stderr, proc.stderr[-3000:]


def test_a_refused_parameter_is_an_error_with_its_message_in_a_host_that_logs_nothing(c_host, fmu_dir, tmp_path):
    # the host instantiates with loggingOn = fmi2False; pythonfmu alone would stay silent and return
    # fmi2OK from fmi2ExitInitializationMode, the first step then a bare fmi2Discard (fmus/host_shim)
    guid, model, outputs = _extract(fmu_dir / "Caravan.fmu", tmp_path / "fmu")
    root = ET.parse(tmp_path / "fmu" / "modelDescription.xml").getroot()
    vr = next(int(v.get("valueReference")) for v in root.iter("ScalarVariable") if v.get("name") == "yaw_inertia")
    proc = _run(c_host, tmp_path / "fmu", guid, model, [list(outputs.values())[0], f"{vr}=-5"])
    assert proc.returncode == 4, proc.stderr[-3000:]              # a call did not return fmi2OK ...
    assert "exit_init(cs[j]) returned 3" in proc.stderr                # ... fmi2ExitInitializationMode: fmi2Error
    assert "parameter 'yaw_inertia' must be > 0 kg m2, got -5.0" in proc.stderr   # with the FMU's reason
    assert " 3 logStatusError]" in proc.stderr                     # logged at error level


def test_a_step_of_a_million_seconds_is_refused_at_once_not_computed_for_hours(c_host, fmu_dir, tmp_path):
    # legal FMI, and one call the host cannot interrupt: fmi2Discard, with the longest step it takes
    guid, model, outputs = _extract(fmu_dir / "Car.fmu", tmp_path / "fmu")
    proc = _run(c_host, tmp_path / "fmu", guid, model, [outputs["speed"]], stop=1e6, step=1e6)
    assert proc.returncode == 4, proc.stderr[-3000:]
    assert "do_step(cs[j], k * h, h, 1) returned 2" in proc.stderr                 # fmi2Discard
    assert "a communication step of 1e+06 s needs 50000000 internal sub-steps" in proc.stderr
    assert "step at most 2000 s at a time" in proc.stderr


def test_a_host_without_a_logger_gets_the_status_codes_and_no_crash(c_host, fmu_dir, tmp_path):
    """With no logger callback the messages have nowhere to go; the refusals still reach the host
    as their status codes, and a good run is unaffected."""
    guid, model, outputs = _extract(fmu_dir / "Caravan.fmu", tmp_path / "fmu")
    root = ET.parse(tmp_path / "fmu" / "modelDescription.xml").getroot()
    vr = next(int(v.get("valueReference")) for v in root.iter("ScalarVariable") if v.get("name") == "yaw_inertia")
    first = list(outputs.values())[0]
    refused = _run(c_host, tmp_path / "fmu", guid, model, [first, f"{vr}=-5"], logger=False)
    assert refused.returncode == 4 and "exit_init(cs[j]) returned 3" in refused.stderr, refused.stderr[-2000:]
    too_long = _run(c_host, tmp_path / "fmu", guid, model, [first], stop=1e6, step=1e6, logger=False)
    assert too_long.returncode == 4 and "do_step(cs[j], k * h, h, 1) returned 2" in too_long.stderr
    assert "logStatus" not in refused.stderr + too_long.stderr           # nothing was logged: no logger
    good = _run(c_host, tmp_path / "fmu", guid, model, [first], logger=False)
    assert good.returncode == 0, good.stderr[-2000:]


def test_resources_without_the_fmus_python_code_are_a_message_not_a_crash(c_host, fmu_dir, tmp_path):
    # pythonfmu calls into a module it could not import (a resource location that is not the FMU's own,
    # a damaged extraction): the binary checks for the code first (fmus/host_shim)
    guid, model, outputs = _extract(fmu_dir / "Towball.fmu", tmp_path / "fmu")
    module = (tmp_path / "fmu" / "resources" / "slavemodule.txt").read_text().strip()
    (tmp_path / "fmu" / "resources" / f"{module}.py").unlink()
    proc = _run(c_host, tmp_path / "fmu", guid, model, list(outputs.values())[:1])
    assert proc.returncode == 5, proc.stderr[-3000:]                 # fmi2Instantiate returned NULL
    assert f"this FMU's Python code {tmp_path / 'fmu' / 'resources' / module}.py is missing" in proc.stderr


def test_a_message_with_printf_conversions_in_it_reaches_a_printf_logger_as_text(c_host, fmu_dir, tmp_path):
    # the host's logger formats each message (FMI 2.0: it is a format); a '%n' in a path it names would
    # write to the host's memory, a '%s' read past its arguments: each '%' goes doubled (fmus/host_shim)
    folder = tmp_path / "fmu%s%n%x"
    guid, model, outputs = _extract(fmu_dir / "Towball.fmu", folder)
    module = (folder / "resources" / "slavemodule.txt").read_text().strip()
    (folder / "resources" / f"{module}.py").unlink()
    proc = _run(c_host, folder, guid, model, list(outputs.values())[:1])
    assert proc.returncode == 5, proc.stderr[-3000:]                 # fmi2Instantiate returned NULL, no crash
    assert f"{folder / 'resources' / module}.py is missing" in proc.stderr


def test_a_resource_uri_with_a_percent_that_is_no_escape_is_read_as_it_is(c_host, fmu_dir, tmp_path):
    """The host here writes the folder into the URI as it is: '%zz' is no percent-escape and stands
    for itself (it was decoded to a NUL, which cut the path short and lost the FMU's resources)."""
    guid, model, outputs = _extract(fmu_dir / "Towball.fmu", tmp_path / "fmu%zz")
    proc = _run(c_host, tmp_path / "fmu%zz", guid, model, outputs.values(), stop=0.05)
    assert proc.returncode == 0, proc.stderr[-3000:]


@pytest.mark.parametrize("prefix", ["file:", "file://localhost"])
def test_every_file_uri_form_of_fmi_2_reaches_the_fmus_resources(c_host, fmu_dir, tmp_path, prefix):
    """FMI 2.0 allows the resource location as file:/abs and file://localhost/abs as well as
    file:///abs; pythonfmu strips only 'file://', and the first two ended the host's process with a
    segmentation fault (a null Python callable inside pythonfmu's fmi2Instantiate)."""
    guid, model, outputs = _extract(fmu_dir / "Towball.fmu", tmp_path / "fmu")
    proc = _run(c_host, tmp_path / "fmu", guid, model, outputs.values(), stop=0.05, uri_prefix=prefix)
    assert proc.returncode == 0, proc.stderr[-3000:]


def test_a_folder_with_a_literal_percent_20_is_a_message_not_another_folder(c_host, fmu_dir, tmp_path):
    """pythonfmu reads %20 as a space: a folder whose name holds it (written %2520 in the URI) would make
    its Python code look in another folder; it is refused with a message. A folder with a space, written
    %20, is read as it is."""
    guid, model, outputs = _extract(fmu_dir / "Towball.fmu", tmp_path / "a b")
    proc = _run(c_host, tmp_path / "a b", guid, model, outputs.values(), stop=0.05, encode=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    guid, model, outputs = _extract(fmu_dir / "Towball.fmu", tmp_path / "a%20b")
    proc = _run(c_host, tmp_path / "a%20b", guid, model, list(outputs.values())[:1], stop=0.05, encode=True)
    assert proc.returncode == 5, proc.stderr[-3000:]                 # fmi2Instantiate returned NULL
    assert "has \"%20\" in its name" in proc.stderr


FMU_CHECKER = shutil.which(os.environ.get("FMU_CHECKER", "fmuCheck.linux64"))


@pytest.mark.skipif(FMU_CHECKER is None, reason="no FMU Compliance Checker (set FMU_CHECKER to its fmuCheck)")
@pytest.mark.parametrize("name", ["Car", "Caravan", "Towball", "Driver"])
def test_the_fmu_compliance_checker_finds_nothing_to_report(build_dir, tmp_path, name):
    """modelica-tools' FMU Compliance Checker (not in a registry: built from its sources where it
    runs) checks each FMU's XML and runs it as co-simulation, in an environment holding only PATH:
    no warning and no error, from the checker or from the FMU."""
    proc = subprocess.run([FMU_CHECKER, "-l", "3", "-s", "1", "-h", "0.005", "-o", str(tmp_path / "out.csv"),
                           "-e", str(tmp_path / "log.txt"), "-t", str(tmp_path), str(build_dir / "fmus" / f"{name}.fmu")],
                          env={"PATH": "/usr/bin:/bin"}, capture_output=True, text=True, timeout=300)
    log = (tmp_path / "log.txt").read_text()
    assert proc.returncode == 0, log
    assert "FMU reported:\n\t0 warning(s) and error(s)" in log, log
    assert "\t0 Warning(s)\n\t0 Error(s)" in log, log
    rows = (tmp_path / "out.csv").read_text().splitlines()
    assert len(rows) > 100 and all(math.isfinite(float(x)) for x in rows[-1].split(","))
