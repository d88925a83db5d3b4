"""`caravan-cosim export-crosscheck`: each FMU in the layout of the FMI cross-check repository.

Under `DIR/fmus/2.0/cs/linux64/caravan-cosim/<version>/<Model>/` for every
FMU `<Model>`: `<Model>.fmu`, `<Model>_in.csv` (the inputs over time,
where the FMU needs any), `<Model>_ref.csv` (the reference outputs),
`<Model>_ref.opt` (StartTime, StopTime, StepSize, RelTol) and `ReadMe.md`
(the case, the outputs, how the reference was made); `LICENSE.txt` beside
the models. fmpy's `validate_vendor_repo` checks the tree. The FMU runs alone
with its default parameters; the reference comes from this project's own FMI
stepping (master/units.py: inputs set at each communication point, linearly
interpolated from the input table, then fmi2DoStep), so another importer
that follows the cross-check rules (FMPy's `simulate_fmu`, the FMU Checker)
should land inside the cross-check band around it.
"""
from __future__ import annotations

import math
import shutil
import sys
from pathlib import Path

import numpy as np

from fmus import experiment
from fmus.layout import FMU_FILE_NAMES

from .scenarios import IMPULSE_AMPLITUDE_DEG, IMPULSE_START, IMPULSE_WIDTH, TOWING_SPEED

# the FMUs' default experiment: the cross-check's .opt file must state the same
START, STOP, STEP = experiment.START_TIME, experiment.STOP_TIME, experiment.STEP_SIZE
REL_TOL = 1e-4


def _pulse(t: np.ndarray, start: float, width: float, height: float) -> np.ndarray:
    """A half-sine of the given width and height starting at `start`."""
    inside = (t >= start) & (t <= start + width)
    return np.where(inside, height * np.sin(math.pi * np.clip(t - start, 0.0, width) / width), 0.0)


