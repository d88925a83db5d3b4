"""One communication step of a unit with continuous states, in equal sub-steps.

A host may ask for any step length. A step of many sub-steps is integrated in
parts of WATCH_EVERY sub-steps, the state looked at after each (`watch`), so
that one that diverges or rolls over early ends then, not after the whole step;
the sub-steps themselves are those of one call over the whole step. A step
needing more than MAX_SUBSTEPS_PER_STEP sub-steps is refused before any work:
it would hold the host for minutes or hours in one call it cannot interrupt
(a 10^6 s step of the car at 20 ms sub-steps is 5*10^7 of them, about three
hours on a 2-core machine).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from vehicle_physics.integrators import substep_count

from .errors import ModelError

MAX_SUBSTEPS_PER_STEP = 100_000   # about 20 s of computing for the car: 2000 s of 20 ms sub-steps
WATCH_EVERY = 250

Integrate = Callable[..., np.ndarray]   # (f, t, x, h, h_max) -> x at t + h
Watch = Callable[[float, np.ndarray], None]


def integrate_over_step(integrate: Integrate, f, t: float, x: np.ndarray, h: float, h_max: float,
                        watch: Watch) -> np.ndarray:
    """x at t + h by `integrate` in equal sub-steps no longer than h_max; `watch(t_k, x_k)` (which
    raises to stop) after every WATCH_EVERY sub-steps of a longer step. A step of at most WATCH_EVERY
    sub-steps is one call of `integrate`, as if this function were not there."""
    n = substep_count(h, h_max)
    if n > MAX_SUBSTEPS_PER_STEP:
        raise ModelError(f"a communication step of {h:.6g} s needs {n} internal sub-steps of "
                         f"{h_max * 1e3:.3g} ms, more than the {MAX_SUBSTEPS_PER_STEP} one step may take: "
                         f"step at most {MAX_SUBSTEPS_PER_STEP * h_max:.6g} s at a time")
    if n <= WATCH_EVERY:
        return integrate(f, t, x, h, h_max)
    dt = h / n
    done = 0
    while done < n:
        k = min(WATCH_EVERY, n - done)
        x = integrate(f, t + done * dt, x, k * dt, dt)    # k sub-steps of dt (substep_count(k dt, dt) = k)
        done += k
        if done < n:
            watch(t + done * dt, x)
    return x
