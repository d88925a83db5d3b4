"""`caravan-cosim stability`, `map`, `levers`, `study` and `report`: the analyses (package
`analysis`) on the command line."""
from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
import time
from pathlib import Path

from master.progress import count_bar
from caravan_cosim.common import (UserError, _changes, _names_listed, _parameter_sets, _refused,
                                  _resumed, _say_if_kmh_meant, _speed_list, _ssp_path, _warn_atypical)


def stability(args: argparse.Namespace) -> int:
    from analysis.cli_args import changes_text
    from analysis.parallel import SchedulerError
    from analysis.stability import describe, run_stability, write_stability
    from vehicle_physics.parameters import ParameterError
    from master.scenarios import MAX_STEERING_WHEEL_DEG
    from master.units import MasterError

    speeds = _speed_list(args.speeds)
    if args.target_g is not None and not (0.0 < args.target_g < 1.5):
        raise UserError("--target-g must be in (0, 1.5) g")
    if not (math.isfinite(args.amplitude) and 0.0 < args.amplitude <= MAX_STEERING_WHEEL_DEG):
        raise UserError(f"--amplitude must be in (0, {MAX_STEERING_WHEEL_DEG:g}] deg, got {args.amplitude:g}")
    if args.jobs < 1:
        raise UserError("--jobs must be >= 1")
    # the job runs the FMUs too: their own settings (a max_roll_angle) go to those runs, from a file as from --set
    overrides, origins = _changes(args, fmu_settings=True)
    _warn_each_moved_alone(overrides, origins)
    sets = _parameter_sets(args.parameter_set)
    ssp = _ssp_path(args.ssp, check_build=True)
    t0 = time.perf_counter()
    try:
        result = run_stability(ssp, speeds, args.parameter_set, sets[args.parameter_set], overrides,
                               args.target_g, args.jobs, args.scheduler, out_dir=Path(args.out),
                               amplitude_deg=args.amplitude, on_resume=_resumed(args.out, "speeds"),
                               progress=count_bar(not args.quiet and sys.stderr.isatty()),
                               on_set_aside=lambda names: print(
                                   f"{args.out} held a job of other settings or another model: its files are "
                                   f"set aside as {', '.join(names)} (started again, that job resumes from them)"))
    except (ParameterError, SchedulerError, MasterError) as exc:   # MasterError: a trim a unit refused
        raise _refused(exc, origins) from None
    title = f"stability, parameter set {args.parameter_set}{changes_text(overrides)}"
    from master.interrupts import uninterrupted
    try:
        with uninterrupted():       # stability.json, stability.png and levers.png are one result
            write_stability(Path(args.out), result, title)
    except OSError as exc:
        raise UserError(f"cannot write the output directory {args.out}: {exc}") from None
    for line in describe(result):
        print(line)
    print(f"wrote {Path(args.out) / 'stability.json'} and stability.png{', levers.png' if result.get('levers') else ''} ({time.perf_counter() - t0:.1f} s)")
    if all(d is None for d in result["damping"]) and result["ended_early_at"]:
        # nothing was measured because the model ended the runs: not a completed job (exit 3)
        print("no speed gave a damping: the runs ended early (a roll-over or a failed step; see the notes above)",
              file=sys.stderr)
        return 3
    return 0


