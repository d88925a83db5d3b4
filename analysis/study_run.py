"""`caravan-cosim study NAME`: one of the thesis' studies, run case by case, beside the thesis' numbers.

Each row of `study.csv` is one case at one speed: the study's value, the
speed, our damping D and articulation frequency (method `time`: the
co-simulated impulse, as the thesis; method `eigen`: the thesis' D of the
linearised model's response), the damping ratio and frequency of the least
stable lateral mode (eigenvalues, both methods; none with a friction
stabiliser), the thesis' D (or its description, chapter 7) and the
difference. Rows are written as they finish, so an interrupted study
started again with the same `--out` redoes none of them and ends with the
same table. `study.png` draws ours against the thesis, one curve per value.
"""
from __future__ import annotations

import csv
import math
import tomllib
from analysis.cli_args import STUDY_METHODS as METHODS
from analysis.fingerprint import model_fingerprint
from analysis.parallel import executor
from master.results import end_last_line
from analysis.sweep import check_runs
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from analysis.studies import load_studies
from vehicle_physics.equilibrium import EquilibriumError
from vehicle_physics.parameters import ParameterError

STABILISER_FILE = Path(__file__).resolve().parent / "data" / "thesis_stabiliser.toml"
COLUMNS = ("study", "series", "value", "speed", "damping", "frequency_hz", "eigen_damping", "eigen_frequency_hz",
           "thesis_damping", "difference", "thesis_note", "note")


@dataclass(frozen=True)
class Task:
    """One case at one speed: the unit of work."""
    study: str
    series: str
    value: float
    speed: float
    overrides: tuple            # ((name, value), ...) so the task is hashable and picklable
    thesis_damping: float | None
    thesis_note: str = ""

    @property
    def key(self) -> tuple:
        return (self.series, round(self.value, 9), round(self.speed, 9))


@dataclass(frozen=True)
class StudyContext:
    """What every case of a study runs on top of: a parameter set and --set changes."""
    parameter_set: str = "baseline"
    overrides: tuple = ()         # ((component.parameter, value), ...): the --set changes
    eigen_base: tuple = ()        # the same for the physics cores: the set's values plus the changes

    @property
    def stamp(self) -> str:
        """'' for the plain baseline (the committed report's stamps), else what the results are about."""
        if self.parameter_set == "baseline" and not self.overrides:
            return ""
        return f" set {self.parameter_set}" + "".join(f" {k}={v!r}" for k, v in self.overrides)


# §6.4: the thesis' preliminary runs with a 90 deg impulse (its mph at 2.25 mph per m/s)
SECTION_6_4 = {
    "car-alone": {
        "line": "car alone against car + caravan, 90 deg impulse at 50 and 70 mph (thesis §6.4, figs 6.3-6.4)",
        "cases": [("car alone", 0.0, "CarAlone"), ("car + caravan", 1.0, "CarCaravan")],
        "speeds": (22.22, 31.11),
        "thesis": {("CarAlone", 22.22): "car yaw heavily damped; smaller heading change than with the caravan",
                   ("CarAlone", 31.11): "car yaw heavily damped; smaller heading change than with the caravan",
                   ("CarCaravan", 22.22): "car yaw underdamped; articulation D = 0.23",
                   ("CarCaravan", 31.11): "car yaw underdamped but decaying; articulation D = 0.14"}},
    "rollover": {
        "line": "90 deg impulse at 80 and 85 mph: wheel lift and roll-over (thesis §6.4, figs 6.11-6.13)",
        "cases": [("caravan", 90.0, "CarCaravan")],
        "speeds": (35.56, 37.78),
        "thesis": {("CarCaravan", 35.56): "caravan wheel loads swing almost to zero",
                   ("CarCaravan", 37.78): "the caravan rolls over: 18 deg of roll in under 0.5 s"}},
}


# the report runs these in the time domain and scores none (chapter 7 has descriptions, not D values)
TIME_ONLY = ("stabiliser", *SECTION_6_4)
# no --method eigen: the 90 deg runs of §6.4 are about wheel lift and roll-over (the stabiliser's
# eigen method is its describing function, analysis.stabiliser)
NO_EIGEN_METHOD = tuple(SECTION_6_4)


def study_names() -> dict[str, str]:
    """name -> one line saying what it is."""
    tables = load_studies()
    out = {n: f"{s.quantity}: {', '.join(f'{c.value:g}' for c in s.cases)} (thesis table {s.table})"
           for n, s in tables.studies.items()}
    st = _stabiliser()
    out["stabiliser"] = f"{st['quantity']}: 0/200/300 at 30 and 40 m/s, 0/300/400/450 with Iz 2156 at 30 m/s ({st['table']})"
    out.update({n: d["line"] for n, d in SECTION_6_4.items()})
    return out


