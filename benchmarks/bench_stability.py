"""Speed of the main job and of its eigenvalue part.

    python benchmarks/bench_stability.py [--repeats 3] [--ssp build/CarCaravan.ssp]

Prints the median wall time of: `run_stability` on the baseline (four
co-simulated impulses in two processes plus the eigenvalue scan), one
linearisation with its eigen-decomposition, the critical-speed search, and
the out-of-sample score over every chapter-6 case (analysis.studies) and
the README's 121-point stability map. Needs
`caravan-cosim build` first.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import vehicle_physics  # noqa: E402,F401
from analysis import linear as ln  # noqa: E402
from analysis.stability import run_stability  # noqa: E402
from analysis.stability_map import Axis, run_map  # noqa: E402
from analysis.studies import linear_curve, load_studies, run_studies  # noqa: E402


def timed(fn, repeats):
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ssp", default=str(ROOT / "build" / "CarCaravan.ssp"))
    args = ap.parse_args()
    tables = load_studies()
    rows = [
        ("stability, baseline (4 speeds, 2 processes, eigen scan)",
         lambda: run_stability(Path(args.ssp), [15.0, 20.0, 25.0, 30.0], jobs=2)),
        ("one linearisation + eigen-decomposition (62 states)",
         lambda: ln.modes(ln.linearise(ln.combination(25.0)))),
        ("critical-speed search, 5-80 m/s",
         lambda: ln.critical_speed(lambda v: ln.combination(v), 5.0, 80.0, 16)),
        ("out-of-sample score, 21 cases x 4 speeds (linear D)",
         lambda: run_studies(linear_curve(tables.speeds))),
        ("map, 11 x 11 points (a_c x yaw inertia), 2 processes",
         lambda: run_map(Axis.parse("caravan.hitch_to_cog=2.9:3.4:11"),
                         Axis.parse("caravan.yaw_inertia=539:2156:11"), {}, Path(tempfile.mkdtemp()), jobs=2)),
    ]
    for label, fn in rows:
        print(f"{label:60s} median {timed(fn, args.repeats):7.2f} s over {args.repeats}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