def stability_map(args: argparse.Namespace) -> int:
    from analysis.cli_args import changes_text
    from analysis.parallel import SchedulerError
    from analysis.linear import known_disagreement
    from analysis.stability import eigen_overrides
    from analysis.stability_map import V_RANGE, Axis, parameter_value, plot_map, run_map
    from vehicle_physics.parameters import ParameterError
    from master.units import MasterError

    if args.jobs < 1:
        raise UserError("--jobs must be >= 1")
    sets = _parameter_sets(args.parameter_set)
    given, origins = _changes(args)
    try:
        x, y = Axis.parse(args.x), Axis.parse(args.y)
    except ParameterError as exc:
        raise UserError(" ".join(str(exc).split())) from None
    own = {}        # a file's value of an axis' parameter: the axis moves it, as a parameter set's
    for option, axis in (("--x", x), ("--y", y)):
        for end in sorted({axis.values[0], axis.values[-1]}):       # a grid typed in mm, say
            _warn_atypical({axis.parameter: end}, {axis.parameter: option})
        if origins.get(axis.parameter) == "--set":
            raise UserError(f"--set {axis.parameter}: it is the map's {option} axis, which sets it at every point")
        if axis.parameter in given:
            own[axis.parameter] = given.pop(axis.parameter)
        _warn_moved_alone(axis.parameter, option)
    base = eigen_overrides(sets[args.parameter_set], given)
    out = Path(args.out)
    t0 = time.perf_counter()
    try:
        rows = run_map(x, y, base, out, args.jobs, progress=count_bar(not args.quiet and sys.stderr.isatty()),
                       scheduler=args.scheduler, on_resume=_resumed(out, "points"))
    except (ParameterError, SchedulerError, MasterError) as exc:   # MasterError: a trim a unit refused
        raise _refused(exc, origins) from None
    except OSError as exc:
        raise UserError(f"cannot write the output directory {out}: {exc}") from None
    plot_map(out / "map.png", x, y, rows, f"critical speed, parameter set {args.parameter_set}{changes_text(given)}",
             tuple(float(own[a.parameter]) if a.parameter in own else parameter_value(a.parameter, base)
                   for a in (x, y)))
    crit = [r["critical_speed"] for r in rows if r["critical_speed"] is not None]
    # stable, but only as far as the car's trim reaches (its note says why), not to the range's end
    short = [r for r in rows if r["critical_speed"] is None
             and (r["stable_up_to"] is None or r["stable_up_to"] < V_RANGE[1])]
    top = f"without a crossing up to {V_RANGE[1]:g} m/s (the top of the range searched)"
    ends = sorted({f"{min(crit):.1f}", f"{max(crit):.1f}"}, key=float) if crit else []
    span = " to ".join(ends)      # one value where every crossing rounds alike
    parts = [f"{len(crit)} with a critical speed, {span} m/s" if crit else "",
             f"{len(rows) - len(crit) - len(short)} {top}" if len(rows) - len(crit) - len(short) else ""]
    if short:
        reach = [r["stable_up_to"] for r in short if r["stable_up_to"] is not None]
        parts.append(f"{len(short)} stable only as far as the car runs straight"
                     + (f" ({min(reach):g}{'' if min(reach) == max(reach) else f' to {max(reach):g}'} m/s; "
                        f"map.csv says why)" if reach else " (map.csv says why)"))
    heavy = sum(1 for r in rows if r["ball_load_n"] is not None and r["ball_load_n"] < 0.0)
    if heavy:
        parts.append(f"{heavy} tail-heavy (a ball load below zero; map.csv)")
    print(f"{len(rows)} points: " + ", ".join(p for p in parts if p))
    print(f"  ({known_disagreement(args.parameter_set)})")
    print(f"wrote {out / 'map.csv'} and map.png ({time.perf_counter() - t0:.1f} s)")
    return 0


def _warn_each_moved_alone(overrides: dict[str, object], origins: dict[str, str]) -> None:
    """_warn_moved_alone for each number the user gave (one that is none is refused, and only said so)."""
    for key, value in overrides.items():
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            _warn_moved_alone(key, origins.get(key, "--set"), _given_with(key, origins))


def _given_with(key: str, origins: dict[str, str]) -> list[str]:
    """The settings given where `key` is (the same file, or --set): a --set over a file's combination
    moves its parameter alone against that combination's others, though the file sets them."""
    def where(k: str) -> str:
        return origins.get(k, "--set").split(" line ")[0]
    return [k for k in origins if where(k) == where(key)]


def _warn_moved_alone(parameter: str, option: str, also_set=()) -> None:
    """A map axis or a setting that a lever moves together with others (a mass with its inertias),
    moved alone (none of the others in `also_set`): that answers another question (a heavier, more
    compact body); said once, naming the lever."""
    from analysis.levers import load_levers
    for lever in load_levers().levers:
        if lever.scale[:1] == (parameter,) and len(lever.scale) > 1 and not set(lever.scale[1:]) & set(also_set):
            others = ", ".join(k for k in lever.scale if k != parameter)
            logging.getLogger("caravan_cosim").warning(
                "%s", f"{option} {parameter} moves it alone, with {others} held; the lever "
                      f"'{lever.label}' moves them together")
            return


