"""`caravan-cosim`: build the FMUs and the .ssp archives, and run scenarios.

User mistakes (bad option, unknown parameter, malformed file, missing FMU)
end with a one-line error naming the problem and exit code 2; nothing
half-written is left presented as a result.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import os
import shutil

import numpy as np
import sys
import time
from dataclasses import replace
from pathlib import Path

from .interrupts import cosimulation_running, deferred_interrupts, interrupted_exit_code, stop_requested

# relative to the current folder: an installed caravan-cosim builds and finds its FMUs where it is run
DEFAULT_BUILD = Path("build")
DEFAULT_OUTPUT_INTERVAL = 0.01     # s between result rows of `run`
DEFAULT_ALGORITHM = "adaptive"     # the master `run` uses where none is asked for
DEFAULT_STEP = 1e-3                # s: the fixed step, or the variable ones' first, where none is asked for


class UserError(Exception):
    """A mistake in what the user asked for: reported in one line, exit code 2."""


# ----------------------------------------------------------------------------- build
def build(out: Path, quiet: bool = False) -> dict[str, Path]:
    """Build the four FMUs into out/fmus and pack out/CarCaravan.ssp and out/CarAlone.ssp."""
    from fmus.build import build_all
    from .ssp_system import pack_ssp, write_ssp_sources
    from .system_description import SYSTEMS
    if out.exists() and not out.is_dir():
        raise UserError(f"cannot build into {out}: it is a file, not a folder")
    fmu_dir = out / "fmus"
    fmus = build_all(fmu_dir)
    missing = [n for n in dict.fromkeys(c for d in SYSTEMS.values() for c in d.components) if n not in fmus]
    if missing:
        raise UserError(f"cannot build the SSP: FMU script(s) missing for {', '.join(missing)}")
    src = out / "ssp"
    write_ssp_sources(fmu_dir, src)
    archives = {}
    for system in SYSTEMS:
        archives[system] = pack_ssp(system, fmu_dir, out / f"{system}.ssp", src)
        if not quiet:
            print(f"{system}: {archives[system]}")
    return archives


def _ssp_path(option: str | None, system: str = "CarCaravan", check_build: bool = False) -> Path:
    """The .ssp to run: the one named (which must exist), or build/<system>.ssp, built if missing.
    `check_build`: warn where the build folder it lies in was built from other sources (not for
    `run`, whose start it would slow)."""
    ssp = Path(option) if option else DEFAULT_BUILD / f"{system}.ssp"
    if check_build and ssp.exists() and (ssp.parent / "fmus").is_dir():
        _warn_stale_build(ssp.parent, [ssp])
    if option and ssp.is_dir():
        inside = sorted(p.name for p in ssp.glob("*.ssp"))
        raise UserError(f"--ssp {ssp}: a folder, not an .ssp file"
                        + (f" (it holds {', '.join(inside)})" if inside else ""))
    if not ssp.exists():
        if option:
            raise UserError(f"SSP file not found: {ssp}")
        print(f"building FMUs and SSP into {DEFAULT_BUILD} ...", file=sys.stderr)
        build(DEFAULT_BUILD, quiet=True)
    return ssp


# ----------------------------------------------------------------------------- run
def _parse_sets(items: list[str]) -> dict[str, object]:
    from analysis.cli_args import parse_sets
    try:
        return parse_sets(items)
    except ValueError as exc:
        raise UserError(str(exc)) from None


PARAMETERS_HELP = ("a TOML file describing the combination: [caravan] (and [car], [towball]) tables of "
                   "parameter = value, over the parameter set; --set goes over it (examples/caravan_1200kg.toml)")


def _names_listed(items: list[str]) -> list[str]:
    """--only's names, given as "a b", "a,b", or one quoted item "a, b" or "a b" (a CI variable)."""
    return [n for item in items for n in item.replace(",", " ").split()]


def _parameter_file(path: str | None, fmu_settings: bool = False) -> tuple[dict[str, object], dict[str, str]]:
    """--parameters FILE's values and where each was given (the file and line); none without one."""
    if not path:
        return {}, {}
    from analysis.cli_args import read_parameter_file
    from vehicle_physics.parameters import ParameterError
    try:
        return read_parameter_file(path, fmu_settings)
    except ParameterError as exc:
        raise UserError(str(exc)) from None


def _changes(args: argparse.Namespace, *, fmu_settings: bool = False, under: dict | None = None,
             under_origin: str = "") -> tuple[dict[str, object], dict[str, str]]:
    """The combination's changes: `under` (a run config's [parameters]), --parameters FILE's values
    over them and each --set over those; and where each was given (`under_origin`, the file and
    line, or "--set") for the messages about them. `fmu_settings`: the file may hold the FMUs' own
    settings too (run)."""
    under = dict(under or {})
    from_file, where = _parameter_file(args.parameters, fmu_settings=fmu_settings)
    sets = _parse_sets(args.set)
    values = {**under, **from_file, **sets}
    origins = {**{k: under_origin for k in under}, **where, **{k: "--set" for k in sets}}
    _warn_atypical(values, origins)
    return values, origins


def _refused(exc: Exception, origins: dict[str, str]) -> "UserError":
    """A refusal of a value, in one line, saying where the value was given when the physics' message
    names only the parameter ("parameter 'sprung_mass' must be > 0 kg", "... check 'sprung_mass' and
    'tyre_vertical_stiffness'": the one of those the user set)."""
    import re
    message = " ".join(str(exc).split())
    named = set(re.findall(r"'(\w+)'", message))
    given = [k for k in origins if k.partition(".")[2] in named]
    if len(given) == 1 and given[0] not in message:
        key = given[0]
        where = origins[key]
        message += f" (set in --set {key})" if where == "--set" else f" (set in {where}: {key})"
    return UserError(message)


def _resumed(out: Path | str, what: str):
    """What a command started again on its own --out says of the work it finds done there."""
    def say(kept: int, total: int) -> None:
        print(f"resuming {out}: {kept} of {total} {what} an earlier run of the same job finished there "
              "are kept, not run again")
    return say


def _warn_atypical(values: dict[str, object], origins: dict[str, str] | None = None) -> None:
    """A warning for each value far outside what a car or caravan has (a unit slip, most likely), once
    per command: each command calls this where it has read its changes."""
    if not values:
        return
    from analysis.cli_args import atypical_settings
    for line in atypical_settings(values):
        key = line.split(" =", 1)[0]
        where = (origins or {}).get(key, "--set")
        logging.getLogger("caravan_cosim").warning("%s", line if where == "--set" else f"{where}: {line}")


def _progress_bar(enabled: bool):
    if not enabled:
        return None
    state = {"last": -1}

    def progress(t, stop):
        pct = int(100 * t / stop) if stop > 0 else 100
        if pct != state["last"]:
            state["last"] = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r[{bar:<25}] {pct:3d}%  t = {t:7.2f} s")
            if pct >= 100:
                sys.stderr.write("\n")
            sys.stderr.flush()
        return True
    return progress


