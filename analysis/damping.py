"""Damping of a decaying oscillation, as the thesis measures articulation-angle damping (§6.5).

`fit_damped_oscillation` fits y = A exp(-zeta w_n t) cos(w_d t + phi) + c by
least squares (scipy), started from the zero crossings and the logarithmic
decrement of successive peaks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DampedOscillation:
    natural_frequency: float   # rad/s
    damping_ratio: float
    amplitude: float

    @property
    def damped_frequency(self) -> float:
        return self.natural_frequency * math.sqrt(max(0.0, 1.0 - self.damping_ratio ** 2))


def _initial_guess(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    crossings = np.nonzero(np.diff(np.signbit(y - np.mean(y[-len(y) // 4:]))))[0]
    if len(crossings) >= 2:
        half_periods = np.diff(t[crossings])
        w_d = math.pi / float(np.median(half_periods))
    else:
        w_d = 2.0 * math.pi / (t[-1] - t[0])
    peaks = [abs(y[i]) for i in range(1, len(y) - 1) if abs(y[i]) >= abs(y[i - 1]) and abs(y[i]) > abs(y[i + 1])]
    zeta = 0.1
    if len(peaks) >= 2 and peaks[1] > 0 and peaks[0] > peaks[1]:
        delta = 2.0 * math.log(peaks[0] / peaks[1])   # successive |peaks| are half a period apart
        zeta = delta / math.sqrt(4 * math.pi ** 2 + delta ** 2)
    return w_d, zeta


def fit_damped_oscillation(t: np.ndarray, y: np.ndarray) -> DampedOscillation:
    """Fit a single damped mode to a free decay (t from the end of the excitation)."""
    t = np.asarray(t, dtype=float) - float(t[0])
    y = np.asarray(y, dtype=float)
    if len(t) < 10 or not np.all(np.isfinite(y)):
        raise ValueError("need at least 10 finite samples of a decaying oscillation")
    w_d0, zeta0 = _initial_guess(t, y)
    a0 = float(np.max(np.abs(y)))

    def model(tt, a, sigma, w_d, ph, c):
        return a * np.exp(-sigma * tt) * np.cos(w_d * tt + ph) + c

    from scipy.optimize import curve_fit   # imported when used: scipy is slow to load
    best = None
    for ph0 in (0.0, math.pi / 2, math.pi, -math.pi / 2):
        try:
            popt, _ = curve_fit(model, t, y, p0=(a0, zeta0 * w_d0, w_d0, ph0, 0.0), maxfev=20000)
        except RuntimeError:
            continue
        res = float(np.sum((model(t, *popt) - y) ** 2))
        if best is None or res < best[0]:
            best = (res, popt)
    if best is None:
        raise ValueError("no damped oscillation could be fitted")
    a, sigma, w_d, _, _ = best[1]
    w_d = abs(w_d)
    w_n = math.hypot(sigma, w_d)
    return DampedOscillation(natural_frequency=w_n, damping_ratio=sigma / w_n, amplitude=abs(a))


def oscillation_peaks(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times and values of the successive extrema (alternating maxima and minima) of y."""
    y = np.asarray(y, dtype=float)
    dy = np.diff(y)
    idx = [i for i in range(1, len(y) - 1) if dy[i - 1] * dy[i] < 0 or (dy[i - 1] != 0 and dy[i] == 0)]
    return np.asarray(t)[idx], y[idx]


