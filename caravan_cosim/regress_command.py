"""`caravan-cosim regress`: the co-simulation regression check against the goldens, for CI."""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

from caravan_cosim.common import (DEFAULT_BUILD, UserError, _build_is_stale, _names_listed, _set_values,
                                  _warn_atypical, _warn_stale_build, build)


def regress(args: argparse.Namespace) -> int:
    from analysis.regress import (CASES_FILE, RegressError, at_time, check_text, default_golden_dir, describe_case,
                                  excess_text, load_cases, miss_text, run_regression, write_junit, write_report)
    from vehicle_physics.parameters import ParameterError
    from master.ssp_archive import SspError
    from master.units import MasterError

    if args.only is not None:       # an empty one (a CI variable unset) is no list, not every case
        args.only = _names_listed(args.only)
        if not args.only:
            raise UserError("--only names no case (regress --list names them)")
    cases_file = Path(args.cases) if args.cases else CASES_FILE
    if args.cases and not cases_file.is_file():
        raise UserError(f"--cases {args.cases}: no such file")
    if args.list:
        try:
            cases = load_cases(cases_file)
        except RegressError as exc:
            raise UserError(str(exc)) from None
        unknown = [n for n in args.only or [] if n not in cases]
        if unknown:
            raise UserError(f"unknown regression case {unknown[0]!r} (choose from {', '.join(cases)})")
        for name in dict.fromkeys(args.only or cases):
            print(f"{name:18s} {describe_case(cases[name])}")
        return 0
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
    golden_dir = Path(args.golden) if args.golden else default_golden_dir(cases_file)
    if args.update:                  # the goldens' folder is written to: found now, not after the runs
        _writable_folder(golden_dir, f"--update: {golden_dir}")
    regress_sets = _set_values(args.set)      # (a relative tyre file: the working folder's, as run's --set)
    _check_components(regress_sets, cases_file)
    _warn_atypical(regress_sets)
    # the cheap refusals above come first; then the build, which takes seconds, and which cases that
    # all run systems of their own (`ssp`) do not need
    build_dir = Path(args.build) if args.build else DEFAULT_BUILD
    own_build = not _only_other_systems(cases_file, args.only)
    if own_build and args.build and not (build_dir / "CarCaravan.ssp").exists():
        raise UserError(f"no CarCaravan.ssp in {build_dir} (build it with caravan-cosim build --out DIR)")
    try:
        if own_build and not (build_dir / "CarCaravan.ssp").exists():
            print(f"building FMUs and SSP into {DEFAULT_BUILD} ...", file=sys.stderr)
            build(DEFAULT_BUILD, quiet=True)
        elif own_build and not args.build and _build_is_stale(build_dir):
            # the default build is the checkout's: a regression check of older FMUs would pass unseen
            print(f"{DEFAULT_BUILD} was built from other sources than this checkout's: rebuilding it ...",
                  file=sys.stderr)
            build(DEFAULT_BUILD, quiet=True)
    except KeyboardInterrupt:        # (Ctrl-C, SIGTERM) the JUnit a CI server reads says that nothing ran
        left = list(dict.fromkeys(args.only or _regress_case_names(cases_file)))
        why = "interrupted while the FMUs were built, before any check"
        if args.report:
            _write_or_say("--report", lambda: write_report(Path(args.report), [], left, update=args.update), "report")
        if args.junit:
            _write_or_say("--junit", lambda: write_junit(Path(args.junit), [], left, why), "JUnit XML")
        print(f"interrupted while the FMUs were built: {len(left)} not run ({', '.join(left)})", file=sys.stderr)
        raise
    warning, runs_stale = _warn_stale_build(build_dir) if own_build else (None, False)
    if runs_stale and args.update:
        raise UserError(f"--update: {warning}: goldens of that build would not be this code's; rebuild first "
                        f"(caravan-cosim build --out {build_dir})")
    t0 = time.perf_counter()
    printed: list = []
    width = max(map(len, args.only or _regress_case_names(cases_file)), default=0)

    def say(r) -> None:             # each case's verdict as it is made: a CI log shows progress
        printed.append(r)
        state = "ERROR" if r.error else "written" if args.update else "ok" if r.passed else "REGRESSION"
        said = "; ".join(n for n in (r.error, r.note) if n)
        print(f"{r.case:{width}s}  {state}" + (f" - {said}" if said else ""), flush=True)
        for c in r.checks:            # one line per signal outside its band; with -v every check's
            if not c.passed:
                print(f"{'':{width}s}    {c.name}: {excess_text(c)}" + at_time(c)
                      + (f" ({miss_text(c)})" if miss_text(c) and math.isfinite(c.worst) else ""), flush=True)
            elif args.verbose and not args.update:
                print(f"{'':{width}s}    {check_text(c)}", flush=True)
    try:
        load_cases(cases_file)        # its own mistakes first: they hide behind no other (a golden folder's)
        if not args.update and not golden_dir.is_dir():     # before any run (said in the JUnit too)
            if args.golden or not args.cases:
                given = f" --cases {args.cases}" if args.cases else ""
                raise RegressError(f"--golden {golden_dir}: no such folder (regress --update{given} --golden DIR "
                                   "writes goldens)")
            raise RegressError(f"no goldens beside --cases {args.cases}: no folder {golden_dir} (regress "
                               f"--update --cases {args.cases} writes them there)")
        results = run_regression(build_dir, args.only, args.update, golden_dir, regress_sets,
                                 cases_file=cases_file, on_result=say)
    except KeyboardInterrupt:
        # what was checked is reported (the JUnit a CI server reads too), the rest said not run
        done = {r.case for r in printed}
        left = [n for n in dict.fromkeys(args.only or _regress_case_names(cases_file)) if n not in done]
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
                cases = list(dict.fromkeys(args.only)) if args.only else list(load_cases(cases_file))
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
    """That `folder` can be written to (or made, where the nearest folder above it that exists can),
    before a run whose results go there: a read-only or full file system is found now, not after the
    run. Nothing is left behind: the folder itself is made by whoever writes into it."""
    import tempfile
    there = Path(folder)
    while not there.exists() and there != there.parent:
        there = there.parent
    if not there.is_dir():
        raise UserError(f"{option}: cannot write there ({there} is a file, not a folder)")
    try:
        fd, probe = tempfile.mkstemp(dir=there, prefix=".write-check-")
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


