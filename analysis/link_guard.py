"""A loaded car-caravan system's step limit where its link is not the baseline's (cheap to ask).

The .ssd's MaxStep (20 ms) holds for the thesis' link; a stiffer one couples stably only at
shorter steps (analysis.coupling). Whether the link's compliance (its stiffness_* and damping_*
parameters) differs from its FMU's defaults is read from the loaded system alone; only then is the
limit computed, since that imports the linear analysis (scipy, about half a second).
"""
from __future__ import annotations

LINK_UNIT = "towball"
LINK_COMPLIANCE = ("stiffness_", "damping_")     # the parameters that set the link's coupling limit


def link_changed(loaded) -> bool:
    """Whether the applied link compliance differs from the values its FMU declares as defaults."""
    unit = loaded.system.units.get(LINK_UNIT)
    applied = loaded.parameters.get(LINK_UNIT, {})
    if unit is None:
        return False
    for name, (_, value) in applied.items():
        if name.startswith(LINK_COMPLIANCE):
            info = unit.variables.get(name)
            if info is not None and info.start is not None and float(value) != float(info.start):
                return True
    return False


def cap_to_link(loaded) -> float | None:
    """Lower the system's step limit (its `max_step`, from the .ssd's MaxStep) to LINK_SAFETY times the
    link's computed limit where the link is changed and that is lower; the limit where it did, else None."""
    system = loaded.system
    if system.max_step is None or not link_changed(loaded):
        return None
    from analysis.coupling import LINK_SAFETY, LINK_SEARCH_FROM, link_limit
    applied = {comp: {name: value for name, (_, value) in params.items()}
               for comp, params in loaded.parameters.items()}
    try:
        limit = link_limit(applied)
    except (ValueError, RuntimeError, ArithmeticError):
        return None      # a value the physics refuses: the FMU says so itself when the run initialises
    if limit is None or LINK_SAFETY * limit >= system.max_step:
        return None
    system.max_step = LINK_SAFETY * max(limit, LINK_SEARCH_FROM)
    return limit
