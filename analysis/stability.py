"""The stability analysis of a car-caravan combination: the main job of the project.

For each speed, the thesis' test (§6.5): a steering-wheel impulse from
steady straight running, co-simulated with the four FMUs, the articulation
angle's amplitude-ratio damping D and frequency; a straight line through
D(v) gives the zero-damping speed v_zd, the speed where D = 0.05 and D at
80 km/h. Beside it, from the physics cores: the eigenvalues of the
linearised combination at each speed (snaking, caravan roll and least
stable lateral mode) and the critical speed where a lateral mode's real
part crosses zero (bracketed root; oscillatory = snaking, divergent =
jack-knife), or the speed it is stable up to. The two measures differ where
the response mixes modes: D includes the forced first peak and averages
over every mode the impulse excites; the eigenvalues see each mode alone
(docs/validation.md).
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from analysis import linear as ln
from analysis.linear import physics_parameters
from analysis.levers import describe_levers, lever_table, plot_levers
from analysis.stabiliser import has_friction, stabiliser_modes, without_friction
from master.scenarios import IMPULSE_AMPLITUDE_DEG
from analysis.sweep import SweepPoint, check_runs, run_sweep, summarise
from vehicle_physics.parameters import ParameterError

EIGEN_RANGE = ln.SEARCH_RANGE    # m/s searched for the critical speed


def eigen_overrides(parameter_set_values: Mapping[str, Any], overrides: Mapping[str, Any],
                    time_domain: bool = False) -> dict:
    """The component.parameter settings of the physics cores for a parameter set plus --set changes.

    `time_domain`: the job also runs the FMUs, which take the settings of their own (start, limits,
    numerics: a max_roll_angle, say); those are theirs, not the linearised analysis' to refuse."""
    out = dict(parameter_set_values)
    out.update(overrides)
    # the initial speed and the driver's test input belong to the time-domain run
    out = {k: v for k, v in out.items() if not k.endswith(".initial_speed") and not k.startswith("driver.")}
    if time_domain:
        out = {k: v for k, v in out.items() if k.partition(".")[2] not in ln.fmu_only_parameters(k.partition(".")[0])}
    return out


def check_parameters(overrides: Mapping[str, Any]) -> None:
    """Raise ParameterError naming an unknown or non-physical parameter, before any run starts."""
    ln.combination(20.0, overrides)


MODES_NOTE = ("least_stable is the lateral mode that decays slowest (the largest real part of its eigenvalue), "
              "the one the articulation's oscillation shows after the impulse and the critical speed follows; "
              "another mode can have a lower damping ratio zeta at a higher frequency and still decay faster, "
              "and where the slowest one changes from one mode to another the curve of its zeta jumps; "
              "'snaking' and 'roll' are the two branches of the snaking band, "
              "named by their shapes (the most articulation, the most caravan roll) at modes_named_at and "
              "followed along the root locus. Where the caravan's roll couples with its yaw, as in Appendix "
              "F's caravan, both carry both motions and the lightly damped one can be the 'roll' branch: "
              "least_stable_is says which it is")


def no_eigenvalues(note: str) -> dict:
    """The `eigen` entry where there are none, saying why."""
    return {"per_speed": None, "critical_speed": None, "kind": None, "stable_up_to": None, "note": note}


