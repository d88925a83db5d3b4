"""Whole-process speed of `caravan-cosim run` and `stability` on the baseline (10 s impulse, 25 m/s).

    python benchmarks/bench_run.py [--repeats 5] [--quick] [--no-accuracy] [--no-libcosim]

Every case is a fresh `caravan-cosim` process (start-up, SSP load, FMU
instantiation, the run, results and plot included), repeated; printed are the
median whole-process wall time, the real-time factor (10 s / median), the
median wall time of the run loop alone (`wall_time_s` in summary.json), the
macro steps, and, from one extra run with `--reference`, the articulation
angle's largest deviation from the monolithic reference in percent of its
peak. Then libcosim (libcosimpy) on the same `.ssp` at the same fixed step
as our fixed-step master, both in-process, the monolithic reference in
process, and the `stability` command end to end. Needs `caravan-cosim build --out build` first (the default `--ssp`).
"""
from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
CLI = [sys.executable, "-m", "caravan_cosim.cli"]
STOP = 10.0

CASES = [
    ("adaptive (default, tol 1e-2)", ["--algorithm", "adaptive"]),
    ("adaptive, tol 1e-2, output every 50 ms", ["--algorithm", "adaptive", "--output-interval", "0.05"]),
    ("adaptive, tol 3e-2 (about 1 % of peak)", ["--algorithm", "adaptive", "--tolerance", "0.03"]),
    ("fixed 20 ms, output every 20 ms (the coupling's limit)", ["--algorithm", "fixed", "--step", "0.02",
                                                                 "--output-interval", "0.02"]),
    ("fixed 10 ms", ["--algorithm", "fixed", "--step", "0.01"]),
    ("fixed 5 ms", ["--algorithm", "fixed", "--step", "0.005"]),
    ("fixed 1 ms (its default)", ["--algorithm", "fixed"]),
    ("gauss-seidel 10 ms", ["--algorithm", "gauss-seidel", "--step", "0.01"]),
    ("ecco (default)", ["--algorithm", "ecco"]),
    ("adaptive, inputs held (ZOH)", ["--algorithm", "adaptive", "--set", "car.input_extrapolation=0",
                                     "--set", "caravan.input_extrapolation=0"]),
]


