"""The benchmarks' repetition: the median wall time of a run over several, and its last result."""
from __future__ import annotations

import statistics
from typing import Any, Callable


def median_of(run: Callable[[], tuple], repeats: int) -> tuple[float, Any]:
    """run() returns (wall time, result, ...); the median wall time over `repeats` calls, the last result."""
    walls, result = [], None
    for _ in range(repeats):
        wall, result, *_ = run()
        walls.append(wall)
    return statistics.median(walls), result