def _default_records(units) -> list[str]:
    """The signals a run records by default: the system description's, where the units have them; in
    a system that has none of them (another project's), every numeric output of every unit."""
    from .system_description import describing
    ours = [n for n in describing(units).recorded
            if n.split(".")[0] in units and n.split(".", 1)[1] in units[n.split(".")[0]].variables]
    from .system import numeric_outputs
    return ours or [f"{u}.{v}" for u, v in numeric_outputs(units)]


# above this a speed [m/s] is more likely meant in km/h: said, not refused
FAST_SPEED = 60.0

# run's options that set a scenario field (master.scenarios.Scenario), option -> field
RUN_SCENARIO_OPTIONS = {"--scenario": "name", "--speed": "speed", "--amplitude": "amplitude_deg",
                        "--start": "start_time", "--duration": "duration", "--table": "table_file",
                        "--radius": "radius", "--final-speed": "final_speed", "--ramp-time": "ramp_time",
                        "--stop-time": "stop_time", "--system": "system"}


def _say_if_kmh_meant(speeds) -> None:
    fast = [v for v in speeds if v > FAST_SPEED]
    if fast:
        logging.getLogger("caravan_cosim").warning("speeds are in m/s: %s", ", ".join(
            f"{v:g} m/s is {3.6 * v:.0f} km/h" for v in fast))


def _dest(option: str) -> str:
    return option[2:].replace("-", "_")


def run(args: argparse.Namespace) -> int:
    from .algorithms import STRATEGIES, AlgorithmSettings
    from .plot_worker import PlotWorker
    from .scenarios import (STEERING_SETTINGS, Scenario, ScenarioError, load_scenario_file, scenario_parameters,
                            unread_settings)

    if not Path(args.out).name or Path(args.out).resolve() == Path("/"):
        raise UserError(f"--out must name a folder for the results, got {args.out!r}")
    try:
        if args.config:
            scenario = load_scenario_file(Path(args.config))
        else:
            scenario = Scenario()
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
                                     under_origin=f"{args.config}: [parameters]")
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
    from .algorithms.run import check_time_args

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
        from .ssp_system import ssd_system_name
        from .system_description import SYSTEMS
        named = ssd_system_name(ssp)
        if named in SYSTEMS and named != scenario.system:
            if args.system or scenario.system != Scenario().system:     # asked for by name
                raise UserError(f"--system {scenario.system}: {ssp.name} describes the system {named}")
            scenario = replace(scenario, system=named).resolved()
            implied = scenario_parameters(replace(scenario, extra={}))
        if named not in SYSTEMS and args.stop_time is None and not args.config:
            # another system's .ssp: its own DefaultExperiment says how long it runs, not the scenario
            from .ssp_system import ssd_default_stop_time
            stop = ssd_default_stop_time(ssp)
            if stop is not None:
                scenario = replace(scenario, stop_time=stop)
                check_times(f"{ssp.name}'s DefaultExperiment stopTime")
        if named not in SYSTEMS and not chosen_master:
            # another tool's system may state the fixed step it is meant to run at (libcosim, OMSimulator)
            from .ssp_system import ssd_stated_step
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
    from .algorithms import STRATEGIES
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
    from .ssp_system import DEFAULT_SET, SspError, parameter_sets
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
    from .algorithms import run_cosimulation
    from .ssp_system import SspError, algorithm_settings, load_ssp, one_line
    from .system_description import first_error
    from .units import MasterError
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
    from .algorithms import STRATEGIES
    from .algorithms.run import units_without_state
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
    recorded = _default_records(system.units)
    try:
        recorded += [n for n in _recorded_by_pattern(system, args.record or []) if n not in recorded]
    except UserError:
        system.close()
        raise
    t0 = time.perf_counter()
    try:
        # SIGINT/SIGTERM stop the run between steps; what was computed is written, marked
        with deferred_interrupts(), cosimulation_running(raise_after=False) as keep_going:
            bar = _progress_bar(not args.quiet and sys.stderr.isatty())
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
    from .units import MasterError
    units = {"time": "s"}
    for name in names:
        unit, _, variable = name.partition(".")
        try:
            units[name] = system.unit(unit).variable(variable).unit or ""
        except (MasterError, KeyError):     # a column of no unit's variable (the master records none)
            units[name] = ""
    return units


TITLE_CHANGES = 4     # a run's plot title names this many of its changes, and how many more there are


def _run_loaded(args, scenario, implied, settings, ssp, plotter, origins) -> int:
    from .results import (peak_values, write_animation, write_results_csv, write_run_ssv,
                          write_summary)
    user_settings = dict(settings)       # the user's changes, before the scenario's are merged in
    from .ssp_system import ssd_system_name, write_run_ssp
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
        from .monolithic import MonolithicSystem, run_monolithic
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
    # the title names every change the user gave (--config's [parameters], --parameters FILE, --set)
    applied = {k: v for k, v in user_settings.items() if k.partition(".")[0] in loaded.system.units}
    given = ", ".join(f"{k}={v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else f"{k}={v}"
                      for k, v in list(applied.items())[:TITLE_CHANGES])
    if len(applied) > TITLE_CHANGES:
        given += f" and {len(applied) - TITLE_CHANGES} more (summary.json)"
    plotter.draw(out / "plots.png", result.time, result.names, result.values,
                 f"{scenario.name} at {scenario.speed:g} m/s ({system_name}, {loaded.parameter_set}"
                 + (f" + {given}" if given else "") + ")")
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
    from .system import numeric_outputs
    outputs = [f"{u}.{v}" for u, v in numeric_outputs(system.units)]
    found = []
    for pat in patterns:
        hits = [n for n in outputs if fnmatch.fnmatchcase(n, pat)]
        if not hits:
            raise UserError(f"--record {pat!r} matches no output of the system (its units: "
                            f"{', '.join(f'{u}.*' for u in system.units)})")
        found += [n for n in hits if n not in found]
    return found


# Exit codes of every command (documented in --help and the README).
INTERNAL_ERROR = 70     # (BSD's EX_SOFTWARE)
EXIT_CODES = {0: "completed", 2: "user error (bad option, parameter or file)",
              3: "ended early by the model (a roll-over, a discarded step), results kept",
              4: "a unit failed (fmi2Error/fmi2Fatal), results up to then kept",
              130: "interrupted (Ctrl-C), results so far kept", 143: "stopped by SIGTERM, results so far kept",
              141: "the reader of the output went away (| head), files written",
              INTERNAL_ERROR: "internal error (a bug in the tool), with its traceback"}


