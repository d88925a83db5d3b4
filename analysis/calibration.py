"""The one calibration of the project: the tyre data the thesis used but never published.

The thesis' Goodyear tyre measurements are not public, and neither is the
width of its steering pulse. Everything else (Appendix F) is data and stays
as printed. This module fits, on the baseline combination only, the
cornering stiffness of the car's front and rear tyres and of the caravan's
tyres (MF scaling factor LKY of each stand-in file), the caravan tyres'
pneumatic trail (LTR) and the pulse width, within stated physical bounds,
by least squares (scipy) against the thesis' baseline damping row
(0.43/0.28/0.18/0.15 at 15-30 m/s), its zero-damping speed (36.3 m/s) and
its statement that the default combination snakes (an oscillation that
grows) at 40 m/s.
No sensitivity table enters the fit: those are the out-of-sample test
(`analysis.studies`).

The damping the fit sees is the thesis' amplitude-ratio D of the
linearised combination's articulation response to the half-sine pulse
(`analysis.linear`): the same measure as a time-domain run at a small
amplitude, at 1/100 of the cost. `--write` puts the fitted factors into the
stand-in tyre files (with a comment naming this module) and the pulse
width into the driver's data file.

    python -m analysis.calibration [--formulation consistent|thesis] [--starts 4] [--at-40 oscillatory|any|none]
                                   [--set component.parameter=value] [--write]
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

from analysis.damping import zero_damping_speed
from analysis.linear import combination, linearise
from analysis.linear import damping_row as linear_damping_row
from analysis.studies import load_studies
from vehicle_physics import car as cr
from vehicle_physics import caravan as cv
from vehicle_physics.parameters import data_file
from vehicle_physics.tyre import MagicFormulaTyre, mounted_pair, read_tir

CAR_TYRE = "tyres/car_185-65R14_standin.tir"
CAR_REAR_TYRE = "tyres/car_185-65R14_rear_standin.tir"
CARAVAN_TYRE = "tyres/caravan_165R13_standin.tir"


@dataclass(frozen=True)
class FitParameter:
    name: str
    lower: float
    upper: float
    start: float
    meaning: str


# Bounds: a passenger radial's cornering stiffness lies near 0.14-0.26 of its load per degree;
# the stand-ins give 0.20 (car 783 N/deg at 3.9 kN, caravan 743 N/deg at 3.7 kN), hence x0.7-1.3.
# Pneumatic trail: x0.5-2 of the book tyre's (22 mm at 3.7 kN). Pulse: 0.2-1.0 s (a steering
# "impulse" a driver can make; the thesis' figures show a single short pulse).
PARAMETERS = (
    FitParameter("car_front_LKY", 0.7, 1.3, 1.0, "car front tyres: cornering stiffness factor"),
    FitParameter("car_rear_LKY", 0.7, 1.3, 1.0, "car rear tyres: cornering stiffness factor"),
    FitParameter("caravan_LKY", 0.7, 1.3, 1.0, "caravan tyres: cornering stiffness factor"),
    FitParameter("caravan_LTR", 0.5, 2.0, 1.0, "caravan tyres: pneumatic trail factor"),
    FitParameter("pulse_width", 0.2, 1.0, 0.4, "steering pulse width [s]"),
)
NAMES = tuple(p.name for p in PARAMETERS)
UNSTABLE_SPEED = 40.0   # m/s: the thesis' default is unstable here (§6.6, figs 6.20-6.22)


def _tyre(path: str, lky: float, ltr: float | None = None) -> MagicFormulaTyre:
    """The stand-in file's tyre with its LKY (and LTR) factors set to these values."""
    tir = read_tir(data_file(path))
    base = MagicFormulaTyre(tir)
    scaling = {"LKY": lky / base.scaling["LKY"]}
    if ltr is not None:
        scaling["LTR"] = ltr / base.scaling["LTR"]
    return MagicFormulaTyre(tir, scaling=scaling)


