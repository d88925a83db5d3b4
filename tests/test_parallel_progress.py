"""analysis/parallel.py: the progress line on a terminal, and silence elsewhere."""
import io

from analysis.parallel import cases_done, executor


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def _square(x):
    return x * x


def test_progress_counts_every_finished_case_on_a_terminal_only():
    tty = _Terminal()
    pairs = list(cases_done(iter([(0, "a"), (2, "c"), (1, "b")]), 3, stream=tty))
    assert pairs == [(0, "a"), (2, "c"), (1, "b")]          # passed through, in finishing order
    text = tty.getvalue()
    assert "1/3 cases done" in text and "3/3 cases done" in text and text.endswith("\n")
    quiet = io.StringIO()
    assert list(cases_done(iter([(0, 1)]), 1, stream=quiet)) == [(0, 1)] and quiet.getvalue() == ""


def test_the_serial_executor_runs_every_case_and_accepts_any_iterable():
    with executor(jobs=1, n_tasks=3) as imap:
        assert sorted(imap(_square, (x for x in range(3)))) == [(0, 0), (1, 1), (2, 4)]
