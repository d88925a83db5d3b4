"""The validation report: every thesis study rerun, ours beside the thesis', regenerated in one command.

    caravan-cosim report [--method time|eigen] [--only NAME ...] [--out docs/validation]

Each study runs through `analysis.study_run` into OUT/studies/NAME/
(resumable), and OUT/report.md gathers them: per study a table of the
thesis' D, ours and the difference at each speed, its plot, and the score
line (entries within +-0.05 of the thesis, directions of change right).
Nothing in it is typed by hand; the findings that explain it stay in
docs/validation.md.
"""
from __future__ import annotations

import math
import os
import shutil
from pathlib import Path
from typing import Callable, Sequence

from analysis.fingerprint import model_fingerprint
from analysis.studies import CLEAR_CHANGE, TOLERANCE, StudyRow, load_studies, score
from analysis.study_run import TIME_ONLY, StudyContext, plot_study, run_study, study_names, study_stamp


def _stale(folder: Path, name: str, method: str, context: StudyContext) -> bool:
    meta = folder / "study.method"
    return not meta.exists() or meta.read_text().strip() != study_stamp(name, method, context)


def _num(x: str) -> float | None:
    return None if x in ("", None) else float(x)


def _study_rows(name: str, rows: Sequence[dict]) -> list[StudyRow]:
    """The CSV rows of a chapter-6 study as StudyRows (for the score)."""
    default = {float(r["speed"]): _num(r["damping"]) for r in rows if r["series"] == "default"}
    tables = load_studies()
    thesis_default = dict(zip(tables.speeds, tables.default_damping))
    out = []
    for r in rows:
        if r["series"] == "default":
            continue
        v = float(r["speed"])
        thesis = math.nan if r["thesis_damping"] == "unstable" else float(r["thesis_damping"])
        out.append(StudyRow(name, float(r["value"]), v, _num(r["damping"]), thesis, default[v], thesis_default[v]))
    return out


def _table(name: str, rows: Sequence[dict]) -> str:
    speeds = sorted({float(r["speed"]) for r in rows})
    cases: dict = {}
    for r in rows:
        cases.setdefault((r["series"], float(r["value"])), {})[float(r["speed"])] = r
    head = "| value | " + " | ".join(f"{v:g} m/s: ours / thesis (diff)" for v in speeds) + " |"
    lines = [head, "|---|" + "---|" * len(speeds)]
    for (series, value), by in cases.items():
        label = f"{value:g}" + (" (default)" if series == "default" else "") + \
            (f" ({series})" if series not in ("default", "case") else "")
        cells = []
        for v in speeds:
            r = by.get(v)
            if r is None:
                cells.append("")
                continue
            ours = "–" if not r["damping"] else f"{float(r['damping']):.3f}"
            th = r["thesis_damping"] or r["thesis_note"] or "–"
            th = th if not th.replace(".", "", 1).isdigit() else f"{float(th):.2f}"
            diff = f" ({float(r['difference']):+.3f})" if r["difference"] else ""
            note = r["note"]
            # the note where it explains a missing D, or where the thesis has no number to set beside ours
            shown = note and (not r["thesis_damping"] or not r["damping"])
            cells.append(f"{ours} / {th}{diff}" + (f"; ours: {note}" if shown else ""))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_report(out: Path, method: str = "time", ssp: Path | None = None, jobs: int = 2,
                 only: Sequence[str] | None = None, scheduler: str | None = None,
                 context: StudyContext | None = None,
                 progress: Callable[[str], Callable[[int, int], None] | None] | None = None) -> Path:
    """Every study (or `only` these) into out/studies/NAME, then out/report.md with the score; each
    case on top of the context's parameter set and changes (the baseline by default). `progress(name)`
    gives each study's progress(finished, total), if any."""
    context = context or StudyContext()
    names = list(only or study_names())
    all_rows: list[StudyRow] = []
    sections = []
    for name in names:
        m = "time" if name in TIME_ONLY else method
        folder = out / "studies" / name
        if folder.exists() and _stale(folder, name, m, context):
            shutil.rmtree(folder)      # another model, method or set: the report reruns it
        rows = run_study(name, m, folder, ssp, jobs, scheduler=scheduler, context=context,
                         progress=progress(name) if progress else None)
        plot_study(out / f"{name}.png", name, rows, changed=bool(context.overrides))
        info = study_names()[name]
        part = [f"## {name}", "", info, "", _table(name, rows), "", f"![{name}]({name}.png)", ""]
        if name not in TIME_ONLY:
            srows = _study_rows(name, rows)
            all_rows += srows
            s = score(srows)
            part.insert(4, f"Within ±{TOLERANCE}: {s['within_tolerance']}/{s['entries']}; directions right: "
                           f"{s['directions_right']}/{s['directions']}"
                           + (f"; wrong: {', '.join(s['wrong_directions'])}" if s["wrong_directions"] else "")
                           + "\n")
        sections.append("\n".join(part))
    s = score(all_rows) if all_rows else None
    head = ["# Validation report: the thesis' studies rerun", "",
            f"Generated by `caravan-cosim report --method {method}` (chapter 7 and §6.4 always in the time domain)"
            + (f", every case on{context.stamp.replace(' set ', ' parameter set ', 1)}" if context.stamp else "")
            + ". "
            "Ours / the thesis' damping D of the articulation angle after the 60° steering impulse, and the "
            "difference; \"unstable\" where the thesis printed no value because the run diverged. "
            f"A direction counts where the thesis' change from the default is at least {CLEAR_CHANGE}. "
            "The findings that explain these numbers are in `docs/validation.md`.", ""]
    if context.overrides:         # the user's own combination: the thesis' numbers are of another caravan
        head += ["**This combination is not the thesis' (changed by --set or --parameters): the thesis' D "
                 "beside ours is its own caravan's, so the score below measures how far this combination is "
                 "from it, not how well the model reproduces the thesis.**", ""]
    if s:
        head += [f"**Score: {s['within_tolerance']}/{s['entries']} entries within ±{TOLERANCE} of the thesis "
                 f"({100 * s['fraction_within']:.0f} %), {s['directions_right']}/{s['directions']} directions "
                 "right.**", ""]
        if s["wrong_directions"]:
            head += ["Directions that disagree with the thesis: " + ", ".join(s["wrong_directions"]) + ".", ""]
    out.mkdir(parents=True, exist_ok=True)
    path = out / "report.md"
    tmp = out / "report.md.part"
    tmp.write_text("\n".join(head + sections) + "\n")
    os.replace(tmp, path)
    return path
