"""The commands' one progress line: drawn by the command on a terminal, counting each finished case
once; the executor that runs the cases draws nothing (a second bar beside it ignored --quiet)."""
import io

from analysis.parallel import executor
from caravan_cosim.common import _count_bar, _progress_bar


def _square(x):
    return x * x


def test_the_case_bar_counts_every_finished_case_and_ends_its_line():
    out = io.StringIO()
    progress = _count_bar(True, stream=out)
    for n in (1, 2, 3):
        progress(n, 3)
    text = out.getvalue()
    assert text.count("\r") == 3 and "1/3 done" in text and "3/3 done" in text
    assert text.endswith("\n") and text.count("\n") == 1
    assert "[" + "#" * 25 + "]" in text and "[" + "#" * 8 + " " * 17 + "]" in text


def test_no_bar_where_it_is_not_wanted():
    assert _count_bar(False) is None and _progress_bar(False) is None


def test_the_serial_executor_runs_every_case_draws_nothing_and_accepts_any_iterable(capsys):
    with executor(jobs=1, n_tasks=3) as imap:
        assert sorted(imap(_square, (x for x in range(3)))) == [(0, 0), (1, 1), (2, 4)]
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""
