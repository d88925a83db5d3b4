"""Articulation-angle damping over a speed sweep and the zero-damping speed (thesis §6.5).

Each speed is one co-simulation of the steering impulse from steady straight
running; the damping is measured on the articulation angle from the start of
the impulse on, with the thesis' amplitude-ratio method, and a straight line
through damping over speed gives the zero-damping speed (and the speed where
the damping is 0.05). Runs are independent: `run_point` is the unit of work a
parallel scheduler (dask) can map over.

    python -m analysis.sweep --speeds 15 20 25 30 [--parameter-set NAME] [--set c.p=v ...]
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.damping import damping_and_frequency, damping_regression
from master.scenarios import DEFAULT_STOP_TIME, IMPULSE_AMPLITUDE_DEG
from vehicle_physics.parameters import ParameterError


#: Fixed communication step of the studies' time-domain runs (stability, sweeps, studies, report).
#: Against 5 ms it halves each run's time and moves D by at most 4e-4 over the baseline at
#: 15-30 m/s, the chapter-6 extremes at 30 m/s (the 1572 kg caravan, yaw inertia 2156 kg m2,
#: ball load 1068 N), the stabiliser at 40 m/s and the set `thesis-program`, and ends the
#: roll-overs at the same time (benchmarks/bench_stability.py, README "Speed").
STUDY_STEP = 0.01


@dataclass(frozen=True)
class SweepPoint:
    speed: float
    damping: float | None
    peak_articulation: float
    peak_caravan_lateral_acceleration: float
    completed: bool
    end_reason: str
    amplitude_deg: float = IMPULSE_AMPLITUDE_DEG
    frequency_hz: float | None = None     # of the articulation oscillation, from its peak spacing
    least_caravan_tyre_load: float | None = None   # N, over the run: 0 once a caravan wheel leaves the road
    caravan_wheel_off_s: float | None = None       # s with a caravan wheel off the road
    damping_note: str | None = None                # why there is no damping, where there is none


TARGET_RETRIES = 3     # smaller trials after one the model stopped (run_point_at_target)


def run_point_at_target(ssp: Path, speed: float, target_g: float, parameter_set: str = "baseline",
                        overrides: dict | None = None, amplitude_deg: float = IMPULSE_AMPLITUDE_DEG) -> SweepPoint:
    """Size the impulse so the caravan's peak lateral acceleration is target_g (thesis §6.4: 0.4 g).

    One trial at amplitude_deg, then one run at the amplitude scaled by target / peak (the
    response is close to linear at these levels). A trial the model stops at one of its angle
    limits (a roll-over) past the target is tried again smaller, by target / its peak so far and
    at least by half, up to TARGET_RETRIES times: its peak says only that the impulse was too
    large. If none runs (above a critical speed every impulse grows), the first trial stands."""
    amplitude = amplitude_deg
    first = trial = run_point(ssp, speed, parameter_set, overrides, amplitude)
    for _ in range(TARGET_RETRIES):
        if trial.completed or not (trial.peak_caravan_lateral_acceleration > target_g * 9.81
                                   and "exceeds max_" in trial.end_reason):
            break
        amplitude *= min(0.5, target_g * 9.81 / trial.peak_caravan_lateral_acceleration)
        trial = run_point(ssp, speed, parameter_set, overrides, amplitude)
    if not trial.completed or trial.peak_caravan_lateral_acceleration <= 0.0:
        return first
    scaled = amplitude * target_g * 9.81 / trial.peak_caravan_lateral_acceleration
    return run_point(ssp, speed, parameter_set, overrides, scaled)


def _impulse_run(ssp: Path, speed: float, parameter_set: str, overrides: dict | None, amplitude_deg: float,
                 stop_time: float, step: float, recorded: list[str]):
    """(result, loaded system, first unit error) of the thesis' impulse co-simulated with the fixed step;
    a Ctrl-C stops it between steps, never inside an FMU."""
    from master.algorithms import AlgorithmSettings, run_cosimulation
    from master.interrupts import cosimulation_running
    from master.scenarios import Scenario, scenario_parameters
    from master.ssp_system import load_ssp
    from master.system_description import first_error
    from master.units import MasterError
    from analysis.link_guard import cap_to_link
    implied = scenario_parameters(Scenario(name="impulse", speed=speed, amplitude_deg=amplitude_deg,
                                           stop_time=stop_time))
    # the scenario's settings apply where the system has them (the car alone has no caravan); the user's must
    loaded = load_ssp(ssp, parameter_set, dict(overrides or {}),
                      optional_overrides={k: v for k, v in implied.items() if k not in (overrides or {})})
    output_interval = min(0.01, stop_time)
    if cap_to_link(loaded) is not None and step > loaded.system.max_step:
        # a link stiffer than the baseline's couples stably only at shorter steps: a whole number of
        # them per result interval, so that the rows stay on the same grid
        step = output_interval / math.ceil(output_interval / loaded.system.max_step - 1e-9)
        logging.getLogger(__name__).info("the link as set needs steps of at most %.3g s: this run steps %.3g s",
                                         loaded.system.max_step, step)
    with cosimulation_running() as keep_going:
        try:
            r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=step), 0.0, stop_time,
                                 output_interval, recorded, progress=lambda t, s: keep_going())
            cause = first_error(loaded.system)
        except MasterError as exc:          # an initialisation a unit refused: the unit's own words
            raise MasterError(first_error(loaded.system) or str(exc)) from None
        finally:
            loaded.system.close()
    return r, loaded, cause


def run_point(ssp: Path, speed: float, parameter_set: str = "baseline", overrides: dict | None = None,
              amplitude_deg: float = IMPULSE_AMPLITUDE_DEG, stop_time: float = DEFAULT_STOP_TIME["impulse"],
              step: float = STUDY_STEP) -> SweepPoint:
    from master.scenarios import Scenario
    start_time = Scenario(name="impulse").start_time
    r, _, _ = _impulse_run(ssp, speed, parameter_set, overrides, amplitude_deg, stop_time, step,
                           ["towball.articulation_angle", "caravan.lateral_acceleration",
                            "caravan.tyre_load_1", "caravan.tyre_load_2"])
    art = r["towball.articulation_angle"]
    keep = r.time >= start_time
    damping, frequency, why = measured_oscillation(r, art, keep)
    least_load, off = caravan_wheel_lift(r)
    return SweepPoint(speed, damping, float(np.max(np.abs(art))),
                      float(np.max(np.abs(r["caravan.lateral_acceleration"]))), r.completed, r.end_reason,
                      amplitude_deg, frequency, least_load, off, why)


def measured_oscillation(r, signal: np.ndarray, keep: np.ndarray) -> tuple[float | None, float | None, str | None]:
    """(D, frequency [Hz], why they are missing) of a run's response after its input: both None,
    with the reason, where the run ended early or the response does not oscillate measurably."""
    if not r.completed:
        return None, None, f"run ended early: {r.end_reason}"
    try:
        damping, frequency = damping_and_frequency(r.time[keep], signal[keep])
    except ValueError as exc:
        return None, None, str(exc)
    return damping, frequency, None


def check_runs(ssp: Path, parameter_set: str = "baseline", overrides: dict | None = None,
               speed: float = 20.0, needs: tuple[str, ...] = ()) -> dict:
    """Load the system and take one step, as each run of a sweep will, before any runs.

    A broken .ssp or a setting no unit accepts (one that only an FMU checks, or one in the .ssp's own
    parameter set), or a system without the units `needs` names, is a ParameterError naming it,
    before anything is run or written. Returns the parameter values the runs apply
    ({component: {parameter: value}})."""
    from master.ssp_archive import SspError, one_line
    from master.units import MasterError
    try:
        r, loaded, cause = _impulse_run(ssp, speed, parameter_set, overrides, IMPULSE_AMPLITUDE_DEG, STUDY_STEP, STUDY_STEP, [])
    except (SspError, OSError) as exc:
        raise ParameterError(one_line(exc)) from None
    except MasterError as exc:
        raise ParameterError(f"initialisation failed: {one_line(exc)}") from None   # (the unit's message)
    missing = [u for u in needs if u not in loaded.system.units]
    if missing:
        raise ParameterError(
            f"{Path(ssp).name} has no {' and no '.join(missing)} (its units: {', '.join(loaded.system.units)}): "
            f"the job measures the articulation of a car and caravan (CarCaravan.ssp); for the car alone, "
            f"`caravan-cosim study car-alone` or `caravan-cosim run --ssp CarAlone.ssp`")
    if not r.completed:
        raise ParameterError(cause or r.end_reason)
    return {comp: {k: (v[1] if isinstance(v, tuple) else v) for k, v in values.items()}
            for comp, values in loaded.parameters.items()}


def caravan_wheel_lift(r) -> tuple[float | None, float]:
    """The caravan's least tyre load [N] over a run and how long [s] a wheel was off the road,
    from its recorded caravan.tyre_load_1/2 (sampled on the run's output grid)."""
    load = np.minimum(r["caravan.tyre_load_1"], r["caravan.tyre_load_2"])
    if len(load) == 0:
        return None, 0.0
    dt = float(np.median(np.diff(r.time))) if len(r.time) > 1 else 0.0
    return float(np.min(load)), float(np.sum(load <= 0.0) * dt)


def run_sweep(ssp: Path, speeds, parameter_set: str = "baseline", overrides: dict | None = None,
              amplitude_deg: float = IMPULSE_AMPLITUDE_DEG, jobs: int = 1, target_g: float | None = None,
              scheduler: str | None = None, done: dict | None = None, on_point=None) -> list[SweepPoint]:
    """run_point for each speed, in speed order; with jobs > 1 or a scheduler on a dask cluster
    (analysis.parallel). With target_g the impulse is sized per speed for that peak caravan
    lateral acceleration. `done` ({speed: SweepPoint}) are not run again; `on_point(point)` is
    called as each run finishes (to write it at once)."""
    from analysis.parallel import executor
    done = dict(done or {})
    todo = [v for v in speeds if v not in done]
    args = [(ssp, v, parameter_set, overrides, amplitude_deg, target_g) for v in todo]
    with executor(jobs, len(args), scheduler) as imap:
        for _, point in imap(_run_point_args, args):
            done[point.speed] = point
            if on_point is not None:
                on_point(point)
    return [done[v] for v in speeds]


def _run_point_args(a):
    import master.units  # noqa: F401  (pythonfmu's exit clean-up in the worker)
    ssp, v, parameter_set, overrides, amplitude_deg, target_g = a
    if target_g is None:
        return run_point(ssp, v, parameter_set, overrides, amplitude_deg)
    return run_point_at_target(ssp, v, target_g, parameter_set, overrides, amplitude_deg)


def summarise(points: list[SweepPoint]) -> dict:
    fit = damping_regression([p.speed for p in points], [p.damping for p in points])
    return {"points": [p.__dict__ for p in points], **{k: v for k, v in fit.items() if k != "note"},
            "regression_note": fit["note"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("--speeds", type=float, nargs="+", default=[15, 20, 25, 30])
    ap.add_argument("--parameter-set", default="baseline")
    ap.add_argument("--set", action="append", default=[], metavar="COMPONENT.PARAMETER=VALUE")
    ap.add_argument("--amplitude", type=float, default=IMPULSE_AMPLITUDE_DEG, help="steering-wheel impulse [deg]")
    ap.add_argument("--ssp", default="build/CarCaravan.ssp")
    ap.add_argument("--target-g", type=float, default=None,
                    help="size the impulse per speed for this peak caravan lateral acceleration [g] "
                         "(the thesis aimed at 0.4 g); default: the fixed --amplitude")
    ap.add_argument("--jobs", type=int, default=1,
                    help="run the speeds in this many processes (Python FMUs hold the GIL: processes, not threads)")
    ap.add_argument("--out", help="write the summary as JSON here")
    args = ap.parse_args(argv)
    from analysis.cli_args import parse_sets
    try:
        overrides = parse_sets(args.set)
    except ValueError as exc:
        print(f"sweep: error: {exc}", file=sys.stderr)
        return 2
    if not Path(args.ssp).exists():
        print(f"sweep: error: SSP file not found: {args.ssp} (run `caravan-cosim build` first)", file=sys.stderr)
        return 2
    if args.jobs < 1:
        print("sweep: error: --jobs must be >= 1", file=sys.stderr)
        return 2
    if args.target_g is not None and not (0.0 < args.target_g < 1.5):
        print("sweep: error: --target-g must be in (0, 1.5) g", file=sys.stderr)
        return 2
    from master.progress import count_bar
    bar, finished = count_bar(sys.stderr.isatty()), []

    def on_point(point) -> None:
        finished.append(point)
        if bar:
            bar(len(finished), len(args.speeds))
    points = run_sweep(Path(args.ssp), args.speeds, args.parameter_set, overrides, args.amplitude, args.jobs,
                       args.target_g, on_point=on_point)
    summary = summarise(points)
    for p in points:
        d = "unstable/none" if p.damping is None else f"{p.damping:.3f}"
        print(f"{p.speed:6.1f} m/s  impulse {p.amplitude_deg:5.1f} deg  damping {d:>8}  peak articulation {math.degrees(p.peak_articulation):6.2f} deg"
              f"  peak caravan a_y {p.peak_caravan_lateral_acceleration / 9.81:5.2f} g"
              f"  caravan wheel off {p.caravan_wheel_off_s or 0.0:4.2f} s  ({p.end_reason})")
    d80 = summary["damping_at_80_kmh"]
    parts = []
    if summary["zero_damping_speed"] is not None:
        parts.append(f"zero-damping speed {summary['zero_damping_speed']:.1f} m/s; damping 0.05 at "
                     f"{summary['speed_at_damping_0.05']:.1f} m/s")
    if d80 is not None:
        parts.append(f"damping at 80 km/h {d80:.3f}")
    if summary["regression_note"]:
        parts.append(summary["regression_note"])
    print("; ".join(parts))
    if args.out:
        Path(args.out).write_text(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
