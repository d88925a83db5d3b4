"""Eigenvalues of the car-caravan combination linearised about steady straight running.

The monolithic assembly of the physics cores (`master.monolithic.Assembly`)
is differentiated by central differences about its initial trim at a given
speed: dx/dt = A dx + B d_sw, with d_sw the steering-wheel angle. The modes
of A say what a time-domain run mixes: the *snaking* mode (the oscillatory
mode whose shape carries most articulation angle) and the caravan *roll*
mode (most caravan roll), each with frequency and damping ratio
zeta = -Re(lambda)/|lambda|. For a single decaying mode the thesis'
amplitude-ratio damping D (analysis.damping.thesis_damping) equals zeta.

The friction stabiliser linearises to a stiff viscous damper (its tanh
regularisation), which says nothing about a Coulomb moment: eigenvalues of a
system with a stabiliser are refused; its describing function (analysis.stabiliser)
stands in, through linearise_with_articulation_damper.
"""
from __future__ import annotations

import contextlib
import dataclasses
import difflib
import functools
import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

from master.monolithic import Assembly, MonolithicSystem
from master.scenarios import IMPULSE_AMPLITUDE_DEG, IMPULSE_WIDTH
from vehicle_physics import car as cr
from vehicle_physics import caravan as cv
from vehicle_physics import driver as dv
from vehicle_physics import towball as tb
from vehicle_physics.differences import jacobian
from vehicle_physics.equilibrium import EquilibriumError
from vehicle_physics.parameters import ParameterError, record_from_mapping
from vehicle_physics.records import RECORDS, VEHICLE_RECORDS

# Oscillatory modes slower than this are rigid-body drift, faster ones suspension/wheel modes.
SNAKING_BAND_HZ = (0.1, 4.0)
# |lambda| below this [1/s] is a neutral rigid-body motion (heading, lateral position, path).
NEUTRAL = 1e-3
def no_crossing_text(up_to: float) -> str:
    """How a stable answer is said: stable only as far as the search went, not beyond."""
    return f"no lateral mode crosses zero up to {up_to:.0f} m/s, the top of the range searched"


# What every answer of the eigenvalues inherits, said where one is read (stability, levers, map).
KNOWN_DISAGREEMENT = ("read with the model's known disagreement: with Appendix F's caravan it finds no instability "
                      "where the thesis' combination snakes, at about 36-40 m/s, its damping is lower at "
                      "15-20 m/s, and where both find a crossing ours lies 7-19 m/s higher, so its critical "
                      "speeds are optimistic; docs/validation.md, finding 1")
# A parameter set that is not a caravan of Appendix F's kind is read as what it stands for instead.
_READ_AS = {"thesis-program": "read as what the parameter set stands for: what the thesis' tables imply its "
                              "program computed (its printed equations with a low sprung CoG), not a real caravan; "
                              "docs/validation.md, \"What the thesis' program computed\""}


def known_disagreement(parameter_set: str = "baseline") -> str:
    """The note every answer of the eigenvalues on `parameter_set` is read with."""
    return _READ_AS.get(parameter_set, KNOWN_DISAGREEMENT)


@functools.lru_cache(maxsize=None)
def fmu_only_parameters(component: str) -> frozenset[str]:
    """The parameters a unit's FMU has beyond its physics record (read only to say so in an error)."""
    from analysis.cli_args import fmu_only_units
    return frozenset(fmu_only_units(component))


def parameter_name_problem(key: str) -> str | None:
    """What is wrong with `component.parameter` as a name the linearised analysis takes, or None."""
    comp, _, name = key.partition(".")
    if comp not in RECORDS or not name:
        near = difflib.get_close_matches(comp, list(RECORDS), 1)
        return (f"not component.parameter with component one of {', '.join(RECORDS)}"
                + (f" (did you mean '{near[0]}'?)" if near and name else ""))
    known = [f.name for f in dataclasses.fields(RECORDS[comp])]
    if name in known:
        return None
    if name in fmu_only_parameters(comp):
        return (f"a setting of the {comp} FMU (its start, limits or numerics), which the linearised "
                f"analysis does not take")
    from master.suggest import did_you_mean
    return f"component '{comp}' has no parameter '{name}'" + did_you_mean(name, known)


