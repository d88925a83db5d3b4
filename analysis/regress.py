"""Co-simulation regression runs against golden results (`caravan-cosim regress`).

The cases and their tolerances are in regression/cases.toml, the goldens in
regression/golden/ (gzip CSV on the output grid; the stability case as
JSON). A signal passes when, at every time t, the new value lies inside the
golden's band: [min - dv, max + dv] of the golden over [t - dt, t + dt]
(dt the case's time tolerance, dv its value tolerance times the golden
signal's range; the golden is taken as linear between its samples), the
way the FMI cross-check tools compare results. The report (markdown, an overlay plot of every signal that left its band, the
table of the worst deviations) goes to --report DIR. Goldens written with --set (into a folder of
one's own, --golden DIR) are noted in that folder's settings.json, and a run whose --set differs
says so beside its verdict.
"""
from __future__ import annotations

import gzip
import io
import json
import math
import os
import re
import sys
from time import perf_counter as _clock
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from master.toml_file import read_toml

ROOT = Path(__file__).resolve().parent.parent
CASES_FILE = ROOT / "regression" / "cases.toml"
GOLDEN_DIR = ROOT / "regression" / "golden"
OUTPUT_INTERVAL = 0.02
STEP = 5e-3


class RegressError(ValueError):
    """A problem with the cases file, a golden or an option; the message names it (`reason`: what
    is wrong, without the way to mend it)."""
    def __init__(self, message: str, reason: str | None = None):
        super().__init__(message)
        self.reason = reason or message


def update_command(name: str, golden_dir: Path, cases_file: Path = CASES_FILE) -> str:
    """The command that writes one case's golden into its folder (never all the project's goldens),
    from its cases file."""
    cases_file = Path(cases_file)
    own_cases = cases_file.resolve() == CASES_FILE.resolve()
    return (f"caravan-cosim regress --update --only {name}"
            + ("" if own_cases else f" --cases {cases_file}")
            + ("" if Path(golden_dir).resolve() == default_golden_dir(cases_file).resolve()
               else f" --golden {golden_dir}"))


def default_golden_dir(cases_file: Path = CASES_FILE) -> Path:
    """Where a cases file's goldens are unless --golden says: the project's beside its cases
    (regression/golden), a cases file of one's own likewise (DIR/cases.toml: DIR/golden)."""
    return GOLDEN_DIR if Path(cases_file).resolve() == CASES_FILE.resolve() else Path(cases_file).parent / "golden"


def case_stop_time(case: Mapping[str, Any]) -> float:
    """Where a case's run ends: its scenario's stop time, else, for a system of one's own, its
    DefaultExperiment's, else the scenario's default."""
    from master.ssp_archive import ssd_default_stop_time
    from master.scenarios import Scenario
    sc = {k: v for k, v in dict(case.get("scenario", {})).items() if k != "extra"}
    own = ssd_default_stop_time(Path(case["ssp_path"])) if "ssp_path" in case and "stop_time" not in sc else None
    return own or Scenario(**sc).resolved().stop_time


def case_output_interval(case: Mapping[str, Any]) -> tuple[float, float]:
    """(step, result interval) of a case: its `step` (default STEP), results a whole number of steps
    apart, OUTPUT_INTERVAL or the nearest."""
    step = float(case.get("step", STEP))
    return step, step * max(1, round(OUTPUT_INTERVAL / step))


