"""Stability map: the critical speed over a grid of two parameters, from the eigenvalues.

    caravan-cosim map --x caravan.hitch_to_cog=2.9:3.4:11 --y caravan.yaw_inertia=539:2156:11 --out DIR

Each grid point is the linearised combination's critical speed (the speed
where a lateral mode's real part crosses zero, analysis.linear), or "stable
up to" the top of the searched range. `DIR/map.csv` gets one line per point
as soon as it is computed, so a run that is interrupted and started again
with the same `--out` and grid skips what it has and ends with the same
table; `DIR/map.png` is the contour plot with the 80 and 100 km/h lines:
a loading guide to read at a glance.
"""
from __future__ import annotations

import csv
import math
import re
from analysis.fingerprint import model_fingerprint
from analysis.parallel import executor
from master.results import end_last_line
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from analysis import linear as ln
from vehicle_physics.equilibrium import EquilibriumError
from vehicle_physics.parameters import ParameterError
from vehicle_physics.records import VEHICLE_RECORDS

V_RANGE = ln.SEARCH_RANGE
MAX_AXIS_POINTS = 200         # per axis: 40 000 points take about 2 h on two cores
COLUMNS = ("x", "y", "critical_speed", "kind", "frequency_hz", "stable_up_to", "ball_load_n", "note")


@dataclass(frozen=True)
class Axis:
    parameter: str
    values: tuple

    @classmethod
    def parse(cls, spec: str) -> "Axis":
        """'component.parameter=start:stop:count' (count >= 2, evenly spaced)."""
        name, sep, rng = spec.partition("=")
        parts = rng.split(":")
        if not sep or "." not in name or len(parts) != 3:
            raise ParameterError(f"grid axis {spec!r}: expected component.parameter=start:stop:count")
        try:
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise ParameterError(f"grid axis {spec!r}: start and stop must be numbers and count an integer") from None
        if count < 2 or not (math.isfinite(start) and math.isfinite(stop)) or start == stop:
            raise ParameterError(f"grid axis {spec!r}: needs two different finite ends and count >= 2")
        if count > MAX_AXIS_POINTS:
            raise ParameterError(f"grid axis {spec!r}: at most {MAX_AXIS_POINTS} points per axis")
        if name.strip().partition(".")[0] == "driver":
            raise ParameterError(f"grid axis {spec!r}: the linearised model holds the steering fixed, "
                                 f"so no driver parameter enters it")
        return cls(name.strip(), tuple(float(v) for v in np.linspace(start, stop, count)))


def point_critical_speed(args: tuple) -> dict:
    """One grid point (a worker's unit of work)."""
    base, xname, x, yname, y = args
    over = dict(base)
    over[xname], over[yname] = x, y
    try:
        r = ln.critical_speed_of(over)
    except EquilibriumError as exc:      # no straight running even at the search's lowest speed
        r = {"critical_speed": None, "kind": None, "frequency_hz": None, "stable_up_to": None,
             "note": f"no steady straight running: {exc}"}
    note = r.get("note")
    from analysis.stability import combination_summary
    ball = combination_summary(over)["caravan_static_ball_load_n"]
    if ball < 0.0:          # allowed (the ball is pulled up), but a loading no owner should tow with
        note = "tail-heavy: the caravan lifts the tow ball" + (f"; {note}" if note else "")
    return {"x": x, "y": y, "critical_speed": r["critical_speed"], "kind": r["kind"],
            "frequency_hz": r["frequency_hz"], "stable_up_to": r["stable_up_to"], "ball_load_n": ball, "note": note}


def _key(x: float, y: float) -> tuple:
    return (round(x, 9), round(y, 9))


def _read_done(path: Path, header: list[str]) -> dict:
    if not path.exists():
        return {}
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows or rows[0] != header:
        raise ParameterError(f"{path} holds another map (its header differs): choose another --out")
    done = {}
    for row in rows[1:]:
        if len(row) != len(COLUMNS):
            continue    # a line cut short by an interruption: computed again
        rec = dict(zip(COLUMNS, row))
        conv = {k: (None if rec[k] in ("", "None") else float(rec[k]))
                for k in ("x", "y", "critical_speed", "frequency_hz", "stable_up_to", "ball_load_n")}
        conv["kind"] = rec["kind"] or None
        conv["note"] = rec["note"] or None
        done[_key(conv["x"], conv["y"])] = conv
    return done


