"""The damping measures against analytic damped oscillations."""
import math

import numpy as np
import pytest

from analysis.damping import (damping_and_frequency, fit_damped_oscillation, half_cycle_peaks, oscillation_peaks, thesis_damping,
                              zero_damping_speed)


@pytest.mark.parametrize("zeta", [0.05, 0.15, 0.3])
def test_both_measures_recover_the_damping_of_a_known_oscillation(zeta):
    wn = 2 * math.pi * 0.9
    t = np.linspace(0, 8, 8001)
    wd = wn * math.sqrt(1 - zeta ** 2)
    y = 0.03 * np.exp(-zeta * wn * t) * np.cos(wd * t + 0.4)
    assert thesis_damping(t, y) == pytest.approx(zeta, rel=1e-3)
    d, f = damping_and_frequency(t, y)          # one set of half-cycles: the same D, and its frequency
    assert d == thesis_damping(t, y) and f == pytest.approx(wd / (2 * math.pi), rel=2e-3)
    fit = fit_damped_oscillation(t, y)
    assert fit.damping_ratio == pytest.approx(zeta, rel=1e-3)
    assert fit.natural_frequency == pytest.approx(wn, rel=1e-3)


def test_zero_damping_speed_from_a_linear_trend():
    speeds = [15, 20, 25, 30]
    d = [0.30 - 0.008 * v for v in speeds]
    assert zero_damping_speed(speeds, d) == pytest.approx(37.5)
    assert zero_damping_speed(speeds, d, level=0.05) == pytest.approx(31.25)


def test_too_few_peaks_is_a_clear_error():
    t = np.linspace(0, 1, 100)
    with pytest.raises(ValueError, match="peaks"):
        thesis_damping(t, np.exp(-t))


def _decay(t, zeta=0.15, wn=2 * math.pi * 0.7, t0=1.0, amp=0.05):
    """A free decay starting at t0, zero before (as the articulation angle after an impulse)."""
    wd = wn * math.sqrt(1 - zeta ** 2)
    tau = np.clip(t - t0, 0.0, None)
    return amp * np.exp(-zeta * wn * tau) * np.sin(wd * tau)


def test_numerical_ripple_does_not_count_as_a_half_cycle():
    """A micro-radian wiggle ahead of the response (a macro step's hold) and a ripple on a flank are
    extrema too; counted as half-cycles they shift every amplitude pair. They must not move D."""
    t = np.linspace(0.0, 10.0, 10001)
    clean = _decay(t)
    d_clean = thesis_damping(t, clean)
    assert d_clean == pytest.approx(0.15, rel=2e-3)
    noisy = clean.copy()
    noisy[(t > 0.98) & (t < 1.0)] = -2e-7                              # a dip before the response
    flank = (t > 1.9) & (t < 2.0)
    noisy[flank] += 2e-4 * np.sin(2 * math.pi * (t[flank] - 1.9) / 0.05)   # a ripple, 0.4 % of the peak
    assert thesis_damping(t, noisy) == pytest.approx(d_clean, abs=2e-3)
    t_clean, _ = half_cycle_peaks(t, clean)
    t_noisy, _ = half_cycle_peaks(t, noisy)
    assert len(t_noisy) == len(t_clean)
    np.testing.assert_allclose(t_noisy, t_clean, atol=0.02)


def test_a_real_reversal_larger_than_the_hysteresis_is_kept():
    """A second mode that turns the signal back by several per cent is a half-cycle of the response
    (the thesis' method then mixes modes): the hysteresis must not hide it."""
    t = np.linspace(0.0, 10.0, 10001)
    y = _decay(t) + _decay(t, zeta=0.05, wn=2 * math.pi * 3.0, amp=0.01)
    t_raw, raw = oscillation_peaks(t, y)
    t_kept, _ = half_cycle_peaks(t, y)
    big = t_raw[np.abs(raw) > 0.03 * np.max(np.abs(y))]     # every extremum above 3 % of the peak
    assert len(big) >= 10 and set(big) <= set(t_kept)


def test_a_decay_that_does_not_oscillate_has_no_damping_even_with_ripple_on_it():
    """At walking pace the articulation after an impulse creeps back without overshooting; a ripple
    on it larger than the hysteresis gives extrema, but half-cycles swing through the final value."""
    t = np.linspace(0.0, 8.0, 8001)
    creep = 0.05 * np.exp(-0.8 * t) * (1.0 + 0.1 * np.sin(2 * math.pi * 2.0 * t))
    assert len(half_cycle_peaks(t, creep)[1]) >= 3                  # extrema enough for the ratios
    with pytest.raises(ValueError, match="does not oscillate"):
        thesis_damping(t, creep)
    # nor does a small oscillation in the tail, after the half-cycles the ratios are taken from
    with pytest.raises(ValueError, match="does not oscillate"):
        thesis_damping(t, creep + 0.0008 * np.sin(2 * math.pi * t))
    # an oscillation that swings through zero from the start is measured as before
    assert thesis_damping(t, _decay(t)) == pytest.approx(0.15, rel=0.02)


def test_a_growing_oscillation_keeps_its_negative_damping():
    """An unstable response (the thesis' printed equations at 30 m/s) is measured, not refused: D < 0."""
    t = np.linspace(0.0, 8.0, 8001)
    assert thesis_damping(t, _decay(t, zeta=-0.08)) == pytest.approx(-0.08, abs=0.01)


def test_a_fit_through_the_only_two_measured_speeds_says_so():
    from analysis.damping import damping_regression
    two = damping_regression([15.0, 20.0, 25.0, 30.0], [None, None, 0.12, 0.06])
    assert two["zero_damping_speed"] == pytest.approx(35.0)
    assert "only two speeds with a measured damping (25 and 30 m/s)" in two["note"]
    # two speeds asked, two measured: that is the fit asked for, nothing to say of it
    assert damping_regression([20.0, 30.0], [0.2, 0.1])["note"] is None
    assert "only two" not in (damping_regression([15.0, 20.0, 25.0], [0.3, 0.2, 0.1])["note"] or "")
