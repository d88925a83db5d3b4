"""The friction stabiliser in the eigenvalues: its describing function (thesis ch. 7).

A Coulomb moment M_st against the articulation rate has no linearisation, but over one cycle of
a swing theta = A sin(w t) it takes out the energy a viscous damper of

    c_eq(A) = 4 M_st / (pi A w)

would (the first harmonic of the moment). The link's moment is regularised, M_st tanh(rate / s)
(vehicle_physics.towball); `equivalent_damping` is that moment's own first harmonic, which tends
to 4 M_st / (pi A w) for A w >> s and to the slope M_st / s for A w << s.

So a swing of articulation amplitude A grows or decays as the combination with a viscous
articulation damper c_eq(A) in place of the friction (analysis.linear.linearise_with_articulation_damper)
says: the damping ratio of its least stable oscillatory lateral mode (the swing; a divergence is
said apart) at that amplitude. Where that mode is unstable without a stabiliser, the damper c_crit
that brings it to zero real part sets
the amplitude of the friction's limit cycle, c_eq(A*) = c_crit: swings smaller than A* decay (the
stabiliser holds them), larger ones grow. A* is in proportion to M_st. Where the combination is
stable without it, the friction only adds damping, the more the smaller the swing, and nothing
grows at any amplitude (as far as the linearised vehicles go: the tyres' saturation is not in it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from scipy.integrate import quad
from scipy.optimize import brentq

from analysis import linear as ln
from vehicle_physics.parameters import ParameterError

FRICTION = "towball.stabiliser_moment"
DAMPING_LIMIT = 1e5     # N m s/rad: the largest articulation damper searched for c_crit
FREQUENCY_PASSES = 8    # fixed-point passes of c_eq(A, w) against the mode's own w


def equivalent_damping(moment: float, smoothing_rate: float, amplitude: float, omega: float) -> float:
    """c_eq [N m s/rad] of the moment M tanh(rate / s) for an articulation A sin(w t): its first
    harmonic over A w. With k = A w / s it is 4 M / (pi A w) times the integral over u in [0, 1] of
    tanh(k sqrt(1 - u^2)) (u = sin of the phase), which is 1 for Coulomb friction (k -> inf)."""
    if not (moment >= 0.0 and smoothing_rate > 0.0 and amplitude > 0.0 and omega > 0.0):
        raise ParameterError(f"equivalent damping needs a moment >= 0 and a smoothing rate, amplitude and "
                             f"frequency > 0 (got {moment!r}, {smoothing_rate!r}, {amplitude!r}, {omega!r})")
    k = amplitude * omega / smoothing_rate
    if k < 1e-6:               # tanh's linear range: the slope, as the integral's limit k pi / 4 gives
        return moment / smoothing_rate
    share, _ = quad(lambda u: math.tanh(k * math.sqrt(1.0 - u * u)), 0.0, 1.0,
                    points=[math.sqrt(max(0.0, 1.0 - (1.0 / k) ** 2))] if k > 1.0 else None, limit=200)
    return 4.0 * moment / (math.pi * amplitude * omega) * share


def has_friction(overrides: Mapping[str, Any] | None) -> bool:
    """Whether the changes give the link a friction stabiliser (which has no linearisation)."""
    return float((overrides or {}).get(FRICTION, 0.0)) > 0.0


def without_friction(overrides: Mapping[str, Any] | None) -> dict:
    """The changes with the stabiliser's moment taken out: the combination the damper stands in on."""
    return {k: v for k, v in (overrides or {}).items() if k != FRICTION}


def swinging_mode(ms: list[ln.Mode]) -> ln.Mode:
    """The least stable oscillatory lateral mode in the snaking band: the swing a stabiliser damps (a
    non-oscillatory mode, a divergence, is no swing and has no describing function)."""
    lo, hi = ln.SNAKING_BAND_HZ
    cand = [md for md in ms if md.lateral and lo <= md.frequency_hz <= hi]
    if not cand:
        raise ValueError("no oscillatory lateral mode in the snaking band")
    return max(cand, key=lambda md: md.eigenvalue.real)


