"""``ecco``: energy-conservation-based co-simulation (libcosim ECCO, Sadjina et al. 2017)."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..system import PowerBond
from ..units import Unit
from .base import ACCEPT, VariableStep

class Ecco(VariableStep):
    """Energy-conservation-based step control over the system's power bonds (no rollback)."""

    name = "ecco"
    needs_power_bonds = True
    default_safety = 0.99
    default_error_norm = "rms"

    @classmethod
    def default_gains(cls, q: float) -> tuple[float, float]:
        return 0.15, 0.2

    @classmethod
    def settings_for(cls, step, tolerance, h_max, nominal, inputs_extrapolated):
        # power residual in W: an absolute floor of tolerance x 1 kW keeps steps sane where the
        # power crosses zero
        from .settings import AlgorithmSettings
        return AlgorithmSettings(name=cls.name, step=step, rtol=tolerance, atol=tolerance * 1000.0, h_max=h_max)

    def __init__(self, bus, s, t0, system):
        super().__init__(bus, s, t0, system)
        bonds: Sequence[PowerBond] = system.power_bonds
        units: dict[str, Unit] = system.units
        N = bus.N
        ia_f, ia_v, ib_f, ib_v, owner = [], [], [], [], []

        def where(un: str, var: str) -> int:
            info = units[un].variable(var)
            if info.causality == "output":
                return bus.index[("y", un, var)]          # new value (row 0)
            return N + bus.index[("u", un, var)]          # held value (row 1, saved)

        for k, b in enumerate(bonds):
            (ua, fa, va), (ub, fb, vb) = b.sides()
            for i in range(len(fa)):
                ia_f.append(where(ua, fa[i])); ia_v.append(where(ua, va[i]))
                ib_f.append(where(ub, fb[i])); ib_v.append(where(ub, vb[i]))
                owner.append(k)
        self.nb = len(bonds)
        m = len(owner)
        self.m = m
        # one gather of [F_a..., v_a..., F_b..., v_b...] from B2 (new | saved rows)
        self.gather = np.array(ia_f + ia_v + ib_f + ib_v, dtype=np.intp)
        self.vals = np.empty(4 * m)
        self.owner = owner

    def _error(self, h: float) -> float:
        """RMS (or max) over bonds of |dP|*h / (atol + rtol*max(|P_a|,|P_b|)*h)."""
        if self.nb == 0:
            return 0.0
        self.bus.B2flat.take(self.gather, out=self.vals)
        v = self.vals.tolist()
        m = self.m
        if m == self.nb:  # one component per bond
            pairs = [(v[i] * v[m + i], v[2 * m + i] * v[3 * m + i]) for i in range(m)]
        else:
            pa = [0.0] * self.nb
            pb = [0.0] * self.nb
            for i, k in enumerate(self.owner):
                pa[k] += v[i] * v[m + i]
                pb[k] += v[2 * m + i] * v[3 * m + i]
            pairs = list(zip(pa, pb))
        atol, rtol = self.atol, self.rtol
        acc = 0.0
        use_max = self.use_max
        for a, b in pairs:
            de = abs(a - b) * h
            den = atol + rtol * max(abs(a), abs(b)) * h
            e = de / den if den > 0.0 else (0.0 if de == 0.0 else math.inf)
            if use_max:
                if e > acc:
                    acc = e
            else:
                acc += e * e
        err = acc if self.use_max else math.sqrt(acc / self.nb)
        return err if math.isfinite(err) else 1e300

    def step(self, t: float, h: float, truncated: bool) -> int:
        np.copyto(self.bus.Bs, self.bus.B)
        self.step_jacobi(t, h)
        err = self._error(h)
        self.err = err
        if err > self.err_max:
            self.err_max = err
        if err == 0.0 or self.ctrl.err_prev == 0.0:
            self.ctrl.keep(err)  # libcosim keeps the step when there is no information
        else:
            self._next_after_accept(h, err, truncated)
        return ACCEPT
