"""Stability of the co-simulation's coupling: the linearised macro-step map of the four units.

    python -m analysis.coupling [--speed 25] [--steps 0.005,0.01,...] [--set c.p=v ...]

The monolithic linearisation (`analysis.linear`) says how the combination behaves;
this says how the co-simulation of it behaves at a macro step H. Each unit's core
is linearised on its own about the straight-running trim (car, caravan, driver:
x' = A x + B u; the link and the driver's outputs are feedthrough), and the
inputs of every unit are what the master gives them: the feedthrough evaluated
at the communication point t_n and, over the step, held (zero-order hold) or
extrapolated linearly from the last two points (the vehicles' `input_extrapolation`,
their default; the driver holds its inputs). Each unit then integrates its step exactly (matrix exponential),
so what is left is the coupling's own error: the map

    z_{n+1} = (Phi + Gamma0 G + e Gamma1 G) z_n - e Gamma1 G z_{n-1}

(z all states, G the inputs' dependence on them, e = 1 with extrapolation) is
stable where its eigenvalues mu lie inside the unit circle. `log|mu| / H` is the
growth rate a run would show; the monolithic model's least stable rate is the
reference it must approach as H -> 0. The units' own integrators are left out
(their sub-steps follow the stiff modes, and a co-simulation with sub-steps of a
quarter still diverges where a full one does), so this is the coupling limit.
"""
from __future__ import annotations

import argparse
import functools
import math
import sys
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from scipy.linalg import expm

from fmus.fmu_settings import FMU_SETTINGS
from analysis import linear as ln
from vehicle_physics import car as cr
from vehicle_physics import caravan as cv
from vehicle_physics import driver as dv
from vehicle_physics.equilibrium import EquilibriumError

DEFAULT_STEPS = (0.005, 0.01, 0.015, 0.02, 0.025, 0.03, 0.04)
UNSTABLE_RATE = 0.05     # 1/s: a growth rate this far above the monolithic model's is the coupling's
MIN_STEP, MAX_STEP = 1e-5, 1.0     # s: the macro steps the command takes


@dataclass
class UnitModel:
    """One core linearised: x' = a x + b u, its states at `states` of the assembled vector, and
    g: its inputs' dependence on all assembled states (through the feedthrough units)."""
    name: str
    states: slice
    a: np.ndarray
    b: np.ndarray
    g: np.ndarray


@dataclass
class CouplingModel:
    speed: float
    units: list[UnitModel]
    monolithic: np.ndarray        # the assembled Jacobian (analysis.linear), the reference
    # its largest real part, at least 0 (the neutral modes): the growth a co-simulation may show
    # without the coupling being to blame (a combination past its critical speed snakes in both)
    monolithic_rate: float = 0.0


def coupling_model(speed: float, overrides: Mapping[str, Any] | None = None) -> CouplingModel:
    """Each unit's core linearised apart about the combination's straight-running trim."""
    lin = ln.linearise(ln.combination(speed, overrides))
    asm, z0 = lin.assembly, lin.x0
    m = asm.m
    nc, nv = asm.nc, asm.nv
    car_s, van_s, drv_s = slice(0, nc), slice(nc, nc + nv), slice(nc + nv, len(z0))

    names = ("car", "caravan", "driver")
    u0 = asm.unit_inputs(0.0, z0)
    sizes = [len(u0[n]) for n in names]
    # each core's inputs as they depend on every state, through the link and the driver
    g_all = ln.central_jacobian(lambda z: np.concatenate([asm.unit_inputs(0.0, z)[n] for n in names]), z0)
    g = dict(zip(names, np.split(g_all, np.cumsum(sizes)[:-1])))

    def car_rhs(xu):
        return cr.car_derivatives(xu[:nc], cr.CarInputs(*xu[nc:]), m.car)

    def van_rhs(xu):
        return cv.caravan_derivatives(xu[:nv], cv.CaravanInputs(*xu[nv:]), m.caravan)
    centre = asm.centre

    def drv_rhs(xu):
        state = dv.DriverState(float(xu[0]), float(xu[1]), *centre)
        return np.array(dv.driver_derivatives(0.0, dv.DriverInputs(*xu[2:]), state, asm.driver_p))
    units = []
    for name, sl, rhs in (("car", car_s, car_rhs), ("caravan", van_s, van_rhs), ("driver", drv_s, drv_rhs)):
        n = sl.stop - sl.start
        jac = ln.central_jacobian(rhs, np.concatenate([z0[sl], u0[name]]))
        units.append(UnitModel(name, sl, jac[:, :n], jac[:, n:], g[name]))
    return CouplingModel(speed, units, lin.a, max(0.0, float(np.max(np.linalg.eigvals(lin.a).real))))