def describing_function_analysis(overrides: Mapping[str, Any], speeds: Sequence[float],
                                 swings: Sequence[float | None]) -> dict:
    """With a friction stabiliser, which has no linearisation: per speed the least stable lateral mode
    with its describing function at that speed's largest articulation swing [rad] (analysis.stabiliser)
    beside the mode without it, the swing above which the stabiliser lets go where the combination
    snakes without it, and the critical speed without it."""
    base = without_friction(overrides)
    per_speed = []
    for v, swing in zip(speeds, swings):
        without = ln.least_stable_mode(ln.modes(ln.linearise(ln.combination(v, base))))
        entry: dict[str, Any] = {"speed": v, "least_stable_without_stabiliser": without.as_dict()}
        if swing is None or not swing > 0.0:
            entry["note"] = "no articulation swing to evaluate the describing function at"
        else:
            r = stabiliser_modes(overrides, v, swing)
            a_star = r.limit_cycle_amplitude
            entry.update({"least_stable": r.mode.as_dict(), "swing_deg": math.degrees(swing),
                          "equivalent_damping": r.equivalent_damping,
                          "limit_cycle_amplitude_deg": None if a_star is None else math.degrees(a_star),
                          "verdict": r.verdict()})
        per_speed.append(entry)
    crit = ln.critical_speed_of(base, up_to=max(speeds))
    shown = [(e["speed"], e["least_stable"]) for e in per_speed if "least_stable" in e]
    curve = {"speeds": [v for v, _ in shown], "damping_ratio": [m["damping_ratio"] for _, m in shown],
             "frequency_hz": [m["frequency_hz"] for _, m in shown]}
    if crit["critical_speed"] is not None:
        without = (f"without it the combination snakes from {crit['critical_speed']:.1f} m/s: above that, a swing "
                   f"larger than the one each speed's line names grows, a smaller one is held")
    else:
        without = f"without it {ln.no_crossing_text(crit['stable_up_to'])}: the stabiliser only adds damping"
    note = ("a friction stabiliser has no linearisation: its describing function stands in (analysis.stabiliser), "
            "the least stable mode with a viscous articulation damper that takes out of the run's largest swing "
            f"what the friction takes out; {without}")
    return {"per_speed": per_speed, "critical_speed": None, "kind": None, "stable_up_to": None,
            "without_stabiliser": crit, "curve": curve,
            "curve_label": "ours: ζ of the least stable lateral mode, the stabiliser's describing function "
                           "at the run's largest swing", "note": note}


def eigen_analysis(overrides: Mapping[str, Any], speeds: Sequence[float],
                   swings: Sequence[float | None] | None = None) -> dict:
    """Per speed the snaking, roll and least stable lateral modes; the critical speed; and `curve`,
    the least stable lateral mode's damping ratio at every speed the analysis linearised at (the
    test speeds, the critical-speed scan and its root search), which the plot draws. With a friction
    stabiliser, describing_function_analysis at the runs' largest swings."""
    if has_friction(overrides):
        return describing_function_analysis(overrides, speeds, swings or [None] * len(speeds))
    seen: dict[float, ln.Mode] = {}

    def least(v: float, ms=None) -> ln.Mode:
        if v not in seen:
            seen[v] = ln.least_stable_mode(ms if ms is not None else
                                           ln.modes(ln.linearise(ln.combination(v, overrides))))
        return seen[v]

    linearised: dict[float, list[ln.Mode]] = {}     # the tracking's modes, each speed linearised once
    named = ln.tracked_modes(lambda v: ln.combination(v, overrides), speeds, cache=linearised)
    per_speed = []
    for v, two in zip(speeds, named):
        weakest = least(float(v), linearised[float(v)])
        entry: dict[str, Any] = {"speed": v, "least_stable": weakest.as_dict()}
        if two is not None:
            entry["snaking"] = two["snaking"].as_dict()
            entry["roll"] = two["roll"].as_dict()
            entry["modes_named_at"] = two["named_at"]      # the speed whose shapes gave the two names
            # which branch the least stable mode is: the one the articulation's oscillation shows
            entry["least_stable_is"] = next((k for k in ("roll", "snaking")
                                             if two[k].eigenvalue == weakest.eigenvalue), "another")
        else:
            entry["note"] = "fewer than two oscillatory lateral modes in the snaking band: no roll and snaking modes"
        per_speed.append(entry)
    v_min, v_max, n_scan = ln.search_range(max(speeds))
    scan = [float(v) for v in np.linspace(v_min, v_max, n_scan)]
    crit = ln.critical_speed_of(overrides, least, up_to=max(speeds))
    if crit["critical_speed"] is not None:
        # the scan stops at the first unstable speed: two more of its speeds show the curve past it
        for v in [v for v in scan if v > max(seen)][:2]:
            least(v)
    vs = sorted(seen)
    curve = {"speeds": vs, "damping_ratio": [float(seen[v].damping_ratio) for v in vs],
             "frequency_hz": [float(seen[v].frequency_hz) for v in vs]}
    return {"per_speed": per_speed, **crit, "curve": curve, "modes_note": MODES_NOTE}


POINT_FIELDS = tuple(f.name for f in dataclasses.fields(SweepPoint))    # a journal line's keys


def _points_file(out_dir: Path, ssp: Path, parameter_set: str, overrides: Mapping[str, Any],
                 target_g, amplitude_deg: float = IMPULSE_AMPLITUDE_DEG) -> tuple[Path, str]:
    from analysis.fingerprint import model_fingerprint
    from analysis.sweep import STUDY_STEP
    from master.ssp_archive import ssp_identity
    # what the .ssp runs, not its file's time: the same sources built again resume the job
    stamp = json.dumps({"ssp": ssp_identity(Path(ssp)), "parameter_set": parameter_set,
                        "overrides": sorted(overrides.items()), "target_g": target_g, "amplitude_deg": amplitude_deg,
                        "model": model_fingerprint(), "step": STUDY_STEP})
    return out_dir / "stability_runs.jsonl", stamp


