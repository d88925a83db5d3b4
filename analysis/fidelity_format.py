"""Cell formats shared by the fidelity tables (analysis.fidelity, analysis.thesis_program)."""
from __future__ import annotations

import math

from analysis.linear import combination, critical_speed, damping_row

SPEEDS = (15.0, 20.0, 25.0, 30.0)


def damping_text(over):
    return " / ".join("-" if d is None else f"{d:.2f}"
                      for d in damping_row(lambda v: combination(v, over), SPEEDS))


def critical_result(over, v_max=80.0):
    """The critical-speed search of the fidelity tables (10 m/s to v_max)."""
    return critical_speed(lambda v: combination(v, over), 10.0, v_max, 15)


def critical_text(over, v_max=80.0):
    r = critical_result(over, v_max)
    if r["critical_speed"] is None:
        return f"none ≤ {v_max:g}"
    return f"{r['critical_speed']:.1f} ({r['kind']}, {r['frequency_hz']:.2f} Hz)"


def mode_text(md):
    return (f"{md.frequency_hz:.2f} Hz, ζ {md.damping_ratio:+.3f} "
            f"(art {md.articulation:.2f}, roll {md.caravan_roll:.2f})")


def at_40_text(osc: float, div: float) -> str:
    """What the combination does at 40 m/s from its largest oscillatory and divergent growth rates."""
    if math.isnan(osc) or math.isnan(div):
        return "cannot be built"
    parts = []
    if osc > 0.0:
        parts.append(f"snakes (oscillatory {osc:+.2f}/s)")
    if div > 0.0:
        parts.append(f"diverges without oscillating ({div:+.2f}/s)")
    return ", ".join(parts) or f"stable (oscillatory {osc:+.2f}/s)"
