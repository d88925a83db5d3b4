"""Golden derivative vectors of the car and the caravan at fixed, non-trivial states.

Each state is rolled, pitched, yawing, side-slipping and driven or braked,
with hitch forces and a moment, so that every term of every equation is
non-zero: flipping any single sign in either equation set changes a
vector. The goldens are regenerated deliberately after a physics change:

    python tests/golden_derivatives.py --update

and the change to `tests/golden/derivatives.json` is reviewed in the commit.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from vehicle_physics import car as cr  # noqa: E402
from vehicle_physics import caravan as cv  # noqa: E402

GOLDEN = Path(__file__).resolve().parent / "golden" / "derivatives.json"


def caravan_cases():
    for formulation, hitch in ((f, h) for f in cv.FORMULATIONS for h in cv.HITCH_ROLL_MODELS):
        m = cv.CaravanModel(cv.CaravanParameters.baseline().replace(formulation=formulation,
                                                                    hitch_roll_model=hitch))
        for k, (speed, kick) in enumerate(((22.0, 1.0), (31.0, -0.7))):
            x = cv.caravan_initial_state(m, speed)
            x[cv.V] += 0.4 * kick
            x[cv.YAW_RATE] += 0.15 * kick
            x[cv.ROLL] += 0.03 * kick
            x[cv.ROLL_RATE] += 0.2 * kick
            x[cv.PITCH] += -0.01 * kick
            x[cv.PITCH_RATE] += 0.05
            x[cv.Z] += 0.004
            x[cv.W] += -0.02
            x[cv.ZW1] += 0.002
            x[cv.ZWD2] += 0.03
            x[cv.OMEGA1] *= 1.01
            x[cv.OMEGA2] *= 0.995
            x[cv.FX1], x[cv.FX2] = 120.0 * kick, -80.0
            x[cv.FY1], x[cv.FY2] = -900.0 * kick, -700.0 * kick
            x[cv.MZ1], x[cv.MZ2] = 25.0 * kick, 18.0 * kick
            inputs = cv.CaravanInputs(hitch_fx=-350.0 * kick, hitch_fy=650.0 * kick,
                                      hitch_fz=-m.s.nose_load - 120.0, hitch_mz=45.0 * kick, brake_torque=60.0)
            rhs = lambda lag_rates=True, x=x, inputs=inputs, m=m: cv.caravan_derivatives(x, inputs, m,
                                                                                     lag_rates=lag_rates)
            yield f"caravan/{formulation}/{hitch}/{k}", x, rhs(), rhs


def car_cases():
    model = cr.CarModel(cr.CarParameters.baseline())
    for k, (speed, kick) in enumerate(((22.0, 1.0), (31.0, -0.7))):
        x, torque = cr.car_initial_state(model, speed, hitch_fz=545.6)
        x = x.copy()
        x[cr.V] += 0.3 * kick
        x[cr.YAW_RATE] += 0.2 * kick
        x[cr.ROLL] += 0.02 * kick
        x[cr.ROLL_RATE] += 0.1 * kick
        x[cr.PITCH] += 0.005
        x[cr.PITCH_RATE] += -0.03 * kick
        x[cr.W] += 0.01
        for i, j in enumerate((cr.ZW1, cr.ZW2, cr.ZW3, cr.ZW4)):
            x[j] += 0.001 * (i + 1) * kick
        x[cr.ZWD3] += 0.02
        for i, j in enumerate((cr.OMEGA1, cr.OMEGA2, cr.OMEGA3, cr.OMEGA4)):
            x[j] *= 1.0 + 0.004 * (i - 1.5)
        for i in range(4):
            x[cr.FY1 + i] += -600.0 * kick * (1 + 0.1 * i)
            x[cr.MZ1 + i] += 15.0 * kick
            x[cr.FX1 + i] += 40.0 * (i - 1.5)
        inputs = cr.CarInputs(0.35 * kick, torque + 150.0, 40.0, 350.0 * kick, -650.0 * kick, 545.6 + 120.0,
                              -45.0 * kick, 4.0, 0.3)
        rhs = lambda lag_rates=True, x=x, inputs=inputs: cr.car_derivatives(x, inputs, model, lag_rates=lag_rates)
        yield f"car/{k}", x, rhs(), rhs


def compute() -> dict[str, list[float]]:
    return {name: [float(v) for v in dx] for name, _, dx, _ in (*caravan_cases(), *car_cases())}


TYRE_GOLDEN = GOLDEN.with_name("tyre_forces.json")


def full_coefficient_tyre():
    """The caravan's stand-in tyre with every coefficient that the stand-ins leave at zero given a
    modest value of alternating sign, and an inflation pressure off the nominal one: every term of
    the Magic Formula acts, so that a flipped sign in any of them moves some force."""
    from vehicle_physics.parameters import data_file
    from vehicle_physics.tyre import MagicFormulaTyre, read_tir
    tir = read_tir(data_file("tyres/caravan_165R13_standin.tir"))
    coefficients = [k for name, section in tir.sections.items() if name.endswith("_COEFFICIENTS")
                    and name != "SCALING_COEFFICIENTS" for k in section]
    zero = [k for k in coefficients if isinstance(tir.get(k), float) and tir.get(k) == 0.0]
    given = {k: (0.004 + 0.003 * (i % 5)) * (1.0 if i % 2 else -1.0) for i, k in enumerate(sorted(zero))}
    tir = tir.with_values(**given, INFLPRES=0.85 * tir.number("NOMPRES"))
    return MagicFormulaTyre(tir)


def tyre_cases():
    """(name, (fz, kappa, alpha, gamma), (fx, fy, mz)) over loads, slips and cambers of both signs."""
    tyre = full_coefficient_tyre()
    points = [(fz, kappa, alpha, gamma) for fz in (1500.0, 3700.0, 6200.0)
              for kappa, alpha in ((0.0, 0.0), (0.03, -0.02), (-0.08, 0.06), (0.25, 0.15), (-0.2, -0.2))
              for gamma in (0.0, 0.04, -0.07)]
    for point in points:
        yield "fz {:g} kappa {:g} alpha {:g} gamma {:g}".format(*point), point, tyre.forces(*point)


if __name__ == "__main__":
    if "--update" not in sys.argv[1:]:
        print(__doc__)
        raise SystemExit(2)
    new = compute()
    old = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
    for name, vec in new.items():
        if name in old:
            delta = np.max(np.abs(np.subtract(vec, old[name])))
            print(f"{name}: max change {delta:.3e}")
        else:
            print(f"{name}: new")
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(new, indent=1) + "\n")
    print(f"wrote {GOLDEN}")
    TYRE_GOLDEN.write_text(json.dumps({name: list(f) for name, _, f in tyre_cases()}, indent=1) + "\n")
    print(f"wrote {TYRE_GOLDEN}")