def exit_code(completed: bool, unit_failed: bool, interrupted: bool = False) -> int:
    """EXIT_CODES' number for a run's end (a unit's own message cannot change it)."""
    if interrupted:
        return interrupted_exit_code()
    if completed:
        return 0
    return 4 if unit_failed else 3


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


# ----------------------------------------------------------------------------- entry point
# ----------------------------------------------------------------------------- stability
def _set_names() -> str:
    """The parameter sets' names for a help text, from ssp/parameter_sets.toml (their one source)."""
    from .ssp_system import SspError, parameter_sets
    try:
        return ", ".join(parameter_sets())
    except SspError:
        return "see ssp/parameter_sets.toml"


def _parameter_sets(name: str) -> dict:
    """Every parameter set of the SSP sources, after checking that `name` is one of them."""
    from .ssp_system import SspError, parameter_sets
    try:
        sets = parameter_sets()
    except SspError as exc:
        raise UserError(str(exc)) from None
    if name not in sets:
        raise UserError(f"unknown parameter set {name!r} (choose from {', '.join(sets)})")
    return sets


def _speed_list(text: str) -> list[float]:
    parts = [part.strip() for part in text.split(",")]
    if len(parts) > 1 and "" in parts:      # "15,,20": a speed left out, not one to skip
        raise UserError(f"--speeds {text!r}: an empty item (two commas together, or one at an end); "
                        f"expected numbers separated by commas, e.g. 15,20,25,30")
    try:
        speeds = [float(x) for part in parts for x in part.split()]
    except ValueError:
        raise UserError(f"--speeds {text!r}: expected numbers separated by commas, e.g. 15,20,25,30") from None
    bad = [v for v in speeds if not (math.isfinite(v) and v > 0.0)]
    if bad:
        raise UserError(f"--speeds: every speed must be > 0 m/s, got {bad[0]:g}")
    twice = sorted({v for v in speeds if speeds.count(v) > 1})
    if twice:
        raise UserError(f"--speeds: {twice[0]:g} m/s is given twice")
    if len(speeds) < 2:
        raise UserError("--speeds: at least two speeds are needed for the straight-line fit")
    _say_if_kmh_meant(speeds)
    return speeds