def damped_modes(overrides: Mapping[str, Any] | None, speed: float, damping: float) -> list[ln.Mode]:
    """Every mode of the combination with a viscous articulation damper in place of the stabiliser."""
    return ln.modes(ln.linearise_with_articulation_damper(ln.combination(speed, without_friction(overrides)),
                                                          damping))


def mode_with_damper(overrides: Mapping[str, Any] | None, speed: float, damping: float) -> ln.Mode:
    """The swinging mode (swinging_mode) of the combination with a viscous articulation damper."""
    return swinging_mode(damped_modes(overrides, speed, damping))


def critical_articulation_damping(overrides: Mapping[str, Any] | None, speed: float) -> tuple[float, ln.Mode] | None:
    """(c_crit, the mode at c_crit): the viscous articulation damping that puts the swinging mode on
    the imaginary axis; None where it is stable without any (nothing for a stabiliser to hold).
    Raises ValueError where no damper up to DAMPING_LIMIT does (a swing the articulation hardly
    carries)."""
    def real(c: float) -> float:
        return mode_with_damper(overrides, speed, c).eigenvalue.real

    if real(0.0) < 0.0:
        return None
    lo, c = 0.0, 10.0
    while real(c) >= 0.0:
        lo, c = c, 3.0 * c
        if c > DAMPING_LIMIT:
            raise ValueError(f"no articulation damping up to {DAMPING_LIMIT:g} N m s/rad stabilises the "
                             f"combination at {speed:g} m/s: its least stable mode is not the snaking")
    c_crit = brentq(real, lo, c, xtol=1e-3, rtol=1e-6)
    return c_crit, mode_with_damper(overrides, speed, c_crit)


def limit_cycle_amplitude(moment: float, smoothing_rate: float, c_crit: float, omega: float) -> float:
    """A* [rad]: the articulation amplitude at which the friction's c_eq equals c_crit (0 where even
    its slope M/s is below c_crit: then every swing grows)."""
    if moment / smoothing_rate <= c_crit:
        return 0.0
    hi = 1.0
    while equivalent_damping(moment, smoothing_rate, hi, omega) > c_crit:
        hi *= 10.0
    return brentq(lambda a: equivalent_damping(moment, smoothing_rate, a, omega) - c_crit,
                  1e-9, hi, xtol=1e-9, rtol=1e-9)


@dataclass(frozen=True)
class StabiliserModes:
    """What the describing function says of one combination, speed and swing."""
    amplitude: float                      # rad, the articulation amplitude it is evaluated at
    equivalent_damping: float             # N m s/rad, c_eq at that amplitude and the mode's frequency
    mode: ln.Mode                         # the swinging mode with c_eq (swinging_mode)
    critical_damping: float | None        # N m s/rad, c_crit; None: stable without a stabiliser
    limit_cycle_amplitude: float | None   # rad, A* (0: every swing grows); None: no swing grows
    divergence: ln.Mode | None = None     # an unstable non-oscillatory lateral mode with c_eq, if any

    @property
    def grows(self) -> bool:
        return self.mode.eigenvalue.real > 0.0

    STABLE = "stable without the stabiliser"      # how verdict() begins where nothing grows

    def verdict(self) -> str:
        """The describing function's answer in words (of the linearised vehicles)."""
        if self.divergence is not None:
            said = (f"a non-oscillatory lateral mode diverges ({self.divergence.eigenvalue.real:+.3f} 1/s), "
                    "which no stabiliser holds")
        elif self.limit_cycle_amplitude is None:
            said = f"{self.STABLE}: the linearised vehicles let no swing grow"
        elif self.limit_cycle_amplitude == 0.0:
            said = "every swing grows: the friction's slope is below what holds it"
        else:
            said = f"swings above {math.degrees(self.limit_cycle_amplitude):.2f} deg grow"
        return said


