"""The .ssp in other masters: libcosim (Open Simulation Platform), Ecos and fmpy's own SSP
simulator load it unchanged.

libcosim's fixed-step master does not pass the tow-ball link's feedthrough on
within a communication point, so the link forces reach the vehicles one step
later than in our master: at 5 ms the stiff link then goes unstable there
(a growing ~10 Hz oscillation after 5 s of the impulse run); at 1 ms the two
masters agree. Ecos selects the parameter set by name. Skipped where
libcosimpy / ecospy (test extras on Linux / CPython 3.11; ecospy needs
Debian's libtbb12, which scripts/setup-venv installs when it can) are missing.
"""
import math
import os
import shutil
import zipfile

import numpy as np
import pytest

try:
    import libcosimpy.CosimExecution as libcosim
    from libcosimpy.CosimObserver import CosimObserver
except ImportError:
    libcosim = None
needs_libcosim = pytest.mark.skipif(libcosim is None, reason="libcosimpy not installed")

from master.algorithms import AlgorithmSettings, run_cosimulation  # noqa: E402
from master.scenarios import Scenario, scenario_parameters  # noqa: E402
from master.ssp_system import load_ssp  # noqa: E402

STEP = 1e-3
SAMPLE = 0.05


def _libcosim_run(ssp_dir, stop, settings):
    ex = libcosim.CosimExecution.from_ssp_file(ssp_path=str(ssp_dir), step_size=int(round(STEP * 1e9)))
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    refs = {(slave, v.name.decode()): v.reference for slave in idx for v in ex.slave_variables(idx[slave])}
    for key, value in settings.items():
        slave, name = key.split(".", 1)
        if isinstance(value, str):
            ex.string_initial_value(idx[slave], refs[(slave, name)], value)
        else:
            ex.real_initial_value(idx[slave], refs[(slave, name)], float(value))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)

    def value(key):
        slave, name = key.split(".", 1)
        return obs.last_real_values(idx[slave], [refs[(slave, name)]])[0]

    times, values = [], []
    n = int(round(stop / SAMPLE))
    for i in range(1, n + 1):
        ex.simulate_until(int(round(i * SAMPLE * 1e9)))
        times.append(i * SAMPLE)
        values.append(value("towball.articulation_angle"))
    last = {k: value(k) for k in ("caravan.sprung_mass", "caravan.tyre_load_1", "car.speed")}
    return np.array(times), np.array(values), last


@pytest.fixture(scope="module")
def ssp_dir(build_dir, tmp_path_factory):
    d = tmp_path_factory.mktemp("ssp_CarCaravan")
    with zipfile.ZipFile(build_dir / "CarCaravan.ssp") as zf:
        zf.extractall(d)
    return d


def test_fmpys_own_ssp_simulator_runs_the_ssp_unchanged(build_dir):
    """fmpy's reference SSP master (fmpy.ssp.simulation: it reads the .ssd itself, starts every
    connection at 0 and steps the FMUs in the .ssd's order) runs CarCaravan.ssp as it is: straight
    running at 25 m/s stays straight, and once the link's first zero-input step has passed, the
    ball carries the caravan's static nose load."""
    from fmpy.ssp.simulation import simulate_ssp
    r = simulate_ssp(str(build_dir / "CarCaravan.ssp"), stop_time=3.0, step_size=STEP)
    assert r["time"][-1] == pytest.approx(3.0, abs=1.5 * STEP)
    assert np.max(np.abs(r["towball.articulation_angle"])) < 1e-9
    assert r["caravan.hitch_fz"][-1] == pytest.approx(-r["caravan.static_nose_load"][-1], abs=1.0)
    assert r["caravan.static_nose_load"][-1] == pytest.approx(545.6, abs=0.1)
    for unit in ("car", "caravan"):
        assert np.all(np.abs(r[f"{unit}.speed"] - 25.0) < 0.1)


@needs_libcosim
def test_libcosim_runs_the_baseline_ssp_in_steady_state(ssp_dir):
    t, art, last = _libcosim_run(ssp_dir, 2.0, {})
    assert last["caravan.sprung_mass"] == pytest.approx(762.1)      # the baseline set (the only binding)
    assert last["caravan.tyre_load_1"] == pytest.approx(3700.8, rel=5e-3)
    assert last["car.speed"] == pytest.approx(25.0, rel=1e-6)
    assert np.max(np.abs(art)) < 1e-9


