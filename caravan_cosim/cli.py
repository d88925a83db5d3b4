"""`caravan-cosim`: the command line (its parser, logging, and the exit for each way a command ends)
over the commands (caravan_cosim.common holds the exit codes).

User mistakes (bad option, unknown parameter, malformed file, missing FMU)
end with a one-line error naming the problem and exit code 2; nothing
half-written is left presented as a result."""
from __future__ import annotations

import argparse
import errno
import logging
import os
import sys
from pathlib import Path

from master.data_file_errors import is_data_file_error, load_data_files_or_exit
# the driver's data file is read as the scenarios load: a broken one, in a line (the physics' files
# are read where a command first needs the physics, and main() says those alike)
load_data_files_or_exit("caravan-cosim", ("master.scenarios",))
from master.scenarios import IMPULSE_AMPLITUDE_DEG  # noqa: E402
from master.interrupts import deferred_interrupts, interrupted_exit_code
from caravan_cosim.analysis_commands import levers, report, stability, stability_map, study
from caravan_cosim.common import (DEFAULT_BUILD, EXIT_CODES, INTERNAL_ERROR, PARAMETERS_HELP, UserError,
                                  _set_names, build)
from caravan_cosim.run_command import DEFAULT_ALGORITHM, DEFAULT_OUTPUT_INTERVAL, DEFAULT_STEP, run
from caravan_cosim.regress_command import regress


def _cluster_options(parser: argparse.ArgumentParser, what: str) -> None:
    """--jobs and --scheduler of a command whose cases run on dask (analysis.parallel)."""
    parser.add_argument("--jobs", type=int, default=2, help=f"{what} on a local dask cluster of this many worker "
                                                            "processes (default 2; 1: in this process)")
    parser.add_argument("--scheduler", help="address of a running dask scheduler (e.g. tcp://host:8786); "
                                            "default: a local cluster of --jobs workers")


class _OneLineParser(argparse.ArgumentParser):
    """argparse's own errors (a value that is no number, an unknown option) in one line, as the
    commands' are, with where the options are told instead of the whole usage block."""
    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (options: {self.prog} --help)\n")