def case_overrides(case: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict:
    """The --set values a case's system has a place for (the car alone has no caravan or link; a
    system of one's own, `ssp`, its own components)."""
    from master.system_description import SYSTEMS
    if "ssp_path" in case:
        components = ssp_components(case["ssp_path"])
    else:
        system = dict(case.get("scenario", {})).get("system", "CarCaravan")
        components = SYSTEMS[system].components if system in SYSTEMS else None
    return {k: v for k, v in overrides.items() if components is None or k.split(".")[0] in components}


def ssp_components(ssp: Path) -> set[str] | None:
    """The names of the components of an .ssp's system, its subsystems' too (None where it cannot be
    read: its run then says why)."""
    from master.ssp_archive import DEFAULT_SSD, SSD_NS, ssd_root
    try:
        return {e.get("name") for e in ssd_root(Path(ssp), DEFAULT_SSD).iter(f"{{{SSD_NS['ssd']}}}Component")}
    except Exception:
        return None


def case_ssp(case: Mapping[str, Any], build_dir: Path) -> Path:
    """The .ssp a case runs: its own (`ssp`, resolved by load_cases), else the build's of its system."""
    if "ssp_path" in case:
        return Path(case["ssp_path"])
    return Path(build_dir) / f"{dict(case.get('scenario', {})).get('system', 'CarCaravan')}.ssp"


@dataclass
class SignalCheck:
    name: str
    worst: float            # largest excursion outside the band (0 inside), in the signal's units
    worst_time: float
    band: float             # dv
    passed: bool
    new_value: float | None = None         # ours where it is worst (stability: our value)
    golden_range: tuple | None = None      # the golden's [min, max] over the time window there (stability: its value)
    unit: str = ""
    time_tolerance: float = 0.0            # dt: the band's window is [t - dt, t + dt]
    relative: float | None = None          # dv as a share of the golden's range (None: an absolute tolerance)
    difference: float = 0.0                # largest |ours - golden| at the same times (what an --update moves)


def quantity(x: float, check: SignalCheck, form: str = "{:.4g}") -> str:
    """A value of a check's signal with its unit ("6.841 N"; a ratio bare)."""
    return form.format(x) + (f" {check.unit}" if check.unit not in ("", "1") else "")


def excess_text(c: SignalCheck, form: str = "{:.3g}", pm: str = "±") -> str:
    """How far a check is outside its band, "0.012 rad beyond ±0.0005 rad", or which side has no value."""
    if c.worst == math.inf and c.relative is None and (c.new_value is None) != (c.golden_range is None):
        return (f"the golden has no value, this run {quantity(c.new_value, c, '{:.6g}')}" if c.golden_range is None
                else f"this run has no value, the golden {quantity(c.golden_range[0], c, '{:.6g}')}")
    if c.worst == math.inf and c.relative is not None:     # (band_check: a value of ours that is no number)
        return "this run's value is no number"
    return f"{quantity(c.worst, c, form)} beyond {pm}{quantity(c.band, c, form)}{tolerance_text(c).replace('+-', pm)}"


def miss_text(check: SignalCheck) -> str:
    """Ours against the band where a check is worst: "new 344.1 N, band 305.1 to 337.3 N" (the
    golden's range over the time window there, widened by the value tolerance)."""
    if check.new_value is None and check.golden_range is None:
        return ""
    ours = "none" if check.new_value is None else quantity(check.new_value, check, "{:.6g}")
    if check.golden_range is None:
        return f"new {ours}, golden none"
    lo, hi = check.golden_range
    return f"new {ours}, band {lo - check.band:.6g} to {quantity(hi + check.band, check, '{:.6g}')}"


def at_time(check: SignalCheck, form: str = " at {:.2f} s") -> str:
    """Where a check's worst excursion lies, or nothing for a check without a time (stability)."""
    return "" if math.isnan(check.worst_time) else form.format(check.worst_time)


@dataclass
class CaseResult:
    case: str
    passed: bool
    checks: list = field(default_factory=list)
    note: str = ""
    time: Any = None
    new: dict = field(default_factory=dict)
    golden: dict = field(default_factory=dict)
    golden_time: Any = None
    seconds: float = 0.0    # wall time of the case's run
    error: str = ""         # why the case could not be checked (its golden missing or unreadable): no verdict


SETTINGS_FILE = "settings.json"      # the --set values goldens were written with (record_golden_settings)
CASE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


#: the settings of each kind of case (a key that is none of them is a typo: refused, not ignored)
SCENARIO_CASE_KEYS = ("scenario", "signals", "time_tolerance", "value_tolerance", "parameter_set", "ssp", "step")
STABILITY_CASE_KEYS = ("kind", "speeds", "damping_tolerance", "speed_tolerance")


def _check_case_keys(path: Path, name: str, case: Mapping[str, Any]) -> None:
    """RegressError naming a case's key that is no setting of its kind, a `kind` that is none, and a
    scenario's key that is no scenario field (each with what was likely meant)."""
    from master.scenarios import SCENARIO_FIELDS
    from master.suggest import did_you_mean
    kind = case.get("kind")
    if "kind" in case and kind != "stability":
        raise RegressError(f"{path}: [{name}] kind: {kind!r} is no kind of case" + did_you_mean(str(kind), ["stability"])
                           + " (\"stability\": the baseline stability table; a scenario case has no kind)")
    known = STABILITY_CASE_KEYS if kind == "stability" else SCENARIO_CASE_KEYS
    for key in case:
        if key not in known and key != "ssp_path":
            raise RegressError(f"{path}: [{name}] {key}: no setting of a {'stability' if kind else 'scenario'} case"
                               + did_you_mean(key, known) + f" (its settings: {', '.join(known)})")
    if "scenario" in case:
        sc = case["scenario"]
        if not isinstance(sc, dict):
            raise RegressError(f"{path}: [{name}] scenario: a table of scenario fields, got {sc!r}")
        fields = (*SCENARIO_FIELDS, "extra")
        for key in sc:
            if key not in fields:
                # run's --amplitude is the field amplitude_deg: said where the name is run's option's
                meant = did_you_mean(key, fields) or did_you_mean(f"{key}_deg", fields)
                raise RegressError(f"{path}: [{name}] scenario.{key}: no scenario field{meant} (the fields: "
                                   f"{', '.join(fields)})")
        extra = sc.get("extra", {})
        if not isinstance(extra, dict) or any("." not in str(k) or isinstance(v, (dict, list))
                                              for k, v in extra.items()):
            nested = isinstance(extra, dict) and any(isinstance(v, dict) for v in extra.values())
            raise RegressError(f"{path}: [{name}] scenario.extra: a table of \"component.parameter\" = value"
                               + (" (quote each key: TOML reads caravan.yaw_inertia unquoted as a table "
                                  "caravan holding yaw_inertia)" if nested else ""))


def case_origins(name: str, case: Mapping[str, Any]) -> dict[str, str]:
    """Where each of a case's own component settings was given, for the messages about them."""
    extra = dict(case.get("scenario", {})).get("extra", {})
    return {key: f"[{name}] scenario.extra" for key in (extra if isinstance(extra, dict) else {})}


def load_cases(path: Path = CASES_FILE) -> dict[str, dict]:
    cases = read_toml(path, RegressError, "regression cases file")
    for name, case in cases.items():
        if not isinstance(case, dict):
            raise RegressError(f"{path}: {name} = {case!r}: each case is a table ([{name}])")
        _check_case_keys(path, name, case)
        extra = case.get("scenario", {}).get("extra")
        if extra:           # a relative tyre file of the case's: beside the cases file, as a parameter file's
            from analysis.cli_args import text_as_meant
            from vehicle_physics.parameters import ParameterError
            try:
                case["scenario"]["extra"] = {k: text_as_meant(k, v, Path(path).parent,
                                                              f"{path}: [{name}] scenario.extra")
                                             for k, v in extra.items()}
            except ParameterError as exc:
                raise RegressError(str(exc)) from None
        # a case's name is its golden's file name in the golden folder, beside SETTINGS_FILE
        if not CASE_NAME.fullmatch(name):
            raise RegressError(f"{path}: case name {name!r}: use letters, digits, '_', '-' and '.' only "
                               f"(it names the case's golden file)")
        if f"{name}.json" == SETTINGS_FILE:
            raise RegressError(f"{path}: case name {name!r} is taken by the golden folder's {SETTINGS_FILE}")
        stability = case.get("kind") == "stability"
        if "ssp_path" in case:               # (the key the file's `ssp` is resolved into, below)
            raise RegressError(f"{path}: [{name}] ssp_path: no case setting; `ssp` names a system's .ssp")
        if "ssp" in case:                    # a system of one's own, beside the cases file
            given = case["ssp"]
            if stability or not isinstance(given, str) or not given:
                raise RegressError(f"{path}: [{name}] ssp: the path of an .ssp file (relative to the cases file) "
                                   f"for a scenario case, got {given!r}")
            found = (Path(path).parent / given).resolve()
            if not found.is_file():
                raise RegressError(f"{path}: [{name}] ssp: no such file: {found}")
            case["ssp_path"] = str(found)
        if "step" in case:
            step = case["step"]
            if isinstance(step, bool) or not isinstance(step, (int, float)) or not (0.0 < step < math.inf):
                raise RegressError(f"{path}: [{name}] step: a number > 0 [s] is needed, got {step!r}")
        if not stability:
            try:
                case_stop_time(case)         # the scenario as the runs build it: a mistake is named now
            except Exception as exc:         # (a ScenarioError, a key no scenario has)
                raise RegressError(f"{path}: [{name}] scenario: {exc}") from None
        # the keys the comparison reads, checked before any run (a run's worth of time is not lost)
        listed = "speeds" if stability else "signals"
        items = case.get(listed)
        if not (isinstance(items, list) and items):
            raise RegressError(f"{path}: [{name}] {listed}: a non-empty list is needed, "
                               + ("but it is missing" if listed not in case else f"got {items!r}"))
        for key in ("damping_tolerance", "speed_tolerance") if stability else ("time_tolerance", "value_tolerance"):
            value = case.get(key)
            if key not in case:
                raise RegressError(f"{path}: [{name}] {key}: missing (a number >= 0; 0: exact)")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0.0 <= value < math.inf):
                raise RegressError(f"{path}: [{name}] {key}: a number >= 0 is needed (0: exact), got {value!r}")
    return cases


