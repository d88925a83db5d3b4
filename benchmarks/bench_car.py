"""Micro-benchmark of the car physics core (plain script, no pytest).

Prints the median time per `car_derivatives` call [us] (over repeats of many
calls) at a steady-cornering state with the stand-in Magic Formula tyres, and
the same with a trivial tyre to show the share of the tyre model. Run:
    python benchmarks/bench_car.py
"""
from __future__ import annotations

import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from vehicle_physics import car  # noqa: E402
from vehicle_physics.integrators import integrate_rk4  # noqa: E402


class _NullTyre:
    def forces(self, fz, kappa, alpha, gamma):
        return 0.0, 0.0, 0.0


def _state(model):
    """A cornering state: trim at 20 m/s, then 1 s of a 40 deg steering-wheel input."""
    x0, torque = car.car_initial_state(model, 20.0)
    inputs = car.CarInputs(steering_wheel_angle=0.7, drive_torque=torque)
    x = integrate_rk4(lambda t, y: model.derivatives(t, y, inputs), 0.0, x0, 1.0, 2e-3)
    return x, inputs


def bench(model, x, inputs, repeats=31, calls=2000):
    f = car.car_derivatives
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            f(x, inputs, model)
        samples.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(samples), min(samples)


def main() -> None:
    p = car.CarParameters.baseline()
    model = car.CarModel(p)
    x, inputs = _state(model)
    med, best = bench(model, x, inputs)
    print(f"car_derivatives, MF 6.1 stand-in tyres      median {med:7.2f} us/call   (best {best:.2f})")
    null = car.CarModel(p, tyres=(_NullTyre(),) * 4)
    med, best = bench(null, x, inputs)
    print(f"car_derivatives, zero-force tyres           median {med:7.2f} us/call   (best {best:.2f})")


if __name__ == "__main__":
    main()