def combination(speed: float, overrides: Mapping[str, Any] | None = None,
                with_caravan: bool = True) -> MonolithicSystem:
    """The baseline combination (Appendix F) with `component.parameter` overrides, at `speed`."""
    if not (math.isfinite(speed) and speed > 0.0):
        raise ParameterError(f"speed must be > 0 m/s, got {speed!r}")
    groups: dict[str, dict[str, Any]] = {comp: {} for comp in RECORDS}
    from master.system_description import driver_knowledge
    overrides = {**driver_knowledge(overrides or {}), **(overrides or {})}    # as the co-simulation's load does
    for key, value in overrides.items():
        problem = parameter_name_problem(key)
        if problem:                   # said as the run command says it, with a suggestion
            raise ParameterError(f"--set {key}: {problem}")
        comp, _, name = key.partition(".")
        groups[comp][name] = value
    records = RECORDS
    # the records' defaults are the data files' values: the baseline with these changes
    built = {}
    for comp, cls in records.items():
        with _naming(comp):         # a record checks its fields as it is built
            built[comp] = record_from_mapping(cls, groups[comp], comp)
    with _naming("towball"):
        tb.validate_towball(built["towball"])     # (the vehicles' models check their own records)
    drv = built["driver"].replace(steering_mode="none", set_speed=speed, final_set_speed=speed)
    with _naming("car"):
        car = cr.CarModel(built["car"])
    m = MonolithicSystem(car=car, driver=drv, car_extra={"initial_speed": speed})
    if with_caravan:
        with _naming("caravan"):
            m.caravan = cv.CaravanModel(built["caravan"])
        m.caravan_extra = {"initial_speed": speed}
        m.link = built["towball"]
    return m


@contextlib.contextmanager
def _naming(component: str):
    """A record's refusal names its component first, as the FMUs' messages do ("car: parameter
    'max_substep' must be > 0 s"): the physics' own message names the parameter only, and more than
    one component may have a parameter of that name."""
    try:
        yield
    except ParameterError as exc:
        message = str(exc)
        if message.startswith(f"{component}: "):
            raise
        raise ParameterError(f"{component}: {message}") from None


def physics_parameters(applied: Mapping[str, Mapping[str, Any]]) -> dict | None:
    """The component.parameter values of the physics cores among an .ssp's applied parameters
    ({component: {parameter: value}}), or None where its system is not the car-caravan one."""
    records = VEHICLE_RECORDS
    if not set(records) <= set(applied):
        return None
    return {f"{comp}.{f.name}": applied[comp][f.name] for comp, cls in records.items()
            for f in dataclasses.fields(cls) if f.name in applied[comp]}


@dataclass
class LinearModel:
    speed: float
    a: np.ndarray              # state matrix
    b: np.ndarray              # input column: steering-wheel angle [rad]
    x0: np.ndarray
    assembly: Assembly

    @property
    def n_car(self) -> int:
        return self.assembly.nc

    def index(self, unit: str, state: int) -> int:
        return state if unit == "car" else self.assembly.nc + state


@dataclass(frozen=True)
class Mode:
    eigenvalue: complex
    frequency_hz: float        # damped frequency
    damping_ratio: float
    articulation: float        # share of the mode's shape in articulation angle (0..1)
    caravan_roll: float        # share in caravan roll
    car_roll: float
    caravan_yaw: float         # caravan yaw / (caravan + car yaw) amplitude
    car_yaw: float
    vertical: float = 0.0      # share in pitch and bounce of both bodies
    lateral: bool = True       # antisymmetric under the left-right mirror (a lateral mode)

    @property
    def kind(self) -> str:
        return "oscillatory" if self.frequency_hz > 0.0 else "divergent"

    def as_dict(self) -> dict[str, float]:
        return {"frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "real_part": self.eigenvalue.real, "articulation_share": self.articulation,
                "caravan_roll_share": self.caravan_roll, "car_roll_share": self.car_roll,
                "caravan_yaw_share": self.caravan_yaw, "car_yaw_share": self.car_yaw, "vertical_share": self.vertical}