def describe_case(case: Mapping[str, Any]) -> str:
    """A case in one line: its scenario, speed, parameter set and what it compares."""
    def num(v) -> str:          # the file's values as written, a number shortest (the shape is not checked)
        return format(v, "g") if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)
    if case.get("kind") == "stability":
        speeds = ", ".join(num(v) for v in case.get("speeds", []))
        return f"the baseline stability table at {speeds} m/s (the damping at each speed, the zero-damping and the D = 0.05 speeds)"
    sc = case.get("scenario", {})
    sc = sc if isinstance(sc, dict) else {}
    if "ssp" in case:       # another system: the scenario's settings apply where it has them
        said = [f"{case['ssp']}" + (f", {sc['name']}" if "name" in sc else "")]
    else:
        said = [str(sc.get("name", "impulse")) + (f" on {sc['system']}" if "system" in sc else "")]
    if "speed" in sc:
        said.append(f"{num(sc['speed'])} m/s" + (f" to {num(sc['final_speed'])}" if "final_speed" in sc else ""))
    if "amplitude_deg" in sc:
        said.append(f"{num(sc['amplitude_deg'])} deg")
    said.append(f"parameter set {case.get('parameter_set', 'baseline')}")
    extra = sc.get("extra", {})
    said += [f"{k}={num(v)}" for k, v in (extra.items() if isinstance(extra, dict) else [])]
    signals = [str(n) for n in case.get("signals", [])] if isinstance(case.get("signals"), list) else []
    return ", ".join(said) + f"; {len(signals)} signals ({', '.join(signals[:3])}{', ...' if len(signals) > 3 else ''})"


# ----------------------------------------------------------------------------- running a case
def run_case(name: str, case: Mapping[str, Any], build_dir: Path, overrides: Mapping[str, Any],
             units: dict | None = None) -> tuple:
    """(time, {signal: values}, note) of one case; `units` (if given) receives each signal's unit."""
    if case.get("kind") == "stability":
        from analysis.stability import run_stability
        r = run_stability(build_dir / "CarCaravan.ssp", case["speeds"], overrides=dict(overrides), jobs=1,
                          levers=False)
        if units is not None:
            units.update({"speeds": "m/s", "damping": "1", "zero_damping_speed": "m/s",
                          "reference_damping_speed": "m/s"})
        # the speeds go into the golden too: one made at other speeds is named as such, not compared
        return None, {"speeds": [float(v) for v in case["speeds"]], "damping": r["damping"],
                      "zero_damping_speed": r["zero_damping_speed"],
                      "reference_damping_speed": r["reference_damping_speed"]}, ""
    from master.algorithms import AlgorithmSettings, run_cosimulation
    from master.interrupts import cosimulation_running
    from master.scenarios import Scenario, scenario_parameters
    from master.ssp_system import load_ssp
    sc = dict(case.get("scenario", {}))
    extra = dict(sc.pop("extra", {}))
    scenario = Scenario(**sc, extra=extra).resolved()
    ssp = case_ssp(case, build_dir)
    if "ssp_path" in case:
        # a system of one's own: what the scenario implies for this project's car and driver applies
        # where it has them, its `extra` and --set where they must; it runs to its own stop time
        implied = scenario_parameters(replace(scenario, extra={}))
        given = case_overrides(case, {**extra, **overrides})
        scenario = replace(scenario, stop_time=case_stop_time(case))
        loaded = load_ssp(ssp, case.get("parameter_set", "baseline"), given, optional_overrides=implied,
                          origins=case_origins(name, case))
    else:
        params = scenario_parameters(scenario)
        params.update(overrides)
        params = case_overrides(case, params)
        loaded = load_ssp(ssp, case.get("parameter_set", "baseline"), params, origins=case_origins(name, case))
    if units is not None:
        for sig in case["signals"]:
            if sig in loaded.system.outputs:          # the system's own output connector, in its unit
                units[sig] = loaded.system.outputs[sig].unit or ""
                continue
            unit, _, variable = sig.partition(".")
            info = loaded.system.units[unit].variables.get(variable) if unit in loaded.system.units else None
            units[sig] = getattr(info, "unit", None) or ""
    with cosimulation_running() as keep_going:
        try:
            step, interval = case_output_interval(case)
            r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=step), 0.0, scenario.stop_time,
                                 interval, list(case["signals"]), progress=lambda t, s: keep_going())
        finally:
            loaded.system.close()
    return r.time, {n: r[n] for n in case["signals"]}, "" if r.completed else f"ended early: {r.end_reason}"