@needs_libcosim
def test_libcosim_impulse_agrees_with_our_master(build_dir, ssp_dir):
    s = Scenario(name="impulse", speed=25.0, stop_time=6.0)
    settings = {k: v for k, v in scenario_parameters(s).items()}
    t, art, _ = _libcosim_run(ssp_dir, 6.0, settings)
    loaded = load_ssp(build_dir / "CarCaravan.ssp", "baseline", settings)
    try:
        r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=STEP), 0.0, 6.0, STEP,
                             ["towball.articulation_angle"])
    finally:
        loaded.system.close()
    ours = np.interp(t, r.time, r["towball.articulation_angle"])
    peak = np.max(np.abs(ours))
    assert peak > math.radians(1.0)
    # Both fixed-step masters at 1 ms; they differ in how the feedthrough link is sequenced.
    assert np.max(np.abs(art - ours)) < 0.02 * peak


# ----------------------------------------------------------------------------- Ecos
def _ecos():
    try:
        from ecospy import EcosSimulation
        return EcosSimulation
    except (ImportError, OSError) as exc:   # ecospy needs Debian's libtbb12
        pytest.skip(f"ecospy not usable here: {exc}")


@pytest.mark.parametrize("parameter_set,yaw_inertia,cog_height", [(None, 1078.8, 1.27), ("baseline", 1078.8, 1.27),
                                                                   ("condition3", 961.0, 1.11)])
def test_ecos_runs_the_ssp_and_its_variants(ssp_dir, tmp_path, parameter_set, yaw_inertia, cog_height):
    """Ecos reads SystemStructure.ssd only, and applies a binding only when asked for it by name: the
    baseline as it is (with or without the name), another set by making its variant the default."""
    EcosSimulation = _ecos()
    if parameter_set not in (None, "baseline"):
        variant = tmp_path / "variant"
        shutil.copytree(ssp_dir / "resources", variant / "resources")
        shutil.copy(ssp_dir / f"{parameter_set}.ssd", variant / "SystemStructure.ssd")
        ssp_dir = variant
    sim = EcosSimulation(step_size=1e-3, ssp_path=str(ssp_dir))
    try:
        if parameter_set is None:
            sim.init()
        else:
            sim.init(parameter_set=parameter_set)
        sim.step_until(1.0)
        assert sim.get_real("caravan::yaw_inertia") == pytest.approx(yaw_inertia)
        assert sim.get_real("caravan::cog_height") == pytest.approx(cog_height)
        assert sim.get_real("caravan::tyre_load_1") == pytest.approx(3700.8, rel=5e-3)
        assert sim.get_real("car::speed") == pytest.approx(25.0, rel=1e-6)
        assert abs(sim.get_real("towball::articulation_angle")) < 1e-9
    finally:
        sim.terminate()
        sim.free()


@needs_libcosim
def test_a_runs_run_ssp_repeats_it_in_libcosim_with_no_caravan_cosim(tmp_path):
    """`caravan-cosim run` writes run.ssp: the run's system with every value it applied bound
    (the impulse's driver settings too). libcosim, given only that file, reproduces the run's
    articulation angle within 1 % of its peak."""
    import csv
    from caravan_cosim.cli import main
    out = tmp_path / "run"
    assert main(["run", "--speed", "25", "--stop-time", "6", "--quiet", "--out", str(out)]) == 0
    with zipfile.ZipFile(out / "run.ssp") as zf:
        zf.extractall(tmp_path / "run_ssp")
        assert sorted(n for n in zf.namelist() if n.endswith(".ssd")) == ["SystemStructure.ssd"]
    t, art, _ = _libcosim_run(tmp_path / "run_ssp", 6.0, {})
    rows = list(csv.reader((out / "results.csv").open()))
    col = rows[0].index("towball.articulation_angle")
    ours = np.interp(t, [float(r[0]) for r in rows[1:]], [float(r[col]) for r in rows[1:]])
    peak = np.max(np.abs(ours))
    assert peak > math.radians(2.0)
    assert np.max(np.abs(art - ours)) < 0.01 * peak