def central_jacobian(f: Callable[[np.ndarray], Any], x0: np.ndarray, rel_step: float = 1e-6) -> np.ndarray:
    """Central differences of f about x0 (vehicle_physics.differences.jacobian), the linearised
    analyses' default step."""
    return jacobian(f, x0, rel_step, central=True)


def linearise(m: MonolithicSystem, rel_step: float = 1e-6) -> LinearModel:
    """Central-difference Jacobian of the assembled right-hand side about its initial trim."""
    if m.link is not None and m.link.stabiliser_moment > 0.0:
        raise ParameterError("parameter 'stabiliser_moment' must be 0 for an eigenvalue analysis: "
                             "a friction moment has no linearisation (its effect: caravan-cosim study stabiliser, "
                             "or stability, which runs the impulse in the time domain)")
    return _linearise(m, rel_step)


# The smoothing rate [rad/s] over which linearise_with_articulation_damper's stand-in builds up its
# moment: the Jacobian's perturbations move the articulation rate by micro-radians per second, so
# tanh is linear there to about 1e-12.
_DAMPER_RATE = 1.0


def linearise_with_articulation_damper(m: MonolithicSystem, damping: float, rel_step: float = 1e-6) -> LinearModel:
    """As linearise, with a viscous damper of `damping` [N m s/rad] on the articulation rate in place
    of the link's friction stabiliser (the describing function's stand-in, analysis.stabiliser). It is
    the link's own regularised moment in its linear range: M = damping * _DAMPER_RATE over that rate."""
    if not (math.isfinite(damping) and damping >= 0.0):
        raise ParameterError(f"articulation damping must be >= 0 N m s/rad, got {damping!r}")
    if m.link is None:
        raise ParameterError("an articulation damper needs the caravan and its link")
    m = dataclasses.replace(m, link=dataclasses.replace(m.link, stabiliser_moment=damping * _DAMPER_RATE,
                                                        stabiliser_smoothing_rate=_DAMPER_RATE))
    return _linearise(m, rel_step)


def _linearise(m: MonolithicSystem, rel_step: float) -> LinearModel:
    asm = Assembly(m)
    x0 = asm.x0.copy()
    f = asm.rhs
    a = central_jacobian(lambda x: f(0.0, x), x0, rel_step)
    hs = 1e-5
    b = (f(0.0, x0, hs) - f(0.0, x0, -hs)) / (2.0 * hs)
    return LinearModel(float(x0[cr.U]), a, b, x0, asm)


def _mirror(asm: Assembly) -> tuple[np.ndarray, np.ndarray]:
    """The left-right mirror of the state vector as (permutation, signs): (S x)[i] = sign[i] x[perm[i]].

    Straight running is mirror-symmetric, so every mode is either symmetric (ride, pitch,
    speed) or antisymmetric (the lateral modes: snaking, roll, jack-knife)."""
    n = len(asm.x0)
    perm, sign = np.arange(n), np.ones(n)

    def body(off, pairs, wheel_groups):
        for i in (cr.Y, cr.YAW, cr.V, cr.YAW_RATE, cr.ROLL, cr.ROLL_RATE):
            sign[off + i] = -1.0
        for first, neg in wheel_groups:
            for a, b in pairs:
                perm[off + first + a], perm[off + first + b] = off + first + b, off + first + a
                if neg:
                    sign[off + first + a] = sign[off + first + b] = -1.0

    car_groups = [(cr.ZW1, False), (cr.ZWD1, False), (cr.OMEGA1, False), (cr.FX1, False),
                  (cr.FY1, True), (cr.MZ1, True)]
    body(0, [(0, 1), (2, 3)], car_groups)
    if asm.nv:
        cv_groups = [(cv.ZW1, False), (cv.ZWD1, False), (cv.OMEGA1, False), (cv.FX1, False),
                     (cv.FY1, True), (cv.MZ1, True)]
        body(asm.nc, [(0, 1)], cv_groups)
    sign[asm.nc + asm.nv + 1] = -1.0   # the steer-pad driver's radial-error integral
    return perm, sign


