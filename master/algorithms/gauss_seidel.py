"""``gauss-seidel`` (alias ``gs``): fixed step, units stepped in step order with the freshest outputs."""
from __future__ import annotations

import numpy as np

from ..units import StepStatus
from .base import ACCEPT
from .bus import StepFailure
from .fixed import Fixed

class GaussSeidel(Fixed):
    """Fixed step; the units step in the system's step order, each with the freshest outputs."""

    name = "gauss-seidel"
    aliases = ("gauss_seidel", "gaussseidel", "gs", "seidel")

    def step(self, t: float, h: float, truncated: bool) -> int:
        bus = self.bus
        np.copyto(bus.Bs, bus.B)
        for unit, has_in, has_out, sc, name in bus.gs_plan:
            if has_in:
                unit.set_inputs()
            st = unit.do_step(t, h, True)
            if st:
                raise StepFailure(name, StepStatus(st), unit.last_step_message, t, h)
            if has_out:
                unit.get_outputs()
                bus.scatter_from(sc)
        for unit, sc in bus.gs_fixup:
            unit.set_inputs()
            unit.get_outputs()
            bus.scatter_from(sc)
        return ACCEPT
