"""Ctrl-C and SIGTERM that never land inside an FMU's Python code.

A Python FMU runs in this interpreter; a KeyboardInterrupt raised while it
steps is turned by pythonfmu into fmi2Fatal, and the run ends as a unit
failure instead of an interruption. Within `deferred_interrupts()` the two
signals raise KeyboardInterrupt at once, except while a co-simulation runs in
this process (`cosimulation_running()`): then they only set a flag, the run's
progress callback stops it between two steps, and KeyboardInterrupt is raised
when the run's block is left (its FMUs freed by then).
"""
from __future__ import annotations

import contextlib
import signal
from typing import Callable, Iterator

_state = {"requested": False, "running": 0, "signal": signal.SIGINT}


def _handler(signum, frame) -> None:
    _state["signal"] = signum
    if _state["running"]:
        _state["requested"] = True
    else:
        raise KeyboardInterrupt


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Install the handlers for SIGINT and SIGTERM (main thread only; elsewhere a no-op)."""
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, _handler)
        except ValueError:      # not the main thread: leave the signals alone
            pass
    _state["requested"] = False
    _state["signal"] = signal.SIGINT
    try:
        yield
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)


def stop_requested() -> bool:
    return _state["requested"]


def interrupted_exit_code() -> int:
    """The shell's code for the signal that stopped the command: 130 for Ctrl-C (SIGINT), 143 for
    SIGTERM (a CI server's timeout, `kill`), so that a caller can tell the two apart."""
    return 128 + int(_state["signal"])


@contextlib.contextmanager
def cosimulation_running(raise_after: bool = True) -> Iterator[Callable[[], bool]]:
    """Around an in-process run: yields `keep_going()` for its progress callback; on leaving,
    raises KeyboardInterrupt if a signal came meanwhile (unless raise_after is False: the
    caller reads `stop_requested()` and keeps the results so far)."""
    _state["running"] += 1
    try:
        yield lambda: not _state["requested"]
    finally:
        _state["running"] -= 1
    if raise_after and _state["requested"]:
        _state["requested"] = False          # raised once: a later run in this process is not stopped by it
        raise KeyboardInterrupt


@contextlib.contextmanager
def fmu_calls() -> Iterator[None]:
    """Around FMU calls outside a run's steps (instantiating, setting up, freeing units): a signal that
    comes meanwhile is held, and raised as KeyboardInterrupt on leaving, unless a run's block encloses
    this one (that run then stops between steps) or the signal had come before (its handler decides)."""
    before = _state["requested"]
    _state["running"] += 1
    try:
        yield
    finally:
        _state["running"] -= 1
        # in `finally`: a signal held while the block failed is still an interrupt, not lost
        if _state["requested"] and not before and not _state["running"]:
            _state["requested"] = False
            raise KeyboardInterrupt


@contextlib.contextmanager
def uninterrupted() -> Iterator[None]:
    """Around writes that belong together (a result's files): a signal meanwhile is raised as
    KeyboardInterrupt once they are all written, so the folder never mixes two results."""
    with cosimulation_running():
        yield