def levers(args: argparse.Namespace) -> int:
    import dataclasses
    from analysis.cli_args import changes_text
    from analysis.levers import describe_levers, lever_table, load_levers, plot_levers
    from analysis.linear import critical_speed_of, known_disagreement, no_crossing_text, search_range
    from analysis.stability import (EIGEN_RANGE, check_parameters, combination_summary, describe_combination,
                                    eigen_overrides)
    from vehicle_physics.equilibrium import EquilibriumError
    from vehicle_physics.parameters import ParameterError

    settings = load_levers()
    if args.speed is not None:
        lowest = EIGEN_RANGE[0]
        if not (math.isfinite(args.speed) and args.speed >= lowest):
            raise UserError(f"--speed must be >= {lowest:g} m/s (the linearised analysis' lowest speed), "
                            f"got {args.speed:g}")
        settings = dataclasses.replace(settings, speed=args.speed)
    if args.step is not None:
        if not (math.isfinite(args.step) and 0.0 < args.step < 0.5):
            raise UserError(f"--step must be in (0, 0.5), a fraction of each quantity (0.1: 10 %), got {args.step:g}")
        settings = dataclasses.replace(settings, step=args.step)
    overrides, origins = _changes(args)
    _warn_each_moved_alone(overrides, origins)
    sets = _parameter_sets(args.parameter_set)
    base = eigen_overrides(sets[args.parameter_set], overrides)
    t0 = time.perf_counter()
    v_min, v_max, _ = search_range(settings.speed)       # the search reaches the levers' speed
    try:
        check_parameters(base)
        found = critical_speed_of(base, up_to=settings.speed)
        crit = found["critical_speed"]
        table = lever_table(base, crit, settings, v_range=(v_min, v_max))
    except ParameterError as exc:
        raise _refused(exc, origins) from None
    except EquilibriumError as exc:      # no steady straight running to linearise about
        said = f"--speed {settings.speed:g}" if args.speed is not None else f"the levers' speed {settings.speed:g} m/s"
        raise UserError(f"{said}: {exc}") from None
    if found.get("note"):
        table["note"] = found["note"]
        if crit is None:              # the search ended where the car stops running straight
            table["stable_up_to"] = found["stable_up_to"]
    if args.speed is not None:
        _say_if_kmh_meant([args.speed])     # after the analysis: a refused speed is one line
    title = f"parameter set {args.parameter_set}{changes_text(overrides)}"
    out = Path(args.out)
    table = {"parameter_set": args.parameter_set, "overrides": overrides,
             "combination": combination_summary(base), **table}
    try:
        out.mkdir(parents=True, exist_ok=True)
        from master.interrupts import uninterrupted
        with uninterrupted():       # levers.json and levers.png are one result
            tmp = out / "levers.json.part"
            tmp.write_text(json.dumps(table, indent=2, allow_nan=False) + "\n")
            os.replace(tmp, out / "levers.json")
            plot_levers(out / "levers.png", table, title)
    except OSError as exc:
        raise UserError(f"cannot write the output directory {out}: {exc}") from None
    print(describe_combination(table["combination"]))
    print(("critical speed " + f"{crit:.1f} m/s ({3.6 * crit:.0f} km/h"
           + (f", {found['frequency_hz']:.2f} Hz" if found.get("frequency_hz") else "") + ")"
           + (f" ({found['note']})" if found.get("note") else "")
           if crit is not None else found.get("note")
           or no_crossing_text(v_max)))
    print(f"  ({known_disagreement(args.parameter_set)})")
    for line in describe_levers(table):
        print(line)
    print(f"wrote {out / 'levers.json'} and levers.png ({time.perf_counter() - t0:.1f} s)")
    return 0


