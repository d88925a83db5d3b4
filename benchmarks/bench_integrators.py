"""The vehicles' internal integrators compared in the full co-simulation (baseline impulse, 10 s).

    python benchmarks/bench_integrators.py [--repeats 3] [--speeds 25 30]

For each speed (at 30 m/s the impulse lifts a caravan wheel for 1.2 s), integrator
(`car.integrator` and `caravan.integrator`: ros34pw2-stiff, rk4, ros34pw2, ros2) and master setting: the median wall time of the run loop over the
repeats (in process, FMUs instantiated fresh each time), the real-time factor,
and the articulation angle's largest deviation from the monolithic reference
in percent of its peak (the reference integrates the same physics cores with
scipy at rtol 1e-8, so the deviation is integration plus coupling error).
Needs `caravan-cosim build --out build` first.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from master.algorithms import AlgorithmSettings, run_cosimulation  # noqa: E402
from master.monolithic import MonolithicSystem, run_monolithic  # noqa: E402
from master.scenarios import Scenario, scenario_parameters  # noqa: E402
from master.ssp_system import algorithm_settings, load_ssp  # noqa: E402
from repeat import median_of  # noqa: E402

SSP = ROOT / "build" / "CarCaravan.ssp"
STOP = 10.0
SIGNAL = "towball.articulation_angle"
MASTERS = [("fixed 2 ms", "fixed", 0.002), ("fixed 5 ms", "fixed", 0.005), ("fixed 10 ms", "fixed", 0.01),
           ("adaptive, tol 1e-2", "adaptive", 0.001)]


def _params(integrator: str, speed: float) -> dict:
    p = scenario_parameters(Scenario(name="impulse", speed=speed, stop_time=STOP))
    p.update({"car.integrator": integrator, "caravan.integrator": integrator})
    return p


def run_once(integrator: str, algorithm: str, step: float, speed: float):
    loaded = load_ssp(SSP, "baseline", _params(integrator, speed))
    system = loaded.system
    try:
        settings = (AlgorithmSettings("fixed", step=step) if algorithm == "fixed"
                    else algorithm_settings(system, algorithm, step, None, applied=loaded.parameters))
        t0 = time.perf_counter()
        r = run_cosimulation(system, settings, 0.0, STOP, 0.01, [SIGNAL])
        return time.perf_counter() - t0, r, loaded
    finally:
        system.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--speeds", type=float, nargs="+", default=[25.0, 30.0])
    args = ap.parse_args(argv)
    print(f"baseline impulse, {STOP:g} s; median of {args.repeats} in-process runs")
    print("| speed | integrator | master | run loop [s] | real time x | macro steps | articulation error [% of peak] |")
    print("|---|---|---|---|---|---|---|")
    for speed in args.speeds:
        _, _, loaded = run_once("rk4", "fixed", 0.01, speed)
        ref = run_monolithic(MonolithicSystem.from_parameters(loaded.parameters), STOP, 0.01, [SIGNAL])[SIGNAL]
        peak = float(np.max(np.abs(ref)))
        for integrator in ("ros34pw2-stiff", "rk4", "ros34pw2", "ros2"):
            for label, algorithm, step in MASTERS:
                med, r = median_of(lambda: run_once(integrator, algorithm, step, speed), args.repeats)
                row = f"| {speed:g} m/s | {integrator} | {label} |"
                if not r.completed:
                    print(f"{row} – | – | – | failed: {r.end_reason} |")
                    continue
                err = 100.0 * float(np.max(np.abs(r[SIGNAL] - ref))) / peak
                print(f"{row} {med:.2f} | {STOP / med:.1f} | {r.stats['macro_steps']} | {err:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