def system_at(speed: float, values: dict, overrides: dict | None = None):
    """The baseline combination at `speed` with the tyres of a calibration `values`."""
    m = combination(speed, overrides)
    # a study's scale (e.g. the caravan's cornering stiffness at 80 %) acts on top of the calibration;
    # the car's own files, scales and trail are kept
    car, van = m.car.p, m.caravan.p
    front = _tyre(car.tyre_file, values["car_front_LKY"] * car.cornering_stiffness_scale, car.aligning_moment_scale)
    rear = _tyre(car.rear_tyre_file or car.tyre_file, values["car_rear_LKY"] * car.cornering_stiffness_scale,
                 car.aligning_moment_scale)
    m.car = cr.CarModel(m.car.p, tyres=(*mounted_pair(front), *mounted_pair(rear)))
    m.caravan = cv.CaravanModel(van, tyre=_tyre(CARAVAN_TYRE, values["caravan_LKY"] * van.cornering_stiffness_scale,
                                                values["caravan_LTR"] * van.aligning_moment_scale))
    return m


def damping_row(values: dict, speeds: Sequence[float], overrides: dict | None = None) -> list[float | None]:
    return linear_damping_row(lambda v: system_at(v, values, overrides), speeds, values["pulse_width"])


def growth_rates(values: dict, speed: float, overrides: dict | None = None) -> tuple[float, float]:
    """Largest real part [1/s] of the oscillatory lateral modes in the snaking band, and of the
    non-oscillatory lateral modes (a divergence: jack-knife, or an oversteering car)."""
    from analysis.linear import SNAKING_BAND_HZ, modes
    ms = [md for md in modes(linearise(system_at(speed, values, overrides))) if md.lateral]
    osc = [md.eigenvalue.real for md in ms if SNAKING_BAND_HZ[0] <= md.frequency_hz <= SNAKING_BAND_HZ[1]]
    div = [md.eigenvalue.real for md in ms if md.frequency_hz == 0.0]
    return max(osc), max(div) if div else -math.inf


AT_40 = ("oscillatory", "any", "none")   # what the fit asks at 40 m/s: a snaking mode unstable (and no
                                         # divergence), any mode unstable, or nothing


def baseline_residuals(x, free, fixed, speeds, target, v_zd, overrides, at_40="oscillatory"):
    """The fit's residuals: the linearised D row against the thesis' default row, the straight-line
    zero-damping speed against its 36.3 m/s and, unless at_40 is 'none', its 40 m/s statement."""
    values = dict(fixed, **dict(zip(free, x)))
    d = damping_row(values, speeds, overrides)
    d = [-0.5 if di is None else di for di in d]
    res = list(np.asarray(d) - target)
    try:
        vz = zero_damping_speed(speeds, d)
        vz = vz if d[0] > d[-1] else 100.0
    except ValueError:
        vz = 100.0
    # 1 m/s of zero-damping speed weighs as 0.005 of damping (the thesis prints D to 0.01)
    res.append(0.005 * (vz - v_zd))
    # the thesis' default combination snakes at 40 m/s (figs 6.20-6.22: the articulation angle
    # and the caravan's yaw oscillate and grow, the car's yaw oscillation is sustained): an
    # oscillatory mode must be unstable there and nothing may diverge without oscillating
    # (0.25 s weighs a growth rate of 0.2/s as 0.05 of damping)
    if at_40 == "none":
        return res
    osc, div = growth_rates(values, UNSTABLE_SPEED, overrides)
    if at_40 == "oscillatory":
        res.append(0.25 * max(0.0, -osc))
        res.append(0.25 * max(0.0, div))
    else:
        res.append(0.25 * max(0.0, -max(osc, div)))
    return res