def _study_context(args: argparse.Namespace):
    """--parameter-set and --set of `study` and `report`, checked (one line for a bad name or value)."""
    from analysis.stability import check_parameters, eigen_overrides
    from analysis.study_run import StudyContext
    from vehicle_physics.parameters import ParameterError
    overrides, origins = _changes(args)
    sets = _parameter_sets(args.parameter_set)
    eigen_base = eigen_overrides(sets[args.parameter_set], overrides)
    try:
        check_parameters(eigen_base)
    except ParameterError as exc:
        raise _refused(exc, origins) from None
    context = StudyContext(args.parameter_set, tuple(sorted(overrides.items())), tuple(sorted(eigen_base.items())))
    return context, origins


def study(args: argparse.Namespace) -> int:
    from analysis.parallel import SchedulerError
    from analysis.study_run import NO_EIGEN_METHOD, plot_study, run_study, study_names
    from vehicle_physics.parameters import ParameterError
    from master.units import MasterError

    if args.list:
        for name, line in study_names().items():
            print(f"{name:15s} {line}")
        return 0
    if not args.name:
        raise UserError("name a study (caravan-cosim study --list names them)")
    if args.name not in study_names():
        from master.suggest import did_you_mean
        raise UserError(f"unknown study {args.name!r}{did_you_mean(args.name.replace('_', '-'), study_names())} "
                        "(caravan-cosim study --list names them)")
    if args.jobs < 1:
        raise UserError("--jobs must be >= 1")
    if args.name in NO_EIGEN_METHOD and args.method == "eigen":
        raise UserError(f"the {args.name} study needs --method time (a large, nonlinear run has no eigenvalues)")
    context, origins = _study_context(args)
    from analysis.cli_args import changes_text
    from analysis.studies import load_studies, refused_change
    st = load_studies().studies.get(args.name)        # (the §6.4 and chapter-7 runs are not tables)
    refused = refused_change(st, dict(context.overrides), args.parameter_set,
                             _parameter_sets(args.parameter_set)[args.parameter_set], origins) if st else None
    if refused:
        raise UserError(refused)
    about = f"parameter set {args.parameter_set}{changes_text(dict(context.overrides))}; method {args.method}"
    print(f"study {args.name} ({about})")
    if context.overrides:       # the thesis' columns stay: what its own caravan gave, for a comparison
        print("  (the thesis' D beside ours is its own caravan's, Appendix F's, not this combination's)")
    ssp = _ssp_path(args.ssp, check_build=True) if args.method == "time" else None
    out = Path(args.out or f"out/study-{args.name}")
    t0 = time.perf_counter()
    try:
        rows = run_study(args.name, args.method, out, ssp, args.jobs,
                         progress=count_bar(not args.quiet and sys.stderr.isatty()), scheduler=args.scheduler,
                         context=context, on_resume=_resumed(out, "cases"))
    except (ParameterError, SchedulerError, MasterError) as exc:   # MasterError: a trim a unit refused
        raise UserError(" ".join(str(exc).split())) from None
    except OSError as exc:
        raise UserError(f"cannot write the output directory {out}: {exc}") from None
    plot_study(out / "study.png", args.name, rows, about, changed=bool(context.overrides))
    print(f"  (D: the thesis' amplitude-ratio damping of the impulse, {'co-simulated' if args.method == 'time' else 'linearised'}"
          "; zeta: the least stable lateral mode's damping ratio; they differ where modes mix: docs/validation.md)")
    for r in rows:
        d = f"{float(r['damping']):.3f}" if r["damping"] else "  -  "
        z = f"{float(r['eigen_damping']):.3f}" if r["eigen_damping"] else "  -  "
        th = r["thesis_damping"] or r["thesis_note"]
        print(f"{r['series']:>22s} {float(r['value']):9g} {float(r['speed']):5g} m/s  D {d}  zeta {z}   thesis {th}"
              + (f"\n{'':>24s}({r['note']})" if r.get("note") else ""))   # a roll-over, a wheel lift: what D is
    # the question the D table answers only through a straight line: at what speed each case snakes
    from analysis.study_run import case_critical_speeds, critical_speed_text, write_case_critical_speeds
    critical = case_critical_speeds(args.name, context)
    from analysis.stabiliser import has_friction
    if has_friction(dict(context.eigen_base)) and args.name in load_studies().studies:
        print("  critical speed: none from the eigenvalues with a friction stabiliser (it has no linearisation; "
              "`stability` gives its describing function)")
    if critical:
        write_case_critical_speeds(out / "critical_speeds.csv", critical)
        print("  critical speed (eigenvalues), beside the thesis' zero-damping speed for its caravan:")
        for r in critical:
            print(f"{r['series']:>22s} {float(r['value']):9g}  {critical_speed_text(r)}   "
                  f"thesis {r['thesis_zero_damping_speed']:g} m/s")
    print(f"wrote {out / 'study.csv'}" + (", critical_speeds.csv" if critical else "")
          + f" and study.png ({time.perf_counter() - t0:.1f} s)")
    return 0


