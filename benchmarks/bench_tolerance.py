"""What `--tolerance` buys: the error it gives against the monolithic reference, its steps and wall time.

    python benchmarks/bench_tolerance.py [--repeats 3] [--output-interval 0.01]

For the adaptive and ECCO masters at tolerances from 1e-3 to 1e-1 (the
baseline impulse at 25 m/s, 10 s, results every 10 ms, where the steps
land): the largest
deviation of the articulation angle from the monolithic reference (scipy,
rtol 1e-8) in percent of its peak, and of the caravan's lateral
acceleration, the macro steps and rejected steps, and the median wall time
of the run loop over the repeats. Needs `caravan-cosim build --out build`.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from master.algorithms import run_cosimulation  # noqa: E402
from master.monolithic import MonolithicSystem, run_monolithic  # noqa: E402
from master.scenarios import Scenario, scenario_parameters  # noqa: E402
from master.ssp_system import algorithm_settings, load_ssp  # noqa: E402
from repeat import median_of  # noqa: E402

SSP = ROOT / "build" / "CarCaravan.ssp"
STOP = 10.0
SIGNALS = ["towball.articulation_angle", "caravan.lateral_acceleration"]
TOLERANCES = (1e-3, 3e-3, 1e-2, 3e-2, 1e-1)


def run_once(algorithm: str, tolerance: float, output_interval: float = 0.01):
    loaded = load_ssp(SSP, "baseline", scenario_parameters(Scenario(name="impulse", speed=25.0, stop_time=STOP)))
    try:
        settings = algorithm_settings(loaded.system, algorithm, 1e-3, tolerance, applied=loaded.parameters)
        t0 = time.perf_counter()
        r = run_cosimulation(loaded.system, settings, 0.0, STOP, output_interval, SIGNALS)
        return time.perf_counter() - t0, r, loaded
    finally:
        loaded.system.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--output-interval", type=float, default=0.01,
                    help="result interval [s]: the masters' steps land on it, so it caps them")
    args = ap.parse_args(argv)
    dt = args.output_interval
    _, _, loaded = run_once("adaptive", 1e-2, dt)
    ref = run_monolithic(MonolithicSystem.from_parameters(loaded.parameters), STOP, dt, SIGNALS)
    print(f"baseline impulse at 25 m/s, {STOP:g} s, results every {dt:g} s; median wall time of "
          f"{args.repeats} in-process runs")
    print("| master | tolerance | articulation error [% of peak] | caravan a_y error [% of peak] "
          "| macro steps (rejected) | run loop [s] |")
    print("|---|---|---|---|---|---|")
    for algorithm in ("adaptive", "ecco"):
        for tol in TOLERANCES:
            wall, r = median_of(lambda: run_once(algorithm, tol, dt), args.repeats)
            if not r.completed:
                print(f"| {algorithm} | {tol:g} | failed: {r.end_reason} | | | |")
                continue
            errs = []
            for name in SIGNALS:
                peak = float(np.max(np.abs(ref[name])))
                errs.append(100.0 * float(np.max(np.abs(r[name] - ref[name]))) / peak)
            print(f"| {algorithm} | {tol:g} | {errs[0]:.3f} | {errs[1]:.2f} | {r.stats['macro_steps']} "
                  f"({r.stats.get('rejected_steps', 0)}) | {wall:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