def _shape_weights(asm: Assembly) -> tuple[float, float, float]:
    """Inertia weights that make the shape's angles comparable in energy (sqrt of kg m2):
    articulation as the caravan yawing about the ball, each body's roll about its roll axis."""
    car = asm.m.car
    w_car_roll = math.sqrt(car.d.roll_inertia_axis)
    if not asm.nv:
        return math.sqrt(car.p.yaw_inertia), 0.0, w_car_roll
    van = asm.m.caravan
    w_art = math.sqrt(van.p.yaw_inertia + van.s.total_mass * van.p.hitch_to_cog ** 2)
    w_roll = math.sqrt(van.p.roll_inertia + van.p.sprung_mass * van.s.h1 ** 2)
    return w_art, w_roll, w_car_roll


def modes(lin: LinearModel) -> list[Mode]:
    """Every mode of A (one per complex pair), with its shape shares; neutral ones dropped.

    The shares split the mode shape's body angles, weighted by inertia (`_shape_weights`),
    into articulation, caravan roll, car roll and vertical (pitch and bounce of both
    bodies, unweighted); `lateral` marks the modes that are antisymmetric under the
    left-right mirror (`_mirror`): ride modes are not, and never take part in snaking."""
    lam, vec = np.linalg.eig(lin.a)
    perm, sign = _mirror(lin.assembly)
    w_art, w_roll, w_car_roll = _shape_weights(lin.assembly)
    out = []
    nc = lin.n_car
    has_caravan = lin.assembly.nv > 0
    van = lin.assembly.m.caravan
    for k, l in enumerate(lam):
        if l.imag < -1e-9 or abs(l) < NEUTRAL:
            continue
        e = vec[:, k]
        mirrored = sign * e[perm]
        lateral_mode = np.linalg.norm(mirrored + e) < np.linalg.norm(mirrored - e)
        psi_c, phi_c = e[cr.YAW], e[cr.ROLL]
        vert = abs(e[cr.PITCH]) + abs(e[cr.Z])
        psi_v = phi_v = 0.0
        if has_caravan:   # the caravan's yaw is its drawbar's, as the link sees it
            psi_v, phi_v = cv.drawbar_yaw(e[nc:], van)[0], e[nc + cv.ROLL]
            vert += abs(e[nc + cv.PITCH]) + abs(e[nc + cv.Z])
        art, roll_v, roll_c = w_art * abs(psi_c - psi_v), w_roll * abs(phi_v), w_car_roll * abs(phi_c)
        tot = float(art + roll_v + roll_c + vert) or 1.0
        yaws = abs(psi_v) + abs(psi_c) or 1.0
        wn = abs(l)
        out.append(Mode(complex(l), float(abs(l.imag)) / (2 * math.pi), float(-l.real / wn),
                        float(art / tot), float(roll_v / tot), float(roll_c / tot),
                        float(abs(psi_v) / yaws), float(abs(psi_c) / yaws), vertical=float(vert / tot),
                        lateral=bool(lateral_mode)))
    return sorted(out, key=lambda md: md.eigenvalue.real, reverse=True)


def _in_band(md: Mode) -> bool:
    return md.lateral and SNAKING_BAND_HZ[0] <= md.frequency_hz <= SNAKING_BAND_HZ[1]


def roll_mode(ms: list[Mode]) -> Mode:
    """The lateral mode in the snaking band whose shape carries the most caravan roll."""
    cand = [md for md in ms if _in_band(md)]
    if not cand:
        raise ValueError("no oscillatory lateral mode in the snaking band")
    return max(cand, key=lambda md: md.caravan_roll)


def snaking_mode(ms: list[Mode]) -> Mode:
    """The lateral mode in the snaking band with the most articulation, other than the roll mode.

    Where roll and snaking mix (the baseline caravan), both modes carry both motions and
    the shares say by how much; the critical speed comes from the least stable mode."""
    cand = [md for md in ms if _in_band(md)]
    if not cand:
        raise ValueError("no oscillatory lateral mode in the snaking band")
    if len(cand) > 1 and any(md.caravan_roll > 0.0 for md in cand):
        roll = roll_mode(ms)
        cand = [md for md in cand if md is not roll]
    return max(cand, key=lambda md: md.articulation)


TRACK_REFERENCE_SPEED = 15.0   # m/s: where the roll and snaking modes are named by their shapes
TRACK_STEP = 1.0               # m/s: the widest speed step over which a mode is followed
TRACK_LOST = 0.5               # a best match further than this (_mode_distance) continues no branch


