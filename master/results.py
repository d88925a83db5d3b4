"""Writing a run's results: results.csv, summary.json, run.ssv, plots and the top-view animation.

Every file is written under a temporary name and renamed when complete, so
an interrupted run never leaves a half-written file that looks like a result.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_results_csv(path: Path, time: np.ndarray, names: list[str], values: np.ndarray) -> None:
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "w") as fh:
        fh.write(",".join(["time"] + names) + "\n")
        np.savetxt(fh, np.column_stack([time, values]), delimiter=",", fmt="%.10g")
    os.replace(tmp, path)


def peak_values(names: list[str], values: np.ndarray) -> dict[str, float]:
    out = {}
    for j, name in enumerate(names):
        col = values[:, j]
        if col.size and np.all(np.isfinite(col)):
            out[name] = float(col[np.argmax(np.abs(col))])
    return out


def write_summary(path: Path, summary: Mapping[str, Any]) -> None:
    def clean(obj):
        if isinstance(obj, dict):
            return {str(k): clean(v) for k, v in obj.items()}
        if isinstance(obj, (list, tuple)):
            return [clean(v) for v in obj]
        if isinstance(obj, (np.floating, float)):
            v = float(obj)
            return v if math.isfinite(v) else None
        if isinstance(obj, (np.integer,)):
            return int(obj)
        return obj
    _atomic_write_text(path, json.dumps(clean(summary), indent=2) + "\n")


def write_run_ssv(path: Path, applied: Mapping[str, Mapping[str, tuple[str, Any]]], set_name: str) -> None:
    """The complete parameter set of the run, names prefixed by component (bind at system level)."""
    flat = {f"{comp}.{name}": value for comp, params in applied.items() for name, value in params.items()}
    from .ssp_write import ssv_text
    _atomic_write_text(path, ssv_text(set_name, flat))


PLOT_PANELS = [
    ("articulation angle [deg]", ["towball.articulation_angle"], 180 / math.pi),
    ("yaw rate [deg/s]", ["car.yaw_rate", "caravan.yaw_rate"], 180 / math.pi),
    ("roll [deg]", ["car.roll", "caravan.roll"], 180 / math.pi),
    ("lateral acceleration [m/s²]", ["car.lateral_acceleration", "caravan.lateral_acceleration"], 1.0),
    ("steering-wheel angle [deg]", ["driver.steering_wheel_angle"], 180 / math.pi),
    ("speed [m/s]", ["car.speed", "caravan.speed"], 1.0),
]


def plot_panels(available: list[str]) -> list[tuple[str, list[str], float]]:
    """The PLOT_PANELS entries with the signals among `available`; panels without any left out."""
    panels = [(lab, [n for n in sig if n in available], k) for lab, sig, k in PLOT_PANELS]
    return [p for p in panels if p[1]]


class PlotFigure:
    """The run plot's figure: one panel per PLOT_PANELS entry whose signals were recorded.

    Built before the data exist (the plot worker builds and draws it while the run steps,
    which creates its axes, ticks and legends once), then filled with a run's results and saved."""

    def __init__(self, available: list[str]):
        # a Figure on the Agg canvas, without pyplot: its import alone costs 0.3 s of every run
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        self.panels = plot_panels(available)
        self.signals = [s for _, sigs, _ in self.panels for s in sigs]
        self.fig = self.axes = None
        self.lines = []
        if not self.panels:
            return
        height = 2.0 * len(self.panels)
        self.fig = fig = Figure(figsize=(8, height))
        FigureCanvasAgg(fig)
        self.axes = np.atleast_1d(fig.subplots(len(self.panels), 1, sharex=True))
        for ax, (label, sigs, _) in zip(self.axes, self.panels):
            for s in sigs:
                self.lines.append(ax.plot([], [], label=s)[0])
            ax.set_ylabel(label, fontsize=8)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")
        self.axes[-1].set_xlabel("time [s]")
        self.title = fig.suptitle("", fontsize=10)
        self.height = height
        # fixed margins: tight_layout would draw the figure twice (a third of a run's wall time)
        fig.subplots_adjust(left=0.1, right=0.98, bottom=0.5 / height, top=self._top(1), hspace=0.12)

    def _top(self, title_lines: int) -> float:
        """The axes' top edge below a title of that many lines (0.45 in for one, 0.17 in each more)."""
        bottom = 0.5 / self.height        # (a title of many lines on one panel leaves the panel a third)
        return max(1.0 - (0.45 + 0.17 * (title_lines - 1)) / self.height, bottom + (1.0 - bottom) / 3.0)

    def save(self, path: Path, time: np.ndarray, names: list[str], values: np.ndarray, title: str) -> None:
        if self.fig is None:
            return
        self.fill(time, names, values, title)
        save_figure(self.fig, path, dpi=PLOT_DPI)

    def fill(self, time: np.ndarray, names: list[str], values: np.ndarray, title: str) -> None:
        """Put a run's results into the figure's lines, axes and title."""
        scale = {s: k for _, sigs, k in self.panels for s in sigs}
        for line, s in zip(self.lines, self.signals):
            line.set_data(time, values[:, names.index(s)] * scale[s])
        for ax in self.axes:
            ax.relim()
            ax.autoscale_view()
        title = wrapped_title(title, TITLE_WIDTH)       # (one with many changes ran off both edges)
        self.title.set_text(title)
        self.fig.subplots_adjust(top=self._top(title.count("\n") + 1))