def _point_line(p: SweepPoint) -> str:
    """A finished run as its line of the runs file."""
    return json.dumps({k: getattr(p, k) for k in POINT_FIELDS}) + "\n"


def _aside(path: Path, stamp: str) -> Path:
    """Where the runs of a job with this stamp wait while another job uses `path`."""
    import hashlib
    return path.with_name(f"{path.stem}.{hashlib.sha256(stamp.encode()).hexdigest()[:12]}{path.suffix}")


RESULT_FILES = ("stability.json", "stability.png", "levers.png")     # what a finished job writes beside its runs


def _swap_in_runs_of(path: Path, stamp: str) -> list[str]:
    """Before a job uses the runs file: an earlier job's runs under other settings are put aside
    (not overwritten: started again, that job resumes too), with the results it wrote (so that an
    interrupted job leaves no other job's stability.json beside its runs), and this job's, if put
    aside, come back. Returns the names the earlier job's files were put aside under."""
    aside = []
    if path.exists():
        first = path.read_text().split("\n", 1)[0]
        if first == stamp:
            return aside
        if first:
            os.replace(path, _aside(path, first))
            aside.append(_aside(path, first).name)
            for name in RESULT_FILES:
                if (path.parent / name).exists():
                    os.replace(path.parent / name, _aside(path.parent / name, first))
                    aside.append(_aside(path.parent / name, first).name)
    mine = _aside(path, stamp)
    if mine.exists():
        os.replace(mine, path)
        for name in RESULT_FILES:
            if _aside(path.parent / name, stamp).exists():
                os.replace(_aside(path.parent / name, stamp), path.parent / name)
    return aside


def _read_points(path: Path, stamp: str) -> dict:
    """The runs an earlier, interrupted job with the same settings and model finished."""
    if not path.exists():
        return {}
    lines = path.read_text().splitlines()
    if not lines or lines[0] != stamp:
        return {}
    done = {}
    for line in lines[1:]:
        try:
            rec = json.loads(line)
            # every field, or the run again: a line cut short by an interruption, or one written
            # before a field existed (its value would be lost)
            done[float(rec["speed"])] = SweepPoint(**{k: rec[k] for k in POINT_FIELDS})
        except (ValueError, KeyError, TypeError):
            continue
    return done


def combination_summary(values: Mapping[str, Any]) -> dict:
    """What a weighbridge would say of the combination analysed (`component.parameter` values of the
    physics cores): the caravan's total mass and static ball load, the tow car's mass."""
    from vehicle_physics.car import CarParameters, derive_car
    from vehicle_physics.caravan import CaravanParameters, caravan_statics
    from vehicle_physics.parameters import record_from_mapping

    def record(cls, component):
        return record_from_mapping(cls, {k.partition(".")[2]: v for k, v in values.items()
                                         if k.partition(".")[0] == component}, component)
    car, caravan = record(CarParameters, "car"), record(CaravanParameters, "caravan")
    statics = caravan_statics(caravan)
    car_mass = derive_car(car).total_mass
    # a CoG over the axle carries no load, not a rounding's 1e-12 N (whose sign would call it tail-heavy)
    nose = round(statics.nose_load, 6) + 0.0
    return {"caravan_total_mass_kg": statics.total_mass, "caravan_static_ball_load_n": nose,
            "ball_load_share_of_caravan_weight": nose / (statics.total_mass * caravan.gravity),
            "car_total_mass_kg": car_mass, "caravan_to_car_mass_ratio": statics.total_mass / car_mass}


def describe_combination(c: dict) -> str:
    """The combination in one line, as an owner checks it against the loading rules."""
    line = (f"caravan {c['caravan_total_mass_kg']:.1f} kg, static ball load {c['caravan_static_ball_load_n']:.1f} N "
            f"({100 * c['ball_load_share_of_caravan_weight']:.1f} % of its weight); car {c['car_total_mass_kg']:.1f} kg, "
            f"caravan/car mass ratio {c['caravan_to_car_mass_ratio']:.2f}")
    if c["caravan_static_ball_load_n"] < 0.0:
        line += " (tail-heavy: the caravan lifts the car's tow ball)"
    from analysis.levers import practice_notes
    notes = practice_notes(c)
    if notes:
        line += f" (against towing practice: {'; '.join(notes)})"
    return line


