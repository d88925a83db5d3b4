"""The speed sweep: damping measured on the co-simulated impulse falls with speed; the regression."""
import pytest

from analysis.sweep import SweepPoint, run_sweep, summarise


def test_damping_falls_with_speed_in_the_co_simulated_system(build_dir):
    points = run_sweep(build_dir / "CarCaravan.ssp", [15.0, 30.0], jobs=2)
    assert all(p.completed for p in points)
    low, high = points
    assert 0.0 < high.damping < low.damping < 1.0
    # the default model's values as docs/validation.md reports them (regression pin, +-0.02)
    assert low.damping == pytest.approx(0.296, abs=0.02)
    assert high.damping == pytest.approx(0.147, abs=0.02)
    # the thesis sized its impulse for about 0.4 g at the caravan: ours is in that band at 25-30 m/s
    assert 0.15 < low.peak_caravan_lateral_acceleration / 9.81 < 0.6
    s = summarise(points)
    # straight line through two points: zero where it crosses D = 0
    slope = (high.damping - low.damping) / 15.0
    assert s["zero_damping_speed"] == pytest.approx(15.0 - low.damping / slope, rel=1e-9)


def test_summary_skips_runs_without_a_damping():
    pts = [SweepPoint(15, 0.3, 0.05, 2.0, True, "stop time reached"),
           SweepPoint(20, None, 0.0, 0.0, False, "roll-over"),
           SweepPoint(25, 0.1, 0.06, 3.0, True, "stop time reached")]
    s = summarise(pts)
    assert s["zero_damping_speed"] == pytest.approx(30.0)    # D = 0.3 - 0.02 (v - 15)
    assert s["speed_at_damping_0.05"] == pytest.approx(27.5)


def test_a_damping_that_rises_with_speed_has_no_zero_damping_speed():
    """The heavy caravan's D rises with speed: its line's root lies behind (a negative speed), which
    is no zero-damping speed; the summary says so instead of printing it."""
    pts = [SweepPoint(15, 0.30, 0.05, 2.0, True, "stop time reached"),
           SweepPoint(30, 0.35, 0.05, 2.0, True, "stop time reached")]
    s = summarise(pts)
    assert s["zero_damping_speed"] is None and s["speed_at_damping_0.05"] is None
    assert "does not fall with speed" in s["regression_note"]
    assert s["damping_at_80_kmh"] == pytest.approx(0.30 + 0.05 / 15 * (80 / 3.6 - 15))


def test_the_damping_at_80_kmh_is_read_inside_the_measured_speeds_only():
    """The thesis reads D at 80 km/h (22.2 m/s) off its 15-30 m/s line; from 25-30 m/s it would be
    an extrapolation, and is left out with a note, while the zero-damping speed stays."""
    pts = [SweepPoint(25, 0.20, 0.05, 2.0, True, "stop time reached"),
           SweepPoint(30, 0.15, 0.05, 2.0, True, "stop time reached")]
    s = summarise(pts)
    assert s["damping_at_80_kmh"] is None and "80 km/h lies outside the measured 25-30 m/s" in s["regression_note"]
    assert s["zero_damping_speed"] == pytest.approx(45.0)


def test_impulse_sized_for_a_target_lateral_acceleration(build_dir):
    from analysis.sweep import run_point_at_target
    p = run_point_at_target(build_dir / "CarCaravan.ssp", 15.0, 0.4)
    assert p.completed
    assert p.peak_caravan_lateral_acceleration / 9.81 == pytest.approx(0.4, rel=0.1)
    assert p.amplitude_deg > 60.0   # at 15 m/s the 60 deg pulse gives only ~0.2 g


def test_a_sizing_trial_the_model_stops_is_tried_again_smaller(build_dir):
    """At 35 m/s the 60 deg trial rolls the caravan over: it used to be the answer (no D, 60 deg);
    now smaller trials follow until one runs, and the impulse is sized from that one."""
    from analysis.sweep import run_point, run_point_at_target
    ssp = build_dir / "CarCaravan.ssp"
    first = run_point(ssp, 35.0, amplitude_deg=60.0)
    assert not first.completed                      # the premise: 60 deg rolls it over there
    p = run_point_at_target(ssp, 35.0, 0.4)
    assert p.completed and p.damping is not None
    assert p.peak_caravan_lateral_acceleration / 9.81 == pytest.approx(0.4, rel=0.15)