def _stabiliser() -> dict:
    with open(STABILISER_FILE, "rb") as fh:
        return tomllib.load(fh)


def study_tasks(name: str) -> list[Task]:
    tables = load_studies()
    if name in SECTION_6_4:
        d = SECTION_6_4[name]
        return [Task(name, series, value, v, (("system", system),), None, d["thesis"][(system, v)])
                for series, value, system in d["cases"] for v in d["speeds"]]
    if name == "stabiliser":
        tasks = []
        for c in _stabiliser()["cases"]:
            for v, note in zip(c["speeds"], c["thesis"]):
                tasks.append(Task(name, c["series"], float(c["value"]), float(v), tuple(sorted(c["set"].items())),
                                  None, note))
        return tasks
    if name not in tables.studies:
        raise ParameterError(f"unknown study {name!r} (caravan-cosim study --list names them)")
    st = tables.studies[name]
    tasks = [Task(name, "default", st.default_value, v, (), d) for v, d in zip(tables.speeds, tables.default_damping)]
    for c in st.cases:
        tasks += [Task(name, "case", c.value, v, tuple(sorted(c.overrides.items())), d)
                  for v, d in zip(tables.speeds, c.thesis_damping)]
    return tasks


def _eigen(over: dict, speed: float, lin=None, amplitude: float | None = None) -> tuple[float | None, float | None, str]:
    """(zeta, frequency [Hz], note) of the least stable lateral mode; with a friction stabiliser, of its
    describing function at the articulation `amplitude` [rad] (analysis.stabiliser)."""
    from analysis import linear as ln   # scipy: imported when used (keeps `caravan-cosim run` quick)
    from analysis.stabiliser import has_friction
    if has_friction(over):
        return _describing_function(over, speed, amplitude)
    md = ln.least_stable_mode(ln.modes(lin if lin is not None else ln.linearise(ln.combination(speed, over))))
    return md.damping_ratio, md.frequency_hz, ""


def _describing_function(over: dict, speed: float, amplitude: float | None) -> tuple[float | None, float | None, str]:
    from analysis.stabiliser import stabiliser_modes
    if amplitude is None or not amplitude > 0.0:
        return None, None, "no articulation swing to evaluate the stabiliser's describing function at"
    try:
        r = stabiliser_modes(over, speed, amplitude)
    except ValueError as exc:
        return None, None, f"describing function: {exc}"
    return (r.mode.damping_ratio, r.mode.frequency_hz,
            f"{DESCRIBING_NOTE} {math.degrees(amplitude):.2f} deg of articulation ({r.verdict()})")


# how a row's note begins its describing function's part (analysis.validation_page reads it)
DESCRIBING_NOTE = "eigen columns: the stabiliser's describing function at"


def _linear_peak_articulation(over: dict, speed: float) -> float:
    """The largest articulation [rad] of the linearised combination's impulse response without the
    stabiliser: the swing its describing function is evaluated at where no run says how large it is."""
    from analysis import linear as ln
    from analysis.stabiliser import without_friction
    _, art = ln.thesis_impulse_response(ln.linearise(ln.combination(speed, without_friction(over))))
    return float(max(abs(a) for a in art))


