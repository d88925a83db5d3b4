"""An SSP system's tree flattened: every component with the values the systems around it bind, and
every connection from one component's connector to another's through the subsystems' connectors."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Mapping

from .ssp_archive import SspError
from .ssp_values import BoundValue, binding_values


@dataclass(frozen=True)
class FlatConnection:
    """A connection from one component's connector to another's, with the linear
    transformations of the connections it was made of (through subsystems' connectors)."""
    start: tuple[str, str]
    end: tuple[str, str]
    factor: float = 1.0
    offset: float = 0.0
    convert_units: bool = True     # False where a connection on the way suppresses unit conversion
    # each connection on the way: (the connector it ends at, its factor, its offset); the last
    # ends at `end`. Through a subsystem connector that declares a unit, the conversion goes hop
    # by hop (each connection's transformation works in its end connector's unit)
    hops: tuple = ()

    @property
    def label(self) -> str:
        return f"{self.start[0]}.{self.start[1]} -> {self.end[0]}.{self.end[1]}"


def flatten_system(system, where: str, transformations: Mapping[tuple, tuple[float, float, bool]] | None = None,
                   units: Mapping[tuple, str] | None = None) -> "FlatSystem":
    """The components of an SSP system with its subsystems opened (SSP 1.0 lets a system hold
    systems), and its connections traced through the subsystems' connectors to component ends.

    A component keeps its own name, which must then be unique in the whole tree (it is the unit's
    name on the command line). A binding on a system names its parameters by the path of elements
    below it ("car.yaw_inertia", "TowCar.car.yaw_inertia"); its values apply after the components'
    own, an outer system's after an inner one's (the integrator's level has the last word). A value
    bound to a system's own connector (a parameter, or an input nothing drives) reaches the
    component connectors its connections lead to, after every binding (OMSimulator's reading: it
    takes the system parameter's value over the component's own binding). `transformations`
    (connection_transformations) are the connections' linear transformations, `units` the units the
    connectors declare (declared_units); `where` names the file for the messages."""
    comps, edges = [], []          # edges: (start node, end node, (factor, offset, unit conversion))
    bindings = []                  # (system path, binding) of the bindings on systems
    tree = {}                      # system path -> {element: ("system", its path) | ("component", name)}

    declared = {}                  # system path -> {the name of each of its own connectors: its kind}

    def node(path: tuple, element: str | None, connector: str, kinds: dict, label: str) -> tuple:
        if not element:                               # the system's own connector
            at = path
        elif kinds.get(element) == "system":
            at = path + (element,)
        elif kinds.get(element) == "component":
            return ("component", element, connector)
        else:
            raise SspError(f"{where}: system '{'/'.join(path)}': connection {label} names '{element}', "
                           f"which is no element of that system")
        if connector not in declared[at]:
            raise SspError(f"{where}: system '{'/'.join(path)}': connection {label}: the system "
                           f"'{'/'.join(at)}' has no connector '{connector}'")
        return ("system", at, connector)

    def flow(sys_el, element: str | None, connector: str) -> str | None:
        """'out' where data leaves this end into the connection, 'in' where it enters, by the
        connector's kind (SSP 1.0: start and end do not say which way the data flows); None where
        the kind does not say (a parameter, inout, or none given)."""
        if not element:                 # the system's own connector, seen from inside the system
            kind = next((c.kind for c in sys_el.connectors if c.name == connector), None)
            return {"input": "out", "parameter": "out", "output": "in"}.get(kind)
        owner = next((e for e in sys_el.elements if e.name == element), None)
        kind = next((c.kind for c in getattr(owner, "connectors", []) if c.name == connector), None)
        return {"output": "out", "input": "in"}.get(kind)

    def walk(sys_el, path: tuple) -> None:
        label = "/".join(path)
        declared[path] = {c.name: c.kind for c in sys_el.connectors}
        kinds = {}
        for e in sys_el.elements:
            kind = e.__class__.__name__
            if kind == "System":
                kinds[e.name] = "system"
                walk(e, path + (e.name,))
            elif kind == "Component":
                kinds[e.name] = "component"
                comps.append(e)
            else:
                raise SspError(f"{where}: system '{label}': element '{e.name}' is a {kind}, which this "
                               f"master cannot run")
        tree[path] = {e.name: (("system", path + (e.name,)) if kinds[e.name] == "system" else ("component", e.name))
                      for e in sys_el.elements}
        bindings.extend((path, b) for b in sys_el.parameterBindings)
        for c in sys_el.connections:
            ends = f"{c.startElement or ''}.{c.startConnector} -> {c.endElement or ''}.{c.endConnector}"
            hop = (transformations or {}).get(
                (path, c.startElement, c.startConnector, c.endElement, c.endConnector), (1.0, 0.0, True))
            a = node(path, c.startElement, c.startConnector, kinds, ends)
            b = node(path, c.endElement, c.endConnector, kinds, ends)
            at_start = flow(sys_el, c.startElement, c.startConnector)
            at_end = flow(sys_el, c.endElement, c.endConnector)
            # written from the input to the output (by either end's kind, the other not saying
            # otherwise): the data flows from end to start
            if (at_start == "in" or at_end == "out") and at_start != "out" and at_end != "in":
                a, b = b, a
            edges.append((a, b, hop))
    walk(system, (system.name,))
    # outer systems' bindings after inner ones: the integrator's level has the last word
    bindings.sort(key=lambda pb: -len(pb[0]))
    names = [c.name for c in comps]
    dotted = next((n for n in names if "." in n), None)
    if dotted:          # component.variable is how --set, --record and system bindings name things
        raise SspError(f"{where}: component name '{dotted}' holds a dot, which this master splits names at "
                       f"(component.variable): rename it in the .ssd")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise SspError(f"{where}: component name '{twice[0]}' is used in more than one system: "
                       f"the names must be unique across subsystems")
    onward: dict[tuple, list] = {}
    for a, b, hop in edges:
        onward.setdefault(a, []).append((b, hop))
    flat, traced = [], set()
    for a, _b, _hop in edges:
        if a[0] == "component" and a not in traced:      # each output once, all its branches
            traced.add(a)
            flat.extend(FlatConnection((a[1], a[2]), end, *path) for end, path in _component_ends(a, onward))
    pairs = [(fc.start, fc.end) for fc in flat]
    twice = next((p for p in pairs if pairs.count(p) > 1), None)
    if twice:
        raise SspError(f"{where}: {twice[0][0]}.{twice[0][1]} reaches {twice[1][0]}.{twice[1][1]} by more than "
                       f"one path through the subsystems")
    sets = {ps.name for b in [b for _, b in bindings] + [b for c in comps for b in c.parameterBindings]
            for ps in b.parameterValues}
    values, unreached = _system_values(bindings, tree, declared, onward, where, units or {})
    # the system's own outputs: each output connector of the top system, from the component output
    # whose connections lead to it (through subsystems' connectors, transformed on the way)
    root = (system.name,)
    outputs = []
    for name in (n for n, kind in declared[root].items() if kind == "output"):
        target = ("system", root, name)
        for a in sorted({a for a, _b, _hop in edges if a[0] == "component"}):
            outputs.extend(FlatConnection((a[1], a[2]), (system.name, name), *path)
                           for _end, path in _component_ends(a, onward, target))
    return FlatSystem(comps, flat, values, sets, tuple(unreached), tuple(outputs))


def _component_ends(start: tuple, onward: Mapping[tuple, list], target: tuple | None = None
                    ) -> list[tuple[tuple[str, str], tuple]]:
    """The component connectors the connections from `start` (a node) lead to, through subsystems'
    connectors, each with its path's (factor, offset, unit conversion, hops) as FlatConnection keeps them;
    with `target` (a system connector's node), the paths that end there instead."""
    ends = []

    def follow(at, factor, offset, convert, seen, hops):
        for nxt, (f, o, conv) in onward.get(at, []):
            if nxt in seen:
                continue
            # y = f (factor x + offset) + o: the transformations compose along the path
            comp_f, comp_o, comp_conv = f * factor, f * offset + o, convert and conv
            path = hops + ((nxt, f, o),)
            if target is not None and nxt == target:
                ends.append(((nxt[1], nxt[2]), (comp_f, comp_o, comp_conv, path)))
            elif nxt[0] == "component":
                if target is None:
                    ends.append(((nxt[1], nxt[2]), (comp_f, comp_o, comp_conv, path)))
            else:
                follow(nxt, comp_f, comp_o, comp_conv, seen | {nxt}, path)
    follow(start, 1.0, 0.0, True, {start}, ())
    return ends


@dataclass(frozen=True)
class FlatSystem:
    components: list
    connections: list
    # component -> [(name as given, parameter, type, value, source)] bound on the systems around
    # it, in the order they apply (after the component's own bindings)
    system_values: dict
    parameter_sets: set      # the names of the ParameterSets any binding in the tree holds
    unreached: tuple = ()    # what to say of values bound to system connectors that lead nowhere
    # the top system's output connectors: a FlatConnection from a component output to (system, connector)
    outputs: tuple = ()


def _system_values(bindings, tree, declared, onward, where: str, units: Mapping[tuple, str]
                   ) -> tuple[dict, list[str]]:
    """The values of bindings on systems, each resolved to its component: a name is the path of
    elements below the binding's system, dot-separated, ending in the component's parameter, or in
    a system's own connector, whose value then goes along its connections to the component
    connectors they reach (transformed on the way), after every binding, an outer system's
    connector's after an inner one's; a value given without a unit is in the unit its connector
    declares (`units`, declared_units' keys), converted to the component's where the path allows.
    Also a line for each such value that reaches no component."""
    out: dict[str, list] = {}
    unreached: list[str] = []
    on_connectors: list[tuple[tuple, BoundValue]] = []      # (the system connector's node, its value)
    for path, b in bindings:
        try:
            values = list(binding_values(b))
        except ValueError as exc:
            raise SspError(f"{where}: {b.source or 'its inline parameter values'}: {exc}") from None
        for bv in values:
            given, name = bv.given, bv.name
            head, _, rest = name.partition(".")
            at, kinds = path, tree[path]
            while rest and kinds.get(head, (None,))[0] == "system":
                at = kinds[head][1]
                kinds = tree[at]
                head, _, rest = rest.partition(".")
            if not rest and head in declared[at]:
                if declared[at][head] == "output":      # what its connection from inside sets
                    raise SspError(f"{where}: {b.source or 'its inline parameter values'}: parameter '{given}' "
                                   f"is the output connector '{head}' of the system '{'/'.join(at)}': a binding "
                                   "sets a parameter or an input's start value")
                on_connectors.append((("system", at, head), bv))
                continue
            if not rest or kinds.get(head, (None,))[0] != "component":
                raise SspError(f"{where}: {b.source or 'its inline parameter values'}: parameter '{given}' of the "
                               f"system '{'/'.join(path)}' "
                               f"names no component's parameter and no connector of a system")
            out.setdefault(kinds[head][1], []).append(dataclasses.replace(bv, name=rest))
    on_connectors.sort(key=lambda nb: -len(nb[0][1]))      # inner systems' connectors first
    for start, bv in on_connectors:
        reached = _component_ends(start, onward)
        if not reached:
            unreached.append(f"{where}: {bv.source or 'its inline parameter values'}: the value bound to the "
                             f"connector '{start[2]}' of the system '{'/'.join(start[1])}' reaches no component "
                             "(no connection leads on from it)")
        unit = bv.unit or (units.get(start) if bv.type == "Real" else None)
        for (component, connector), (factor, offset, convert, _hops) in reached:
            out.setdefault(component, []).append(dataclasses.replace(
                bv, name=connector, unit=unit, convert_units=bv.convert_units and convert,
                transformation=_composed(bv.transformation, factor, offset)))
    return out, unreached


def _composed(first: tuple[float, float] | None, factor: float, offset: float) -> tuple[float, float] | None:
    """A value's own transformation (an .ssm entry's) followed by a path's (factor, offset)."""
    if (factor, offset) == (1.0, 0.0):
        return first
    f0, o0 = first or (1.0, 0.0)
    return factor * f0, factor * o0 + offset
