"""``fixed`` (alias ``jacobi``): fixed step, every unit stepped with its inputs held (zero-order hold)."""
from __future__ import annotations

import numpy as np

from .base import ACCEPT, Strategy

class Fixed(Strategy):
    """Fixed step, Jacobi: every unit steps from t to t+h with its inputs held at t."""

    name = "fixed"
    aliases = ("jacobi", "fixed-jacobi", "fixed_jacobi")

    def __init__(self, bus, s, t0, system):
        super().__init__(bus, s, t0, system)
        self.h0 = s.step
        self.n = 0            # index of the last fixed grid point t0 + n*h0 reached
        self.on_grid = True

    def proposal(self, t: float) -> tuple[float, float]:
        """(step, end time) of the next nominal step: to the next grid point t0 + (n+1)*h0.

        On the grid the step is exactly h0 (not a difference of two times, which
        would vary in the last bits); the end time is computed from n, without drift.
        """
        t_end = self.t0 + (self.n + 1) * self.h0
        return (self.h0 if self.on_grid else t_end - t), t_end

    def reached(self, t_new: float, eps: float) -> None:
        if abs(self.t0 + (self.n + 1) * self.h0 - t_new) <= eps:
            self.n += 1
            self.on_grid = True
        else:
            self.on_grid = False

    def step(self, t: float, h: float, truncated: bool) -> int:
        np.copyto(self.bus.Bs, self.bus.B)
        self.step_jacobi(t, h)
        return ACCEPT