def _section_6_4(task: Task, ssp: Path, parameter_set: str = "baseline", overrides: dict | None = None) -> dict:
    """A 90 deg impulse run of §6.4: damping of the articulation (or the car's yaw rate when alone),
    the car's heading change, the caravan's least tyre load and largest roll, and how it ended."""
    import numpy as np

    from analysis.sweep import STUDY_STEP, caravan_wheel_lift, measured_oscillation
    from master.algorithms import AlgorithmSettings, run_cosimulation
    from master.interrupts import cosimulation_running
    from master.scenarios import Scenario, scenario_parameters
    from master.ssp_system import load_ssp
    system = dict(task.overrides)["system"]
    sc = Scenario(name="impulse", speed=task.speed, amplitude_deg=90.0, system=system).resolved()
    params = scenario_parameters(sc)
    params.update(overrides or {})
    path = Path(ssp)
    if system == "CarAlone":
        params = {k: v for k, v in params.items() if k.split(".")[0] in ("car", "driver")}
        path = path.with_name("CarAlone.ssp")
    rec = ["car.yaw", "car.yaw_rate"] + ([] if system == "CarAlone" else
                                         ["towball.articulation_angle", "caravan.roll", "caravan.tyre_load_1",
                                          "caravan.tyre_load_2"])
    loaded = load_ssp(path, parameter_set, params)
    with cosimulation_running() as keep_going:
        try:
            r = run_cosimulation(loaded.system, AlgorithmSettings("fixed", step=STUDY_STEP), 0.0, sc.stop_time, 0.01, rec,
                                 progress=lambda t, s: keep_going())
        finally:
            loaded.system.close()
    keep = r.time >= sc.start_time
    signal = r["car.yaw_rate"] if system == "CarAlone" else r["towball.articulation_angle"]
    damping, frequency, why = measured_oscillation(r, signal, keep)
    notes = [f"car heading change {np.degrees(r['car.yaw'][-1]):.1f} deg" if r.completed else ""]
    if system != "CarAlone":
        least_load, _ = caravan_wheel_lift(r)
        notes.append(f"least caravan tyre load {least_load:.0f} N, largest roll "
                     f"{np.degrees(np.max(np.abs(r['caravan.roll']))):.1f} deg")
    if damping is None:
        notes.append(f"damping: {why}")
    return {"study": task.study, "series": task.series, "value": task.value, "speed": task.speed,
            "damping": damping, "frequency_hz": frequency,
            "eigen_damping": None, "eigen_frequency_hz": None, "thesis_damping": None, "difference": None,
            "thesis_note": task.thesis_note, "note": " ".join("; ".join(n for n in notes if n).split())}


def run_task(task: Task, method: str, ssp: Path | None, context: "StudyContext | None" = None) -> dict:
    """Our numbers for one task (a worker's unit of work), on top of the context's parameter set
    and changes (the baseline by default)."""
    ctx = context or StudyContext()
    if task.study in SECTION_6_4:
        return _section_6_4(task, ssp, ctx.parameter_set, dict(ctx.overrides))
    over = dict(task.overrides)
    if ctx.eigen_base:
        # a case can be invalid on a set (a CoG below the set's roll axis): a row that says so
        from analysis.linear import combination
        try:
            combination(task.speed, {**dict(ctx.eigen_base), **over})
        except ParameterError as exc:
            return _row(task, None, None, None, None, f"not valid on parameter set {ctx.parameter_set}: {exc}")
    try:
        return _run_case(task, method, ssp, ctx, over)
    except EquilibriumError as exc:      # a case whose car cannot run straight at the speed: a row says so
        return _row(task, None, None, None, None, f"no steady straight running: {exc}")


def _run_case(task: Task, method: str, ssp: Path | None, ctx: "StudyContext", over: dict) -> dict:
    from analysis.stabiliser import has_friction
    notes = []
    lin = None
    if method == "time":
        from analysis.sweep import run_point
        from master.units import MasterError
        try:
            p = run_point(ssp, task.speed, ctx.parameter_set, {**dict(ctx.overrides), **over})
        except MasterError as exc:       # a unit refused the case's start (its trim): a row says so
            return _row(task, None, None, None, None, f"the run could not start: {exc}")
        damping, freq = p.damping, p.frequency_hz
        peak = p.peak_articulation
        if damping is None:
            notes.append(p.damping_note or f"run ended early: {p.end_reason}")
        if p.caravan_wheel_off_s:
            notes.append(f"a caravan wheel off the road for {p.caravan_wheel_off_s:.2f} s")
    elif has_friction(over):
        damping = freq = None        # a friction moment has no linear impulse response
        peak = _linear_peak_articulation({**dict(ctx.eigen_base), **over}, task.speed)
        notes.append("D: none without a run (a friction moment); the swing is the largest of the linear "
                     "response without the stabiliser in 9 s")
    else:
        from analysis import linear as ln
        lin = ln.linearise(ln.combination(task.speed, {**dict(ctx.eigen_base), **over}))
        peak = None
        try:       # D and frequency of the same linear impulse response (the mode's are columns of their own)
            damping, freq = ln.linear_impulse_oscillation(lin)
        except ValueError as exc:
            damping, freq = None, None
            notes.append(f"linear response: {exc}")
    ez, ef, enote = _eigen({**dict(ctx.eigen_base), **over}, task.speed, lin, peak)
    if enote:
        notes.append(enote)
    from analysis.levers import OTHER_MODE
    if method == "eigen" and ef is not None and freq and abs(ef - freq) > OTHER_MODE * freq:
        # the eigen columns are the least stable mode's; the linear response's D may be another mode's
        notes.append(f"the least stable mode ({ef:.2f} Hz) is not the one the response shows ({freq:.2f} Hz)")
    return _row(task, damping, freq, ez, ef, " ".join("; ".join(notes).split()))