def _inputs(t: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    """Per FMU (instance name), the input signals of its cross-check case (none: defaults only)."""
    ball_x = TOWING_SPEED * t
    side = _pulse(t, 1.0, 0.5, 0.002)          # the coupling head pushed 2 mm sideways and back
    side_rate = np.gradient(side, t)
    return {
        # the thesis' impulse (the car coasts: no drive torque)
        "car": {"steering_wheel_angle": _pulse(t, IMPULSE_START, IMPULSE_WIDTH, math.radians(IMPULSE_AMPLITUDE_DEG))},
        # a lateral push at the coupling; the nose load stays the input's start value
        "caravan": {"hitch_fy": _pulse(t, 1.0, 0.5, 500.0)},
        "towball": {"car_hitch_x": ball_x, "car_hitch_vx": np.full_like(t, TOWING_SPEED),
                        "car_hitch_z": np.full_like(t, -0.45), "caravan_hitch_x": ball_x,
                        "caravan_hitch_y": side, "caravan_hitch_z": np.full_like(t, -0.45),
                        "caravan_hitch_vx": np.full_like(t, TOWING_SPEED), "caravan_hitch_vy": side_rate,
                        "static_nose_load": np.full_like(t, 545.6)},
        # the speed falls from 25 to 24 m/s, then rises to 27: the speed controller's torque follows
        # (its default steering is none)
        "driver": {"speed": TOWING_SPEED - np.clip(t - 1.0, 0.0, 1.0) + 3.0 * np.clip(t - 4.0, 0.0, 1.0),
                       "x": TOWING_SPEED * t},
    }


# what each case does, for its ReadMe (the values are those of _inputs, in <Model>_in.csv)
CASES = {
    "car": "the thesis' steering impulse (a half-sine of steering-wheel angle) from steady running, "
           "the car coasting with no drive torque and no caravan",
    "caravan": "a lateral push at the coupling (a half-sine of force), the caravan rolling at its "
               "default speed with its static nose load",
    "towball": "the coupling head moved sideways and back (a half-sine) while both hitch points travel "
               "on at the same speed",
    "driver": "the speed falls, then rises above its start: the speed controller's torque follows "
              "(its default steering is none)",
}
TOOL = "caravan-cosim"
PLATFORM = "linux64"

OUTPUTS = {
    "car": ["yaw_rate", "lateral_acceleration", "roll", "speed", "hitch_y"],
    "caravan": ["yaw_rate", "roll", "y", "tyre_load_1", "lateral_acceleration"],
    "towball": ["car_fy", "caravan_fy", "deflection_y"],
    "driver": ["drive_torque"],    # its brake output is zero, as in the thesis (DRIV1)
}


def _write_csv(path: Path, t: np.ndarray, columns: dict[str, np.ndarray]) -> None:
    names = list(columns)
    with path.open("w") as fh:
        fh.write(",".join(f'"{n}"' for n in ("time", *names)) + "\n")   # every name quoted (the rules)
        for i, ti in enumerate(t):
            fh.write(",".join([repr(float(ti)), *(repr(float(columns[n][i])) for n in names)]) + "\n")


def reference(fmu: Path, inputs: dict[str, np.ndarray], t_in: np.ndarray, outputs: list[str]) -> dict:
    """Step the FMU alone from START to STOP: inputs interpolated at each communication point."""
    from .units import FmuUnit
    n = int(round((STOP - START) / STEP))
    times = START + STEP * np.arange(n + 1)
    out = {name: np.empty(n + 1) for name in outputs}
    unit = FmuUnit(fmu, fmu.stem.lower())
    try:
        def set_inputs(t):
            for name, values in inputs.items():
                unit.set(name, float(np.interp(t, t_in, values)))
        set_inputs(START)
        unit.setup_experiment(START, STOP)
        unit.enter_initialization_mode()
        unit.exit_initialization_mode()
        for name in outputs:
            out[name][0] = unit.get(name)
        for k in range(n):
            set_inputs(times[k])
            status = unit.do_step(times[k], STEP)
            if status.name != "OK":
                raise RuntimeError(f"{fmu.name}: fmi2DoStep at t={times[k]:.4g} s returned {status.name}")
            for name in outputs:
                out[name][k + 1] = unit.get(name)
    finally:
        unit.close()
    return {"time": times, **out}


def tool_version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(TOOL)
    except PackageNotFoundError:
        return "unreleased"


def models_dir(out_dir: Path, version: str | None = None) -> Path:
    """Where the cross-check repository keeps this tool's co-simulation FMUs (`version`: this
    tool's installed one)."""
    return Path(out_dir) / "fmus" / "2.0" / "cs" / PLATFORM / TOOL / (version or tool_version())


def _readme(model: str, instance: str, inputs: dict) -> str:
    fed = ", ".join(inputs) if inputs else "none (parameters at their defaults)"
    return (f"# {model}.fmu\n\nThe {instance} of caravan-cosim, the car-caravan model of D. Fratila's 1994 "
            f"Bath thesis, as an FMI 2.0 co-simulation FMU (pythonfmu; it needs Python "
            f"{sys.version_info.major}.{sys.version_info.minor}, the building one, with numpy: "
            f"resources/python_host.txt, and docs/toolchains.md of the project).\n\n"
            f"Case: {CASES[instance]}.\n\nInputs ({model}_in.csv, linear between its rows): {fed}.\n\n"
            f"Outputs ({model}_ref.csv): {', '.join(OUTPUTS[instance])}.\n\n"
            f"The reference was computed by the project's own FMI stepping: the inputs set at each "
            f"communication point, then fmi2DoStep with the fixed step of {model}_ref.opt. FMPy's "
            f"simulate_fmu meets it within the cross-check band (the project's tests/test_crosscheck.py).\n")


def export_crosscheck(fmu_dir: Path, out_dir: Path) -> list[Path]:
    """Write the cross-check files of every FMU in fmu_dir under out_dir (models_dir); return the
    FMUs written."""
    root = models_dir(out_dir)
    t_in = np.linspace(START, STOP, 2001)
    written = []
    for instance, inputs in _inputs(t_in).items():
        file_name = FMU_FILE_NAMES[instance]
        model = Path(file_name).stem
        here = root / model
        here.mkdir(parents=True, exist_ok=True)
        fmu = here / file_name
        shutil.copy2(fmu_dir / file_name, fmu)
        if inputs:
            _write_csv(here / f"{model}_in.csv", t_in, inputs)
        ref = reference(fmu, inputs, t_in, OUTPUTS[instance])
        _write_csv(here / f"{model}_ref.csv", ref["time"], {k: v for k, v in ref.items() if k != "time"})
        (here / f"{model}_ref.opt").write_text(
            f"StartTime, {START}\nStopTime, {STOP}\nStepSize, {STEP}\nRelTol, {REL_TOL}\n")
        (here / "ReadMe.md").write_text(_readme(model, instance, inputs))
        written.append(fmu)
    licence = Path(__file__).resolve().parent.parent / "LICENSE"
    if licence.exists():
        shutil.copy2(licence, root / "LICENSE.txt")
    return written