def run_map(x: Axis, y: Axis, base: Mapping[str, Any], out_dir: Path, jobs: int = 2,
            progress: Callable[[int, int], None] | None = None, compute=point_critical_speed,
            scheduler: str | None = None, on_resume: Callable[[int, int], None] | None = None) -> list[dict]:
    """Every grid point, skipping those `out_dir/map.csv` already holds (`on_resume(kept, total)` is
    told how many, where any); returns all, x fastest."""
    if x.parameter == y.parameter:
        raise ParameterError(f"--x and --y both name {x.parameter}")
    stabiliser = "towball.stabiliser_moment"
    moments = [float(base.get(stabiliser, 0.0))] + [v for a in (x, y) if a.parameter == stabiliser for v in a.values]
    if max(moments) > 0.0:
        raise ParameterError("parameter 'stabiliser_moment' must be 0 for a map: a friction moment has no "
                             "eigenvalues")
    for option, axis in (("--x", x), ("--y", y)):
        problem = ln.parameter_name_problem(axis.parameter)
        if problem:
            raise ParameterError(f"{option} {axis.parameter}: {problem}")
    ln.combination(20.0, base)                      # the combination itself first: its own mistakes
    for xv in (x.values[0], x.values[-1]):          # every corner must be a valid combination
        for yv in (y.values[0], y.values[-1]):
            try:
                ln.combination(20.0, {**base, x.parameter: xv, y.parameter: yv})
            except ParameterError as exc:   # say which axis (or corner) it is about
                named = [f"--{a} {ax.parameter}" for a, ax in (("x", x), ("y", y))
                         if re.search(rf"\b{re.escape(ax.parameter.partition('.')[2])}\b", str(exc))]
                where = " and ".join(named) or f"the corner {x.parameter}={xv:g}, {y.parameter}={yv:g}"
                raise ParameterError(f"{where}: {exc}") from None
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "map.csv"
    # the axes' parameters named, and each column's unit where its name does not carry it
    header = [f"x:{_axis_label(x.parameter)}", f"y:{_axis_label(y.parameter)}",
              *(f"{c} [m/s]" if c in ("critical_speed", "stable_up_to") else c for c in COLUMNS[2:])]
    meta = out_dir / "map.grid"
    grid_text = (f"x {x.parameter} {list(x.values)}\ny {y.parameter} {list(y.values)}\nbase {sorted(base.items())}\n"
                 f"model {model_fingerprint()}\n")
    if meta.exists() and meta.read_text() != grid_text:
        held = dict(line.split(" ", 1) for line in meta.read_text().splitlines() if " " in line)
        mine = dict(line.split(" ", 1) for line in grid_text.splitlines())
        what = {"x": "its x axis", "y": "its y axis", "base": "the combination the axes vary (--set, parameter set)",
                "model": "the model version"}
        differs = [what[k] for k in what if held.get(k) != mine[k]] or ["its grid file"]
        raise ParameterError(f"{out_dir} holds a map of another grid, base or model version (map.grid; "
                             f"it differs in {' and '.join(differs)}): choose another --out (or remove it)")
    meta.write_text(grid_text)
    done = _read_done(path, header)
    todo = [(dict(base), x.parameter, xv, y.parameter, yv) for yv in y.values for xv in x.values
            if _key(xv, yv) not in done]
    total = len(x.values) * len(y.values)
    if len(todo) < total and on_resume is not None:
        on_resume(total - len(todo), total)
    new_file = not path.exists()
    end_last_line(path)
    with path.open("a", newline="") as fh:
        w = csv.writer(fh)
        if new_file:
            w.writerow(header)
            fh.flush()
        n_total, n = len(x.values) * len(y.values), len(done)
        with executor(jobs, len(todo), scheduler) as imap:
            for _, r in imap(compute, todo):
                w.writerow([r[c] if r[c] is not None else "" for c in COLUMNS])
                fh.flush()
                done[_key(r["x"], r["y"])] = r
                n += 1
                if progress:
                    progress(n, n_total)
    rows = [done[_key(xv, yv)] for yv in y.values for xv in x.values]
    # the points finish in any order; the complete map is kept in grid order (x fastest), so that a
    # rerun gives the same file
    tmp = path.with_name(path.name + ".part")
    with tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows([r[c] if r[c] is not None else "" for c in COLUMNS] for r in rows)
    tmp.replace(path)
    return rows


def parameter_value(name: str, base: Mapping[str, Any]) -> float | None:
    """The value `component.parameter` has in the combination `base` describes (for the plot's marker)."""
    if name in base:
        return float(base[name])
    m = ln.combination(20.0, base)
    record = {"car": m.car.p, "caravan": m.caravan.p, "towball": m.link, "driver": m.driver}.get(name.split(".")[0])
    value = getattr(record, name.split(".", 1)[1], None)
    return float(value) if isinstance(value, (int, float)) else None


