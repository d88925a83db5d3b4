"""Worker processes for the studies, sweeps and maps (Python FMUs hold the GIL: processes, not threads)."""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager


@contextmanager
def pool(jobs: int, n_tasks: int):
    """A process pool of `jobs` workers, or None (run in this process) for one job or one task;
    shut down (workers joined) on the way out, also when the caller is interrupted."""
    if jobs <= 1 or n_tasks <= 1:
        yield None
        return
    ex = ProcessPoolExecutor(max_workers=min(jobs, n_tasks))
    try:
        yield ex
    finally:
        ex.shutdown(wait=True, cancel_futures=True)