def assembled(cm: CouplingModel) -> np.ndarray:
    """The monolithic Jacobian as the units' parts give it: blockdiag(A) + blockdiag(B) G."""
    n = cm.monolithic.shape[0]
    out = np.zeros((n, n))
    for u in cm.units:
        out[u.states, u.states] += u.a
        out[u.states, :] += u.b @ u.g
    return out


# the units with an `input_extrapolation` parameter (their FMUs' own settings say which)
EXTRAPOLATING_UNITS = tuple(unit for unit, own in FMU_SETTINGS.items()
                            if any(name == "input_extrapolation" for name, *_ in own))
INPUT_NAMES = {"car": cr.CarInputs._fields, "caravan": cv.CaravanInputs._fields, "driver": dv.DriverInputs._fields}


def step_map(cm: CouplingModel, h: float, extrapolate: bool = True,
             exact: frozenset[tuple[str, str]] = frozenset(),
             own: frozenset[tuple[str, str]] = frozenset(), passes: int = 1) -> np.ndarray:
    """The macro-step map on [z_n, z_{n-1}] of a Jacobi co-simulation at step h.

    `passes` > 1: the step is taken again from its start (a rollback) that many times in all, each
    input now interpolated linearly from its value at t_n to the one the last pass gave at t_n+1
    (a waveform iteration; its inputs need FMI's input derivatives, which pythonfmu has not).

    `exact`: (unit, input) channels taken as in the monolithic model, along the step (as an
    implicit or iterated coupling of that channel would), to see which channel limits the step.
    `own`: channels whose dependence on the receiving unit's own states is taken along the step
    (a unit that evaluates the link law itself), the rest from the communication points."""
    unknown = sorted(f"{u}.{c}" for u, c in exact | own if c not in INPUT_NAMES.get(u, ()))
    if unknown:
        raise ValueError(f"no such input channel: {', '.join(unknown)}")
    n = cm.monolithic.shape[0]
    a = np.zeros((n, n))
    cols, rows, units_of = [], [], []       # the explicit channels: B column (all states), G row, unit
    for u in cm.units:
        a[u.states, u.states] += u.a
        for k, name in enumerate(INPUT_NAMES[u.name]):
            col = np.zeros(n)
            col[u.states] = u.b[:, k]
            g_row = u.g[k]
            if (u.name, name) in exact:
                a += np.outer(col, g_row)
                continue
            if (u.name, name) in own:
                g_own = np.zeros(n)
                g_own[u.states] = g_row[u.states]
                a += np.outer(col, g_own)
                g_row = g_row - g_own
            if np.any(col) and np.any(g_row):
                cols.append(col)
                rows.append(g_row)
                units_of.append(u.name)
    m_in = len(cols)
    b, g = np.array(cols).T.reshape(n, m_in), np.array(rows).reshape(m_in, n)
    # which channels a unit extrapolates (or, in a repeated pass, interpolates): the vehicles (their
    # `input_extrapolation`); the driver holds its inputs
    vehicle = np.array([1.0 if unit in EXTRAPOLATING_UNITS else 0.0 for unit in units_of])
    e = vehicle if extrapolate else np.zeros_like(vehicle)
    # x' = A x + B a, a' = c / h, c' = 0: a(s) = u_n + c s / h with c = e (u_n - u_{n-1}); the units'
    # own states and inputs are block-diagonal in A and B, so one exponential steps them all apart
    aug = np.zeros((n + 2 * m_in, n + 2 * m_in))
    aug[:n, :n] = a
    aug[:n, n:n + m_in] = b
    aug[n:n + m_in, n + m_in:] = np.eye(m_in) / h
    big = expm(aug * h)
    phi, gam0, gam1 = big[:n, :n], big[:n, n:n + m_in], big[:n, n + m_in:]
    # the end state as a map of [z_n, z_{n-1}]; then each further pass from the same start
    at_n = np.hstack([np.eye(n), np.zeros((n, n))])
    end = phi @ at_n + (gam0 + gam1 * e) @ g @ at_n - (gam1 * e) @ g @ np.hstack([np.zeros((n, n)), np.eye(n)])
    for _ in range(passes - 1):
        end = phi @ at_n + gam0 @ g @ at_n + (gam1 * vehicle) @ g @ (end - at_n)
    return np.vstack([end, at_n])