def _mode_distance(a: Mode, b: Mode) -> float:
    """How unlike two modes of neighbouring speeds are: eigenvalue (relative) and shape shares."""
    return (abs(b.eigenvalue - a.eigenvalue) / max(abs(a.eigenvalue), 1e-9)
            + abs(b.articulation - a.articulation) + abs(b.caravan_roll - a.caravan_roll))


def _named_by_shape(ms: list[Mode], speed: float) -> dict[str, Any] | None:
    """The roll and snaking modes by their shapes at one speed (None: fewer than two in the band)."""
    band = [md for md in ms if _in_band(md)]
    if len(band) < 2:
        return None
    return {"roll": roll_mode(band), "snaking": snaking_mode(band), "named_at": speed}


def _followed(named: dict[str, Any], ms: list[Mode]) -> dict[str, Any] | None:
    """`named`'s two modes at a neighbouring speed: the most like each among every oscillatory lateral
    mode (in the band or not); None where either is lost (no close match, or it left the band)."""
    cand = [md for md in ms if md.lateral and md.frequency_hz > 0.0]
    out = {"named_at": named["named_at"]}
    for name in ("roll", "snaking"):
        left = [md for md in cand if all(md is not out.get(k) for k in ("roll", "snaking"))]
        if not left:
            return None
        best = min(left, key=lambda md: _mode_distance(named[name], md))
        if _mode_distance(named[name], best) > TRACK_LOST or not _in_band(best):
            return None
        out[name] = best
    return out


def tracked_modes(build: Callable[[float], MonolithicSystem], speeds: Sequence[float],
                  step: float = TRACK_STEP, reference: float = TRACK_REFERENCE_SPEED,
                  cache: dict[float, list[Mode]] | None = None) -> list[dict[str, Any] | None]:
    """{"roll": Mode, "snaking": Mode, "named_at": speed} at each of `speeds` (None where there are not two).

    The two are named by their shapes (roll_mode, snaking_mode) at the reference speed, whatever
    speeds are asked, and each is followed from there, up and down, over speed steps of at most
    `step` to the mode of the next speed most like it. So a name stays with one branch of the root
    locus however its shares change along it (the baseline's modes trade roll and articulation
    between 15 and 30 m/s; named by shares at each speed alone the names jumped between branches).
    Where a branch is lost (no close match, or it leaves the snaking band) the two are named by
    their shapes afresh, and `named_at` says where. `cache` ({speed: modes}), if given, is read and
    filled, so that a caller keeps the linearisations."""
    wanted = sorted({float(v) for v in speeds})
    if not wanted:
        return []
    cache = {} if cache is None else cache

    def modes_at(v: float) -> list[Mode]:
        if v not in cache:
            cache[v] = modes(linearise(build(v)))
        return cache[v]

    start = _named_by_shape(modes_at(reference), reference)
    found: dict[float, dict[str, Any] | None] = {reference: start}
    for targets in ([v for v in wanted if v > reference], [v for v in reversed(wanted) if v < reference]):
        named, at = start, reference
        for target in targets:
            n = max(1, math.ceil(abs(target - at) / step - 1e-9))
            for k in range(1, n + 1):
                v = target if k == n else at + (target - at) * k / n
                ms = modes_at(v)
                named = (_followed(named, ms) if named is not None else None) or _named_by_shape(ms, v)
            found[target], at = named, target
    return [found[float(v)] for v in speeds]


def least_stable_mode(ms: list[Mode]) -> Mode:
    """The least stable lateral mode (snaking band or non-oscillatory): the one that decays slowest, by
    the real part of its eigenvalue, not the one with the lowest damping ratio; what sets the critical
    speed."""
    cand = [md for md in ms if _in_band(md) or (md.lateral and md.frequency_hz == 0.0)]
    return max(cand, key=lambda md: md.eigenvalue.real)


