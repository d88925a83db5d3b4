"""The signal bus of a run (every coupling signal in one array) and the failure of a unit's step."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..system import RECORDABLE_TYPES, Connection, PowerBond, System
from ..units import MasterError, StepStatus

_SCALAR_SCATTER_MAX = 8   # up to this many connections per source: Python loop

class SignalBus:
    """All signals of a run in one float64 array B = [outputs | inputs | extras].

    Units get contiguous views (``bind_io``).  ``B2`` stacks B with a saved
    copy (row 1) so that "held" (start-of-step) and "new" values can be
    gathered with one ``np.take``.
    """

    def __init__(self, system: System, recorded: Sequence[tuple[str, str]], bonds: Sequence[PowerBond]):
        order = list(system.step_order)
        units = system.units
        self.order = order
        self.units = [units[n] for n in order]
        pos = {n: i for i, n in enumerate(order)}

        inputs: dict[str, list[str]] = {n: [] for n in order}
        outputs: dict[str, list[str]] = {n: [] for n in order}
        extras: dict[str, list[str]] = {n: [] for n in order}
        for c in system.connections:
            inputs[c.target_unit].append(c.target_variable)
            if c.source_variable not in outputs[c.source_unit]:
                outputs[c.source_unit].append(c.source_variable)
        for b in bonds:
            for un, forces, vels in b.sides():
                for v in (*forces, *vels):
                    if units[un].variable(v).causality == "output" and v not in outputs[un]:
                        outputs[un].append(v)
        for un, var in recorded:
            info = units[un].variable(var)
            if info.type not in RECORDABLE_TYPES:
                raise MasterError(f"cannot record '{un}.{var}': type {info.type} is not numeric")
            if info.causality == "output":
                if var not in outputs[un]:
                    outputs[un].append(var)
            elif var not in inputs[un] and var not in extras[un]:
                extras[un].append(var)

        ny = sum(len(outputs[n]) for n in order)
        nu = sum(len(inputs[n]) for n in order)
        nx = sum(len(extras[n]) for n in order)
        self.N = N = ny + nu + nx
        self.B2 = np.zeros((2, max(N, 1)))
        self.B = self.B2[0]
        self.Bs = self.B2[1]
        self.B2flat = self.B2.reshape(-1)
        self.y_slice = slice(0, ny)
        self.u_slice = slice(ny, ny + nu)
        self.index: dict[tuple[str, str, str], int] = {}  # (kind, unit, var) -> index in B
        oy, ou, ox = 0, ny, ny + nu
        for n in order:
            u = units[n]
            yo, uo, xo = oy, ou, ox
            for v in outputs[n]:
                self.index[("y", n, v)] = oy; oy += 1
            for v in inputs[n]:
                self.index[("u", n, v)] = ou; ou += 1
            for v in extras[n]:
                self.index[("x", n, v)] = ox; ox += 1
            u.bind_io(inputs[n], outputs[n], extras[n],
                      self.B[uo:ou], self.B[yo:oy], self.B[xo:ox])
        self.n_inputs = {n: len(inputs[n]) for n in order}
        self.n_outputs = {n: len(outputs[n]) for n in order}
        self.units_with_extras = [units[n] for n in order if extras[n]]
        self.units_with_inputs = [units[n] for n in order if inputs[n]]

        # connections grouped by source unit, in step order
        by_src: dict[str, list[Connection]] = {n: [] for n in order}
        for c in system.connections:
            by_src[c.source_unit].append(c)
        # the outputs other units read (connections, power bonds): a NaN there spreads; one only recorded does not
        exchanged = {self.index[("y", c.source_unit, c.source_variable)] for c in system.connections}
        exchanged |= {self.index[("y", un, v)] for b in bonds for un, forces, vels in b.sides()
                      for v in (*forces, *vels) if ("y", un, v) in self.index}
        self.exchanged_outputs = np.array(sorted(exchanged), dtype=np.intp)
        sources_of: dict[str, set[str]] = {n: set() for n in order}
        for c in system.connections:
            sources_of[c.target_unit].add(c.source_unit)
        # Scatter of one source unit's outputs into the target inputs.  Few
        # connections: a Python loop over (source index, target index[, factor,
        # offset]) is faster than numpy fancy indexing (0.13 us vs ~1 us per call);
        # many: np.take/np.put into a preallocated buffer.
        self.scatter: dict[str, tuple | None] = {}
        for n in order:
            cs = by_src[n]
            if not cs:
                self.scatter[n] = None
                continue
            sidx = [self.index[("y", n, c.source_variable)] for c in cs]
            tidx = [self.index[("u", c.target_unit, c.target_variable)] for c in cs]
            if len(cs) <= _SCALAR_SCATTER_MAX:
                copies = tuple((a, b) for a, b, c in zip(sidx, tidx, cs) if c.is_identity)
                lins = tuple((a, b, c.factor, c.offset) for a, b, c in zip(sidx, tidx, cs)
                             if not c.is_identity)
                self.scatter[n] = (copies, lins, None)
            else:
                vec = (np.array(sidx, dtype=np.intp), np.array(tidx, dtype=np.intp),
                       np.array([c.factor for c in cs]), np.array([c.offset for c in cs]),
                       np.empty(len(cs)), all(c.is_identity for c in cs))
                self.scatter[n] = ((), (), vec)

        # exchange plan: for each unit in order (pre_set, get, scatter); then post-set list
        plan = []
        post = []
        for n in order:
            u = units[n]
            has_in = bool(inputs[n])
            srcs = sources_of[n]
            all_before = all(pos[s] < pos[n] for s in srcs)
            # set the inputs before reading the outputs only if they can matter:
            # feedthrough and at least one source already updated in this pass
            pre = has_in and u.feedthrough and any(pos[s] < pos[n] for s in srcs)
            if has_in and (not u.feedthrough or not all_before):
                post.append(u)
            has_out = bool(outputs[n])
            if pre or has_out:
                plan.append((u, pre, has_out, self.scatter[n]))
        self.exchange_plan = plan
        self.post_set = post
        # Gauss-Seidel: feedthrough units that read from units stepped after them
        self.gs_plan = [(units[n], bool(inputs[n]), bool(outputs[n]), self.scatter[n], n) for n in order]
        self.gs_fixup = [(units[n], self.scatter[n]) for n in order
                         if units[n].feedthrough and inputs[n] and outputs[n]
                         and any(pos[s] >= pos[n] for s in sources_of[n])]

        # recorded variables -> index in B
        rec = []
        for un, var in recorded:
            info = units[un].variable(var)
            if info.causality == "output":
                rec.append(self.index[("y", un, var)])
            elif ("u", un, var) in self.index:
                rec.append(self.index[("u", un, var)])
            else:
                rec.append(self.index[("x", un, var)])
        self.rec_idx = np.array(rec, dtype=np.intp)
        self.rec_is_extra = np.array([i >= ny + nu for i in rec], dtype=bool)

    # -- the hot path ----------------------------------------------------
    def exchange(self) -> None:
        """Propagate outputs to inputs at a communication point (one pass in step order)."""
        for unit, pre, has_out, sc in self.exchange_plan:
            if pre:
                unit.set_inputs()
            if has_out:
                unit.get_outputs()
                self.scatter_from(sc)
        for unit in self.post_set:
            unit.set_inputs()

    def _scatter_vec(self, vec) -> None:
        sidx, tidx, f, o, tmp, identity = vec
        B = self.B
        B.take(sidx, out=tmp)
        if not identity:
            tmp *= f
            tmp += o
        B.put(tidx, tmp)

    def scatter_from(self, sc) -> None:
        if sc is not None:
            B = self.B
            copies, lins, vec = sc
            for a, b in copies:
                B[b] = B[a]
            for a, b, f, o in lins:
                B[b] = B[a] * f + o
            if vec is not None:
                self._scatter_vec(vec)

    def push_all_inputs(self) -> None:
        for u in self.units_with_inputs:
            u.set_inputs()


class StepFailure(Exception):
    """Internal: a unit ended the run during a step."""

    def __init__(self, unit: str, status: StepStatus, message: str, t: float, h: float):
        self.unit, self.status, self.message, self.t, self.h = unit, status, message, t, h

    def reason(self) -> str:
        text = " ".join(self.message.split())  # one line
        text = text.removeprefix(f"{self.unit}: ")   # the FMU's instance name: the unit is named already
        msg = f": {text}" if text else ""
        t = f"{self.t:.6g}"
        if self.status == StepStatus.TERMINATE:
            return f"unit '{self.unit}' asked to terminate in the step from t={t} s{msg}"
        if self.status == StepStatus.DISCARD:
            return f"unit '{self.unit}' discarded the step at t={t} s (h={self.h:.3g} s){msg}"
        if self.status == StepStatus.FATAL:
            return f"unit '{self.unit}' failed (fmi2Fatal) at t={t} s{msg}"
        return f"unit '{self.unit}' failed (fmi2Error) at t={t} s{msg}"
