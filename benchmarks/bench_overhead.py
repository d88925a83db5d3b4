"""Where a run's loop spends its time: physics, FMU wrapper, master (a sampling profile).

    python benchmarks/bench_overhead.py [--repeats 5] [--interval 0.0005]

Runs the 10 s baseline impulse at 25 m/s in this process (the default adaptive
master and the fixed 10 ms step the studies use) and samples the main thread's
stack every `interval` s of CPU time (SIGPROF). Each sample goes to the
innermost frame that belongs to one of the project's parts, so numpy or math
called from the physics count as physics:

- physics: the packed `vehicle_physics` of the FMUs (derivatives, tyres,
  integrators, the link's and the driver's outputs);
- wrapper: the FMUs' own Python around it (`fmus/slave_base.py`, the slave
  scripts, pythonfmu's Python side), and time in the C bridges, which a
  sample attributes to the Python frame that called into them;
- master: `master/` (the run loop, the bus, fmpy calls, state saves).

Printed: the median share of each part over the repeats and the loop's wall
time. "Overhead" in the README is wrapper + master. Needs `caravan-cosim
build --out build` first. Linux (setitimer).
"""
from __future__ import annotations

import argparse
import collections
import signal
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from master.algorithms import AlgorithmSettings, run_cosimulation  # noqa: E402
from master.system_description import default_records  # noqa: E402
from master.scenarios import Scenario, scenario_parameters  # noqa: E402
from master.ssp_system import algorithm_settings, load_ssp  # noqa: E402

SSP = ROOT / "build" / "CarCaravan.ssp"
PARTS = ("physics", "wrapper", "master")


def part_of(filename: str) -> str | None:
    name = filename.replace("\\", "/")
    if "/vehicle_physics" in name:
        return "physics"
    if "/fmus_" in name or "_slave_" in name or "/pythonfmu/" in name:
        return "wrapper"
    if "/master/" in name or "/fmpy/" in name:
        return "master"
    return None


def sample_run(settings_for, interval: float) -> tuple[dict, float]:
    loaded = load_ssp(SSP, "baseline", scenario_parameters(Scenario(name="impulse", speed=25.0, stop_time=10.0)))
    counts: collections.Counter = collections.Counter()

    def handler(_sig, frame):
        while frame is not None:
            part = part_of(frame.f_code.co_filename)
            if part is not None:
                counts[part] += 1
                return
            frame = frame.f_back

    try:
        settings = settings_for(loaded)
        old = signal.signal(signal.SIGPROF, handler)
        signal.setitimer(signal.ITIMER_PROF, interval, interval)
        try:
            r = run_cosimulation(loaded.system, settings, 0.0, 10.0, 0.01, default_records(loaded.system.units))
        finally:
            signal.setitimer(signal.ITIMER_PROF, 0.0, 0.0)
            signal.signal(signal.SIGPROF, old)
    finally:
        loaded.system.close()
    total = sum(counts.values()) or 1
    return {p: counts[p] / total for p in PARTS}, r.stats["wall_time_total"]


CASES = [
    ("adaptive (default)", lambda l: algorithm_settings(l.system, "adaptive", 1e-3, None, applied=l.parameters)),
    ("fixed 10 ms (the studies')", lambda l: AlgorithmSettings("fixed", step=0.01)),
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--interval", type=float, default=0.0005)
    args = ap.parse_args()
    print(f"baseline impulse 25 m/s, 10 s, in process; median of {args.repeats} runs, "
          f"samples every {args.interval * 1e3:g} ms of CPU time")
    print("| master | physics | FMU wrapper | master | overhead (wrapper + master) | run loop [s] |")
    print("|---|---|---|---|---|---|")
    for label, settings_for in CASES:
        runs = [sample_run(settings_for, args.interval) for _ in range(args.repeats)]
        med = {p: statistics.median(r[0][p] for r in runs) for p in PARTS}
        over = statistics.median(r[0]["wrapper"] + r[0]["master"] for r in runs)
        wall = statistics.median(r[1] for r in runs)
        print(f"| {label} | {100 * med['physics']:.0f} % | {100 * med['wrapper']:.0f} % | "
              f"{100 * med['master']:.0f} % | {100 * over:.0f} % | {wall:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