@dataclass(frozen=True)
class CouplingStability:
    step: float
    extrapolate: bool
    growth_rate: float            # 1/s, log|mu|/h of the map's largest eigenvalue (0: the neutral modes)
    frequency_hz: float           # of that eigenvalue, as a run samples it (at most 1/(2h))
    reference_rate: float         # the monolithic model's (CouplingModel.monolithic_rate)

    @property
    def stable(self) -> bool:
        return self.growth_rate <= self.reference_rate + UNSTABLE_RATE


def coupling_stability(cm: CouplingModel, h: float, extrapolate: bool = True,
                       exact: frozenset[tuple[str, str]] = frozenset(),
                       own: frozenset[tuple[str, str]] = frozenset(), passes: int = 1) -> CouplingStability:
    mu = np.linalg.eigvals(step_map(cm, h, extrapolate, exact, own, passes))
    top = mu[int(np.argmax(np.abs(mu)))]
    return CouplingStability(h, extrapolate, math.log(abs(top)) / h, abs(np.angle(top)) / (2 * math.pi * h),
                             cm.monolithic_rate)


def step_limit(cm: CouplingModel, extrapolate: bool = True, lo: float = 0.002, hi: float = 0.1,
               tol: float = 2e-4, exact: frozenset[tuple[str, str]] = frozenset(),
               own: frozenset[tuple[str, str]] = frozenset(), passes: int = 1) -> float | None:
    """The longest macro step at which the map is stable (bisection), None if it is stable at hi, 0.0 if
    not even at lo.
    (The growth rate need not rise monotonically with the step: this is the first crossing that
    bisection between lo and hi finds, checked against the time domain in the tests.)"""
    def stable(h):
        return coupling_stability(cm, h, extrapolate, exact=exact, own=own, passes=passes).stable
    if stable(hi):
        return None
    if not stable(lo):
        return 0.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo


LINK_SAFETY = 0.9        # a run's steps are capped at this share of the computed limit


LINK_SEARCH_FROM = 1e-4  # s: the shortest step link_limit looks at (a link stiffer than any ball)


@functools.lru_cache(maxsize=32)
def _limit_of(overrides: tuple) -> float | None:
    return step_limit(coupling_model(25.0, dict(overrides)), lo=LINK_SEARCH_FROM, tol=min(2e-4, LINK_SEARCH_FROM))


def link_limit(applied: Mapping[str, Mapping[str, Any]]) -> float | None:
    """The coupling's step limit (vehicles' inputs extrapolated) of the car-caravan system as an .ssp
    applies it ({component: {parameter: value}}); None where the system is another. Of what a user
    changes, the link's stiffness moves it by far the most (1e5 N/m: 22.9 ms; 2e5: 13.9 ms; 1e6:
    4.5 ms; a caravan of half the mass: 22.3 ms), so analysis.link_guard asks only for a changed
    link. The friction stabiliser is left out (a friction moment has no linearisation). 0.0 where
    even LINK_SEARCH_FROM is too long; a ParameterError for a value the physics refuses."""
    over = ln.physics_parameters(applied)
    if over is None:
        return None
    over["towball.stabiliser_moment"] = 0.0
    return _limit_of(tuple(sorted(over.items())))


def link_channels(directions: str = "xyz", sides: Sequence[str] = ("car", "caravan")) -> frozenset[tuple[str, str]]:
    """The link's force inputs of the vehicles: directions from x, y, z and m (its yaw moment)."""
    names = {"x": "hitch_fx", "y": "hitch_fy", "z": "hitch_fz", "m": "hitch_mz"}
    return frozenset((side, names[d]) for side in sides for d in directions)


