"""The run's plots drawn by a second process (master.plot_worker): the same figure as in process,
and the plot still written when the worker is gone."""
import numpy as np
import pytest

from master.plot_worker import PlotWorker
from master.results import write_plots


def _results():
    t = np.linspace(0.0, 5.0, 501)
    names = ["towball.articulation_angle", "car.yaw_rate", "caravan.yaw_rate", "car.speed"]
    values = np.column_stack([0.05 * np.exp(-0.5 * t) * np.sin(4 * t), 0.1 * np.sin(t), 0.1 * np.cos(t),
                              25.0 - 0.01 * t])
    return t, names, values


def _worker_or_skip():
    w = PlotWorker()
    if w._proc is None:
        w.close()
        pytest.skip("one core: the plots are drawn in process")
    return w


def test_the_worker_draws_the_figure_the_run_would_draw_itself(tmp_path):
    t, names, values = _results()
    w = _worker_or_skip()
    w.draw(tmp_path / "worker.png", t, names, values, "impulse at 25 m/s")
    write_plots(tmp_path / "here.png", t, names, values, "impulse at 25 m/s")
    assert (tmp_path / "worker.png").read_bytes() == (tmp_path / "here.png").read_bytes()
    assert not list(tmp_path.glob("*.npz"))           # its hand-over file is gone


def test_the_worker_s_figure_drawn_ahead_gives_the_same_plot_as_a_fresh_one(tmp_path):
    # a run recording every plotted signal (the default) gets the figure the worker built and
    # drew with made-up data while the run stepped
    from master.results import PLOT_PANELS
    names = [s for _, sigs, _ in PLOT_PANELS for s in sigs]
    t = np.linspace(0.0, 10.0, 1001)
    values = np.column_stack([np.sin((j + 1) * t) * (j + 1) for j in range(len(names))])
    w = _worker_or_skip()
    w.draw(tmp_path / "worker.png", t, names, values, "impulse at 25 m/s")
    write_plots(tmp_path / "here.png", t, names, values, "impulse at 25 m/s")
    assert (tmp_path / "worker.png").read_bytes() == (tmp_path / "here.png").read_bytes()


def test_a_dead_worker_leaves_the_plot_to_this_process(tmp_path):
    t, names, values = _results()
    w = _worker_or_skip()
    w._proc.kill()
    w._proc.wait()
    w.draw(tmp_path / "plots.png", t, names, values, "title")
    write_plots(tmp_path / "here.png", t, names, values, "title")
    assert (tmp_path / "plots.png").read_bytes() == (tmp_path / "here.png").read_bytes()


def test_a_worker_without_a_job_ends_with_its_input_or_on_close():
    w = _worker_or_skip()
    proc = w._proc
    proc.stdin.close()                                # the parent gone: end of its input
    assert proc.wait(timeout=60) == 0
    w2 = _worker_or_skip()
    proc2 = w2._proc
    w2.close()
    assert proc2.poll() is not None and w2._proc is None
    w2.close()                                        # twice is harmless


def test_a_plot_handed_over_is_drawn_while_the_caller_goes_on(tmp_path):
    """start() does not wait: the run writes its other files while the worker draws; finish() then
    finds the plot written (the same as drawn in process) and removes the hand-over file. A plot
    handed over and then abandoned (close) leaves no hand-over file either."""
    import time
    t, names, values = _results()
    w = _worker_or_skip()
    w.start(tmp_path / "plots.png", t, names, values, "title")
    deadline = time.monotonic() + 60.0
    while not (tmp_path / "plots.png").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert (tmp_path / "plots.png").exists()          # drawn before anyone waited for it
    w.finish()
    write_plots(tmp_path / "here.png", t, names, values, "title")
    assert (tmp_path / "plots.png").read_bytes() == (tmp_path / "here.png").read_bytes()
    assert not list(tmp_path.glob("*.npz"))
    w2 = _worker_or_skip()
    w2.start(tmp_path / "other.png", t, names, values, "title")
    w2.close()
    assert not list(tmp_path.glob("*.npz"))


def test_a_long_title_is_wrapped_inside_the_figure_and_above_the_plots():
    """A run with many changes has a title longer than the figure is wide: it ran off both edges and,
    wrapped, would run into the first plot. It is wrapped and the plots moved down for it."""
    from master.results import PlotFigure
    t, names, values = _results()
    changes = ", ".join(f"caravan.parameter_{i}=1234.5" for i in range(7))
    for title in ("impulse at 25 m/s", f"impulse at 30 m/s (CarCaravan, baseline + {changes} and 2 more)"):
        figure = PlotFigure(names)
        figure.fill(t, names, values, title)
        renderer = figure.fig.canvas.get_renderer()
        box, width = figure.title.get_window_extent(renderer), figure.fig.bbox.width
        top_plot = figure.axes[0].get_window_extent(renderer)
        assert box.x0 >= 0.0 and box.x1 <= width and box.y1 <= figure.fig.bbox.height
        assert top_plot.y1 < box.y0                                     # the plots start below it
        assert " ".join(figure.title.get_text().split()) == " ".join(title.split())
