"""`caravan-cosim run`: one scenario co-simulated from an .ssp, its results, summary and plot."""
from __future__ import annotations

import argparse
import json
import logging
import math
import os
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from master.interrupts import cosimulation_running, deferred_interrupts, stop_requested
from master.system_description import default_records
from master.progress import run_bar
from caravan_cosim.common import (UserError, _changes, _say_if_kmh_meant, _ssp_path,
                                  _warn_table_in_degrees, exit_code)


DEFAULT_OUTPUT_INTERVAL = 0.01     # s between result rows of `run`


DEFAULT_ALGORITHM = "adaptive"     # the master `run` uses where none is asked for


DEFAULT_STEP = 1e-3                # s: the fixed step, or the variable ones' first, where none is asked for


# run's options that set a scenario field (master.scenarios.Scenario), option -> field
RUN_SCENARIO_OPTIONS = {"--scenario": "name", "--speed": "speed", "--amplitude": "amplitude_deg",
                        "--start": "start_time", "--duration": "duration", "--table": "table_file",
                        "--radius": "radius", "--final-speed": "final_speed", "--ramp-time": "ramp_time",
                        "--stop-time": "stop_time", "--system": "system"}


def _dest(option: str) -> str:
    return option[2:].replace("-", "_")


def run(args: argparse.Namespace) -> int:
    from master.algorithms import STRATEGIES, AlgorithmSettings
    from master.plot_worker import PlotWorker
    from master.scenarios import (SCENARIO_FIELDS, STEERING_SETTINGS, Scenario, ScenarioError, contradicting_settings,
                                  load_scenario_file, scenario_parameters, unread_settings)

    if not Path(args.out).name or Path(args.out).resolve() == Path("/"):
        raise UserError(f"--out must name a folder for the results, got {args.out!r}")
    try:
        from_file = load_scenario_file(Path(args.config)) if args.config else None
        scenario = from_file or Scenario()
        changes = {field: getattr(args, _dest(opt)) for opt, field in RUN_SCENARIO_OPTIONS.items()
                   if getattr(args, _dest(opt)) is not None}
        option = {field: opt for opt, field in RUN_SCENARIO_OPTIONS.items()}
        name = changes.get("name", scenario.name)
        unread = unread_settings(name, changes)
        if unread and name in STEERING_SETTINGS:
            raise ScenarioError(f"{', '.join(option[k] for k in unread)}: not read by the scenario '{name}' "
                                f"(it takes {', '.join(option[k] for k in STEERING_SETTINGS[name]) or 'no steering settings'})")
        scenario = replace(scenario, **changes).resolved()
        args.scenario_asked = bool(args.config) or bool(set(changes) - {"stop_time"})
        # what the scenario implies for this project's car and driver applies where the .ssp has
        # them (another system may not); what the user sets (--set, the config's [parameters]) must
        implied = scenario_parameters(replace(scenario, extra={}))
        settings, origins = _changes(args, fmu_settings=True, under=scenario.extra,
                                     under_origin=f"{args.config}: [parameters]",
                                     under_base=Path(args.config).parent if args.config else None)
        in_file = {f for f in SCENARIO_FIELDS if args.config and f not in changes
                   and getattr(from_file, f) != getattr(Scenario(), f)}
        for field, key, ours, theirs in contradicting_settings(scenario, set(changes) | in_file, settings):
            value = _shown(getattr(scenario, field))
            asked = f"{args.config}: {field} = {value}" if field in in_file else f"{option[field]} {value}"
            told = f"{origins[key]} {key}" if origins[key].endswith(("--set", "]")) else f"{origins[key]}: {key}"
            raise ScenarioError(f"{asked} sets {key} = {_shown(ours)}, and {told} = {_shown(theirs)} "
                                "says otherwise; give one of them")
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    if scenario.name == "table":
        _warn_table_in_degrees(scenario.table_file)
    if args.start is not None and scenario.name in ("impulse", "step", "sine") \
            and scenario.start_time >= scenario.stop_time:
        logging.getLogger("caravan_cosim").warning(
            "the %s input starts at t = %g s, not before the run's end at %g s: the run has no steering input",
            scenario.name, scenario.start_time, scenario.stop_time)
    for name, value in (("--step", args.step), ("--tolerance", args.tolerance),
                        ("--output-interval", args.output_interval)):
        if value is not None and (not math.isfinite(value) or value <= 0):
            raise UserError(f"{name} must be > 0, got {value}")
    chosen_master = args.algorithm is not None or args.step is not None or args.tolerance is not None
    try:
        resolved = AlgorithmSettings(name=args.algorithm or DEFAULT_ALGORITHM, step=args.step or DEFAULT_STEP).resolved()
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if args.tolerance is not None and not STRATEGIES[resolved.name].variable_step:
        variable = ", ".join(n for n, st in STRATEGIES.items() if st.variable_step)
        raise UserError(f"--tolerance: the {resolved.name} master takes no tolerance (its step is --step); "
                        f"the variable-step ones do ({variable})")
    _say_if_kmh_meant([scenario.speed])

    _fit_results_to_step(args, "--step")
    from master.algorithms.run import check_time_args

    def check_times(stop_from: str) -> None:      # the master's own check, before anything is loaded
        try:
            check_time_args(0.0, scenario.stop_time, args.output_interval or DEFAULT_OUTPUT_INTERVAL)
        except ValueError as exc:
            raise UserError(str(exc).replace("stop_time", stop_from).replace("output_interval",
                                                                              "--output-interval")) from None
    check_times("--stop-time")        # (before a build of a missing .ssp, too)
    ssp = _ssp_path(args.ssp, scenario.system)
    if args.ssp:
        # the system is the .ssp's: --system (or a config's) only where it says the same
        from master.ssp_archive import ssd_system_name
        from master.system_description import SYSTEMS
        named = ssd_system_name(ssp)
        if named in SYSTEMS and named != scenario.system:
            if args.system or scenario.system != Scenario().system:     # asked for by name
                raise UserError(f"--system {scenario.system}: {ssp.name} describes the system {named}")
            scenario = replace(scenario, system=named).resolved()
            implied = scenario_parameters(replace(scenario, extra={}))
        if named not in SYSTEMS and args.stop_time is None and not args.config:
            # another system's .ssp: its own DefaultExperiment says how long it runs, not the scenario
            from master.ssp_archive import ssd_default_stop_time
            stop = ssd_default_stop_time(ssp)
            if stop is not None:
                scenario = replace(scenario, stop_time=stop)
                check_times(f"{ssp.name}'s DefaultExperiment stopTime")
        if named not in SYSTEMS and not chosen_master:
            # another tool's system may state the fixed step it is meant to run at (libcosim, OMSimulator)
            from master.ssp_archive import ssd_stated_step
            stated = ssd_stated_step(ssp)
            if stated is not None:
                args.algorithm, args.step = "fixed", stated[0]
                if args.output_interval is None:      # results a whole number of its steps apart
                    args.output_interval = stated[0] * max(1, round(DEFAULT_OUTPUT_INTERVAL / stated[0]))
                _fit_results_to_step(args, f"{ssp.name}'s step (its annotation; --algorithm chooses another master)")
                print(f"{ssp.name} states a fixed step of {stated[0]:g} s ({stated[1]}): the fixed master "
                      f"runs at it (--algorithm, --step choose another)")
    args.algorithm_defaulted = args.algorithm is None     # (another system's units may not take the default)
    args.algorithm = args.algorithm or DEFAULT_ALGORITHM
    # matplotlib loads in a second process while the FMUs load and the run steps (master.plot_worker);
    # every way out of this function from here on closes it
    plotter = PlotWorker()
    try:
        return _run_loaded(args, scenario, implied, settings, ssp, plotter, origins)
    finally:
        plotter.close()