def stability(args: argparse.Namespace) -> int:
    from analysis.cli_args import changes_text
    from analysis.parallel import SchedulerError
    from analysis.stability import describe, run_stability, write_stability
    from vehicle_physics.parameters import ParameterError
    from .units import MasterError

    speeds = _speed_list(args.speeds)
    if args.target_g is not None and not (0.0 < args.target_g < 1.5):
        raise UserError("--target-g must be in (0, 1.5) g")
    if not (math.isfinite(args.amplitude) and 0.0 < args.amplitude <= 720.0):
        raise UserError(f"--amplitude must be in (0, 720] deg, got {args.amplitude:g}")
    if args.jobs < 1:
        raise UserError("--jobs must be >= 1")
    # the job runs the FMUs too: their own settings (a max_roll_angle) go to those runs, from a file as from --set
    overrides, origins = _changes(args, fmu_settings=True)
    for key in overrides:
        _warn_moved_alone(key, origins.get(key, "--set"), overrides)
    sets = _parameter_sets(args.parameter_set)
    ssp = _ssp_path(args.ssp, check_build=True)
    t0 = time.perf_counter()
    try:
        result = run_stability(ssp, speeds, args.parameter_set, sets[args.parameter_set], overrides,
                               args.target_g, args.jobs, args.scheduler, out_dir=Path(args.out),
                               amplitude_deg=args.amplitude, on_resume=_resumed(args.out, "speeds"),
                               progress=_count_bar(not args.quiet and sys.stderr.isatty()),
                               on_set_aside=lambda names: print(
                                   f"{args.out} held a job of other settings or another model: its files are "
                                   f"set aside as {', '.join(names)} (started again, that job resumes from them)"))
    except (ParameterError, SchedulerError, MasterError) as exc:   # MasterError: a trim a unit refused
        raise _refused(exc, origins) from None
    title = f"stability, parameter set {args.parameter_set}{changes_text(overrides)}"
    from .interrupts import uninterrupted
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
    from analysis.linear import KNOWN_DISAGREEMENT
    from analysis.stability import eigen_overrides
    from analysis.stability_map import V_RANGE, Axis, parameter_value, plot_map, run_map
    from vehicle_physics.parameters import ParameterError
    from .units import MasterError

    if args.jobs < 1:
        raise UserError("--jobs must be >= 1")
    sets = _parameter_sets(args.parameter_set)
    given, origins = _changes(args)
    try:
        x, y = Axis.parse(args.x), Axis.parse(args.y)
    except ParameterError as exc:
        raise UserError(" ".join(str(exc).split())) from None
    for option, axis in (("--x", x), ("--y", y)):
        for end in sorted({axis.values[0], axis.values[-1]}):       # a grid typed in mm, say
            _warn_atypical({axis.parameter: end}, {axis.parameter: option})
        if origins.get(axis.parameter) == "--set":
            raise UserError(f"--set {axis.parameter}: it is the map's {option} axis, which sets it at every point")
        given.pop(axis.parameter, None)      # a file's value of it: the axis moves it, as a parameter set's
        _warn_moved_alone(axis.parameter, option)
    base = eigen_overrides(sets[args.parameter_set], given)
    out = Path(args.out)
    t0 = time.perf_counter()
    try:
        rows = run_map(x, y, base, out, args.jobs, progress=_count_bar(not args.quiet and sys.stderr.isatty()),
                       scheduler=args.scheduler, on_resume=_resumed(out, "points"))
    except (ParameterError, SchedulerError, MasterError) as exc:   # MasterError: a trim a unit refused
        raise _refused(exc, origins) from None
    except OSError as exc:
        raise UserError(f"cannot write the output directory {out}: {exc}") from None
    plot_map(out / "map.png", x, y, rows, f"critical speed, parameter set {args.parameter_set}{changes_text(given)}",
             (parameter_value(x.parameter, base), parameter_value(y.parameter, base)))
    crit = [r["critical_speed"] for r in rows if r["critical_speed"] is not None]
    # stable, but only as far as the car's trim reaches (its note says why), not to the range's end
    short = [r for r in rows if r["critical_speed"] is None
             and (r["stable_up_to"] is None or r["stable_up_to"] < V_RANGE[1])]
    top = f"without a crossing up to {V_RANGE[1]:g} m/s (the top of the range searched)"
    parts = [f"critical speed {min(crit):.1f} to {max(crit):.1f} m/s" if crit else "",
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
    print(f"  ({KNOWN_DISAGREEMENT})")
    print(f"wrote {out / 'map.csv'} and map.png ({time.perf_counter() - t0:.1f} s)")
    return 0


def _warn_table_in_degrees(path: str) -> None:
    """A steering table whose angles lie beyond what a driver's input takes (degrees typed for radians,
    most likely), said as the steering amplitude's slip is; an unreadable table is the driver FMU's to refuse."""
    import dataclasses
    from vehicle_physics.driver import DriverParameters, read_driver_table
    from vehicle_physics.parameters import ParameterError
    try:
        table = read_driver_table(path)
    except ParameterError:
        return
    lo, hi = next(f for f in dataclasses.fields(DriverParameters) if f.name == "steer_amplitude").metadata["typical"]
    worst = max(table.steering, key=abs)
    if not lo <= worst <= hi:
        logging.getLogger("caravan_cosim").warning(
            "%s", f"{path}: a steering-wheel angle of {worst:g} rad is outside what a driver's input takes "
                  f"({lo:g} to {hi:g} rad)" + (": a value in deg?" if lo <= math.radians(worst) <= hi else ""))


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
    from analysis.linear import KNOWN_DISAGREEMENT, critical_speed_of, no_crossing_text, search_range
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
    for key in overrides:
        _warn_moved_alone(key, origins.get(key, "--set"), overrides)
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
        from .interrupts import uninterrupted
        with uninterrupted():       # levers.json and levers.png are one result
            tmp = out / "levers.json.part"
            tmp.write_text(json.dumps(table, indent=2, allow_nan=False) + "\n")
            os.replace(tmp, out / "levers.json")
            plot_levers(out / "levers.png", table, title)
    except OSError as exc:
        raise UserError(f"cannot write the output directory {out}: {exc}") from None
    print(describe_combination(table["combination"]))
    print(("critical speed " + f"{crit:.1f} m/s" + (f" ({found['note']})" if found.get("note") else "")
           if crit is not None else found.get("note")
           or no_crossing_text(v_max)))
    print(f"  ({KNOWN_DISAGREEMENT})")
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
    from analysis.study_run import TIME_ONLY, plot_study, run_study, study_names
    from vehicle_physics.parameters import ParameterError
    from .units import MasterError

    if args.list:
        for name, line in study_names().items():
            print(f"{name:15s} {line}")
        return 0
    if not args.name:
        raise UserError("name a study (caravan-cosim study --list names them)")
    if args.name not in study_names():
        from .suggest import did_you_mean
        raise UserError(f"unknown study {args.name!r}{did_you_mean(args.name.replace('_', '-'), study_names())} "
                        "(caravan-cosim study --list names them)")
    if args.jobs < 1:
        raise UserError("--jobs must be >= 1")
    if args.name in TIME_ONLY and args.method == "eigen":
        raise UserError(f"the {args.name} study needs --method time (a friction moment or a large, nonlinear "
                        "run has no eigenvalues)")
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
    ssp = _ssp_path(args.ssp, check_build=True) if args.method == "time" or args.name in TIME_ONLY else None
    out = Path(args.out or f"out/study-{args.name}")
    t0 = time.perf_counter()
    try:
        rows = run_study(args.name, args.method, out, ssp, args.jobs,
                         progress=_count_bar(not args.quiet and sys.stderr.isatty()), scheduler=args.scheduler,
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
    print(f"wrote {out / 'study.csv'} and study.png ({time.perf_counter() - t0:.1f} s)")
    return 0


def report(args: argparse.Namespace) -> int:
    from analysis.parallel import SchedulerError
    from analysis.report import write_report
    from analysis.study_run import TIME_ONLY, study_names
    from vehicle_physics.parameters import ParameterError
    from .units import MasterError

    names = study_names()
    if args.only:
        args.only = _names_listed(args.only)
    unknown = [n for n in (args.only or []) if n not in names]
    if unknown:
        from .suggest import did_you_mean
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
        path = write_report(Path(args.out), args.method, ssp, args.jobs, args.only, args.scheduler, context)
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


def regress(args: argparse.Namespace) -> int:
    from analysis.regress import GOLDEN_DIR, RegressError, at_time, miss_text, run_regression, write_junit, write_report
    from vehicle_physics.parameters import ParameterError
    from .ssp_system import SspError
    from .units import MasterError

    from analysis.regress import describe_case, excess_text, load_cases
    if args.only is not None:       # an empty one (a CI variable unset) is no list, not every case
        args.only = _names_listed(args.only)
        if not args.only:
            raise UserError("--only names no case (regress --list names them)")
    if args.list:
        try:
            cases = load_cases()
        except RegressError as exc:
            raise UserError(str(exc)) from None
        unknown = [n for n in args.only or [] if n not in cases]
        if unknown:
            raise UserError(f"unknown regression case {unknown[0]!r} (choose from {', '.join(cases)})")
        for name in dict.fromkeys(args.only or cases):
            print(f"{name:18s} {describe_case(cases[name])}")
        return 0
    build_dir = Path(args.build) if args.build else DEFAULT_BUILD
    if not (build_dir / "CarCaravan.ssp").exists():
        if args.build:
            raise UserError(f"no CarCaravan.ssp in {build_dir} (build it with caravan-cosim build --out DIR)")
        print(f"building FMUs and SSP into {DEFAULT_BUILD} ...", file=sys.stderr)
        build(DEFAULT_BUILD, quiet=True)
    elif not args.build and _build_is_stale(build_dir):
        # the default build is the checkout's: a regression check of older FMUs would pass unseen
        print(f"{DEFAULT_BUILD} was built from other sources than this checkout's: rebuilding it ...",
              file=sys.stderr)
        build(DEFAULT_BUILD, quiet=True)
    if args.report:                  # before the runs, as for --junit below
        _writable_folder(Path(args.report), f"--report {args.report}")
    if args.junit and args.update:
        raise UserError("--junit reports a check against the goldens; --update writes them (run the check after)")
    if args.junit and (Path(args.junit).is_dir() or not Path(args.junit).name):
        raise UserError(f"--junit must name a file, got {args.junit!r}")
    junit = Path(args.junit) if args.junit else None
    if junit is not None and not (junit.is_symlink() or (junit.exists() and not junit.is_file())):
        # a file written beside itself first (a link, a pipe, a device such as /dev/stdout: written through)
        _writable_folder(junit.parent, f"--junit {args.junit}")
    golden_dir = Path(args.golden) if args.golden else GOLDEN_DIR
    regress_sets = _parse_sets(args.set)
    _check_components(regress_sets)
    _warn_atypical(regress_sets)
    warning, runs_stale = _warn_stale_build(build_dir)
    if runs_stale and args.update:
        raise UserError(f"--update: {warning}: goldens of that build would not be this code's; rebuild first "
                        f"(caravan-cosim build --out {build_dir})")
    t0 = time.perf_counter()
    printed: list = []
    width = max(map(len, args.only or _regress_case_names()), default=0)

    def say(r) -> None:             # each case's verdict as it is made: a CI log shows progress
        printed.append(r)
        state = "ERROR" if r.error else "written" if args.update else "ok" if r.passed else "REGRESSION"
        said = "; ".join(n for n in (r.error, r.note) if n)
        print(f"{r.case:{width}s}  {state}" + (f" - {said}" if said else ""), flush=True)
        for c in [c for c in r.checks if not c.passed]:      # one line per signal outside its band
            print(f"{'':{width}s}    {c.name}: {excess_text(c)}" + at_time(c)
                  + (f" ({miss_text(c)})" if miss_text(c) and math.isfinite(c.worst) else ""), flush=True)
    try:
        if not args.update and not golden_dir.is_dir():     # before any run (said in the JUnit too)
            raise RegressError(f"--golden {golden_dir}: no such folder (regress --update --golden DIR writes goldens)")
        results = run_regression(build_dir, args.only, args.update, golden_dir, regress_sets, on_result=say)
    except KeyboardInterrupt:
        # what was checked is reported (the JUnit a CI server reads too), the rest said not run
        done = {r.case for r in printed}
        left = [n for n in dict.fromkeys(args.only or _regress_case_names()) if n not in done]
        why = "interrupted before its check was made"
        # the interruption stays what is reported; a file that cannot be written is said
        if args.report:              # (rewritten even with nothing checked: the old one is another run's)
            _write_or_say("--report", lambda: write_report(Path(args.report), printed, left, warning,
                                                           update=args.update), "report")
        if args.junit:
            _write_or_say("--junit", lambda: write_junit(Path(args.junit), printed, left, why, warning), "JUnit XML")
        what = ("golden(s) written" if args.update else "case checked" if len(printed) == 1 else "cases checked")
        regressed = [r.case for r in printed if not r.passed and not r.error]
        print(f"interrupted: {len(printed)} {what}" + (f" (regressions: {', '.join(regressed)})"
                                                       if regressed and not args.update else "")
              + f", {len(left)} not run ({', '.join(left) or 'none'})", file=sys.stderr)
        raise
    except (RegressError, ParameterError, SspError, MasterError) as exc:
        message = " ".join(str(exc).split())
        if args.junit:               # CI reads the file: it says why nothing ran
            from analysis.regress import load_cases, write_junit_error
            try:
                cases = list(dict.fromkeys(args.only)) if args.only else list(load_cases())
            except RegressError:
                cases = ["regress"]
            try:
                write_junit_error(Path(args.junit), cases, message)
            except OSError:
                pass
        raise UserError(message) from None
    # the verdicts above stand whatever happens to the files: one that cannot be written is said, the
    # other is still written, and the exit code stays a regression's where there is one
    unwritten = []
    if args.report and not _write_or_say("--report", lambda: write_report(Path(args.report), results, warning=warning,
                                                                          update=args.update), "report"):
        unwritten.append("--report")
    if args.junit and not _write_or_say("--junit", lambda: write_junit(Path(args.junit), results, warning=warning),
                                        "JUnit XML"):
        unwritten.append("--junit")
    failed = [r.case for r in results if not r.passed and not r.error]
    unchecked = [r.case for r in results if r.error]
    took = f"({time.perf_counter() - t0:.1f} s)"
    if args.update:
        print(f"{len(results) - len(unchecked)} golden(s) written, {len(failed)} of them changed beyond the "
              f"tolerances" + (f", {len(unchecked)} not written ({', '.join(unchecked)})" if unchecked else "")
              + f" {took}")
        return 2 if unchecked or unwritten else 0
    print(f"{len(results) - len(failed) - len(unchecked)}/{len(results)} cases inside their bands"
          + (f"; regressions: {', '.join(failed)}" if failed else "")
          + (f"; not checked: {', '.join(unchecked)} (said above)" if unchecked else "")
          + (f"; {' and '.join(unwritten)} not written (said above)" if unwritten else "")
          + (" - of a build from other sources (said above)" if warning else "") + f" {took}")
    # a regression anywhere outranks a golden that is missing or a file that could not be written
    return 1 if failed else 2 if unchecked or unwritten else 0


def _writable_folder(folder: Path, option: str) -> None:
    """`folder` made if need be and written to once, before a run whose results go there (a read-only
    or full file system is found now, not after the run)."""
    import tempfile
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".write-check-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise UserError(f"{option}: cannot write there ({exc.strerror or exc})") from None


def _write_or_say(option: str, write, label: str) -> bool:
    """write() a result file and print where; an OSError is said on stderr (False), not raised."""
    try:
        print(f"{label}: {write()}", flush=True)
        return True
    except OSError as exc:
        where = f" {exc.filename}" if exc.filename else ""
        print(f"caravan-cosim: error: {option}: cannot write{where} ({exc.strerror or exc})", file=sys.stderr)
        return False


def _check_components(sets: dict[str, object]) -> None:
    """A --set whose component no system has is a mistake (each case takes the --set values its own
    system has a place for, so a misspelt component would otherwise change nothing, unsaid)."""
    from .suggest import did_you_mean
    from .system_description import SYSTEMS
    known = list(dict.fromkeys(c for d in SYSTEMS.values() for c in d.components))
    for key in sets:
        component = key.partition(".")[0]
        if component not in known:
            raise UserError(f"--set {key}: no component '{component}' in the systems (components: "
                            f"{', '.join(known)})" + did_you_mean(component, known))


def _regress_case_names() -> list[str]:
    from analysis.regress import RegressError, load_cases
    try:
        return list(load_cases())
    except RegressError:
        return []


def _build_is_stale(build_dir: Path) -> bool:
    from fmus.build import stale_fmus
    from .system_description import SYSTEMS
    return bool(stale_fmus(build_dir / "fmus")) or any(
        stale_fmus(build_dir / f"{name}.ssp") for name in SYSTEMS if (build_dir / f"{name}.ssp").exists())


def _warn_stale_build(build_dir: Path, ssps: list | None = None) -> tuple[str, bool]:
    """A warning where the build's FMUs were made from other sources than this checkout's: a run
    would check or study that build, not the code beside it. The FMUs looked at are those in its
    fmus/ and those packed in the .ssp files that run (`ssps`, else the project's systems');
    returns (the warning's text, '' where none; whether an FMU that runs is among them)."""
    from fmus.build import stale_fmus
    from .system_description import SYSTEMS
    build_dir = Path(build_dir)
    stale = stale_fmus(build_dir / "fmus")
    running = []
    for ssp in ssps if ssps is not None else [build_dir / f"{name}.ssp" for name in SYSTEMS]:
        if Path(ssp).exists():
            running += [f"{Path(ssp).name}: {name}" for name in stale_fmus(Path(ssp))]
    if not stale and not running:
        return "", False
    said = f"{build_dir} holds FMUs built from other sources than this checkout's ({', '.join(stale + running)})"
    logging.getLogger("caravan_cosim").warning("%s: the results are that build's; rebuild with caravan-cosim "
                                               "build --out %s", said, build_dir)
    return said, bool(running)


def _count_bar(enabled: bool):
    if not enabled:
        return None

    def progress(n, total):
        sys.stderr.write(f"\r[{'#' * (25 * n // total):<25}] {n}/{total}")
        if n >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return progress


def make_parser() -> argparse.ArgumentParser:
    from analysis.cli_args import STUDY_METHODS as METHODS
    from .algorithms import ALGORITHMS
    from .scenarios import (DEFAULT_SPEED, DEFAULT_STOP_TIME, SCENARIO_FIELDS, SCENARIOS, STEER_PAD_FINAL_SPEED,
                            TOWING_SPEED, Scenario)
    sc = Scenario()
    from .system_description import DEFAULT_SYSTEM, SYSTEMS
    codes = "exit codes: " + "; ".join(f"{k} {v}" for k, v in EXIT_CODES.items())
    ap = argparse.ArgumentParser(prog="caravan-cosim", description=(
        "Car-caravan lateral stability (Fratila 1994) as an FMI 2.0 co-simulation."), epilog=codes)
    ap.add_argument("-v", "--verbose", action="count", default=0,
                    help="more log output on stderr: -v the FMUs' messages and the master's steps "
                         "(accepted/rejected, discards), at DEBUG")
    ap.add_argument("-q", "--quiet-log", action="store_true", help="only errors on stderr")
    ap.add_argument("--log-fmi", action="store_true", help="log every FMI call (fmpy's call logger; implies -v)")
    sub = ap.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="build the four FMUs and the CarCaravan/CarAlone .ssp archives")
    b.add_argument("--out", default=str(DEFAULT_BUILD), help="output directory (default: build/)")
    st = sub.add_parser("stability", help="articulation damping over speed, zero-damping speed, eigenvalues and "
                                          "the critical speed, and the levers: DIR/stability.json, stability.png "
                                          "and levers.png")
    st.add_argument("--speeds", default="15,20,25,30", help="test speeds [m/s], comma separated (default 15,20,25,30)")
    st.add_argument("--parameter-set", default="baseline",
                    help=f"parameter set of the SSP ({_set_names()})")
    st.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP)
    st.add_argument("--set", action="append", metavar="COMPONENT.PARAMETER=VALUE",
                    help="change any FMU parameter, e.g. caravan.yaw_inertia=2156 (repeatable)")
    st.add_argument("--amplitude", type=float, default=60.0,
                    help="steering-wheel amplitude of the impulse [deg] (default 60, the thesis'; with --target-g "
                         "the trial run's): a smaller one keeps the caravan's wheels on the road")
    st.add_argument("--target-g", type=float, help="size the impulse per speed for this peak caravan lateral "
                                                   "acceleration [g] (the thesis aimed at 0.4); default: --amplitude")
    st.add_argument("--jobs", type=int, default=2, help="speeds run on a local dask cluster of this many "
                                                        "worker processes (default 2; 1: in this process)")
    st.add_argument("--ssp", help="the .ssp to run (default: build/CarCaravan.ssp, built if missing)")
    st.add_argument("--out", default="out/stability", help="output directory (default out/stability)")
    st.add_argument("--quiet", action="store_true", help="no progress bar (shown only on a terminal)")
    st.add_argument("--scheduler", help="address of a running dask scheduler (e.g. tcp://host:8786); default: a local cluster of --jobs workers")
    mp = sub.add_parser("map", help="critical speed (eigenvalues) over a grid of two parameters: "
                                    "DIR/map.csv (one line per point, resumable) and map.png")
    mp.add_argument("--x", required=True, metavar="COMPONENT.PARAMETER=START:STOP:COUNT",
                    help="first axis, e.g. caravan.hitch_to_cog=2.9:3.4:11")
    mp.add_argument("--y", required=True, metavar="COMPONENT.PARAMETER=START:STOP:COUNT",
                    help="second axis, e.g. caravan.yaw_inertia=539:2156:11")
    mp.add_argument("--parameter-set", default="baseline", help="parameter set the grid is about (default baseline)")
    mp.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP)
    mp.add_argument("--set", action="append", metavar="COMPONENT.PARAMETER=VALUE", help="further changes (repeatable)")
    mp.add_argument("--jobs", type=int, default=2, help="points computed on a local dask cluster of this many "
                                                        "worker processes (default 2; 1: in this process)")
    mp.add_argument("--out", default="out/map", help="output directory (default out/map); an earlier run of the "
                                                     "same grid there is resumed")
    mp.add_argument("--quiet", action="store_true", help="no progress bar")
    mp.add_argument("--scheduler", help="address of a running dask scheduler (e.g. tcp://host:8786); default: a local cluster of --jobs workers")
    lv = sub.add_parser("levers", help="what would make the combination safer: each lever (analysis/data/levers.toml) "
                                       "moved -/+ a step, from the eigenvalues: DIR/levers.json and levers.png")
    lv.add_argument("--parameter-set", default="baseline", help="parameter set the levers are about (default baseline)")
    lv.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP)
    lv.add_argument("--set", action="append", metavar="COMPONENT.PARAMETER=VALUE",
                    help="change any FMU parameter first, e.g. caravan.yaw_inertia=2156 (repeatable)")
    lv.add_argument("--speed", type=float, help="speed the damping ratios are taken at [m/s] "
                                                "(default: analysis/data/levers.toml's)")
    lv.add_argument("--step", type=float, help="relative change of each quantity (default: levers.toml's)")
    lv.add_argument("--out", default="out/levers", help="output directory (default out/levers)")
    sd = sub.add_parser("study", help="one of the thesis' studies, case by case beside the thesis' numbers: "
                                      "DIR/study.csv (resumable) and study.png")
    sd.add_argument("name", nargs="?", help="the study (see --list)")
    sd.add_argument("--list", action="store_true", help="name every study with one line each")
    sd.add_argument("--method", choices=METHODS, default="time",
                    help="time: co-simulated impulses, as the thesis (default); eigen: the linearised model "
                         "(fast; D of its impulse response, beside the least stable mode's zeta)")
    sd.add_argument("--jobs", type=int, default=2, help="runs on a local dask cluster of this many worker "
                                                        "processes (default 2; 1: in this process)")
    sd.add_argument("--ssp", help="the .ssp for --method time (default: build/CarCaravan.ssp, built if missing)")
    sd.add_argument("--parameter-set", default="baseline",
                    help="parameter set every case is changed from (default baseline; thesis-program: the "
                         "thesis' tables' model, docs/validation.md)")
    sd.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP)
    sd.add_argument("--set", action="append", metavar="COMPONENT.PARAMETER=VALUE",
                    help="a change to every case, the default included (repeatable); not of what the study's cases set")
    sd.add_argument("--out", help="output directory (default out/study-NAME); an earlier run there is resumed")
    sd.add_argument("--quiet", action="store_true", help="no progress bar")
    sd.add_argument("--scheduler", help="address of a running dask scheduler (e.g. tcp://host:8786); default: a local cluster of --jobs workers")
    rp = sub.add_parser("report", help="rerun every thesis study and write the validation report "
                                       "(DIR/report.md, a plot per study, the score)")
    rp.add_argument("--method", choices=METHODS, default="time",
                    help="time (the thesis' co-simulated impulse, default) or eigen (the linearised model)")
    rp.add_argument("--only", nargs="+", action="extend", metavar="NAME", help="just these studies")
    rp.add_argument("--jobs", type=int, default=2, help="local dask workers (default 2; 1: in this process)")
    rp.add_argument("--scheduler", help="address of a running dask scheduler")
    rp.add_argument("--ssp", help="the .ssp (default: build/CarCaravan.ssp, built if missing)")
    rp.add_argument("--out", default="docs/validation", help="output directory (default docs/validation); "
                                                             "studies already there are resumed")
    rp.add_argument("--parameter-set", default="baseline",
                    help="parameter set every case is changed from (default baseline); another set needs "
                         "its own --out")
    rp.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP)
    rp.add_argument("--set", action="append", metavar="COMPONENT.PARAMETER=VALUE",
                    help="a change to every case (repeatable); needs its own --out")
    from .crosscheck import models_dir     # (the version is read when exporting: importlib.metadata is slow)
    xc = sub.add_parser("export-crosscheck", help="each FMU in the FMI cross-check repository's layout: "
                                                  f"{models_dir(Path('DIR'), '<version>').as_posix()}/<Model>/ with "
                                                  "<Model>.fmu, _in.csv, _ref.csv, _ref.opt and a ReadMe.md")
    xc.add_argument("--out", required=True, help="output directory")
    xc.add_argument("--build", help="folder with fmus/ (default: build/, built if missing)")
    rg = sub.add_parser("regress", help="run the canonical cases against their golden results "
                                        "(regression/cases.toml); exit 1 on a regression",
                        epilog="A signal passes where it stays inside its golden's band: the golden's range over "
                               "+-time_tolerance widened by value_tolerance times the golden's range (both per "
                               "case in regression/cases.toml). Exit codes: 0 every case inside its bands, "
                               "1 a regression in any case, 2 no regression but a case not checked (its golden "
                               "missing or broken; with --update, a run that makes no golden) or a user "
                               "mistake or a result file that cannot be written, 130 interrupted, 143 stopped "
                               "by SIGTERM (what was checked is reported in both), "
                               f"{INTERNAL_ERROR} an internal error (a bug), with its traceback. The band is the "
                               "golden's over the time window: on a steep flank a value may be off by the "
                               "slope times time_tolerance and still pass.")
    rg.add_argument("--only", nargs="+", action="extend", metavar="CASE",
                    help="just these cases (space or comma separated; --list names them)")
    rg.add_argument("--list", action="store_true", help="name every case with one line each")
    rg.add_argument("--update", action="store_true", help="rewrite the goldens (a deliberate change) and "
                                                          "say what moved")
    rg.add_argument("--report", metavar="DIR", help="write DIR/report.md and overlay plots of every signal "
                                                   "that left its band")
    rg.add_argument("--set", action="append", metavar="COMPONENT.PARAMETER=VALUE",
                    help="change a parameter in every case (to see what a change moves)")
    rg.add_argument("--junit", metavar="FILE", help="also write the results as JUnit XML (one test case per "
                                                    "regression case), the report format CI servers read")
    rg.add_argument("--build", help="the build folder with the FMUs and .ssp (default build/, built if missing)")
    rg.add_argument("--golden", help="the goldens' folder (default regression/golden)")
    r = sub.add_parser("run", help="run a scenario and write results.csv, summary.json, run.ssv, plots",
                       formatter_class=_DefaultsHelpFormatter, epilog=codes + ". The results "
                       "are written beside --out and moved into it when complete: an earlier run there stays "
                       "readable until then; Ctrl-C or SIGTERM stops between steps and keeps what was computed.")
    r.add_argument("--config", help=f"scenario TOML file: the fields {', '.join(SCENARIO_FIELDS)} (the options "
                                    "below) and a [parameters] table of component.parameter settings; options "
                                    "given here override it")
    r.add_argument("--scenario", choices=SCENARIOS,
                   help="driver input: steering impulse, step with ramp, one-period sine, steer-pad circle "
                        "(DRIV2), straight running, or a CSV time table (default: impulse)")
    r.add_argument("--system", choices=list(SYSTEMS), help=f"system (default: {DEFAULT_SYSTEM})")
    r.add_argument("--speed", type=float, help=f"initial and set forward speed [m/s] (default {TOWING_SPEED:g}"
                   + "".join(f", {k} {v:g}" for k, v in DEFAULT_SPEED.items()) + ")")
    r.add_argument("--amplitude", type=float, help=f"steering-wheel amplitude [deg] (default {sc.amplitude_deg:g}, "
                                                   "the thesis' impulse)")
    r.add_argument("--start", type=float, help=f"start time of the steering input [s] (default {sc.start_time:g})")
    r.add_argument("--duration", type=float, help="impulse width (half-sine) / step ramp / sine period [s] "
                                                  f"(default {sc.duration:g})")
    r.add_argument("--table", help="CSV time table for --scenario table: time_s,steering_wheel_angle_rad[,...]")
    r.add_argument("--radius", type=float, help=f"steer-pad radius [m] (default {sc.radius:g})")
    r.add_argument("--final-speed", type=float, help="set speed at the end of the speed ramp [m/s] "
                                                      f"(steer-pad default {STEER_PAD_FINAL_SPEED:g})")
    r.add_argument("--ramp-time", type=float, help=f"duration of the speed ramp [s] (default {sc.ramp_time:g})")
    r.add_argument("--parameter-set", default="baseline",
                   help=f"SSP parameter set (baseline: Appendix F, test condition 1): {_set_names()}")
    r.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP + "; the FMUs' own settings too")
    r.add_argument("--set", action="append", metavar="COMPONENT.PARAMETER=VALUE",
                   help="override one parameter, e.g. caravan.yaw_inertia=2156 (repeatable)")
    r.add_argument("--algorithm", choices=ALGORITHMS,
                   help=f"master algorithm (default {DEFAULT_ALGORITHM}; another tool's system that states a "
                        f"fixed step in its .ssd, as libcosim's and OMSimulator's annotations do, runs with "
                        f"the fixed master at that step)")
    r.add_argument("--step", type=float, help="fixed step, or initial step of adaptive/ecco [s] (default 1e-3; "
                                              "their steps stay within the .ssd's MaxStep, 20 ms for the car and "
                                              "caravan)")
    r.add_argument("--tolerance", type=float, help="tolerance of adaptive/ecco, relative to each coupling "
                                                   "signal's size (default 1e-2; what each tolerance gives "
                                                   "against the monolithic reference is measured in the README, "
                                                   "Speed)")
    r.add_argument("--stop-time", type=float, help="end time [s] (default per scenario: " + ", ".join(
        f"{n} {v:g}" for n, v in DEFAULT_STOP_TIME.items()) + ")")
    r.add_argument("--output-interval", type=float, help=f"result sampling interval [s] (default {DEFAULT_OUTPUT_INTERVAL:g}; "
                        "a fixed --step longer than that: every step)")
    r.add_argument("--ssp", help="the .ssp to run (default: build/<system>.ssp, built if missing)")
    r.add_argument("--out", default="out/run", help="output directory")
    r.add_argument("--animate", action="store_true", help="also write a top-view animation (animation.gif)")
    r.add_argument("--reference", action="store_true",
                   help="also run the monolithic reference (scipy, tight tolerance): reference.csv, and the "
                        "co-simulation error per signal in summary.json")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--record", action="append", metavar="PATTERN",
                   help="also record every FMU output matching this shell-style pattern in results.csv, "
                        "e.g. 'caravan.tyre_*' or 'car.*' (repeatable)")
    return ap