# ----------------------------------------------------------------------------- goldens
def golden_path(name: str, case: Mapping[str, Any], golden_dir: Path) -> Path:
    return golden_dir / (f"{name}.json" if case.get("kind") == "stability" else f"{name}.csv.gz")


def replace_whole(path: Path, write: Callable[[Path], None]) -> None:
    """write(tmp) into a file of its own beside `path`, then moved onto it: a reader never sees half a
    file, and two processes writing the same path do not share their temporary file."""
    import tempfile
    fd, name = tempfile.mkstemp(dir=Path(path).parent, prefix=f".{Path(path).name}.", suffix=".part")
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        # mkstemp's file is the owner's alone (0600): the result gets the mode a plain open would give
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_golden(path: Path, time, signals: Mapping[str, Any]) -> None:
    def write(tmp: Path) -> None:
        if time is None:
            tmp.write_text(json.dumps(signals, indent=1) + "\n")
            return
        names = list(signals)
        buf = io.StringIO()
        buf.write(",".join(["time"] + names) + "\n")
        np.savetxt(buf, np.column_stack([time] + [signals[n] for n in names]), delimiter=",", fmt="%.9g")
        # mtime 0: the same golden gives the same bytes
        with gzip.GzipFile(tmp, "wb", mtime=0) as fh:
            fh.write(buf.getvalue().encode())
    replace_whole(path, write)



def _set_text(overrides: Mapping[str, Any]) -> str:
    return " ".join(f"--set {k}={v}" for k, v in sorted(overrides.items())) or "no --set"


def read_golden_settings(golden_dir: Path) -> dict[str, dict]:
    """{case: the --set values its golden was written with} of a folder of goldens (none: {})."""
    path = Path(golden_dir) / SETTINGS_FILE
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise RegressError(f"{path}: cannot read it ({exc})") from None
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise RegressError(f"{path}: expected an object of case -> {{parameter: value}}")
    return data


def record_golden_settings(golden_dir: Path, case: str, overrides: Mapping[str, Any]) -> None:
    """Note the --set values a golden was written with (a golden of the model as it is leaves no
    entry, so the project's goldens carry no such file)."""
    data = read_golden_settings(golden_dir)
    if overrides:
        data[case] = json.loads(json.dumps(dict(overrides)))
    else:
        data.pop(case, None)
    path = Path(golden_dir) / SETTINGS_FILE
    if data:
        replace_whole(path, lambda tmp: tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n"))
    else:
        path.unlink(missing_ok=True)


def settings_mismatch(recorded: Mapping[str, Any], overrides: Mapping[str, Any]) -> str:
    """'' when a run's --set values are those its golden was written with, else what differs."""
    if json.loads(json.dumps(dict(overrides))) == dict(recorded):
        return ""
    return f"the golden was written with {_set_text(recorded)}, this run has {_set_text(overrides)}"


STABILITY_KEYS = ("damping", "zero_damping_speed", "reference_damping_speed")


def read_golden(path: Path, cases_file: Path = CASES_FILE) -> tuple:
    """(time, {signal: values}) of a golden (time None for the stability case's JSON). RegressError
    naming the file where it is missing, unreadable, or holds anything but finite numbers: a NaN
    in a golden would make its band NaN, which every value passes."""
    path = Path(path)
    command = update_command(path.name.removesuffix(".csv.gz").removesuffix(".json"), path.parent, cases_file)
    if not path.exists():
        raise RegressError(f"no golden result {path} (create it with {command})", f"no golden result {path}")
    again = f"write it again with {command}"

    def broken(what: str) -> RegressError:
        return RegressError(f"golden {path}: {what}; {again}", f"golden {path}: {what}")
    if path.suffix == ".json":
        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise broken(f"cannot read it ({exc})") from None
        missing = [k for k in STABILITY_KEYS if not isinstance(data, dict) or k not in data]
        if missing:
            raise broken(f"has no {missing[0]}")
        if not isinstance(data["damping"], list):
            raise broken("its damping is no list (one value per speed)")
        speeds = data.get("speeds", [])
        if not isinstance(speeds, list) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in speeds):
            raise broken("its speeds are no list of numbers")
        values = data["damping"] + [data["zero_damping_speed"], data["reference_damping_speed"]]
        if not all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v))
                   for v in values):
            raise broken("holds a value that is neither a finite number nor null")
        return None, data
    try:
        with gzip.open(path, "rt") as fh:
            lines = fh.read().splitlines()
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise broken(f"cannot read it ({' '.join(str(exc).split())})") from None
    header = lines[0].strip().split(",") if lines else []
    rows = []
    for number, line in enumerate(lines[1:], start=2):      # every position said as the file's line
        if not line.strip():
            continue
        items = line.split(",")
        if len(items) != len(header):
            raise broken(f"line {number} has {len(items)} values where the header names {len(header)}")
        try:
            rows.append([float(x) for x in items])
        except ValueError:
            raise broken(f"line {number}: {line.strip()[:60]!r} is no row of numbers") from None
    if not rows or header[:1] != ["time"]:
        raise broken("holds no samples" if header[:1] == ["time"] else "is no table of time and signals")
    data = np.array(rows)
    numbers = [n for n, line in enumerate(lines[1:], start=2) if line.strip()]
    for j, name in enumerate(header):
        bad = np.flatnonzero(~np.isfinite(data[:, j]))
        if bad.size:
            raise broken(f"{name} is {data[bad[0], j]} at line {numbers[bad[0]]}"
                         + (f" (t = {data[bad[0], 0]:g} s)" if j else "") + ": a golden holds finite numbers")
    if np.any(np.diff(data[:, 0]) <= 0.0):
        raise broken("its times do not increase")
    return data[:, 0], {n: data[:, i + 1] for i, n in enumerate(header[1:])}