def fit(formulation: str = "consistent", starts: int = 4, free: Sequence[str] = NAMES,
        seed: int = 1, at_40: str = "oscillatory", overrides: dict | None = None) -> dict:
    """Multi-start bounded least squares; returns the best values, the residual row and the starts.

    `at_40`: what the fit asks of the combination at 40 m/s (AT_40); `overrides`: model choices
    (component.parameter) the fit is made for, besides the formulation."""
    if at_40 not in AT_40:
        raise ValueError(f"at_40 must be one of {', '.join(AT_40)}, got {at_40!r}")
    if "caravan.formulation" in (overrides or {}):
        raise ValueError("set the formulation with formulation= (--formulation), not as an override")
    tables = load_studies()
    speeds, target = list(tables.speeds), np.asarray(tables.default_damping)
    overrides = {**(overrides or {}), "caravan.formulation": formulation}
    params = [p for p in PARAMETERS if p.name in free]
    fixed = {p.name: p.start for p in PARAMETERS if p.name not in free}
    lo, hi = np.array([p.lower for p in params]), np.array([p.upper for p in params])
    rng = np.random.default_rng(seed)
    x_starts = [np.array([p.start for p in params])] + [lo + (hi - lo) * rng.random(len(params))
                                                        for _ in range(max(0, starts - 1))]
    best, tried = None, []
    for x0 in x_starts:
        r = least_squares(baseline_residuals, x0, bounds=(lo, hi), diff_step=1e-3, x_scale=hi - lo,
                          args=([p.name for p in params], fixed, speeds, target,
                                tables.default_zero_damping_speed, overrides, at_40))
        tried.append({"start": dict(zip(free, map(float, x0))), "cost": float(r.cost),
                      "values": dict(zip(free, map(float, r.x)))})
        if best is None or r.cost < best.cost:
            best = r
    values = dict(fixed, **dict(zip([p.name for p in params], map(float, best.x))))
    row = damping_row(values, speeds, overrides)
    return {"formulation": formulation, "at_40": at_40, "overrides": overrides, "values": values,
            "cost": float(best.cost),
            "growth_rates_at_40": growth_rates(values, UNSTABLE_SPEED, overrides),
            "damping": row, "thesis": list(target),
            "zero_damping_speed": zero_damping_speed(speeds, row) if None not in row else None,
            "at_bound": [p.name for p in params
                         if min(values[p.name] - p.lower, p.upper - values[p.name]) < 1e-3 * (p.upper - p.lower)],
            "starts": tried}


def starting_values() -> dict:
    """The uncalibrated stand-ins (every factor 1) and the driver's pulse width."""
    return {p.name: p.start for p in PARAMETERS}


def out_of_sample(values: dict, overrides: dict | None = None) -> dict:
    """The chapter-6 score (analysis.studies.score) of the combination with these tyres."""
    from analysis.studies import run_studies, score
    tables = load_studies()
    base = dict(overrides or {})
    rows = run_studies(lambda over: damping_row(values, tables.speeds, {**base, **over}), {}, None, tables)
    return score(rows)


# ----------------------------------------------------------------------------- writing the result

def _set_tir_factor(text: str, key: str, value: float, note: str) -> str:
    pat = re.compile(rf"^({key}\s*=\s*)([^\s$]+)(.*)$", re.MULTILINE)
    if not pat.search(text):
        raise ValueError(f"no {key} line in the tyre file")
    return pat.sub(lambda mm: f"{mm.group(1)}{value:.4f}          $ {note}", text, count=1)