def _fit_results_to_step(args, what: str) -> None:
    """A fixed step lands on every result time: a longer one needs results at least that far apart
    (set so where --output-interval was not given; a user error where it was)."""
    from master.algorithms import STRATEGIES
    if args.step is None or STRATEGIES[args.algorithm or DEFAULT_ALGORITHM].variable_step:
        return
    interval = args.output_interval or DEFAULT_OUTPUT_INTERVAL
    if args.step > interval * (1.0 + 1e-9):
        if args.output_interval is not None:
            raise UserError(f"{what} {args.step:g} s is longer than --output-interval {interval:g} s: "
                            f"a fixed step lands on every result time")
        args.output_interval = args.step       # results every step


def _set_changes_nothing_here(name: str, system) -> list[str]:
    """The components a project parameter set changes, where the system has none of them (the
    caravan's sets on CarAlone); [] otherwise, and for a set ssp/parameter_sets.toml does not hold."""
    from master.ssp_sets import DEFAULT_SET, parameter_sets
    from master.ssp_archive import SspError
    if name == DEFAULT_SET:
        return []
    try:
        values = parameter_sets().get(name)
    except SspError:
        return []
    components = sorted({k.split(".", 1)[0] for k in values or {}})
    return components if components and not any(c in system.units for c in components) else []