# ----------------------------------------------------------------------------- comparing
def band_check(t_ref: np.ndarray, ref: np.ndarray, t_new: np.ndarray, new: np.ndarray,
               dt: float, dv: float) -> tuple[float, float]:
    """(worst excursion outside the golden's band, its time); 0 when inside everywhere."""
    worst, when = 0.0, float("nan")
    # the windows' ends, for every sample at once
    lo_i, hi_i = np.searchsorted(t_ref, t_new - dt), np.searchsorted(t_ref, t_new + dt)
    ends_lo, ends_hi = np.interp(t_new - dt, t_ref, ref), np.interp(t_new + dt, t_ref, ref)
    for i, t in enumerate(t_new):
        if t < t_ref[0] - dt or t > t_ref[-1] + dt or not math.isfinite(new[i]):
            return math.inf, float(t)      # no golden near this time, or no number of ours (NaN passes no band)
        lo, hi = _window(ref, lo_i[i], hi_i[i], ends_lo[i], ends_hi[i])
        out = max(lo - dv - new[i], new[i] - hi - dv, 0.0)
        if out > worst:
            worst, when = float(out), float(t)
    return worst, when


def _window(ref: np.ndarray, lo_i: int, hi_i: int, end_lo: float, end_hi: float) -> tuple[float, float]:
    """[min, max] of the golden's samples lo_i:hi_i and its values at the window's two ends."""
    inner = ref[lo_i:hi_i]
    if len(inner) == 0:
        return min(end_lo, end_hi), max(end_lo, end_hi)
    return float(min(inner.min(), end_lo, end_hi)), float(max(inner.max(), end_lo, end_hi))


def golden_window(t_ref: np.ndarray, ref: np.ndarray, t: float, dt: float) -> tuple[float, float]:
    """The golden's [min, max] over [t - dt, t + dt] (linear between its samples): the band before dv."""
    lo_i, hi_i = np.searchsorted(t_ref, [t - dt, t + dt])
    end_lo, end_hi = np.interp([t - dt, t + dt], t_ref, ref)
    return _window(ref, lo_i, hi_i, float(end_lo), float(end_hi))


def compare_case(name: str, case: Mapping[str, Any], time, new: Mapping[str, Any], golden: tuple,
                 note: str = "", units: Mapping[str, str] | None = None,
                 golden_dir: Path = GOLDEN_DIR, cases_file: Path = CASES_FILE) -> CaseResult:
    t_ref, ref = golden

    def misfit(what: str) -> RegressError:          # the golden does not fit the case
        return RegressError(f"{what} ({update_command(name, golden_dir, cases_file)})", what)

    def unit_of(signal: str) -> str:
        return (units or {}).get(signal, "")
    res = CaseResult(name, True, note=note, time=time, new=dict(new), golden=dict(ref), golden_time=t_ref)
    if case.get("kind") == "stability":
        tol_d, tol_v = float(case["damping_tolerance"]), float(case["speed_tolerance"])
        made_at = ref.get("speeds")      # (a golden written before it held them: by position)
        if made_at is not None and [float(v) for v in made_at] != [float(v) for v in case["speeds"]]:
            raise misfit(f"the golden was made at {', '.join(f'{v:g}' for v in made_at)} m/s, the case runs "
                         f"{', '.join(f'{float(v):g}' for v in case['speeds'])} m/s")
        if len(ref["damping"]) != len(new["damping"]):
            raise misfit(f"the golden holds {len(ref['damping'])} damping values, the case has "
                         f"{len(new['damping'])} speeds")

        def check(label, a, b, tol, unit):
            both = a is not None and b is not None
            ok = (a is None) == (b is None) and (a is None or abs(a - b) <= tol)
            return SignalCheck(label, 0.0 if ok else (abs(a - b) - tol if both else math.inf), float("nan"), tol,
                               ok, a, None if b is None else (b, b), unit,
                               difference=abs(a - b) if both else (0.0 if ok else math.inf))
        for i, (a, b) in enumerate(zip(new["damping"], ref["damping"])):
            res.checks.append(check(f"damping at {case['speeds'][i]:g} m/s", a, b, tol_d, unit_of("damping")))
        for key in ("zero_damping_speed", "reference_damping_speed"):
            res.checks.append(check(key, new[key], ref[key], tol_v, unit_of(key)))
    else:
        if time is None or len(time) == 0:          # the model failed before its first result: a regression
            res.passed, res.note = False, note or "the run produced no output"
            return res
        dt = float(case["time_tolerance"])
        stop = case_stop_time(case)
        if t_ref[0] > time[0] + dt or abs(t_ref[-1] - stop) > dt:
            raise misfit(f"the golden covers {t_ref[0]:g} to {t_ref[-1]:g} s, the case {time[0]:g} to {stop:g} s")
        # (the run's note says it did not finish; the signals are checked up to where it stopped)
        ended_early = bool(note) or time[-1] < stop - dt
        missing = [sig for sig in case["signals"] if sig not in ref]
        if missing:
            raise misfit(f"the golden has no signal {', '.join(missing)}")
        for sig in case["signals"]:
            span = float(np.ptp(ref[sig])) or 1.0
            relative = float(case["value_tolerance"])
            dv = relative * span
            worst, when = band_check(t_ref, ref[sig], time, new[sig], dt, dv)
            ours = golden = None
            if worst > 0.0 and math.isfinite(worst):
                ours = float(np.interp(when, time, new[sig]))
                golden = golden_window(t_ref, ref[sig], when, dt)
            at = (time >= t_ref[0]) & (time <= t_ref[-1])
            moved = np.abs(np.asarray(new[sig])[at] - np.interp(time[at], t_ref, ref[sig]))
            difference = float(moved.max()) if moved.size and np.all(np.isfinite(moved)) else math.inf
            res.checks.append(SignalCheck(sig, worst, when, dv, worst == 0.0, ours, golden, unit_of(sig), dt,
                                          relative, difference))
        if ended_early:
            res.note = res.note or f"ended early, at {time[-1]:g} s of {stop:g} s"
            res.passed = False
            return res
    res.passed = all(c.passed for c in res.checks)
    return res