def write_calibration(values: dict) -> list[Path]:
    """Write fitted factors into the stand-in tyre files and the pulse width into the driver data."""
    note = "calibrated on the baseline, python -m analysis.calibration --write"
    written = []
    for path, items in ((CARAVAN_TYRE, {"LKY": values["caravan_LKY"], "LTR": values["caravan_LTR"]}),
                        (CAR_TYRE, {"LKY": values["car_front_LKY"]})):
        f = data_file(path)
        text = f.read_text()
        for k, v in items.items():
            text = _set_tir_factor(text, k, v, note)
        f.write_text(text)
        written.append(f)
    # the rear axle: the same stand-in tyre with its own calibrated cornering stiffness
    rear = data_file(CAR_REAR_TYRE)
    text = data_file(CAR_TYRE).read_text()
    text = _set_tir_factor(text, "LKY", values["car_rear_LKY"], note + " (rear axle)")
    rear.write_text(text)
    written.append(rear)
    car_toml = data_file("car_sierra.toml")
    car_toml.write_text(re.sub(r'^rear_tyre_file = .*$',
                               f'rear_tyre_file = "{CAR_REAR_TYRE}"   # calibrated rear axle (analysis/calibration.py)',
                               car_toml.read_text(), count=1, flags=re.MULTILINE))
    written.append(car_toml)
    drv = data_file("driver_f4.toml")
    drv.write_text(re.sub(r"^steer_duration = .*$",
                          f"steer_duration = {values['pulse_width']:.3f}            # s, pulse width / ramp time / "
                          "sine period (impulse width calibrated: analysis/calibration.py)",
                          drv.read_text(), count=1, flags=re.MULTILINE))
    written.append(drv)
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.calibration", description=__doc__.split("\n\n")[0])
    ap.add_argument("--formulation", choices=cv.FORMULATIONS, default="consistent")
    ap.add_argument("--starts", type=int, default=4, help="multi-start count (the first start is the stand-ins)")
    ap.add_argument("--free", nargs="+", choices=NAMES, default=list(NAMES), help="the parameters to fit")
    ap.add_argument("--at-40", choices=AT_40, default="oscillatory",
                    help="what the fit asks at 40 m/s: a snaking mode unstable (default), any mode, nothing")
    ap.add_argument("--set", action="append", default=[], metavar="COMPONENT.PARAMETER=VALUE",
                    help="a model choice the fit is made for (e.g. caravan.hitch_roll_model=coupling-head)")
    ap.add_argument("--write", action="store_true", help="write the result into the data files")
    ap.add_argument("--out", help="write the fit record as JSON here")
    args = ap.parse_args(argv)
    if args.starts < 1:
        print("calibration: error: --starts must be >= 1", file=sys.stderr)
        return 2
    from analysis.cli_args import parse_sets
    try:
        overrides = parse_sets(args.set)
    except ValueError as exc:
        print(f"calibration: error: {exc}", file=sys.stderr)
        return 2
    from vehicle_physics.parameters import ParameterError
    try:
        result = fit(args.formulation, args.starts, args.free, at_40=args.at_40, overrides=overrides)
    except (ParameterError, ValueError) as exc:
        print(f"calibration: error: {exc}", file=sys.stderr)
        return 2
    for p in PARAMETERS:
        v = result["values"][p.name]
        print(f"{p.name:15s} {v:7.4f}   bounds [{p.lower}, {p.upper}]  {p.meaning}")
    print("damping  " + " ".join("unmeasurable" if d is None else f"{d:.3f}" for d in result["damping"])
          + "   thesis " + " ".join(f"{d:.2f}" for d in result["thesis"]))
    if result["zero_damping_speed"] is not None:
        print(f"zero-damping speed {result['zero_damping_speed']:.1f} m/s (thesis 36.3)")
    osc, div = result["growth_rates_at_40"]
    print(f"at {UNSTABLE_SPEED:g} m/s: oscillatory growth rate {osc:+.3f} 1/s (thesis: snaking), "
          f"divergent {div:+.3f} 1/s (thesis: none)")
    if result["at_bound"]:
        print("at a bound: " + ", ".join(result["at_bound"]))
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=2))
    if args.write:
        if args.formulation != cv.CaravanParameters.baseline().formulation:
            print("calibration: error: --write calibrates the default formulation only", file=sys.stderr)
            return 2
        for f in write_calibration(result["values"]):
            print(f"wrote {f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