def half_cycle_peaks(t: np.ndarray, y: np.ndarray, noise_fraction: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """The extrema of y that bound its half-cycles: oscillation_peaks without numerical ripple.

    A wiggle of a few micro-radians (a macro step's hold at the start of the
    input, a ripple on a flank) is an extremum too, and one such extremum
    shifts every amplitude pair of the thesis' ratio. Here an extremum counts
    only once y has turned back from it by more than `noise_fraction` of the
    largest |y| (a zigzag with that hysteresis), so reversals smaller than
    that, and the half-cycles of a tail decayed below it, are not counted.
    The values are y's own at those extrema, as in oscillation_peaks."""
    y = np.asarray(y, dtype=float)
    t = np.asarray(t)
    if len(y) < 3:
        return t[:0], y[:0]
    tol = noise_fraction * float(np.max(np.abs(y)))
    moved = np.nonzero(np.abs(y - y[0]) > tol)[0]
    if len(moved) == 0:
        return t[:0], y[:0]
    j = int(moved[0])
    rising = y[j] > y[0]
    ext = j
    idx = []
    for i in range(j + 1, len(y)):
        v = y[i]
        if rising:
            if v > y[ext]:
                ext = i
            elif y[ext] - v > tol:
                idx.append(ext)
                rising, ext = False, i
        else:
            if v < y[ext]:
                ext = i
            elif v - y[ext] > tol:
                idx.append(ext)
                rising, ext = True, i
    return t[idx], y[idx]


def _side_changes(peaks: np.ndarray, centre: float, tol: float) -> int:
    """How often successive extrema beyond `tol` of `centre` change sides of it."""
    off = peaks - centre
    sides = np.signbit(off[np.abs(off) > tol])
    return int(np.count_nonzero(sides[1:] != sides[:-1]))


def thesis_damping(t: np.ndarray, y: np.ndarray, min_fraction: float = 0.10,
                   noise_fraction: float = 0.01) -> float:
    """Damping of a decaying oscillation by the thesis' §6.5 method (amplitude ratios, as ISO 9815).

    With A_i the successive absolute extrema (half_cycle_peaks: numerical
    ripple removed), r is the mean of (A_i + A_{i+1}) / (A_{i+1} + A_{i+2})
    over the peak pairs whose sum is at least `min_fraction` of the first
    pair's, and D = ln r / sqrt(pi^2 + ln^2 r).
    """
    return damping_and_frequency(t, y, min_fraction, noise_fraction)[0]


def damping_and_frequency(t: np.ndarray, y: np.ndarray, min_fraction: float = 0.10,
                          noise_fraction: float = 0.01) -> tuple[float, float]:
    """(thesis_damping, frequency [Hz]) of one response from one set of half-cycles: the
    frequency from their median spacing (ValueError, with the reason, where there is no D)."""
    times, peaks = half_cycle_peaks(t, y, noise_fraction)
    a = np.abs(peaks)
    if len(a) < 3:
        raise ValueError("fewer than three oscillation peaks: the articulation settles without a decaying "
                         "oscillation to measure (heavily damped, or the run too short)")
    sums = a[:-1] + a[1:]
    keep = int(np.sum(sums >= min_fraction * sums[0]))
    sums = sums[:max(keep, 2)]
    # An oscillation swings through the value it oscillates about (the response's median: that of
    # a decay about its final value, and of a growing oscillation about its centre too) and back.
    # Extrema that stay on one side of it (beyond the peaks' hysteresis) are ripple on a creep, no
    # damping at all: the half-cycles the ratios use must cross it (the first ones may be a
    # shoulder, so once is enough there), and the response must cross it twice.
    y = np.asarray(y, dtype=float)
    centre, tol = float(np.median(y)), noise_fraction * float(np.max(np.abs(y)))
    if _side_changes(peaks[:len(sums) + 1], centre, tol) < 1 or _side_changes(peaks, centre, tol) < 2:
        raise ValueError("the response does not swing through its centre and back: it does not "
                         "oscillate, no damping to measure")
    ratios = sums[:-1] / sums[1:]
    r = float(np.mean(ratios))
    lr = math.log(r)
    return lr / math.sqrt(math.pi ** 2 + lr ** 2), float(0.5 / np.median(np.diff(times)))


REFERENCE_SPEED = 80.0 / 3.6    # m/s: the thesis' reference speed damping is D at 80 km/h (§6.5 d)


def damping_regression(speeds, dampings) -> dict:
    """The thesis' §6.5 straight-line fit D = C1 + C2 v over the speeds with a measured D (None skipped).

    Returns zero_damping_speed, speed_at_damping_0.05, damping_at_80_kmh and note. The two speeds are
    None where D does not fall with speed (the line's root then lies behind, at no speed ahead),
    everything is None with fewer than two measured speeds; note says why."""
    speeds = list(speeds)
    pts = [(float(v), float(d)) for v, d in zip(speeds, dampings) if d is not None]
    out = {"zero_damping_speed": None, "speed_at_damping_0.05": None, "damping_at_80_kmh": None, "note": None}
    if len(pts) < 2:
        out["note"] = "fewer than two speeds with a measured damping: no straight-line fit"
        return out
    v, d = np.array(pts).T
    c2, c1 = np.polyfit(v, d, 1)
    notes = []
    if len(pts) == 2 and len(pts) < len(speeds):     # a line through two points is no fit to judge
        notes.append(f"the line passes through the only two speeds with a measured damping ({v[0]:g} and "
                     f"{v[1]:g} m/s): read it as a rough extrapolation")
    if v.min() <= REFERENCE_SPEED <= v.max():
        out["damping_at_80_kmh"] = float(c1 + c2 * REFERENCE_SPEED)
    else:            # the thesis reads it inside its 15-30 m/s; a line's far end is no measurement
        notes.append(f"80 km/h lies outside the measured {v.min():g}-{v.max():g} m/s: no damping at 80 km/h")
    if c2 < 0.0:
        out["zero_damping_speed"] = float(-c1 / c2)
        out["speed_at_damping_0.05"] = float((0.05 - c1) / c2)
    else:
        notes.insert(0, "damping does not fall with speed: no zero-damping speed")
    out["note"] = "; ".join(notes) or None
    return out


def zero_damping_speed(speeds, dampings, level: float = 0.0) -> float:
    """Speed where the straight-line fit D = C1 + C2 v reaches `level` (thesis §6.5 b, c)."""
    c2, c1 = np.polyfit(np.asarray(speeds, float), np.asarray(dampings, float), 1)
    if c2 == 0:
        raise ValueError("damping does not change with speed: no zero-damping speed")
    return (level - c1) / c2