def critical_speed(build: Callable[[float], MonolithicSystem], v_min: float = 5.0, v_max: float = 60.0,
                   n_scan: int = 12, least: Callable[[float], Mode] | None = None) -> dict[str, Any]:
    """Lowest speed in [v_min, v_max] where a lateral mode's real part crosses zero (brentq on a scan bracket).

    Returns {"critical_speed": v or None, "kind": "oscillatory"|"divergent"|None,
    "frequency_hz": at v, "stable_up_to": v_max when none crosses}. `least(v)`, if given, is the
    least stable lateral mode of `build(v)` (a caller that keeps what it has computed)."""
    if least is None:
        def least(v):
            return least_stable_mode(modes(linearise(build(v))))

    def found(v, note=None):
        md = least(v)
        out = {"critical_speed": float(v), "kind": md.kind, "frequency_hz": md.frequency_hz, "stable_up_to": None}
        if note:
            out["note"] = note
        return out

    prev_v = None
    for v in np.linspace(v_min, v_max, n_scan):
        try:
            real = least(float(v)).eigenvalue.real
        except EquilibriumError as exc:
            if prev_v is None:       # no straight running even at the lowest speed: nothing to search
                raise
            # the car cannot run straight this fast (a drag it cannot overcome): searched up to here
            return {"critical_speed": None, "kind": None, "frequency_hz": None, "stable_up_to": prev_v,
                    "note": f"no steady straight running at {float(v):g} m/s ({exc}): every lateral mode "
                            f"stable up to {prev_v:g} m/s, as far as it runs"}
        if real >= 0.0:
            if prev_v is None:
                return found(float(v), "unstable already at the lowest speed searched")
            return found(brentq(lambda s: least(s).eigenvalue.real, prev_v, float(v), xtol=0.01))
        prev_v = float(v)
    return {"critical_speed": None, "kind": None, "frequency_hz": None, "stable_up_to": float(v_max)}


SEARCH_RANGE = (5.0, 80.0)    # m/s searched for a combination's critical speed (stability, levers, map)
SEARCH_SCAN = 16              # speeds of the scan that brackets it


def search_range(up_to: float | None = None) -> tuple[float, float, int]:
    """(lowest, highest speed, scan points) of the critical-speed search: SEARCH_RANGE, or further,
    to `up_to` (a caller's own speeds beyond it: "stable up to" must not stop short of them), at
    SEARCH_RANGE's scan density."""
    v_min, v_max = SEARCH_RANGE
    top = max(v_max, up_to or 0.0)
    return v_min, top, max(SEARCH_SCAN, int(math.ceil(SEARCH_SCAN * (top - v_min) / (v_max - v_min))))


def critical_speed_of(overrides: Mapping[str, Any] | None = None,
                      least: Callable[[float], Mode] | None = None, up_to: float | None = None) -> dict[str, Any]:
    """critical_speed of the combination `overrides` over search_range(up_to)."""
    v_min, v_max, scan = search_range(up_to)
    return critical_speed(lambda v: combination(v, overrides), v_min, v_max, n_scan=scan, least=least)


def impulse_response(lin: LinearModel, steering: Callable[[float], float], stop_time: float,
                     dt: float = 0.01, method: str = "exact") -> tuple[np.ndarray, np.ndarray]:
    """Articulation angle of the linear model under a steering-wheel input: integrated exactly (ZOH
    discretisation, the input at mid-step) or, for analysis.fidelity's integrator probe, with
    backward Euler ("bdf1") or the second-order BDF ("bdf2", started by one backward-Euler step),
    the input at the step's end."""
    n = len(lin.x0)
    if method == "exact":
        big = np.zeros((n + 1, n + 1))
        big[:n, :n] = lin.a * dt
        big[:n, n] = lin.b * dt
        phi = expm(big)
        ad, bd = phi[:n, :n], phi[:n, n]
    elif method in ("bdf1", "bdf2"):
        one = np.linalg.inv(np.eye(n) - dt * lin.a)
        two = np.linalg.inv(np.eye(n) - (2.0 / 3.0) * dt * lin.a)
    else:
        raise ValueError(f"method must be exact, bdf1 or bdf2, got {method!r}")
    nc = lin.n_car
    van = lin.assembly.m.caravan     # the caravan's yaw is its drawbar's, as the link sees it
    t = np.arange(int(round(stop_time / dt)) + 1) * dt
    x = before = np.zeros(n)
    art = np.empty(len(t))
    for i, ti in enumerate(t):
        art[i] = x[cr.YAW] - cv.drawbar_yaw(x[nc:], van)[0]
        if method == "exact":
            x = ad @ x + bd * steering(ti + 0.5 * dt)
        elif method == "bdf1" or i == 0:
            before, x = x, one @ (x + dt * lin.b * steering(ti + dt))
        else:
            before, x = x, two @ ((4.0 * x - before) / 3.0 + (2.0 / 3.0) * dt * lin.b * steering(ti + dt))
    return t, art