def _axis_label(name: str) -> str:
    """`component.parameter [unit]`, the unit from the parameter's record."""
    import dataclasses
    component, _, field = name.partition(".")
    fields = dataclasses.fields(VEHICLE_RECORDS[component]) if component in VEHICLE_RECORDS else ()
    unit = next((f.metadata.get("unit", "") for f in fields if f.name == field), "")
    return f"{name} [{unit}]" if unit else name


def _middle_of_longest(pieces) -> tuple[float, float]:
    """The point half-way along the longest of a contour line's pieces (arrays of x, y vertices)."""
    def length(p):
        return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0
    piece = max(pieces, key=length)
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(piece, axis=0).T))])
    half = along[-1] / 2
    return float(np.interp(half, along, piece[:, 0])), float(np.interp(half, along, piece[:, 1]))


SMALL_GRID = 36      # a map of at most this many points has each point's critical speed written on it


def plot_map(path: Path, x: Axis, y: Axis, rows: Sequence[dict], title: str = "",
             mark: tuple | None = None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from master.results import save_figure, wrapped_title

    def shown(r):   # a stable point at the speed it is stable up to (the range's end, or as far as it runs)
        if r["critical_speed"] is not None:
            return r["critical_speed"]
        return np.nan if r["stable_up_to"] is None else min(r["stable_up_to"], V_RANGE[1])
    z = np.array([[shown(r) for r in rows[j * len(x.values):(j + 1) * len(x.values)]]
                  for j in range(len(y.values))], dtype=float)
    fig, ax = plt.subplots(figsize=(7, 5))
    levels = np.linspace(min(10.0, float(np.nanmin(z)) if np.isfinite(z).any() else 10.0), V_RANGE[1], 15)
    cs = ax.contourf(x.values, y.values, z, levels=levels, cmap="RdYlGn")
    fig.colorbar(cs, ax=ax, label=f"critical speed [m/s] ({V_RANGE[1]:g}: no crossing up to {V_RANGE[1]:g})")
    # what was computed, told from what the contours interpolate between the points: the points, and
    # on a small grid, where most of the picture is interpolation, each point's own answer
    gx, gy = np.meshgrid(x.values, y.values)
    ax.plot(gx.ravel(), gy.ravel(), ".", color="k", ms=2)
    if len(x.values) * len(y.values) <= SMALL_GRID:
        for r, px, py in zip(rows, gx.ravel(), gy.ravel()):
            said = (f"{r['critical_speed']:.1f}" if r["critical_speed"] is not None else
                    "?" if r["stable_up_to"] is None else f">{r['stable_up_to']:.0f}")
            # written towards the inside of the map, so that no edge or corner cuts it
            right, top = px == max(x.values), py == max(y.values)
            ax.annotate(said, (px, py), fontsize=7, textcoords="offset points", xytext=(-3 if right else 3,
                        -3 if top else 3), ha="right" if right else "left", va="top" if top else "bottom")
    for v, label in ((80 / 3.6, "80 km/h"), (100 / 3.6, "100 km/h")):
        if np.nanmin(z) < v < np.nanmax(z):
            c = ax.contour(x.values, y.values, z, levels=[v], colors="k", linewidths=1.5)
            # the label at the middle of the line's longest piece (matplotlib's own place can be a
            # corner of the axes, where the label is cut)
            ax.clabel(c, fmt={v: label}, fontsize=8, manual=[_middle_of_longest(c.allsegs[0])])
    inside = mark is not None and None not in mark and all(
        min(a.values) <= m <= max(a.values) for a, m in zip((x, y), mark))
    if inside:              # (outside the grid it would stretch the axes away from the map)
        ax.plot(*mark, "k*", ms=10, label="the combination without the map's changes")
        ax.legend(fontsize=7, loc="best", framealpha=0.7)
    ax.set_xlabel(_axis_label(x.parameter))
    ax.set_ylabel(_axis_label(y.parameter))
    ax.set_title(wrapped_title(title or "critical speed of the car-caravan combination (eigenvalues)", 80),
                 fontsize=9)
    fig.text(0.01, 0.005, "dots: the grid's points, each computed; the colours between them are interpolated",
             fontsize=6, color="0.4", va="bottom")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


__all__ = ["Axis", "run_map", "plot_map", "point_critical_speed", "parameter_value"]
