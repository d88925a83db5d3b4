"""Running many independent cases: in this process, or on a dask cluster (local or remote).

Python FMUs hold the GIL, so parallel cases need processes: `executor`
yields `imap(fn, items)`, an iterator of `(index, result)` pairs in the
order the cases finish. With one job (or one case) everything runs here;
otherwise on a dask `LocalCluster` of `jobs` single-threaded worker
processes, or on the cluster whose scheduler is at `scheduler` (e.g.
tcp://host:8786). `fn` must be a module-level function and the items
picklable. It draws nothing: a command that shows progress counts the
pairs as they come (caravan_cosim.common's bar, which --quiet silences).
"""
from __future__ import annotations

import logging
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Sequence


class SchedulerError(RuntimeError):
    """The dask scheduler named by the user cannot be reached."""


@contextmanager
def executor(jobs: int = 1, n_tasks: int = 2, scheduler: str | None = None):
    if scheduler is None and (jobs <= 1 or n_tasks <= 1):
        yield lambda fn, items: _serial(fn, list(items))
        return
    from dask.distributed import Client, LocalCluster
    cluster = None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="3s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerError(f"cannot reach the dask scheduler at {scheduler}: "
                                 f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
    else:
        with _workers_ignore_ctrl_c():
            cluster = LocalCluster(n_workers=min(jobs, n_tasks), threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
    try:
        if cluster is not None:
            # our own workers say what this process would (the command's -q/-v, the FMUs' messages
            # only with -v), and a case that fails is re-raised here, in the command's words, so the
            # worker need not log it too; a user's cluster keeps its own logging
            levels = {name: logging.getLogger(name).level for name in LOGGERS}
            # the model's warnings about the settings are the command's to say, once, before the cases
            client.run(_set_log_levels, {**levels, "distributed.worker": logging.CRITICAL,
                                         "caravan_cosim.model": logging.CRITICAL})
            client.run(_ignore_model_warnings)
        yield lambda fn, items: _on_dask(client, fn, list(items))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@contextmanager
def _workers_ignore_ctrl_c():
    """Start processes that ignore SIGINT: a terminal's Ctrl-C reaches the whole process group, and the
    workers printed a KeyboardInterrupt traceback each; this process handles it and closes them. (A
    Python started with SIGINT ignored keeps it ignored, and so do the workers a nanny starts again.)
    The price: a Ctrl-C in the second or two the cluster takes to start is not seen."""
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


LOGGERS = ("caravan_cosim", "caravan_cosim.fmu")


def _ignore_model_warnings() -> None:
    """A worker's physics warns of the settings as Python warnings (vehicle_physics builds models in
    the eigen studies and maps too): the command has said them once, before the cases."""
    import warnings
    warnings.filterwarnings("ignore", category=UserWarning, module=r"vehicle_physics(\.|$)")


def _set_log_levels(levels: dict[str, int]) -> None:
    for name, level in levels.items():
        logging.getLogger(name).setLevel(level)


def _serial(fn: Callable, items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
    for i, item in enumerate(items):
        yield i, fn(item)


def _on_dask(client, fn: Callable, items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
    from dask.distributed import as_completed
    futures = client.map(fn, list(items), pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for f in as_completed(futures):
            yield index[f.key], f.result()
    finally:
        client.cancel(futures)