def run_stability(ssp: Path, speeds: Sequence[float], parameter_set: str = "baseline",
                  parameter_set_values: Mapping[str, Any] | None = None, overrides: Mapping[str, Any] | None = None,
                  target_g: float | None = None, jobs: int = 2, scheduler: str | None = None,
                  out_dir: Path | None = None, amplitude_deg: float = IMPULSE_AMPLITUDE_DEG, levers: bool = True,
                  on_resume: Callable[[int, int], None] | None = None,
                  on_set_aside: Callable[[list[str]], None] | None = None,
                  progress: Callable[[int, int], None] | None = None) -> dict:
    """The stability table; with `out_dir`, each finished speed is written to
    out_dir/stability_runs.jsonl at once, and a job started again with the same settings skips them
    (`on_resume(kept, total)` is told how many, where any are; `on_set_aside(names)` the names an
    earlier job's runs and results in out_dir, under other settings, were put aside under);
    `progress(finished, total)` is called as each speed's run finishes."""
    overrides = dict(overrides or {})
    check_parameters(eigen_overrides(parameter_set_values or {}, overrides, time_domain=True))
    # the .ssp's own values, as its runs apply them (another .ssp than the build's may differ), checked
    # by the units once before anything in out_dir is touched
    eig_over = physics_parameters(check_runs(ssp, parameter_set, overrides, float(speeds[0]),
                                             needs=("car", "caravan", "towball")))
    if eig_over is not None:
        check_parameters(eig_over)
    done, fh = {}, None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        path, stamp = _points_file(out_dir, ssp, parameter_set, overrides, target_g, amplitude_deg)
        aside = _swap_in_runs_of(path, stamp)
        if aside and on_set_aside is not None:
            on_set_aside(aside)
        done = _read_points(path, stamp)
        # the runs kept, whole: a line an interruption cut short would glue onto the next one appended
        path.write_text(stamp + "\n" + "".join(_point_line(pt) for pt in done.values()))
        fh = path.open("a")
        kept = sum(1 for v in done if v in speeds)
        if kept and on_resume is not None:
            on_resume(kept, len(speeds))

    finished = [sum(1 for v in done if v in speeds)]

    def record(p):
        if fh is not None:
            fh.write(_point_line(p))
            fh.flush()
        finished[0] += 1
        if progress is not None:
            progress(finished[0], len(speeds))
    try:
        points = run_sweep(ssp, list(speeds), parameter_set, overrides, amplitude_deg, jobs=jobs, target_g=target_g,
                           scheduler=scheduler, done={v: p for v, p in done.items() if v in speeds},
                           on_point=record)
    finally:
        if fh is not None:
            fh.close()
    summary = summarise(points)
    measured = [p.speed for p in points if p.damping is not None]
    vzd = summary.get("zero_damping_speed")
    notes = []
    for p in points:
        if p.damping is not None:
            notes.append(None if not p.caravan_wheel_off_s else
                         f"a caravan wheel left the road for {p.caravan_wheel_off_s:.2f} s: D is measured "
                         f"through that nonlinear event")
        else:
            notes.append(p.damping_note or (f"run ended early: {p.end_reason}" if not p.completed else None))
    out = {
        "speeds": [p.speed for p in points],
        "damping": [p.damping for p in points],
        "frequency_hz": [p.frequency_hz for p in points],
        "impulse_deg": [p.amplitude_deg for p in points],
        "peak_caravan_lateral_acceleration_g": [p.peak_caravan_lateral_acceleration / 9.81 for p in points],
        "least_caravan_tyre_load_n": [p.least_caravan_tyre_load for p in points],
        "caravan_wheel_off_s": [p.caravan_wheel_off_s for p in points],
        "notes": notes,
        "ended_early_at": [p.speed for p in points if not p.completed],     # a roll-over or a failed step
        **large_amplitude(points),
        # an impulse whose swing grows (D < 0): unstable at that amplitude whatever the eigenvalues say
        "swing_grows_at": [p.speed for p in points if p.damping is not None and p.damping < 0.0],
        "zero_damping_speed": vzd,
        # a speed past the highest one with a D is the line's far end, not a measurement
        "zero_damping_speed_extrapolated": None if vzd is None else bool(vzd > max(measured)),
        "reference_damping_speed": summary.get("speed_at_damping_0.05"),
        "damping_at_80kmh": summary.get("damping_at_80_kmh"),
        "parameter_set": parameter_set, "overrides": overrides, "target_g": target_g,
    }
    if summary["regression_note"]:
        out["regression_note"] = _with_growing_swings(summary["regression_note"], out["swing_grows_at"])
    if eig_over is not None:
        out["combination"] = combination_summary(eig_over)
    out["eigen"] = (eigen_analysis(eig_over, [p.speed for p in points], [p.peak_articulation for p in points])
                    if eig_over is not None else
                    no_eigenvalues(f"{Path(ssp).name} is not the project's car-caravan system: no eigenvalues"))
    # the levers move a linearised combination's modes: none with a friction moment
    out["levers"] = (None if not levers or out["eigen"]["per_speed"] is None or has_friction(eig_over) else
                     lever_table(eig_over, out["eigen"]["critical_speed"],
                                 v_range=ln.search_range(max(speeds))[:2]))
    return out