OMSIMULATOR = shutil.which(os.environ.get("OMSIMULATOR", "OMSimulator"))
needs_omsimulator = pytest.mark.skipif(OMSIMULATOR is None, reason="no OMSimulator (set OMSIMULATOR to its executable)")


@needs_omsimulator
@pytest.mark.parametrize("archive,load_n", [("CarCaravan.ssp", 545.6), ("CarAlone.ssp", None)])
def test_omsimulator_runs_the_ssp_from_its_command_line(build_dir, tmp_path, archive, load_n):
    """OMSimulator (its own fixed-step master, named in the .ssd's first annotation, the only one it
    reads) runs the .ssp as a C host, with nothing of the project in its environment: straight
    running at 25 m/s stays straight and the ball carries the static nose load. It imports no String
    connector or value (the FMUs keep their defaults, the baseline's): those, and only those, are the
    errors it logs."""
    import csv
    import subprocess
    proc = subprocess.run([OMSIMULATOR, "--stopTime=1", "--resultFile=out.csv", str(build_dir / archive)],
                          cwd=tmp_path, env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
                          capture_output=True, text=True, timeout=300)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log
    errors = [line for line in log.splitlines() if line.startswith("error:")]
    assert errors and all('with type "String"' in e or "Unknown ParameterBinding-type" in e for e in errors), errors
    with open(tmp_path / "out.csv") as f:
        rows = list(csv.reader(f))
    column = {".".join(name.split(".")[-2:]): i for i, name in enumerate(rows[0])}     # (model.system.unit.name)
    data = np.array([[float(x) for x in row] for row in rows[1:]])
    assert data[-1, 0] == pytest.approx(1.0)
    assert np.all(np.abs(data[:, column["car.speed"]] - 25.0) < 1e-6)
    assert np.max(np.abs(data[:, column["car.yaw_rate"]])) < 1e-9
    if load_n is not None:
        assert np.max(np.abs(data[:, column["towball.articulation_angle"]])) < 1e-9
        assert np.all(np.abs(data[:, column["towball.car_fz"]] - load_n) < 0.1)


OMSIMULATOR_PYTHON = os.environ.get("OMSIMULATOR_PYTHON")     # OMSimulator's lib folder: its package and library


@pytest.mark.skipif(not OMSIMULATOR_PYTHON, reason="no OMSimulator Python API (set OMSIMULATOR_PYTHON to its lib folder)")
def test_omsimulators_own_master_runs_the_impulse_as_ours(build_dir, tmp_path):
    """OMSimulator's Python API (its SSP reader, which takes String values, and its fixed-step master)
    on CarCaravan.ssp with the thesis' impulse set: the articulation follows ours at the same step.
    (Its reader refused the .ssp while every variant was named alike.)"""
    import csv
    import subprocess
    import sys
    from pathlib import Path
    stop = 6.0
    settings = {"driver.steering_mode": "impulse"}
    script = Path(__file__).parent / "scripts" / "run_in_omsimulator.py"
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "PYTHONPATH": OMSIMULATOR_PYTHON,
           "LD_LIBRARY_PATH": OMSIMULATOR_PYTHON}
    proc = subprocess.run([sys.executable, str(script), str(build_dir / "CarCaravan.ssp"), str(stop), str(STEP),
                           "res.csv", *(f"{k}={v}" for k, v in settings.items())],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    with open(tmp_path / "res.csv") as f:
        rows = csv.reader(f)
        header = next(rows)
        column = next(i for i, n in enumerate(header) if n.endswith("towball.articulation_angle"))
        theirs = np.array([[float(r[0]), float(r[column])] for r in rows])
    loaded = load_ssp(build_dir / "CarCaravan.ssp", "baseline", settings)
    try:
        r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=STEP), 0.0, stop, 0.01,
                             ["towball.articulation_angle"])
    finally:
        loaded.system.close()
    ours = r["towball.articulation_angle"]
    at_ours = np.interp(r.time, theirs[:, 0], theirs[:, 1])
    peak = np.max(np.abs(ours))
    assert theirs[-1, 0] == pytest.approx(stop) and peak > math.radians(1.0)
    assert np.max(np.abs(at_ours - ours)) < 1e-6 * peak
