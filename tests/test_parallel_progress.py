"""The commands' one progress line (master.progress): drawn by the command on a terminal, counting
each finished case once; the executor that runs the cases draws nothing (a second bar beside it
ignored --quiet)."""
import io
import sys

from analysis.parallel import executor
from master.progress import count_bar, run_bar


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def _square(x):
    return x * x


def test_the_case_bar_counts_every_finished_case_and_ends_its_line():
    out = io.StringIO()
    progress = count_bar(True, label="mass", stream=out)
    for n in (1, 2, 3):
        progress(n, 3)
    text = out.getvalue()
    assert text.count("\r") == 3 and "mass 1/3 done" in text and "mass 3/3 done" in text
    assert text.endswith("\n") and text.count("\n") == 1
    assert "[" + "#" * 25 + "]" in text and "[" + "#" * 8 + " " * 17 + "]" in text


def test_the_run_bar_redraws_only_when_the_percentage_moves():
    out = io.StringIO()
    progress = run_bar(True, stream=out)
    for t in (0.0, 0.01, 0.02, 5.0, 10.0):
        assert progress(t, 10.0) is True          # the master goes on
    text = out.getvalue()
    assert text.count("\r") == 3 and " 50%" in text and text.endswith("\n")


def test_no_bar_where_it_is_not_wanted():
    assert count_bar(False) is None and run_bar(False) is None


def test_the_serial_executor_runs_every_case_and_draws_nothing_even_on_a_terminal(monkeypatch):
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    with executor(jobs=1, n_tasks=3) as imap:
        assert sorted(imap(_square, (x for x in range(3)))) == [(0, 0), (1, 1), (2, 4)]
    assert terminal.getvalue() == ""