def large_amplitude(points: Sequence[SweepPoint]) -> dict:
    """Where the test's impulse took the combination past the small-angle model: the speeds whose run
    ended in a roll-over (an angle limit, not a diverged state) and those where a caravan wheel left
    the road. A roll-over ends the test before any snaking found above it, so it is said beside them."""
    return {"rolled_over_at": [p.speed for p in points if not p.completed and "roll-over, run stopped" in p.end_reason],
            "wheel_lift_at": [p.speed for p in points if p.caravan_wheel_off_s]}


def write_stability(out_dir: Path, result: dict, title: str = "") -> None:
    """stability.json and stability.png, each written beside and moved into place when complete."""
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = out_dir / "stability.json.part"
    tmp.write_text(json.dumps(result, indent=2, allow_nan=False, default=_json_default) + "\n")
    os.replace(tmp, out_dir / "stability.json")
    plot_stability(out_dir / "stability.png", result, title)
    if result.get("levers"):
        plot_levers(out_dir / "levers.png", result["levers"], title)


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def plot_stability(path: Path, result: dict, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from master.results import save_figure, wrapped_title
    speeds = np.asarray(result["speeds"], float)
    d = [np.nan if x is None else x for x in result["damping"]]
    fig, ax = plt.subplots(figsize=(7, 4.6))
    ax.plot(speeds, d, "o", color="C0", label="ours: D of the impulse (co-simulation)")
    for v, x, off in zip(speeds, d, result.get("caravan_wheel_off_s") or [None] * len(d)):
        if off and not math.isnan(x):
            ax.annotate("wheel lift", (v, x), xytext=(4, 2), textcoords="offset points", fontsize=6, color="C0",
                        va="bottom")
    ok = [(v, x) for v, x in zip(speeds, d) if not math.isnan(x)]
    v_hi = float(max(speeds.max() + 10.0, EIGEN_RANGE[0] + 5))
    vzd = result.get("zero_damping_speed")
    if len(ok) >= 2:
        c2, c1 = np.polyfit([o[0] for o in ok], [o[1] for o in ok], 1)
        if vzd is not None and speeds.max() < vzd < 100.0:
            v_hi = max(v_hi, vzd + 5.0)
        vv = np.linspace(speeds.min() - 2.0, v_hi, 50)
        ax.plot(vv, c1 + c2 * vv, "-", color="C0", lw=1, label="straight-line fit (thesis §6.5)")
        if vzd is not None and 0.0 < vzd < v_hi:
            ax.axvline(vzd, color="C0", ls=":", lw=1)
            ax.annotate(f"v_zd {vzd:.1f} m/s (fit" + (", extrapolated)" if result.get(
                "zero_damping_speed_extrapolated") else ")"), (vzd, 0.02), fontsize=8, color="C0", rotation=90,
                        va="bottom")
    rolled = result.get("rolled_over_at") or []
    if rolled:          # no D there: the test ended first, which the picture must not leave out
        ax.plot(rolled, [0.0] * len(rolled), "x", color="k", ms=8, mew=2,
                label="ours: the impulse rolled the combination over (no D)")
    eig = result.get("eigen") or {}
    vc = eig.get("critical_speed")
    if vc is not None and vc < 100.0:
        v_hi = max(v_hi, vc + 5.0)          # the crossing on the plot, not past its edge
    if eig.get("curve"):
        lo = max(EIGEN_RANGE[0], speeds.min() - 5.0)
        # a non-oscillatory least stable mode (ζ 1 by definition, at 0 Hz) leaves a gap, not a jump to 1
        pts = [(v, z if f > 0.0 else np.nan) for v, z, f in zip(eig["curve"]["speeds"], eig["curve"]["damping_ratio"],
                                                                  eig["curve"]["frequency_hz"]) if lo <= v <= v_hi]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], ".-", color="C3", lw=1.5, ms=3,
                label=eig.get("curve_label", "ours: ζ of the least stable lateral mode (eigenvalues)"))
        # where the curve's mode is another branch's, as the console says: between the two test speeds,
        # at the curve's largest jump of frequency there (the midpoint where it has no point between)
        cv, cf = eig["curve"]["speeds"], eig["curve"]["frequency_hz"]
        for v, (here, before, v_before) in branch_changes(result).items():
            steps = [(abs(cf[i + 1] - cf[i]), 0.5 * (cv[i] + cv[i + 1])) for i in range(len(cv) - 1)
                     if v_before <= cv[i] and cv[i + 1] <= v]
            at = max(steps)[1] if steps else 0.5 * (v + v_before)
            ax.axvline(at, color="C3", ls=":", lw=0.8)
            ax.annotate(f"{before} → {here} branch", (at, 0.98), xycoords=("data", "axes fraction"),
                        fontsize=7, color="C3", rotation=90, va="top", ha="right")
        if vc is not None and vc <= v_hi:
            ax.axvline(vc, color="C3", ls="--", lw=1)
            ax.annotate(f"critical {vc:.1f} m/s ({eig.get('kind')})", (vc, 0.02), fontsize=8, color="C3",
                        rotation=90, va="bottom")
    if eig.get("per_speed") is not None and vc is None and eig.get("stable_up_to") is not None:
        # what the plot's fit line may seem to say otherwise: the eigenvalues' verdict, on the plot
        ax.text(0.01, 0.99, f"eigenvalues: no lateral mode crosses zero up to {eig['stable_up_to']:.0f} m/s",
                transform=ax.transAxes, fontsize=7, color="C3", va="top")
    for v in swing_grows_below_critical(result):
        x = d[list(speeds).index(v)]
        ax.annotate("swing grows", (v, x), xytext=(4, -2), textcoords="offset points", fontsize=6, color="C0",
                    va="top")
    from analysis.studies import load_studies, thesis_case
    tables = load_studies()
    found = (thesis_case(result.get("overrides") or {}, tables)
             if result.get("parameter_set", "baseline") == "baseline" else None)
    if found is not None:      # the thesis ran this very caravan: its row, beside its default's
        study, case = found
        ax.plot(tables.speeds, case.thesis_damping, "D", mfc="none", color="0.2",
                label=f"thesis, {study.quantity.split(' [')[0]} {case.value:g} (table {study.table})")
        for v, x in zip(tables.speeds, case.thesis_damping):
            if math.isnan(x):           # the thesis' "unstable": said where its mark would be
                ax.annotate("thesis: unstable", (v, 0.0), fontsize=7, color="0.2", rotation=90, va="bottom")
    if found is not None or (not result.get("overrides") and result.get("parameter_set", "baseline") in THESIS_CARAVAN_SETS):
        # the thesis' baseline beside its own cases; a design of one's own is not the thesis' caravan, and
        # its row on that plot was read as the design's
        ax.plot(tables.speeds, tables.default_damping, "s", mfc="none", color="0.4",
                label="thesis, default caravan (table 6.3)")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.axvline(80 / 3.6, color="0.7", lw=0.8)
    ax.axvline(100 / 3.6, color="0.7", lw=0.8)
    y0 = ax.get_ylim()[0]
    ax.text(80 / 3.6, y0, " 80 km/h", fontsize=7, color="0.5", va="bottom")
    ax.text(100 / 3.6, y0, " 100 km/h", fontsize=7, color="0.5", va="bottom")
    ax.set_xlabel("speed [m/s]")
    ax.set_ylabel("articulation damping D, damping ratio ζ [-]")
    ax.set_title(wrapped_title(title or "articulation-angle damping against speed", 80), fontsize=9)
    ax.grid(True, alpha=0.3)
    # below the axes: inside, the speed lines' labels (critical, v_zd), which rise from the bottom, ran under it
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, frameon=False)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