def _shown(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else repr(value)


def _scenario_had_no_place(loaded, implied: dict) -> bool:
    """Whether none of what the scenario implies found a place in the loaded system (another
    project's, with none of this project's units)."""
    return bool(implied) and set(loaded.skipped_settings) >= set(implied)


def _load_and_run(args, scenario, implied, settings, ssp, origins):
    """Load the .ssp and run it: (loaded system, settings applied, algorithm, result, wall time, interrupted)."""
    from master.algorithms import run_cosimulation
    from master.ssp_archive import SspError, one_line
    from master.ssp_system import algorithm_settings, load_ssp
    from master.system_description import first_error
    from master.units import MasterError
    try:
        loaded = load_ssp(ssp, args.parameter_set, settings, optional_overrides=implied, origins=origins)
    except (SspError, MasterError, OSError) as exc:
        raise UserError(one_line(exc)) from None
    system = loaded.system
    untouched = _set_changes_nothing_here(args.parameter_set, system)
    if untouched:
        logging.getLogger("caravan_cosim").warning(
            "the parameter set %s changes only %s, which %s does not have: this run is the baseline's",
            args.parameter_set, ", ".join(untouched), ssp.name)
    nothing_applied = _scenario_had_no_place(loaded, implied)
    if loaded.skipped_settings and (args.scenario_asked or not nothing_applied):
        # (a system with nothing of this project's in it runs without the scenario: said only if asked for)
        held = dict(loaded.skipped_not_parameters)
        absent = [k for k in loaded.skipped_settings if k not in held]
        if absent:
            logging.getLogger("caravan_cosim").warning(
                "the scenario's settings for what %s does not have were not applied: %s",
                ssp.name, ", ".join(absent))
        if held:
            logging.getLogger("caravan_cosim").warning(
                "the scenario's settings for variables %s has, but not as parameters, were not applied: %s "
                "(--set component.name=value gives an input its start value)",
                ssp.name, ", ".join(f"{k} (its {causality})" for k, causality in held.items()))
    if loaded.replaced_bindings:
        logging.getLogger("caravan_cosim").warning(
            "the %s scenario replaced values %s binds: %s (its options, or --set component.parameter=value, "
            "choose them)", scenario.name, ssp.name,
            ", ".join(f"{k} {_shown(b)} -> {_shown(n)}" for k, b, n in loaded.replaced_bindings))
    settings = {**{k: v for k, v in implied.items() if k not in loaded.skipped_settings}, **settings}
    from analysis.link_guard import cap_to_link
    limit = cap_to_link(loaded)
    from master.algorithms import STRATEGIES
    from master.algorithms.run import units_without_state
    stateless = units_without_state(system)
    if getattr(args, "algorithm_defaulted", False) and stateless and STRATEGIES[args.algorithm].needs_state \
            and args.tolerance is None:
        # the default master rolls steps back; most other tools' FMUs cannot: the fixed step, said so
        args.algorithm = "fixed"
        try:
            _fit_results_to_step(args, "--step")
        except UserError:
            system.close()
            raise
        print(f"{' and '.join(stateless)} cannot get/set {'its' if len(stateless) == 1 else 'their'} state "
              f"(canGetAndSetFMUstate), which the default "
              f"'{DEFAULT_ALGORITHM}' master needs to roll a step back: the fixed-step master runs at "
              f"{args.step or DEFAULT_STEP:g} s (--algorithm, --step choose another)")
    try:
        algorithm = algorithm_settings(system, args.algorithm, args.step or DEFAULT_STEP, args.tolerance,
                                       h_max=None, applied=loaded.parameters).resolved()
    except (ValueError, MasterError) as exc:
        system.close()
        raise UserError(str(exc)) from None
    if limit is not None and STRATEGIES[algorithm.name].variable_step:
        logging.getLogger("caravan_cosim").warning(
            "the link as set is stable in this co-simulation only at steps %s (python -m analysis.coupling), "
            "below %s's MaxStep: steps are capped at %.3g ms",
            f"up to {1e3 * limit:.1f} ms" if limit > 0.0 else "below 0.1 ms", ssp.name, 1e3 * system.max_step)
    beyond_limit = (args.step is not None and system.max_step is not None
                    and args.step > system.max_step * (1 + 1e-9) and not STRATEGIES[algorithm.name].variable_step)
    if beyond_limit:
        logging.getLogger("caravan_cosim").warning(
            "--step %g s is longer than %s (%g s), the longest step at which its explicit coupling is "
            "known to stay stable: the run may diverge", args.step,
            f"{ssp.name}'s MaxStep" if limit is None else "the step limit of the link as set", system.max_step)
    recorded = default_records(system.units) + list(system.outputs)     # (and the system's own outputs)
    try:
        recorded += [n for n in _recorded_by_pattern(system, args.record or []) if n not in recorded]
    except UserError:
        system.close()
        raise
    t0 = time.perf_counter()
    try:
        # SIGINT/SIGTERM stop the run between steps; what was computed is written, marked
        with deferred_interrupts(), cosimulation_running(raise_after=False) as keep_going:
            bar = run_bar(not args.quiet and sys.stderr.isatty())
            result = run_cosimulation(system, algorithm, 0.0, scenario.stop_time,
                                      args.output_interval or DEFAULT_OUTPUT_INTERVAL, recorded,
                                      progress=lambda t, stop: keep_going() and (bar is None or bar(t, stop)))
            was_interrupted = stop_requested()
        cause = first_error(system)
    except MasterError as exc:          # a unit refused to initialise: its own words say why
        raise UserError(first_error(system) or f"initialisation failed: {exc}") from None
    except ValueError as exc:           # the run's settings (a result table too large to hold)
        raise UserError(str(exc).replace("output_interval", "--output-interval")) from None
    finally:
        system.close()
    wall = time.perf_counter() - t0
    if beyond_limit and not result.completed and not was_interrupted:
        # a model check that fires in a step beyond the coupling's limit is most likely the coupling
        # diverging (its accelerations run to hundreds of g first), not the combination rolling over
        result.end_reason += (f"; the step ({1e3 * args.step:g} ms) is beyond {ssp.name}'s stable coupling "
                              f"step ({'MaxStep ' if limit is None else ''}{1e3 * system.max_step:.3g} ms): most "
                              f"likely the co-simulation's coupling diverged, not the model "
                              f"(python -m analysis.coupling)")
    if was_interrupted:
        result.end_reason = f"interrupted at t={float(result.time[-1]) if len(result.time) else 0.0:.6g} s"
    elif not result.completed and (len(result.time) == 0 or result.time[-1] <= 0.0):
        # stopped before the first step: a setting no unit accepts (the first error logged says which)
        raise UserError(cause or result.end_reason)
    return loaded, settings, algorithm, result, wall, was_interrupted


def _result_units(system, names) -> dict[str, str]:
    """The unit of each results.csv column, as its FMU declares it ('' where none is declared)."""
    from master.units import MasterError
    units = {"time": "s"}
    for name in names:
        unit, _, variable = name.partition(".")
        if name in getattr(system, "outputs", {}):         # the system's own output connector
            units[name] = system.outputs[name].unit or ""
            continue
        try:
            units[name] = system.unit(unit).variable(variable).unit or ""
        except (MasterError, KeyError):     # a column of no unit's variable (the master records none)
            units[name] = ""
    return units


TITLE_CHANGES = 4     # a run's plot title names this many of its changes, and how many more there are


def _run_loaded(args, scenario, implied, settings, ssp, plotter, origins) -> int:
    from master.results import (peak_values, write_animation, write_results_csv, write_run_ssv,
                          write_summary)
    user_settings = dict(settings)       # the user's changes, before the scenario's are merged in
    from master.ssp_archive import ssd_system_name
    from master.ssp_write import write_run_ssp
    if scenario.system == "CarAlone":
        implied = {k: v for k, v in implied.items() if not k.startswith(("caravan.", "towball."))}
    out = Path(args.out)
    # The run writes into a staging folder beside --out; the results move into --out only when
    # they are all written, so an earlier run's results stay readable until then.
    stage = out.with_name(f".{out.name}.part")
    try:
        shutil.rmtree(stage, ignore_errors=True)
        stage.mkdir(parents=True)
    except OSError as exc:
        raise UserError(f"cannot write the output directory {out}: {exc}") from None
    try:
        loaded, settings, algorithm, result, wall, was_interrupted = _load_and_run(args, scenario, implied,
                                                                                   settings, ssp, origins)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)     # nothing was computed: no staging folder is left behind
        raise
    final_out, out = out, stage   # from here on every file goes to the stage; _move_results moves them
    system_name = ssd_system_name(ssp) or scenario.system      # the .ssp's own (another project's, say)
    # the title names every change the user gave (--config's [parameters], --parameters FILE, --set)
    applied = {k: v for k, v in user_settings.items() if k.partition(".")[0] in loaded.system.units}
    given = ", ".join(f"{k}={v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else f"{k}={v}"
                      for k, v in list(applied.items())[:TITLE_CHANGES])
    if len(applied) > TITLE_CHANGES:
        given += f" and {len(applied) - TITLE_CHANGES} more (summary.json)"
    # handed over first: the worker draws while the results, the .ssv, the .ssp and the summary are written
    plotter.start(out / "plots.png", result.time, result.names, result.values,
                  f"{scenario.name} at {scenario.speed:g} m/s ({system_name}, {loaded.parameter_set}"
                  + (f" + {given}" if given else "") + ")")
    write_results_csv(out / "results.csv", result.time, result.names, result.values)
    write_run_ssv(out / "run.ssv", loaded.parameters, f"{loaded.parameter_set}+run")
    write_run_ssp(out / "run.ssp", ssp, loaded.ssd_member, loaded.parameters, f"{loaded.parameter_set}+run",
                  stop_time=scenario.stop_time)
    summary = {
        # (the system run, another tool's by its .ssd name; applied: whether any of the scenario's
        # settings had a place in it, which another system's may not)
        "scenario": {**scenario.__dict__, "extra": scenario.extra, "system": system_name,
                     "applied": not _scenario_had_no_place(loaded, implied)},
        "system": system_name, "ssp": str(ssp), "parameter_set": loaded.parameter_set,
        "settings": settings, "algorithm": algorithm.__dict__, "statistics": result.stats,
        "completed": result.completed, "end_reason": result.end_reason,
        "end_time": float(result.time[-1]) if len(result.time) else 0.0,
        "wall_time_s": wall,
        "real_time_factor": (float(result.time[-1]) / wall) if wall > 0 and len(result.time) else None,
        "peaks": peak_values(result.names, result.values),
        "units": _result_units(loaded.system, result.names),
    }
    if args.reference:
        from vehicle_physics.equilibrium import EquilibriumError
        from vehicle_physics.parameters import ParameterError
        from master.monolithic import MonolithicSystem, run_monolithic
        try:
            ref = run_monolithic(MonolithicSystem.from_parameters(loaded.parameters), float(result.time[-1]),
                                 args.output_interval or DEFAULT_OUTPUT_INTERVAL, result.names)
        except (ParameterError, EquilibriumError, OSError) as exc:
            raise UserError(f"monolithic reference: {exc}") from None
        write_results_csv(out / "reference.csv", ref.time, ref.names, ref.values)
        n = min(len(ref.time), len(result.time))
        errors = {}
        for j, name in enumerate(result.names):
            if name in ref.names:
                r_col = ref.values[:n, ref.names.index(name)]
                peak = float(np.max(np.abs(r_col))) if n else 0.0
                diff = float(np.max(np.abs(result.values[:n, j] - r_col))) if n else 0.0
                errors[name] = {"max_abs_error": diff, "relative_to_peak": diff / peak if peak > 0 else None}
        summary["reference"] = {"statistics": ref.stats, "errors": errors}
    write_summary(out / "summary.json", summary)
    plotter.finish()       # the plot handed over above, drawn meanwhile
    if args.animate:
        write_animation(out / "animation.gif", result.time, result.names, result.values)
    where = final_out
    if result.completed:        # an interrupted run kept beside an earlier one is superseded now
        shutil.rmtree(final_out / INTERRUPTED_FOLDER, ignore_errors=True)
    elif was_interrupted and _completed_run_in(final_out):
        # an interruption must not cost the complete run it would replace: both are kept
        where = final_out / INTERRUPTED_FOLDER
        shutil.rmtree(where, ignore_errors=True)
        print(f"the earlier completed run in {final_out} is kept; this interrupted one's results go to {where}")
    _move_results(stage, where)
    body = result.values[:-1] if not result.completed else result.values    # (a stopped run's last row may lack extras)
    nan_from = [(name, float(result.time[np.flatnonzero(~np.isfinite(body[:, j]))[0]]))
                for j, name in enumerate(result.names) if len(body) and not np.isfinite(body[:, j]).all()]
    if nan_from:      # recorded only, read by no other unit: the run went on, but the column is no result
        logging.getLogger("caravan_cosim").warning(
            "results.csv: %s", "; ".join(f"{n} is not finite from t={t:g} s" for n, t in nan_from[:5])
            + (f" and {len(nan_from) - 5} more" if len(nan_from) > 5 else ""))
    forced = result.stats.get("forced_accepts") or 0
    if forced:      # the tolerance was not met there: a result that says "completed" may still be far off
        logging.getLogger("caravan_cosim").warning(
            "the %s master accepted %d of %d steps at its smallest step (%g s) without meeting its tolerance: "
            "the result may be far off (a jump no step size resolves, such as an output feeding straight "
            "through); check it with --algorithm fixed --step", algorithm.name, forced,
            result.stats.get("macro_steps", 0), algorithm.h_min)
    status = "completed" if result.completed else ("interrupted" if was_interrupted else "stopped early")
    print(f"{status}: {result.end_reason}; results in {where} "
          f"(the run loop at {summary['real_time_factor'] or 0:.1f}x real time; loading, results and plots "
          f"come on top)")
    if summary.get("reference"):     # the check asked for, said where it is read
        worst = max(((n, e["relative_to_peak"]) for n, e in summary["reference"]["errors"].items()
                     if e["relative_to_peak"] is not None), key=lambda ne: ne[1], default=None)
        if worst is not None:
            print(f"against the monolithic reference: largest deviation {100 * worst[1]:.2g} % of its peak "
                  f"({worst[0]}); every signal in summary.json, the reference in reference.csv")
    return exit_code(result.completed, result.unit_failed, was_interrupted)