def _row(task: Task, damping, freq, eigen_damping, eigen_freq, note: str) -> dict:
    thesis = task.thesis_damping
    diff = None
    if damping is not None and thesis is not None and not math.isnan(thesis):
        diff = damping - thesis
    return {"study": task.study, "series": task.series, "value": task.value, "speed": task.speed,
            "damping": damping, "frequency_hz": freq, "eigen_damping": eigen_damping,
            "eigen_frequency_hz": eigen_freq,
            "thesis_damping": ("unstable" if thesis is not None and math.isnan(thesis) else thesis),
            "difference": diff, "thesis_note": task.thesis_note, "note": note}


def _run_task_args(a):
    import master.units  # noqa: F401  (pythonfmu's exit clean-up in the worker)
    return run_task(*a)


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _done_rows(path: Path) -> dict:
    if not path.exists():
        return {}
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    done = {}
    for r in rows:
        if None in r.values() or set(r) != set(COLUMNS):
            continue          # a line cut short by an interruption: computed again
        done[(r["series"], round(float(r["value"]), 9), round(float(r["speed"]), 9))] = r
    return done


def study_stamp(name: str, method: str, context: StudyContext | None = None) -> str:
    """What out_dir/study.method says its results are: study, method (with the time-domain runs'
    step), model, and the set if not the baseline."""
    from analysis.sweep import STUDY_STEP
    method_part = f"{method} step {STUDY_STEP:g}" if method == "time" else method
    return f"{name} {method_part} model {model_fingerprint()}{(context or StudyContext()).stamp}"


def run_study(name: str, method: str, out_dir: Path, ssp: Path | None = None, jobs: int = 2,
              runner: Callable[[tuple], dict] = _run_task_args,
              progress: Callable[[int, int], None] | None = None, scheduler: str | None = None,
              context: StudyContext | None = None, check: bool = True,
              on_resume: Callable[[int, int], None] | None = None) -> list[dict]:
    """Every task of the study not yet in out_dir/study.csv; returns the whole table as read back.
    `check`: for --method time, load the .ssp with the common changes once first (analysis.sweep.check_runs).
    `on_resume(kept, total)` is told how many cases an earlier run there had finished, where any."""
    context = context or StudyContext()
    if method not in METHODS:
        raise ParameterError(f"unknown method {method!r} (time or eigen)")
    tasks = study_tasks(name)
    if name in NO_EIGEN_METHOD and method == "eigen":
        raise ParameterError(f"the {name} study needs --method time (a large, nonlinear run has no eigenvalues)")
    if method == "time" and (ssp is None or not Path(ssp).exists()):
        raise ParameterError(f"SSP file not found: {ssp}")
    if method == "time" and check:
        # the .ssp and the common changes, checked by the units once before anything is run or written
        check_runs(Path(ssp), context.parameter_set, dict(context.overrides))
    out_dir.mkdir(parents=True, exist_ok=True)
    meta = out_dir / "study.method"
    stamp = study_stamp(name, method, context)
    if meta.exists() and meta.read_text().strip() != stamp:
        held = meta.read_text().strip()
        held_study, _, rest = held.partition(" model ")
        same_but_model = held_study == stamp.partition(" model ")[0] and rest.split(" ", 1)[0] != model_fingerprint() \
            and rest.partition(" ")[2] == context.stamp.lstrip()
        what = "of another model version" if same_but_model else f"'{held}'"
        raise ParameterError(f"{out_dir} holds study results {what}: choose another --out (or remove it)")
    meta.write_text(stamp + "\n")
    path = out_dir / "study.csv"
    done = _done_rows(path)
    todo = [t for t in tasks if t.key not in done]
    if len(todo) < len(tasks) and on_resume is not None:
        on_resume(len(tasks) - len(todo), len(tasks))
    fresh = not path.exists()
    end_last_line(path)
    with path.open("a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        if fresh:
            w.writeheader()
            fh.flush()
        args = [(t, method, ssp, context) for t in todo]
        n = len(tasks) - len(todo)
        with executor(jobs, len(args), scheduler) as imap:
            for _, r in imap(runner, args):
                w.writerow({k: _fmt(r[k]) for k in COLUMNS})
                fh.flush()
                n += 1
                if progress:
                    progress(n, len(tasks))
    table = _done_rows(path)
    rows = [table[t.key] for t in tasks]
    # the cases finish in any order; the complete table is kept in the study's, so that a rerun
    # gives the same file (a committed report does not churn)
    tmp = path.with_name(path.name + ".part")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)
    return rows