#: the parameter sets that are the thesis' default caravan (Appendix F's, and its program's reading):
#: its table 6.3 is drawn beside them; the load conditions and one's own designs are other caravans
THESIS_CARAVAN_SETS = ("baseline", "thesis-program")


def branch_changes(result: dict) -> dict[float, tuple[str, str, float]]:
    """The test speeds at which the least stable mode is on another branch (roll, snaking) than at
    the test speed before: speed -> (its branch, the branch before, the speed before)."""
    changes, previous = {}, None
    for e in (result.get("eigen") or {}).get("per_speed") or []:
        here = e.get("least_stable_is")
        if here and previous and here != previous[1]:
            changes[e["speed"]] = (here, previous[1], previous[0])
        if here:
            previous = (e["speed"], here)
    return changes


def describe(result: dict) -> list[str]:
    """The lines the command prints."""
    lines = [describe_combination(result["combination"])] if result.get("combination") else []
    # beside each impulse's D, the least stable lateral mode there: the two measures side by side
    least = {e["speed"]: e.get("least_stable") for e in (result["eigen"].get("per_speed") or [])}
    held = {e["speed"]: e.get("limit_cycle_amplitude_deg") for e in (result["eigen"].get("per_speed") or [])}
    changes = branch_changes(result)
    sized = result.get("target_g") is not None
    impulses = result.get("impulse_deg") or [None] * len(result["speeds"])
    peaks = result.get("peak_caravan_lateral_acceleration_g") or [None] * len(result["speeds"])
    for v, d, f, n, a, g in zip(result["speeds"], result["damping"], result["frequency_hz"], result["notes"],
                                impulses, peaks):
        ds = f"D {d:.3f}" if d is not None else "D -    "
        fs = f", {f:.2f} Hz" if f is not None else ""
        if sized and a is not None:      # the impulse --target-g chose at this speed, and what it reached
            fs += f", impulse {a:.0f} deg" + (f" for {g:.2f} g" if g is not None else "")
        md = least.get(v)
        ms = ("" if not md else
              f"  | least stable mode zeta {md['damping_ratio']:.3f}, {md['frequency_hz']:.2f} Hz"
              if md["frequency_hz"] > 0.0 else      # a real root: ζ 1 says nothing of its margin
              f"  | least stable mode non-oscillatory, real part {md['real_part']:+.3f} 1/s")
        if held.get(v) is not None:      # a stabiliser on a combination that snakes without it
            ms += f" (the stabiliser holds swings below {held[v]:.1f} deg)"
        if v in changes:      # the answer is another mode's from here on
            here, before, v_before = changes[v]
            ms += f" ({here} branch; the {before} branch at {v_before:g} m/s)"
        lines.append(f"{v:6.1f} m/s  {ds}{fs}{ms}" + (f"  ({n})" if n else ""))
    rolled, lifted = result.get("rolled_over_at") or [], result.get("wheel_lift_at") or []
    if rolled or lifted:
        said = [f"rolled the combination over at {_speeds(rolled)}" if rolled else "",
                f"lifted a caravan wheel at {_speeds(lifted)}" if lifted else ""]
        lines.append("large amplitude: the impulse " + " and ".join(x for x in said if x)
                     + (" (a roll-over ends the test before any snaking found above it)" if rolled else
                        " (D there is measured through wheel lift)"))
    # the eigenvalues' verdict first: the straight-line fit below is the thesis' measure of a test
    vzd = result.get("zero_damping_speed")
    eig = result["eigen"]
    if eig.get("note"):
        lines.append(eig["note"])
    elif eig.get("critical_speed") is not None:
        lines.append(f"eigenvalues: {eig['kind']} instability from {eig['critical_speed']:.1f} m/s "
                     f"({3.6 * eig['critical_speed']:.0f} km/h, {eig['frequency_hz']:.2f} Hz)")
    else:
        lines.append(f"eigenvalues: {ln.no_crossing_text(eig['stable_up_to'])}")
    grows = swing_grows_below_critical(result)
    if grows:
        crit = eig.get("critical_speed")
        zetas = {e["speed"]: (e.get("least_stable") or {}).get("damping_ratio") for e in eig.get("per_speed") or []}
        said = ", ".join(f"{zetas[v]:.3f}" for v in grows if zetas.get(v) is not None)
        lines.append(f"large amplitude: the impulse's swing grew (D < 0) at {_speeds(grows)}, where the linearised "
                     f"combination is damped (least stable mode zeta {said}; " + (
                         f"its critical speed is {crit:.1f} m/s" if crit is not None
                         else "no mode crosses zero") + "): an instability of large "
                     "swings, which straight running's eigenvalues do not show; the critical speed holds for small "
                     "disturbances only (a smaller impulse, --amplitude, tells the two apart)")
    if vzd is not None:
        d80 = result["damping_at_80kmh"]
        measured = max(v for v, d in zip(result["speeds"], result["damping"]) if d is not None)
        where = []
        if result.get("zero_damping_speed_extrapolated"):
            where.append(f"extrapolated {vzd - measured:.1f} m/s past the highest speed with a D, {measured:g} m/s")
        if rolled and vzd > min(rolled):
            where.append(f"above the {min(rolled):g} m/s where the impulse rolled the combination over")
        no_crossing = eig.get("critical_speed") is None and eig.get("stable_up_to") is not None \
            and vzd < eig["stable_up_to"] and not eig.get("note")
        # where no mode crosses, the line's zero is not the combination's: said so beside its number
        where.insert(0, f"no critical speed: no mode's damping reaches zero below {eig['stable_up_to']:g} m/s"
                     if no_crossing else "straight-line fit")
        lines.append("thesis' measure: " + (f"the straight line through D reaches zero at {vzd:.1f} m/s, its "
                                            "zero-damping speed (" if no_crossing else f"zero-damping speed {vzd:.1f} m/s (")
                     + "; ".join(where) + f"), D = 0.05 at {result['reference_damping_speed']:.1f} m/s"
                     + (f", D at 80 km/h {d80:.3f}" if d80 is not None else ""))
        rises = _damping_rises(result)
        if rises:
            lines.append(f"  (D does not fall with speed: {rises}; a straight line through it is no trend, "
                         "and designs ranked by it can come out the wrong way round)")
        lines.append("  (the fit follows the impulse D, which its forced first peak lifts most at low speed: "
                     "compare designs by the least stable mode's zeta at a speed or by the critical speed)")
    if result.get("regression_note"):
        lines.append(result["regression_note"])
    if eig.get("per_speed") is not None:
        # the one thing every answer here inherits, said where the answer is read
        lines.append(f"  ({ln.known_disagreement(result.get('parameter_set', 'baseline'))})")
    if result.get("levers"):
        lines.extend(describe_levers(result["levers"]))
    return lines