def stabiliser_modes(overrides: Mapping[str, Any] | None, speed: float, amplitude: float) -> StabiliserModes:
    """The describing function of the link's stabiliser (`towball.stabiliser_moment` and its
    smoothing rate among the overrides, else the link's data) for a swing of `amplitude` [rad]."""
    if not (math.isfinite(amplitude) and amplitude > 0.0):
        raise ParameterError(f"articulation amplitude must be > 0 rad, got {amplitude!r}")
    link = ln.combination(speed, overrides).link
    moment, rate = link.stabiliser_moment, link.stabiliser_smoothing_rate
    ms = damped_modes(overrides, speed, 0.0)
    md, c_eq = swinging_mode(ms), 0.0
    for _ in range(FREQUENCY_PASSES):     # c_eq is taken at the frequency of the mode it damps
        c_new = equivalent_damping(moment, rate, amplitude, 2.0 * math.pi * md.frequency_hz)
        settled = abs(c_new - c_eq) <= 1e-4 * max(1.0, c_new)     # moves zeta by about 1e-6
        c_eq = c_new
        if settled:
            break
        ms = damped_modes(overrides, speed, c_eq)
        md = swinging_mode(ms)
    real = [m for m in ms if m.lateral and m.frequency_hz == 0.0 and m.eigenvalue.real > 0.0]
    crit = critical_articulation_damping(overrides, speed)
    a_star = None
    if crit is not None:
        a_star = limit_cycle_amplitude(moment, rate, crit[0], 2.0 * math.pi * crit[1].frequency_hz)
    return StabiliserModes(amplitude, c_eq, md, None if crit is None else crit[0], a_star,
                           max(real, key=lambda m: m.eigenvalue.real) if real else None)


# Where ours snakes without a stabiliser (the critical table of docs/validation.md): the ball-load
# study's 0 N caravan above its 37 m/s and the yaw-inertia study's 2156 kg m^2 one above its 47 m/s.
LIMIT_CYCLE_CASES = (("ball load 0 N", {"caravan.hitch_to_cog": 3.35}, (40.0, 45.0, 50.0)),
                     ("yaw inertia 2156 kg m²", {"caravan.yaw_inertia": 2156.0}, (50.0, 55.0, 60.0)))
LIMIT_CYCLE_MOMENTS = (50.0, 100.0, 200.0, 300.0)     # N m (the thesis' stabiliser: 300)


def limit_cycle_table() -> str:
    """Per snaking case and speed: the least stable mode without a stabiliser, c_crit, and the
    swing each stabiliser moment holds (A*: smaller swings decay, larger ones grow)."""
    from vehicle_physics.towball import TowballParameters
    rate = TowballParameters.baseline().stabiliser_smoothing_rate
    head = " | ".join(f"A* at {m:g} N m [deg]" for m in LIMIT_CYCLE_MOMENTS)
    lines = [f"| caravan | speed | least stable mode without a stabiliser | c_crit [N m s/rad] | {head} |",
             "|---|---|---|---|" + "---|" * len(LIMIT_CYCLE_MOMENTS)]
    for label, over, speeds in LIMIT_CYCLE_CASES:
        for v in speeds:
            md = mode_with_damper(over, v, 0.0)
            crit = critical_articulation_damping(over, v)
            free = f"{md.frequency_hz:.2f} Hz, Re {md.eigenvalue.real:+.3f} 1/s"
            if crit is None:
                lines.append(f"| {label} | {v:g} m/s | {free} | – (does not snake) |"
                             + " – |" * len(LIMIT_CYCLE_MOMENTS))
                continue
            c_crit, at = crit
            omega = 2.0 * math.pi * at.frequency_hz
            held = " | ".join(f"{math.degrees(limit_cycle_amplitude(m, rate, c_crit, omega)):.2f}"
                              for m in LIMIT_CYCLE_MOMENTS)
            lines.append(f"| {label} | {v:g} m/s | {free} | {c_crit:.0f} | {held} |")
    return "\n".join(lines)