# ----------------------------------------------------------------------------- the whole run
def update_note(r: CaseResult) -> str:
    """What an --update did to a golden: identical, or its largest change at equal times, the signal
    that moved most against its band named (a change within ±dt of time may pass a band it exceeds)."""
    if not r.passed:
        return "updated: changed beyond the tolerances"
    moved = [c for c in r.checks if c.difference != 0.0]
    if not moved:
        return "updated: identical"
    c = max(moved, key=lambda c: c.difference / c.band if c.band else math.inf)
    return (f"updated: within the tolerances of the old golden; the largest change at equal times "
            f"{quantity(c.difference, c, '{:.3g}')} in {c.name} (band ±{quantity(c.band, c, '{:.3g}')})")


def unfinished(time, new: Mapping[str, Any], note: str) -> str:
    """Why a run's results make no golden ('' where they do): it ended early, or holds a value that
    is no number (a golden of it would fail every later check, or pass with a NaN band)."""
    if note:
        return f"{note}: no golden written"
    for name, values in new.items():
        flat = [v for v in (values if isinstance(values, (list, tuple, np.ndarray)) else [values]) if v is not None]
        bad = [i for i, v in enumerate(flat) if not math.isfinite(float(v))]
        if bad:
            when = f" at t = {float(time[bad[0]]):g} s" if time is not None and len(time) == len(flat) else ""
            return f"this run's {name} is {flat[bad[0]]}{when}: no golden written"
    return ""


def run_regression(build_dir: Path, names: Sequence[str] | None = None, update: bool = False,
                   golden_dir: Path = GOLDEN_DIR, overrides: Mapping[str, Any] | None = None,
                   cases_file: Path = CASES_FILE, on_result=None) -> list[CaseResult]:
    """Every case (or `names`) run and checked against its golden (written instead with `update`),
    each result passed to `on_result` as it is made. A case whose golden is missing or broken is
    a result with its `error`, and the others still run; what no case can run with (a cases file,
    an unknown case, a --set no unit accepts) raises RegressError."""
    from master.ssp_archive import SspError
    from master.units import MasterError
    from vehicle_physics.parameters import ParameterError
    cases = load_cases(cases_file)
    names = list(dict.fromkeys(names)) if names else None      # a case named twice runs once
    if update and overrides and Path(golden_dir).resolve() == GOLDEN_DIR.resolve():   # (the project's, whatever cases)
        raise RegressError("--update with --set would write a changed model into the project's goldens; "
                           "change the parameter file instead, or write them elsewhere with --golden DIR")
    unknown = [n for n in names or [] if n not in cases]
    if unknown:
        raise RegressError(f"unknown regression case {unknown[0]!r} (choose from {', '.join(cases)})")
    if overrides:
        # a change no unit accepts is the user's mistake, not a regression (nor a golden to --update):
        # checked on each system and parameter set the chosen cases run
        from analysis.sweep import check_runs
        checked: set = set()
        for n in names or cases:        # each system and parameter set once
            key = (case_ssp(cases[n], build_dir), cases[n].get("parameter_set", "baseline"))
            if key not in checked:
                checked.add(key)
                check_runs(key[0], key[1], case_overrides(cases[n], overrides))
    recorded = read_golden_settings(golden_dir)
    results = []
    for name in names or list(cases):
        case = cases[name]
        started = _clock()
        units: dict[str, str] = {}
        try:
            time, new, note = run_case(name, case, build_dir, overrides or {}, units)
        except (SspError, MasterError, ParameterError, OSError) as exc:    # (a --set no unit takes was refused
            # above; an OSError is the machine's, a full temporary folder: this case's, the others still run)
            r = CaseResult(name, False, error=f"the run failed: {' '.join(str(exc).split())}",
                           seconds=_clock() - started)
            results.append(r)
            if on_result is not None:
                on_result(r)
            continue
        seconds = _clock() - started
        path = golden_path(name, case, golden_dir)
        why_not = unfinished(time, new, note) if update else ""
        if why_not:
            r = CaseResult(name, False, error=why_not)
        elif update:
            try:
                old, unreadable = (read_golden(path, cases_file) if path.exists() else None), ""
            except RegressError as exc:          # a broken golden is what --update mends
                old, unreadable = None, exc.reason
            golden_dir.mkdir(parents=True, exist_ok=True)
            write_golden(path, time, new)
            record_golden_settings(golden_dir, name, case_overrides(case, overrides or {}))
            if old is None:
                r = CaseResult(name, True, note=f"replaced a golden that could not be read ({unreadable})"
                               if unreadable else "new golden")
            else:
                try:       # the golden as written (9 digits) against the old one: "identical" is exact
                    t_written, written = read_golden(path, cases_file)
                    r = compare_case(name, case, t_written, written, old, note, units, golden_dir, cases_file)
                    r.note = update_note(r)
                except RegressError as exc:      # the old one no longer fits the case
                    r = CaseResult(name, True, note=f"updated: the old golden did not fit ({exc.reason})")
        else:
            try:
                r = compare_case(name, case, time, new, read_golden(path, cases_file), note, units, golden_dir,
                                 cases_file)
            except RegressError as exc:
                r = CaseResult(name, False, note=note, error=" ".join(str(exc).split()))
            differs = settings_mismatch(recorded.get(name, {}), case_overrides(case, overrides or {}))
            if differs:         # not a regression of the model the golden holds: say which model it holds
                r.note = "; ".join(n for n in (r.note, differs) if n)
        r.seconds = seconds
        results.append(r)
        if on_result is not None:
            on_result(r)
    return results