#: how analysis.damping.damping_regression says a D that does not fall (tests/test_stability_command.py
#: holds the two together; the damping measure itself is part of the model's fingerprint)
NO_FALL = "damping does not fall with speed: no zero-damping speed"


def _with_growing_swings(note: str, grows: Sequence[float]) -> str:
    """The fit's note, where D does not fall but is below zero somewhere: said as the instability it
    is, not as a mere absence of a zero-damping speed."""
    if not grows or not note.startswith(NO_FALL):
        return note
    return (f"D is below zero (the swing grows) at {', '.join(f'{v:g}' for v in grows)} m/s: the combination is "
            "unstable there, and with D not falling across the speeds measured the line gives no zero-damping "
            "speed" + note[len(NO_FALL):])


#: the least damping ratio at which a growing swing is said to be the swing's size, not the estimate's
#: scatter: near a crossing the D of a few peaks and the mode's ζ differ by about 0.02
CLEARLY_DAMPED = 0.01


def swing_grows_below_critical(result: dict) -> list[float]:
    """The test speeds where the impulse's swing grew (D < 0) although the eigenvalues find the
    combination clearly damped there (its least stable mode's ζ above CLEARLY_DAMPED)."""
    eig = result.get("eigen") or {}
    if "without_stabiliser" in eig:     # a friction stabiliser's describing function: no linearisation
        return []
    least = {e["speed"]: e.get("least_stable") for e in eig.get("per_speed") or []}
    return [v for v in result.get("swing_grows_at") or []
            if least.get(v) and least[v]["frequency_hz"] > 0.0 and least[v]["damping_ratio"] > CLEARLY_DAMPED]


def _damping_rises(result: dict) -> str:
    """Where the impulse D rises from one measured speed to the next, said with the wheel lift that
    explains it where there was one ('' where D falls throughout)."""
    measured = [(v, d) for v, d in zip(result["speeds"], result["damping"]) if d is not None]
    lifted = set(result.get("wheel_lift_at") or [])
    said = [f"{d0:.3f} at {v0:g} m/s, {d1:.3f} at {v1:g} m/s"
            + (" (a caravan wheel left the road there)" if v1 in lifted else "")
            for (v0, d0), (v1, d1) in zip(measured, measured[1:]) if d1 > d0]
    return "; ".join(said)


def _speeds(speeds: Sequence[float]) -> str:
    return (", ".join(f"{v:g}" for v in speeds[:-1]) + " and " if len(speeds) > 1 else "") + f"{speeds[-1]:g} m/s"


__all__ = ["run_stability", "write_stability", "describe", "eigen_overrides", "ParameterError"]