CRITICAL_COLUMNS = ("series", "value", "critical_speed", "kind", "frequency_hz", "stable_up_to",
                    "thesis_zero_damping_speed", "note")


def case_critical_speeds(name: str, context: StudyContext | None = None) -> list[dict]:
    """Each case's critical speed from the eigenvalues (the question the study's D table answers only
    through a straight line), beside the thesis' zero-damping speed for its own caravan; none for the
    studies that are no chapter-6 table (section 6.4's runs, the friction stabiliser)."""
    from analysis import linear as ln
    from analysis.stabiliser import has_friction
    tables = load_studies()
    context = context or StudyContext()
    if name not in tables.studies or has_friction(dict(context.eigen_base)):   # (friction: no linearisation)
        return []
    st = tables.studies[name]
    cases = [("default", st.default_value, {}, tables.default_zero_damping_speed)]
    cases += [("case", c.value, c.overrides, c.thesis_zero_damping_speed) for c in st.cases]
    rows = []
    for series, value, over, vzd in cases:
        try:
            r = ln.critical_speed_of({**dict(context.eigen_base), **over})
        except (EquilibriumError, ParameterError) as exc:
            r = {"critical_speed": None, "kind": None, "frequency_hz": None, "stable_up_to": None,
                 "note": str(exc)}
        rows.append({"series": series, "value": value, "critical_speed": r["critical_speed"], "kind": r["kind"],
                     "frequency_hz": r["frequency_hz"], "stable_up_to": r["stable_up_to"],
                     "thesis_zero_damping_speed": vzd, "note": r.get("note")})
    return rows


def write_case_critical_speeds(path: Path, rows: Sequence[dict]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CRITICAL_COLUMNS)
        w.writeheader()
        w.writerows({k: _fmt(r[k]) for k in CRITICAL_COLUMNS} for r in rows)


def critical_speed_text(r: Mapping[str, Any]) -> str:
    """A case's critical speed as the console says it."""
    from analysis import linear as ln
    if r["critical_speed"] is not None:
        return (f"{r['critical_speed']:.1f} m/s ({3.6 * r['critical_speed']:.0f} km/h, {r['kind']}"
                + (f", {r['frequency_hz']:.2f} Hz" if r["frequency_hz"] else "") + ")")
    if r["stable_up_to"] is not None:
        return ln.no_crossing_text(r["stable_up_to"])
    return r.get("note") or "no critical speed"


def plot_study(path: Path, name: str, rows: Sequence[dict], about: str = "", changed: bool = False) -> None:
    """The study's D against speed, ours beside the thesis'; `about` (the parameter set, changes and
    method the rows are for) goes into the title. `changed`: the rows are of a combination the user
    changed, so the thesis' curves are of another caravan (its own) and are labelled so."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from master.results import save_figure, wrapped_title
    fig, ax = plt.subplots(figsize=(7, 4.2))
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["series"], float(r["value"])), []).append(r)
    for i, ((series, value), rs) in enumerate(groups.items()):
        vs = [float(r["speed"]) for r in rs]
        ours = [float(r["damping"]) if r["damping"] else math.nan for r in rs]
        label = f"{value:g}" + (f" ({series})" if series not in ("case", "default") else "") + \
            (" (default)" if series == "default" else "")
        ax.plot(vs, ours, "o-", color=f"C{i}", label=f"ours {label}")
        th = [float(r["thesis_damping"]) if r["thesis_damping"] not in ("", "unstable") else math.nan for r in rs]
        if any(not math.isnan(t) for t in th):
            ax.plot(vs, th, "s--", mfc="none", color=f"C{i}",
                    label=f"thesis {label}" + (" (its own caravan)" if changed else ""))
        unstable = [v for v, r in zip(vs, rs) if r["thesis_damping"] == "unstable"]
        if unstable:        # the thesis' "unstable": a mark where its D would be, not a gap
            ax.plot(unstable, [0.0] * len(unstable), "x", color=f"C{i}", ms=8, mew=2,
                    label=f"thesis {label}: unstable")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("speed [m/s]")
    ax.set_ylabel("articulation damping D [-]")
    ax.set_title(wrapped_title(f"study {name}" + (f" ({about})" if about else ""), 80), fontsize=9)
    ax.grid(True, alpha=0.3)
    study = load_studies().studies.get(name)
    # the values' quantity and unit (a chapter-6 table's), as the legend's title
    ax.legend(fontsize=6, ncol=2, title=study.quantity if study is not None else None, title_fontsize=6)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