def _check_components(sets: dict[str, object], cases_file: Path) -> None:
    """A --set whose component no system has is a mistake (each case takes the --set values its own
    system has a place for, so a misspelt component would otherwise change nothing, unsaid): the
    project's systems and those the cases file names (`ssp`)."""
    from analysis.regress import RegressError, ssp_components, load_cases
    from master.suggest import did_you_mean
    from master.system_description import SYSTEMS
    known = list(dict.fromkeys(c for d in SYSTEMS.values() for c in d.components))
    if sets:
        try:
            cases = load_cases(cases_file)
        except RegressError:
            cases = {}              # (the cases file's own mistake is said where it is read)
        for case in (c for c in cases.values() if "ssp_path" in c):
            known += sorted((ssp_components(case["ssp_path"]) or set()) - set(known))
    for key in sets:
        component = key.partition(".")[0]
        if component not in known:
            raise UserError(f"--set {key}: no component '{component}' in the systems (components: "
                            f"{', '.join(known)})" + did_you_mean(component, known))


def _only_other_systems(cases_file: Path, only: list[str] | None) -> bool:
    """Whether every case to run names a system of its own (`ssp`), so that none needs this project's
    FMUs built. False where the cases file cannot be read (its mistake is said where it is read)."""
    from analysis.regress import RegressError, load_cases
    try:
        cases = load_cases(cases_file)
    except RegressError:
        return False
    names = set(only or cases)
    return bool(names) and names <= set(cases) and all("ssp_path" in cases[n] for n in names)


def _regress_case_names(cases_file: Path) -> list[str]:
    from analysis.regress import RegressError, load_cases
    try:
        return list(load_cases(cases_file))
    except RegressError:
        return []