def make_parser() -> argparse.ArgumentParser:
    from analysis.cli_args import STUDY_METHODS as METHODS
    from master.algorithms import ALGORITHMS
    from master.algorithms.settings import COMMAND_TOLERANCE
    from master.scenarios import (DEFAULT_SPEED, DEFAULT_STOP_TIME, SCENARIO_FIELDS, SCENARIOS, STEER_PAD_FINAL_SPEED,
                            TOWING_SPEED, Scenario)
    sc = Scenario()
    from master.system_description import DEFAULT_SYSTEM, SYSTEMS
    codes = "exit codes: " + "; ".join(f"{k} {v}" for k, v in EXIT_CODES.items())
    ap = _OneLineParser(prog="caravan-cosim", description=(
        "Car-caravan lateral stability (Fratila 1994) as an FMI 2.0 co-simulation."), epilog=codes)
    ap.add_argument("-v", "--verbose", action="count", default=0,
                    help="more log output on stderr: -v the FMUs' messages and the master's steps "
                         "(accepted/rejected, discards), at DEBUG")
    ap.add_argument("-q", "--quiet-log", action="store_true", help="only errors on stderr")
    ap.add_argument("--log-fmi", action="store_true", help="log every FMI call (fmpy's call logger; implies -v)")
    sub = ap.add_subparsers(dest="command", required=True)
    ap.command_parsers = sub.choices      # (each command's own parser: main says its mistakes by it)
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
    st.add_argument("--amplitude", type=float, default=IMPULSE_AMPLITUDE_DEG,
                    help=f"steering-wheel amplitude of the impulse [deg] (default {IMPULSE_AMPLITUDE_DEG:g}, the thesis'; with --target-g "
                         "the trial run's): a smaller one keeps the caravan's wheels on the road")
    st.add_argument("--target-g", type=float, help="size the impulse per speed for this peak caravan lateral "
                                                   "acceleration [g] (the thesis aimed at 0.4); default: --amplitude")
    _cluster_options(st, "speeds run")
    st.add_argument("--ssp", help="the .ssp to run (default: build/CarCaravan.ssp, built if missing)")
    st.add_argument("--out", default="out/stability", help="output directory (default out/stability)")
    st.add_argument("--quiet", action="store_true", help="no progress bar (shown only on a terminal)")
    mp = sub.add_parser("map", help="critical speed (eigenvalues) over a grid of two parameters: "
                                    "DIR/map.csv (one line per point, resumable) and map.png")
    mp.add_argument("--x", required=True, metavar="COMPONENT.PARAMETER=START:STOP:COUNT",
                    help="first axis, e.g. caravan.hitch_to_cog=2.9:3.4:11")
    mp.add_argument("--y", required=True, metavar="COMPONENT.PARAMETER=START:STOP:COUNT",
                    help="second axis, e.g. caravan.yaw_inertia=539:2156:11")
    mp.add_argument("--parameter-set", default="baseline", help="parameter set the grid is about (default baseline)")
    mp.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP)
    mp.add_argument("--set", action="append", metavar="COMPONENT.PARAMETER=VALUE", help="further changes (repeatable)")
    _cluster_options(mp, "points computed")
    mp.add_argument("--out", default="out/map", help="output directory (default out/map); an earlier run of the "
                                                     "same grid there is resumed")
    mp.add_argument("--quiet", action="store_true", help="no progress bar")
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
    _cluster_options(sd, "runs")
    sd.add_argument("--ssp", help="the .ssp for --method time (default: build/CarCaravan.ssp, built if missing)")
    sd.add_argument("--parameter-set", default="baseline",
                    help="parameter set every case is changed from (default baseline; thesis-program: the "
                         "thesis' tables' model, docs/validation.md)")
    sd.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP)
    sd.add_argument("--set", action="append", metavar="COMPONENT.PARAMETER=VALUE",
                    help="a change to every case, the default included (repeatable); not of what the study's cases set")
    sd.add_argument("--out", help="output directory (default out/study-NAME); an earlier run there is resumed")
    sd.add_argument("--quiet", action="store_true", help="no progress bar")
    rp = sub.add_parser("report", help="rerun every thesis study and write the validation report "
                                       "(DIR/report.md, a plot per study, the score)")
    rp.add_argument("--method", choices=METHODS, default="time",
                    help="time (the thesis' co-simulated impulse, default) or eigen (the linearised model)")
    rp.add_argument("--only", nargs="+", action="extend", metavar="NAME", help="just these studies")
    _cluster_options(rp, "the studies' runs")
    rp.add_argument("--ssp", help="the .ssp (default: build/CarCaravan.ssp, built if missing)")
    rp.add_argument("--quiet", action="store_true", help="no progress bar (one per study, shown only on a terminal)")
    rp.add_argument("--out", default="docs/validation", help="output directory (default docs/validation); "
                                                             "studies already there are resumed")
    rp.add_argument("--parameter-set", default="baseline",
                    help="parameter set every case is changed from (default baseline); another set needs "
                         "its own --out")
    rp.add_argument("--parameters", metavar="FILE", help=PARAMETERS_HELP)
    rp.add_argument("--set", action="append", metavar="COMPONENT.PARAMETER=VALUE",
                    help="a change to every case (repeatable); needs its own --out")
    from master.crosscheck import models_dir     # (the version is read when exporting: importlib.metadata is slow)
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
    rg.add_argument("--cases", metavar="FILE",
                    help="a cases file of one's own, in regression/cases.toml's form (default that file); its "
                         "goldens are in golden/ beside it unless --golden says")
    rg.add_argument("--update", action="store_true", help="rewrite the goldens (a deliberate change) and "
                                                          "say what moved")
    rg.add_argument("--report", metavar="DIR", help="write DIR/report.md and overlay plots of every signal "
                                                   "that left its band")
    rg.add_argument("--set", action="append", metavar="COMPONENT.PARAMETER=VALUE",
                    help="change a parameter in every case (to see what a change moves)")
    rg.add_argument("--junit", metavar="FILE", help="also write the results as JUnit XML (one test case per "
                                                    "regression case), the report format CI servers read")
    rg.add_argument("--build", help="the build folder with the FMUs and .ssp (default build/, built if missing)")
    rg.add_argument("--golden", help="the goldens' folder (default regression/golden; with --cases FILE, "
                                     "golden/ beside FILE)")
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
    r.add_argument("--step", type=float, help=f"fixed step, or initial step of adaptive/ecco [s] (default {DEFAULT_STEP:g}; "
                                              "their steps stay within the .ssd's MaxStep, 20 ms for the car and "
                                              "caravan)")
    r.add_argument("--tolerance", type=float, help="tolerance of adaptive/ecco, relative to each coupling "
                                                   f"signal's size (default {COMMAND_TOLERANCE:g}; what each tolerance gives "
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
    from master.fmi_log import trace_fmi_calls
    trace_fmi_calls(args.log_fmi)
    _say_model_warnings()


def _say_model_warnings() -> None:
    """The physics' warnings about the settings (vehicle_physics, built in this process by the analyses)
    as one line each, as the FMUs' are said, not as Python's file:line report; each once."""
    import warnings
    from master.fmi_log import say_model_warning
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


def _with_negative_values_attached(argv: list[str]) -> list[str]:
    """`--speeds -15,20` as `--speeds=-15,20`: argparse takes a value that starts with '-' and is no
    plain number for an option and says "expected one argument", hiding the negative speed that
    the command's own check would name. (No positional argument of these commands is a number.)"""
    out: list[str] = []
    for token in argv:
        if (out and out[-1].startswith("--") and "=" not in out[-1] and len(token) > 1
                and token[0] == "-" and (token[1].isdigit() or token[1] == ".")):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = make_parser()
    args, extra = ap.parse_known_args(_with_negative_values_attached(sys.argv[1:] if argv is None else list(argv)))
    if extra:           # said by the command they were given to, whose options they are not
        ap.command_parsers.get(args.command, ap).error(f"unrecognized arguments: {' '.join(extra)}")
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
        if exc.errno not in _USER_FILE_ERRORS:
            return _internal_error(args)
        # an --out, --report or --build that names a file, a folder this user cannot write, a read-only
        # or full file system: the machine's answer, not the tool's fault
        print(f"caravan-cosim: error: cannot use {exc.filename or 'the path'}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        if is_data_file_error(exc):     # a data file broken as the physics loads it, no command's own message
            print(f"caravan-cosim: error: {exc}", file=sys.stderr)
            return 2
        return _internal_error(args)


# the file-system answers to a user's paths (a file where a folder belongs, no permission, read-only, full)
_USER_FILE_ERRORS = {errno.EEXIST, errno.ENOTDIR, errno.EISDIR, errno.EACCES, errno.EPERM, errno.EROFS,
                     errno.ENOSPC, errno.EDQUOT, errno.ENOENT, errno.ENAMETOOLONG}


def _internal_error(args) -> int:
    """A fault of the tool itself: its own exit code (not 1, a regression's), with the traceback to report."""
    import traceback
    traceback.print_exc()
    print(f"caravan-cosim: internal error in '{args.command}' (a bug: the traceback above says where; "
          f"please report it)", file=sys.stderr)
    return INTERNAL_ERROR


def export_crosscheck_command(args) -> int:
    from master.crosscheck import export_crosscheck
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
    anyway, and pythonfmu's exit crash, which is disarmed first (master.pythonfmu_exit)."""
    code = main(sys.argv[1:])
    if _ENDED.get("command") != "run":
        sys.exit(code)
    logging.shutdown()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:        # the reader went away: nothing more to say
        pass
    from master.pythonfmu_exit import neutralise_pythonfmu_exit_crash
    neutralise_pythonfmu_exit_crash()
    os._exit(code)


if __name__ == "__main__":
    entry()