def check_text(c: SignalCheck) -> str:
    """A check inside its band, in a line: its band and what it is made of, and how far this run is
    from the golden (the JUnit's system-out, and `regress -v`)."""
    unit = f" {c.unit}" if c.unit not in ("", "1") else ""
    moved = (f"largest difference at equal times {quantity(c.difference, c)}" if c.relative is not None
             else f"difference {quantity(c.difference, c)}")
    return f"{c.name}: ok, worst 0{unit}, band +-{quantity(c.band, c)}{tolerance_text(c)}, {moved}"


def write_junit(path: Path, results: Sequence[CaseResult], not_run: Sequence[str] = (),
                why_not_run: str = "", warning: str = "") -> Path:
    """The results as JUnit XML, the report format CI servers read (a test case per regression
    case, a failure listing each signal outside its band, an error for a case that could not be
    checked or not run (`not_run`, with `why_not_run`). Written whole, then moved in place."""
    from xml.etree import ElementTree as ET
    failed = [r for r in results if not r.passed and not r.error]
    errors = [r for r in results if r.error]
    suite = ET.Element("testsuite", name="caravan-cosim regress", tests=str(len(results) + len(not_run)),
                       failures=str(len(failed)), errors=str(len(errors) + len(not_run)), skipped="0",
                       time=f"{sum(r.seconds for r in results):.3f}")
    if warning:                # (a stale build: the results are that build's)
        ET.SubElement(ET.SubElement(suite, "properties"), "property", name="warning", value=warning)
    for r in results:
        tc = ET.SubElement(suite, "testcase", classname="regress", name=r.case, time=f"{r.seconds:.3f}")
        bad = [c for c in r.checks if not c.passed]
        if r.error:
            ET.SubElement(tc, "error", message=r.error, type="not checked").text = r.error
        elif not r.passed:
            lines = [f"{c.name}: {excess_text(c, '{:.4g}', '+-')}{at_time(c, ' at t = {:.2f} s')}"
                     + (f" ({miss_text(c)})" if miss_text(c) and math.isfinite(c.worst) else "") for c in bad]
            checked = "signals" if r.time is not None else "values"     # a stability case checks numbers
            head = (f"{len(bad)} of {len(r.checks)} {checked} outside their bands" + (f" ({r.note})" if r.note else "")
                    if bad or not r.note else r.note)
            ET.SubElement(tc, "failure", message=head, type="regression").text = "\n".join(lines)
        out = [check_text(c) if c.passed else f"{c.name}: REGRESSION, {excess_text(c, '{:.4g}', '+-')}"
               for c in r.checks]
        ET.SubElement(tc, "system-out").text = "\n".join(([r.note] if r.note else []) + out)
    for case in not_run:         # an error, not a skip: a dashboard must not show an interrupted run as green
        tc = ET.SubElement(suite, "testcase", classname="regress", name=case, time="0.000")
        ET.SubElement(tc, "error", message=f"not run: {why_not_run}", type="not run").text = why_not_run
    return _write_suite(path, suite)


def tolerance_text(c: SignalCheck) -> str:
    """What a band's half-width is made of: " (0.2 % of the golden's range, within +-0.01 s)"."""
    if c.relative is None:
        return ""
    return f" ({100 * c.relative:g} % of the golden's range, within +-{c.time_tolerance:g} s)"


def _open_through(path: Path):
    """`path` opened for writing as it is; a named pipe nobody reads is an OSError at once (opening
    it for writing would wait for a reader for ever, and CI would hang at the end of a green run)."""
    import errno
    import stat
    if path.exists() and stat.S_ISFIFO(path.stat().st_mode):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
        except OSError as exc:
            if exc.errno == errno.ENXIO:
                raise OSError(errno.ENXIO, "a named pipe that nothing reads (start its reader first)",
                              str(path)) from None
            raise
        os.set_blocking(fd, True)       # a reader is there: write as to any file
        return os.fdopen(fd, "wb")
    return open(path, "wb")


def _write_suite(path: Path, suite) -> Path:
    """The one <testsuite> inside <testsuites> (its counts repeated there), written whole, then moved in place."""
    from xml.etree import ElementTree as ET
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    root = ET.Element("testsuites", name="caravan-cosim",
                      **{k: suite.get(k) for k in ("tests", "failures", "errors", "skipped")})
    root.append(suite)
    stream = _our_stream(path)
    if stream is not None:
        # /dev/stdout (or stderr) of a command whose output goes to a file: opened again, it would start
        # at the file's beginning (and truncate it) under the lines already printed; written through it
        stream.flush()
        ET.ElementTree(root).write(stream.buffer, encoding="utf-8", xml_declaration=True)
        stream.buffer.write(b"\n")
        stream.flush()
        return path
    if path.is_symlink() or (path.exists() and not path.is_file()):
        # a link, a pipe, a device (/dev/stdout): written through, never replaced by a file
        with _open_through(path) as fh:
            ET.ElementTree(root).write(fh, encoding="utf-8", xml_declaration=True)
        return path
    replace_whole(path, lambda tmp: ET.ElementTree(root).write(tmp, encoding="utf-8", xml_declaration=True))
    return path


def _our_stream(path: Path):
    """This process' standard output or error where `path` is it (/dev/stdout, /dev/stderr, the file
    either is redirected to) and it can take bytes, else None."""
    try:
        there = os.stat(path)
    except (OSError, ValueError):
        return None
    for stream in (sys.stdout, sys.stderr):
        try:
            mine = os.fstat(stream.fileno())
        except (OSError, ValueError, AttributeError):
            continue
        if (mine.st_dev, mine.st_ino) == (there.st_dev, there.st_ino) and hasattr(stream, "buffer"):
            return stream
    return None