def run_cli(args: list[str], out: Path) -> tuple[float, dict]:
    t0 = time.perf_counter()
    subprocess.run([*CLI, *args, "--out", str(out), "--quiet"], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    summary_file = out / "summary.json"
    return wall, json.loads(summary_file.read_text()) if summary_file.exists() else {}


def bench_cases(repeats: int, accuracy: bool, tmp: Path) -> None:
    print(f"`caravan-cosim run`, baseline impulse 25 m/s, {STOP:g} s simulated; median of {repeats} processes "
          "(the cases in turn, round robin)")
    run_cli(["run", *CASES[0][1]], tmp / "run")      # untimed: the first process after a build pays for cold caches
    print("| case | whole process [s] | real time x | run loop [s] | macro steps | articulation error [% of peak] |")
    print("|---|---|---|---|---|---|")
    # round robin: each repeat runs every case once, so that a slow spell of the machine (or the first
    # processes after the untimed one) does not fall on one case's repeats alone
    walls_of = {label: [] for label, _ in CASES}
    loops_of = {label: [] for label, _ in CASES}
    summary_of: dict[str, dict] = {}
    for _ in range(repeats):
        for label, args in CASES:
            w, summary_of[label] = run_cli(["run", *args], tmp / "run")
            walls_of[label].append(w)
            loops_of[label].append(summary_of[label].get("wall_time_s", float("nan")))
    for label, args in CASES:
        walls, loops, summary = walls_of[label], loops_of[label], summary_of[label]
        err = ""
        if accuracy:
            _, s = run_cli(["run", *args, "--reference"], tmp / "ref")
            e = s.get("reference", {}).get("errors", {}).get("towball.articulation_angle")
            err = f"{100 * e['relative_to_peak']:.2f}" if e else "-"
        med = statistics.median(walls)
        steps = summary.get("statistics", {}).get("macro_steps", "-")
        print(f"| {label} | {med:.2f} | {STOP / med:.1f} | {statistics.median(loops):.2f} | {steps} | {err} |")


def bench_libcosim(repeats: int, step: float, ssp: Path) -> None:
    try:
        import libcosimpy.CosimExecution as libcosim
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        log_output_level(CosimLogLevel.ERROR)
    except ImportError:
        print("libcosim: libcosimpy not installed, skipped")
        return
    from master.algorithms import AlgorithmSettings, run_cosimulation
    from master.ssp_system import load_ssp

    tmp = Path(tempfile.mkdtemp(prefix="bench_libcosim_"))
    try:
        shutil.unpack_archive(str(ssp), str(tmp), "zip")
        own, theirs = [], []
        for _ in range(repeats):
            loaded = load_ssp(ssp, "baseline", {})
            try:
                t0 = time.perf_counter()
                run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=step), 0.0, STOP, 0.05,
                                 ["towball.articulation_angle"])
                own.append(time.perf_counter() - t0)
            finally:
                loaded.system.close()
            ex = libcosim.CosimExecution.from_ssp_file(ssp_path=str(tmp), step_size=int(round(step * 1e9)))
            t0 = time.perf_counter()
            ex.simulate_until(int(round(STOP * 1e9)))
            theirs.append(time.perf_counter() - t0)
            del ex
        a, b = statistics.median(own), statistics.median(theirs)
        print(f"\nsame .ssp, fixed {step * 1e3:g} ms, straight running {STOP:g} s, run loop only, median of {repeats}:")
        print(f"| master | wall [s] | real time x |\n|---|---|---|\n| caravan-cosim (fmpy) | {a:.2f} | {STOP / a:.1f} |"
              f"\n| libcosim (libcosimpy) | {b:.2f} | {STOP / b:.1f} |")
        print(f"libcosim / own wall time: {b / a:.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def bench_monolithic(repeats: int, ssp: Path) -> None:
    """The monolithic reference (the physics cores in one scipy LSODA integration at rtol 1e-8,
    what `--reference` compares with), in process, on the same impulse."""
    from master.monolithic import MonolithicSystem, run_monolithic
    from master.scenarios import Scenario, scenario_parameters
    from master.ssp_system import load_ssp

    loaded = load_ssp(ssp, "baseline", scenario_parameters(Scenario(name="impulse", speed=25.0, stop_time=STOP)))
    loaded.system.close()
    walls = []
    for _ in range(repeats):
        system = MonolithicSystem.from_parameters(loaded.parameters)
        t0 = time.perf_counter()
        run_monolithic(system, STOP, 0.01, ["towball.articulation_angle"])
        walls.append(time.perf_counter() - t0)
    med = statistics.median(walls)
    print(f"\nmonolithic reference (scipy LSODA, rtol 1e-8), baseline impulse 25 m/s, in process, median of "
          f"{repeats}: {med:.2f} s ({STOP / med:.2f}x real time)")


def bench_stability(repeats: int, tmp: Path) -> None:
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([*CLI, "stability", "--out", str(tmp / "stab")], cwd=ROOT, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        walls.append(time.perf_counter() - t0)
        shutil.rmtree(tmp / "stab", ignore_errors=True)   # no resume: every repeat does the whole job
    print(f"\n`caravan-cosim stability` (baseline, 4 speeds + eigenvalues), whole process, median of "
          f"{repeats}: {statistics.median(walls):.2f} s")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="2 repeats, first three cases only")
    ap.add_argument("--no-accuracy", action="store_true", help="skip the runs against the monolithic reference")
    ap.add_argument("--no-libcosim", action="store_true")
    ap.add_argument("--ssp", default=str(ROOT / "build" / "CarCaravan.ssp"))
    args = ap.parse_args()
    repeats = 2 if args.quick else args.repeats
    if args.quick:
        del CASES[3:]
    tmp = Path(tempfile.mkdtemp(prefix="bench_run_"))
    try:
        bench_cases(repeats, not args.no_accuracy, tmp)
        if not args.no_libcosim:
            bench_libcosim(repeats, 0.005, Path(args.ssp))   # libcosim's coupling diverges at 10 ms
        bench_monolithic(min(repeats, 3), Path(args.ssp))
        bench_stability(min(repeats, 3), tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
