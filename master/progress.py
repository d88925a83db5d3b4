"""The commands' one progress line on stderr: a run's (time of its stop time) and a job's (cases
finished of all), redrawn in place. Drawn only where asked (a terminal, no --quiet): the code
that runs the cases draws nothing of its own."""
from __future__ import annotations

import sys
import time
from typing import Callable


def draw_bar(fraction: float, text: str, stream=None) -> None:
    """The progress line: a bar of 25 and `text`; a full one ends the line."""
    stream = sys.stderr if stream is None else stream
    fraction = min(max(fraction, 0.0), 1.0)
    stream.write(f"\r[{'#' * int(25 * fraction):<25}] {text}")
    if fraction >= 1.0:
        stream.write("\n")
    stream.flush()


def run_bar(enabled: bool, stream=None) -> Callable[[float, float], bool] | None:
    """A run's progress(t, stop_time), as the master calls it (None where not `enabled`)."""
    if not enabled:
        return None
    state = {"last": -1}

    def progress(t, stop):
        pct = int(100 * t / stop) if stop > 0 else 100
        if pct != state["last"]:
            state["last"] = pct
            draw_bar(pct / 100, f"{pct:3d}%  t = {t:7.2f} s", stream)
        return True
    return progress


def count_bar(enabled: bool, label: str = "", stream=None) -> Callable[[int, int], None] | None:
    """progress(finished, total) of a job's cases, with the time taken (None where not `enabled`)."""
    if not enabled:
        return None
    t0 = time.perf_counter()
    head = f"{label} " if label else ""

    def progress(n, total):
        draw_bar(n / max(total, 1), f"{head}{n}/{total} done ({time.perf_counter() - t0:.0f} s)", stream)
    return progress