def write_junit_error(path: Path, cases: Sequence[str], message: str) -> Path:
    """A JUnit file for a check that could not run (a bad --set, a missing golden): each case named
    an error with the reason, so that a CI server shows what stopped it instead of no report."""
    from xml.etree import ElementTree as ET
    suite = ET.Element("testsuite", name="caravan-cosim regress", tests=str(len(cases)), failures="0",
                       errors=str(len(cases)), skipped="0", time="0.000")
    for case in cases:
        tc = ET.SubElement(suite, "testcase", classname="regress", name=case, time="0.000")
        ET.SubElement(tc, "error", message=message, type="not checked").text = message
    return _write_suite(path, suite)


def write_report(out: Path, results: Sequence[CaseResult], not_run: Sequence[str] = (), warning: str = "",
                 update: bool = False) -> Path:
    """report.md with the worst deviations, and an overlay plot of every signal outside its band
    (`not_run`: the cases an interruption left out, said at the top). An earlier report's plots go
    first, so that none stands beside a report that passed. `update`: the results of --update, each
    the new golden against the old one (a new golden has nothing to be compared with)."""
    out.mkdir(parents=True, exist_ok=True)
    ours = {r.case for r in results} | set(load_cases())
    for old in out.glob("*__*.png"):
        if old.name.split("__", 1)[0] in ours:
            old.unlink(missing_ok=True)      # (another run writing the same report may have taken it)
    errors = [r for r in results if r.error]
    if update:
        written = [r for r in results if not r.error]
        changed = [r.case for r in written if not r.passed]
        head = (f"{len(written)} golden(s) written, {len(changed)} of them changed beyond the old golden's "
                f"tolerances" + (f" ({', '.join(changed)})" if changed else "") + ".")
        lines = ["# Regression report (--update)", "", head, "", "Written:", ""]
        lines += [f"- {r.case}: {r.note or 'written'}" for r in written] + [""]
    else:
        lines = ["# Regression report", "",
                 f"{sum(r.passed for r in results)}/{len(results)} cases inside their bands.", ""]
    if warning:
        lines += [f"**Warning:** {warning}.", ""]
    if not_run:
        lines += [f"Interrupted: not run {', '.join(not_run)}.", ""]
    if errors:
        lines += ["Not checked:", ""] + [f"- {r.case}: {r.error}" for r in errors] + [""]
    said = [r for r in results if not r.passed and not r.error and r.note and not update]
    if said:
        lines += ["Failed:", ""] + [f"- {r.case}: {r.note}" for r in said] + [""]
    lines += [
             "| case | signal | worst excursion beyond the band | at t [s] | band half-width | there: ours, the band "
             "| result |",
             "|---|---|---|---|---|---|---|"]
    rows = [(r, c) for r in results for c in r.checks]
    rows.sort(key=lambda rc: (rc[1].passed, -(rc[1].worst / rc[1].band if rc[1].band else 0.0)))
    for r, c in rows:
        lines.append(f"| {r.case} | {c.name} | {excess_text(c) if c.worst == math.inf else quantity(c.worst, c)} | "
                     f"{at_time(c, '{:.2f}') or '–'} | "
                     f"{quantity(c.band, c, '{:.3g}')} | "
                     f"{miss_text(c) or '–'} | {'ok' if c.passed else '**changed**' if update else '**REGRESSION**'} |")
    plots = [(r, c) for r, c in rows if not c.passed and r.time is not None and c.name in r.golden]
    if plots:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        lines += ["", "## Signals outside their bands", ""]
        for r, c in plots:
            # what the check measures: the band (the golden over each time window, widened by the value
            # tolerance) and how far this run leaves it
            t_ref, ref = np.asarray(r.golden_time), np.asarray(r.golden[c.name])
            t_new, new = np.asarray(r.time), np.asarray(r.new[c.name])
            band = np.array([golden_window(t_ref, ref, t, c.time_tolerance) for t in t_ref])
            inside = (t_new >= t_ref[0] - c.time_tolerance) & (t_new <= t_ref[-1] + c.time_tolerance)
            windows = np.array([golden_window(t_ref, ref, t, c.time_tolerance) for t in t_new[inside]])
            beyond = np.maximum.reduce([windows[:, 0] - c.band - new[inside], new[inside] - windows[:, 1] - c.band,
                                        np.zeros(int(inside.sum()))]) if inside.any() else np.zeros(0)
            unit = f" [{c.unit}]" if c.unit not in ("", "1") else ""
            fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
            ax.fill_between(t_ref, band[:, 0] - c.band, band[:, 1] + c.band, color="0.85", label="band")
            ax.plot(t_ref, ref, color="0.5", lw=1.5, label="golden")
            ax.plot(t_new, new, color="C3", lw=1, label="this run")
            if c.new_value is not None:
                ax.plot([c.worst_time], [c.new_value], "kx", ms=7, label="worst")
            ax.set_title(f"{r.case}: {c.name}", fontsize=9)
            ax.set_ylabel(f"{c.name}{unit}", fontsize=7)
            ax.legend(fontsize=7)
            ax.grid(True, alpha=0.3)
            ax2.plot(t_new[inside], beyond, color="C3", lw=1, label="this run beyond the band")
            ax2.set_xlabel("time [s]")
            ax2.set_ylabel(f"beyond{unit}", fontsize=7)
            ax2.legend(fontsize=7)
            ax2.grid(True, alpha=0.3)
            fig.tight_layout()
            png = out / f"{r.case}__{c.name.replace('.', '_')}.png"
            fig.savefig(png, dpi=90)
            plt.close(fig)
            lines.append(f"![{r.case} {c.name}]({png.name})")
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
