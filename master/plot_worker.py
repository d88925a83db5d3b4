"""A run's plots drawn in a second process, so that loading matplotlib overlaps the run.

Importing matplotlib and drawing the panels is about half a second, as long as
the whole start-up of a run; on a machine with a second core it need not wait
for the run. `PlotWorker()` starts `python -m master.plot_worker` before the
run steps: the worker loads matplotlib, builds the figure of a run that
records every plotted signal (`master.results.PlotFigure`) and draws it once
with made-up data (the first draw loads fonts and caches and makes the axes'
ticks and legends), then waits for one job on stdin (a JSON line naming the
results saved as .npz, the PNG to write and the title), puts the results into
that figure (or builds the one the results need) and saves it. `PlotWorker.draw` hands the
job over and waits for it (`start` hands it over, `finish` waits: the run writes its other
files meanwhile); where there is no worker (one core, a failed start)
or it fails, it draws in this process instead, so the plot is the same either
way. A worker whose job never comes exits at the end of its input (the parent
gone) or is stopped by `close`.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
WAIT_S = 120.0


class PlotWorker:
    def __init__(self) -> None:
        self._proc: subprocess.Popen | None = None
        self._job: tuple | None = None         # the plot handed over by start(), until finish()
        self._data: Path | None = None         # its hand-over file
        if (os.cpu_count() or 1) < 2:
            return
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
        try:
            self._proc = subprocess.Popen([sys.executable, "-m", "master.plot_worker"], stdin=subprocess.PIPE,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
        except OSError:
            self._proc = None

    def draw(self, path: Path, time: np.ndarray, names: list[str], values: np.ndarray, title: str) -> None:
        """Write the plots to path: by the worker if it is there and succeeds, else here."""
        self.start(path, time, names, values, title)
        self.finish()

    def start(self, path: Path, time: np.ndarray, names: list[str], values: np.ndarray, title: str) -> None:
        """Hand the plot over to the worker, without waiting: the caller writes its other files
        meanwhile, then `finish` waits for the plot."""
        self._job = (path, time, names, values, title)
        proc = self._proc
        if proc is None:
            return
        data = path.with_name(path.stem + ".plotdata.npz")
        self._data = data
        try:
            np.savez(data, time=time, values=values, names=np.array(names, dtype=str))
            # one line, flushed: the worker starts on it; communicate() in finish() closes its input
            proc.stdin.write((json.dumps({"data": str(data), "png": str(path), "title": title}) + "\n").encode())
            proc.stdin.flush()
        except (OSError, ValueError):
            self._stop_worker()

    def finish(self) -> None:
        """Wait for the plot handed over by `start`; where the worker is gone or failed, draw it here."""
        from .results import write_plots
        job, self._job = self._job, None
        if job is None:
            return
        proc, self._proc = self._proc, None
        path = job[0]
        try:
            if proc is not None:
                try:
                    proc.communicate(timeout=WAIT_S)
                    if proc.returncode == 0 and path.exists():
                        return
                except (OSError, ValueError, subprocess.TimeoutExpired):
                    proc.kill()
                    proc.wait()
            write_plots(*job)
        finally:
            if self._data is not None:
                self._data.unlink(missing_ok=True)
                self._data = None

    def _stop_worker(self) -> None:
        proc, self._proc = self._proc, None
        if proc is not None:
            proc.kill()
            proc.wait()

    def close(self) -> None:
        """Stop a worker whose plot is not awaited (never handed over, or `finish` not reached)."""
        self._stop_worker()
        self._job = None
        if self._data is not None:
            self._data.unlink(missing_ok=True)
            self._data = None


def _warm_up(figure) -> None:
    """Draw the figure once with made-up data while the run steps: fonts, glyph caches, the axes'
    ticks and legends are made on the first draw. Into memory: the worker may be killed meanwhile
    (a run that fails), and a file of its own would then be left behind."""
    import io
    from master.results import PLOT_DPI
    if figure.fig is None:
        return
    t = np.linspace(0.0, 10.0, 11)
    try:
        figure.fill(t, figure.signals, np.zeros((t.size, len(figure.signals))), "warm-up")
        figure.fig.savefig(io.BytesIO(), dpi=PLOT_DPI, format="png")
    except Exception:      # a warm-up only: the real job reports its own failure
        pass


def main() -> int:
    import importlib
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C stops the run, whose results are still plotted
    for module in ("matplotlib.figure", "matplotlib.backends.backend_agg"):   # the slow part, meanwhile
        importlib.import_module(module)
    from master.results import PLOT_PANELS, PlotFigure, plot_panels
    # the figure of a run that records every plotted signal (the default); another gets its own
    figure = PlotFigure([s for _, sigs, _ in PLOT_PANELS for s in sigs])
    _warm_up(figure)
    line = sys.stdin.readline()
    if not line.strip():
        return 0
    job = json.loads(line)
    with np.load(job["data"]) as data:
        names = [str(n) for n in data["names"]]
        if plot_panels(names) != figure.panels:
            figure = PlotFigure(names)
        figure.save(Path(job["png"]), data["time"], names, data["values"], job["title"])
    sys.stderr.flush()
    os._exit(0)     # the plot is written and closed: skip the interpreter's teardown, which the run waits for


if __name__ == "__main__":
    raise SystemExit(main())