# What is taken exactly (as an implicit coupling would; `own`: from the receiver's own motion only,
# as a unit that evaluated the link law itself would) for the attribution table, and its label.
ATTRIBUTION = (
    ("nothing (the co-simulation as it runs)", frozenset(), frozenset()),
    ("the link's vertical force", link_channels("z"), frozenset()),
    ("the link's lateral force", link_channels("y"), frozenset()),
    ("the link's lateral and vertical forces", link_channels("yz"), frozenset()),
    ("the link's forces in all three directions", link_channels("xyz"), frozenset()),
    ("every input of the caravan from the link", link_channels("xyzm", ("caravan",)), frozenset()),
    ("every input of the car from the link", link_channels("xyzm", ("car",)), frozenset()),
    ("each vehicle's link forces from its own motion, the other's from the last points", frozenset(),
     link_channels("xyzm")),
)


def _limit_text(lim: float | None) -> str:
    return ("none up to 100 ms" if lim is None else "unstable at every step from 2 ms" if lim == 0.0
            else f"{1e3 * lim:.1f} ms")


def table(speed: float, steps: Sequence[float], overrides: Mapping[str, Any] | None = None) -> str:
    cm = coupling_model(speed, overrides)
    lines = [f"monolithic model's largest growth rate at {speed:g} m/s: {cm.monolithic_rate:+.3f} 1/s "
             f"(a step is unstable where the co-simulation grows faster by over {UNSTABLE_RATE:g} 1/s)", "",
             f"| macro step at {speed:g} m/s | inputs held: growth rate [1/s] | inputs extrapolated (the FMUs' "
             "default): growth rate [1/s] | frequency of the extrapolated one |", "|---|---|---|---|"]
    for h in steps:
        held, extra = coupling_stability(cm, h, False), coupling_stability(cm, h, True)
        lines.append(f"| {1e3 * h:g} ms | {held.growth_rate:+.2f}{' stable' if held.stable else ' unstable'} "
                     f"| {extra.growth_rate:+.2f}{' stable' if extra.stable else ' unstable'} "
                     f"| {'-' if extra.stable else f'{extra.frequency_hz:.1f} Hz'} |")
    lines += ["", "| taken exactly along the step, the rest explicit | step limit, inputs held "
              "| step limit, inputs extrapolated |", "|---|---|---|"]
    for label, exact, own in ATTRIBUTION:
        lines.append(f"| {label} | {_limit_text(step_limit(cm, False, exact=exact, own=own))} "
                     f"| {_limit_text(step_limit(cm, True, exact=exact, own=own))} |")
    for passes in (2, 3):
        lines.append(f"| nothing, but each step taken {passes} times from its start, the vehicles' inputs "
                     f"interpolated to the previous pass's end values | {_limit_text(step_limit(cm, False, passes=passes))} "
                     f"| {_limit_text(step_limit(cm, True, passes=passes))} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from analysis.cli_args import parse_sets
    ap = argparse.ArgumentParser(prog="python -m analysis.coupling", description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=25.0, help="straight-running speed of the trim [m/s] "
                    "(default 25)")
    ap.add_argument("--steps", default=",".join(f"{h:g}" for h in DEFAULT_STEPS),
                    help="macro steps [s], comma-separated (default %(default)s)")
    ap.add_argument("--set", action="append", default=[], metavar="COMPONENT.PARAMETER=VALUE",
                    help="a parameter of the combination (e.g. towball.stiffness_y=2e5); repeatable")
    args = ap.parse_args(argv)
    try:
        try:
            steps = [float(x) for x in args.steps.split(",")]
        except ValueError:
            raise ValueError(f"--steps: expected macro steps in s, comma-separated, got {args.steps!r}") from None
        if not all(math.isfinite(h) and MIN_STEP <= h <= MAX_STEP for h in steps):
            raise ValueError(f"--steps must be between {MIN_STEP:g} and {MAX_STEP:g} s, got {args.steps}")
        print(table(args.speed, steps, parse_sets(args.set)))
    except (ValueError, EquilibriumError) as exc:
        print(f"python -m analysis.coupling: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