def report(args: argparse.Namespace) -> int:
    from analysis.parallel import SchedulerError
    from analysis.report import write_report
    from analysis.study_run import TIME_ONLY, study_names
    from vehicle_physics.parameters import ParameterError
    from master.units import MasterError

    names = study_names()
    if args.only:
        args.only = _names_listed(args.only)
    unknown = [n for n in (args.only or []) if n not in names]
    if unknown:
        from master.suggest import did_you_mean
        raise UserError(f"unknown study {unknown[0]!r}{did_you_mean(unknown[0].replace('_', '-'), names)} "
                        "(caravan-cosim study --list names them)")
    if args.jobs < 1:
        raise UserError("--jobs must be >= 1")
    context, origins = _study_context(args)
    from analysis.studies import load_studies, refused_change
    named = _parameter_sets(args.parameter_set)[args.parameter_set]
    refused = {name: why for name, st in load_studies().studies.items() if name in (args.only or names)
               for why in [refused_change(st, dict(context.overrides), args.parameter_set, named, origins)] if why}
    if refused:                # tables the report would label falsely: all of them said at once
        why = next(iter(refused.values()))
        others = [n for n in (args.only or names) if n not in refused]
        raise UserError(f"{why}; the studies that cannot run on this combination: {', '.join(refused)} "
                        f"(the others: --only {','.join(others)})")
    from analysis.validation_page import REPORT
    if context.stamp and Path(args.out).resolve() == REPORT.resolve():
        raise UserError(f"--out {args.out} holds the baseline's report: give another --out for "
                        f"--parameter-set {args.parameter_set} / --set")
    needs_time = args.method == "time" or bool(set(TIME_ONLY) & set(args.only or names))
    ssp = _ssp_path(args.ssp, check_build=True) if needs_time else None
    t0 = time.perf_counter()
    try:
        shown = not args.quiet and sys.stderr.isatty()
        path = write_report(Path(args.out), args.method, ssp, args.jobs, args.only, args.scheduler, context,
                            progress=lambda name: count_bar(shown, label=name))
    except (ParameterError, SchedulerError, MasterError) as exc:   # MasterError: a trim a unit refused
        raise UserError(" ".join(str(exc).split())) from None
    except OSError as exc:
        raise UserError(f"cannot write the output directory {args.out}: {exc}") from None
    score_line = next((ln for ln in path.read_text().splitlines() if ln.startswith("**Score")), "")
    if score_line:
        print(score_line.strip("*") + (" (against the thesis' own caravan: this combination is not the thesis')"
                                       if context.overrides else ""))
    print(f"wrote {path} ({time.perf_counter() - t0:.1f} s)")
    from analysis.validation_page import PAGE, PageError, update_page
    if (Path(args.out).resolve() == REPORT.resolve() and args.method == "time" and not args.only
            and args.ssp is None and not context.stamp):
        # the project's own report of its own build: the tables of docs/validation.md follow it
        # (the calibration fits among them take about three minutes)
        print(f"rewriting the tables of {PAGE} ...", file=sys.stderr)
        try:
            update_page(PAGE, REPORT)
        except (PageError, ParameterError) as exc:
            raise UserError(str(exc)) from None
        except OSError as exc:
            raise UserError(f"cannot write {PAGE}: {exc}") from None
        print(f"rewrote the tables of {PAGE}")
    return 0