def half_sine_pulse(amplitude: float = math.radians(IMPULSE_AMPLITUDE_DEG), width: float = IMPULSE_WIDTH,
                    start: float = 0.0) -> Callable[[float], float]:
    """The steering-wheel impulse of the scenarios (master.scenarios): a half-sine of `width` s."""
    def steer(t: float) -> float:
        s = t - start
        return amplitude * math.sin(math.pi * s / width) if 0.0 < s < width else 0.0
    return steer


def damping_row(make: Callable[[float], MonolithicSystem], speeds: Sequence[float],
                width: float | None = None) -> list[float | None]:
    """linear_thesis_damping of the combination `make(v)` at each speed; None where it has too few peaks."""
    out: list[float | None] = []
    for v in speeds:
        try:
            out.append(linear_thesis_damping(linearise(make(float(v))), width=width))
        except ValueError:
            out.append(None)
    return out


def linear_impulse_oscillation(lin: LinearModel, width: float | None = None,
                               stop_time: float = 9.0) -> tuple[float, float | None]:
    """(D, frequency [Hz]) of the linear model's articulation response to the impulse: the thesis'
    amplitude-ratio damping and the half-cycles' frequency of the same response (ValueError, with
    the reason, where it does not oscillate measurably).

    `width` defaults to the driver's pulse width (vehicle_physics/data/driver_f4.toml)."""
    from analysis.damping import damping_and_frequency
    return damping_and_frequency(*thesis_impulse_response(lin, width, stop_time))


def thesis_impulse_response(lin: LinearModel, width: float | None = None,
                            stop_time: float = 9.0) -> tuple[np.ndarray, np.ndarray]:
    """(t, articulation) of the linear model under the test's 60 deg half-sine impulse; `width`
    defaults to the driver's pulse width (vehicle_physics/data/driver_f4.toml)."""
    if width is None:
        width = dv.DriverParameters.baseline().steer_duration
    return impulse_response(lin, half_sine_pulse(width=width), stop_time)


def linear_thesis_damping(lin: LinearModel, width: float | None = None, stop_time: float = 9.0) -> float:
    """The thesis' D of the linear model's impulse response (linear_impulse_oscillation)."""
    return linear_impulse_oscillation(lin, width, stop_time)[0]


def classic_equivalent(lin: LinearModel):
    """The classic car-trailer model (analysis.classic) with this combination's masses, inertias,
    geometry and axle cornering stiffnesses at the static tyre loads of its trim."""
    from analysis.classic import CarTrailer
    m, x0, nc = lin.assembly.m, lin.x0, lin.n_car
    cp, d = m.car.p, m.car.d
    fz = [cp.tyre_vertical_stiffness * (x0[cr.ZW1 + i] + cp.tyre_free_radius) for i in range(4)]
    cf = sum(m.car.tyres[i].cornering_stiffness(fz[i]) for i in (0, 1))
    c_r = sum(m.car.tyres[i].cornering_stiffness(fz[i]) for i in (2, 3))
    vp, vs = m.caravan.p, m.caravan.s
    fzt = [vp.tyre_vertical_stiffness * (x0[nc + cv.ZW1 + i] + vp.tyre_free_radius) for i in range(2)]
    ct = m.caravan.tyre_right.cornering_stiffness(fzt[0]) + m.caravan.tyre.cornering_stiffness(fzt[1])
    return CarTrailer(d.total_mass, cp.yaw_inertia, cp.front_axle_to_cog, cp.wheelbase - cp.front_axle_to_cog,
                      cp.cog_to_hitch, cf, c_r, vs.total_mass, vp.yaw_inertia, vp.hitch_to_cog, vs.cog_to_axle, ct)