def _recorded_by_pattern(system, patterns: list[str]) -> list[str]:
    """Every numeric output "unit.variable" matching one of the shell-style patterns (e.g. caravan.tyre_*)."""
    import fnmatch
    from master.system import numeric_outputs
    outputs = [f"{u}.{v}" for u, v in numeric_outputs(system.units)] + list(system.outputs)
    found = []
    for pat in patterns:
        hits = [n for n in outputs if fnmatch.fnmatchcase(n, pat)]
        if not hits:
            raise UserError(f"--record {pat!r} matches no output of the system (its units: "
                            f"{', '.join(f'{u}.*' for u in system.units)})")
        found += [n for n in hits if n not in found]
    return found


INTERRUPTED_FOLDER = "interrupted"     # inside --out: an interrupted run's results beside a complete one


def _completed_run_in(out: Path) -> bool:
    """Whether `out` holds the results of a run that reached its stop time."""
    try:
        return bool(json.loads((out / "summary.json").read_text()).get("completed")) and (out / "results.csv").exists()
    except (OSError, ValueError, AttributeError):
        return False


def _move_results(stage: Path, out: Path) -> None:
    """Replace the files of an earlier run in `out` by the staged ones, then drop the stage."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        produced = {p.name for p in stage.iterdir()}
        for stale in ("results.csv", "summary.json", "run.ssv", "plots.png", "animation.gif", "reference.csv"):
            if stale not in produced:
                (out / stale).unlink(missing_ok=True)
        for p in stage.iterdir():
            os.replace(p, out / p.name)
        stage.rmdir()
    except OSError as exc:
        raise UserError(f"cannot write the output directory {out}: {exc}") from None