PLOT_DPI = 90     # the run plot's resolution
TITLE_WIDTH = 100  # characters of the run plot's title on a line: its 8 in at 10 pt


def end_last_line(path: Path) -> None:
    """Before rows are appended to a file a run was writing: a last line an interruption cut short
    is ended, so that the next row does not glue onto it and get lost with it."""
    if path.exists() and path.stat().st_size:
        with path.open("rb+") as fh:
            fh.seek(-1, 2)
            if fh.read(1) != b"\n":
                fh.write(b"\n")


def wrapped_title(text: str, width: int = 95) -> str:
    """A plot title broken into lines that fit the figure (a title with many --set changes ran off both
    edges)."""
    import textwrap
    return "\n".join(textwrap.fill(part, width, break_on_hyphens=False) for part in text.split("\n"))


def save_figure(fig, path: Path, dpi: int = 100) -> None:
    """fig as a PNG at path, written beside it and moved into place when complete (a reader never
    sees half a file; an earlier plot stays until then)."""
    tmp = path.with_name(path.stem + ".part.png")
    fig.savefig(tmp, dpi=dpi)
    os.replace(tmp, path)


def write_plots(path: Path, time: np.ndarray, names: list[str], values: np.ndarray, title: str) -> None:
    PlotFigure(names).save(path, time, names, values, title)


def write_animation(path: Path, time: np.ndarray, names: list[str], values: np.ndarray,
                    car_length: float = 4.4, caravan_length: float = 5.0, fps: int = 10) -> None:
    """Top view of car and caravan (rectangles at their CoG positions and yaw), as a GIF."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    need = ["car.x", "car.y", "car.yaw"]
    if not all(n in names for n in need):
        return
    col = {n: values[:, names.index(n)] for n in names}
    stride = max(1, int(round(1.0 / fps / max(time[1] - time[0], 1e-9)))) if len(time) > 1 else 1
    idx = np.arange(0, len(time), stride)
    fig, ax = plt.subplots(figsize=(6, 4))

    def box(x, y, yaw, length, width):
        c, s = math.cos(yaw), math.sin(yaw)
        pts = [(length / 2, width / 2), (length / 2, -width / 2), (-length / 2, -width / 2),
               (-length / 2, width / 2), (length / 2, width / 2)]
        # SAE: Y to the right of X; drawn with the Y axis inverted (down-screen), a view from above
        return [x + px * c - py * s for px, py in pts], [y + px * s + py * c for px, py in pts]

    def draw(i):
        ax.clear()
        xs, ys = box(col["car.x"][i], col["car.y"][i], col["car.yaw"][i], car_length, 1.7)
        ax.plot(xs, ys, "b-", label="car")
        if "caravan.x" in col:
            xs2, ys2 = box(col["caravan.x"][i], col["caravan.y"][i], col["caravan.yaw"][i], caravan_length, 2.1)
            ax.plot(xs2, ys2, "r-", label="caravan")
        cx, cy = col["car.x"][i], col["car.y"][i]
        ax.set_xlim(cx - 15, cx + 8)
        ax.set_ylim(cy + 8, cy - 8)          # inverted: Y (to the right of X) points down-screen
        ax.set_aspect("equal")
        ax.set_xlabel("X [m]")
        ax.set_ylabel("Y [m]")
        ax.legend(fontsize=7, loc="upper left")
        ax.set_title(f"t = {time[i]:.2f} s (top view, X right, Y down-screen)", fontsize=9)

    anim = FuncAnimation(fig, draw, frames=idx, interval=1000 / fps)
    tmp = path.with_name(path.stem + ".part.gif")
    anim.save(tmp, writer=PillowWriter(fps=fps))
    plt.close(fig)
    os.replace(tmp, path)