class _DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Adds "(default: X)" only where an option has a default of its own and its help does not
    already say it: most of run's defaults come from the scenario, and "(default: None)" after
    "(default 25)" misleads."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default in (None, False, argparse.SUPPRESS) or "default" in text:
            return text
        return super()._get_help_string(action)


def _stderr_handler():
    import logging

    class StderrHandler(logging.StreamHandler):
        """Writes to the sys.stderr of the moment: a caller that calls main() again after replacing
        sys.stderr (a notebook, a test) must not get a handler bound to a closed stream."""

        @property
        def stream(self):
            return sys.stderr

        @stream.setter
        def stream(self, value):
            pass

    return StderrHandler()


def _configure_logging(args: argparse.Namespace) -> None:
    import logging
    level = logging.ERROR if args.quiet_log else (logging.DEBUG if args.verbose or args.log_fmi else logging.WARNING)
    root = logging.getLogger("caravan_cosim")
    root.setLevel(level)
    # the FMUs' own messages only with -v (as its help says): otherwise the command reports the
    # cause itself, in one line (a user mistake) or in the run's end reason
    logging.getLogger("caravan_cosim.fmu").setLevel(
        logging.DEBUG if args.verbose or args.log_fmi else logging.CRITICAL)
    if not any(getattr(h, "_caravan_cosim", False) for h in root.handlers):
        h = _stderr_handler()
        h.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        h._caravan_cosim = True
        root.addHandler(h)
    from .units import trace_fmi_calls
    trace_fmi_calls(args.log_fmi)
    _say_model_warnings()


def _say_model_warnings() -> None:
    """The physics' warnings about the settings (vehicle_physics, built in this process by the analyses)
    as one line each, as the FMUs' are said, not as Python's file:line report; each once."""
    import warnings
    from .units import say_model_warning
    if getattr(warnings.showwarning, "_caravan_cosim", False):
        return
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, UserWarning) and "vehicle_physics" in str(filename):
            say_model_warning(str(message))
        else:
            shown(message, category, filename, lineno, file, line)
    show._caravan_cosim = True
    warnings.showwarning = show


_ENDED: dict[str, str] = {}      # the command main() last ran (entry() reads it)


def main(argv: list[str] | None = None) -> int:
    ap = make_parser()
    args = ap.parse_args(argv)
    _ENDED["command"] = args.command
    _configure_logging(args)
    try:
        for option in ("out", "report"):        # every command's output folder, said alike and first
            value = getattr(args, option, None)
            if value and Path(value).exists() and not Path(value).is_dir():
                raise UserError(f"--{option} {value}: a file, not a folder for the results")
        if args.command == "build":
            build(Path(args.out))
            return 0
        if args.command == "export-crosscheck":
            return export_crosscheck_command(args)
        with deferred_interrupts():   # in-process runs stop between steps on Ctrl-C, never inside an FMU
            if args.command in ANALYSIS_COMMANDS:
                return ANALYSIS_COMMANDS[args.command](args)
            return run(args)
    except UserError as exc:
        print(f"caravan-cosim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        resumes = "; the same command resumes" if args.command in RESUMING_COMMANDS else ""
        print(f"caravan-cosim: interrupted (what was finished is kept{resumes})", file=sys.stderr)
        return interrupted_exit_code()
    except BrokenPipeError:
        # the reader of stdout went away (| head): the files are written; no traceback, no more output
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:
        # an --out, --report or --build that names a file, a folder this user cannot write, a read-only
        # or full file system: the machine's answer, not the tool's fault
        print(f"caravan-cosim: error: cannot use {exc.filename or 'the path'}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception:
        # a fault of the tool itself: its own exit code (not 1, a regression's), with the traceback to report
        import traceback
        traceback.print_exc()
        print(f"caravan-cosim: internal error in '{args.command}' (a bug: the traceback above says where; "
              f"please report it)", file=sys.stderr)
        return INTERNAL_ERROR


def export_crosscheck_command(args) -> int:
    from .crosscheck import export_crosscheck
    build_dir = Path(args.build) if args.build else DEFAULT_BUILD
    if not (build_dir / "fmus").is_dir():
        if args.build:
            raise UserError(f"no FMUs in {build_dir / 'fmus'}")
        build(DEFAULT_BUILD, quiet=True)
    for fmu in export_crosscheck(build_dir / "fmus", Path(args.out)):
        print(f"{fmu.stem}: {fmu.parent}")
    return 0


ANALYSIS_COMMANDS = {"stability": stability, "levers": levers, "map": stability_map, "study": study,
                     "report": report, "regress": regress}
RESUMING_COMMANDS = ("stability", "map", "study", "report")   # started again on the same --out, they skip what is done


def entry() -> None:
    """The `caravan-cosim` command: main(); after a co-simulation run, without the interpreter's
    teardown (about 40 ms of a one-second run). By then every file is written and closed, the FMUs
    are freed and their folders removed; what is left is unloading modules, which the exit does
    anyway, and pythonfmu's exit crash, which is disarmed first (master.units)."""
    code = main(sys.argv[1:])
    if _ENDED.get("command") != "run":
        sys.exit(code)
    logging.shutdown()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:        # the reader went away: nothing more to say
        pass
    from .units import neutralise_pythonfmu_exit_crash
    neutralise_pythonfmu_exit_crash()
    os._exit(code)


if __name__ == "__main__":
    entry()
