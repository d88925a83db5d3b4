"""Magic Formula 6.1 tyre: stiffness, peaks, combined slip, scaling, signs."""

import math
from pathlib import Path

import pytest

from vehicle_physics.tyre import MagicFormulaTyre, read_tir

DATA = Path(__file__).resolve().parents[1] / "vehicle_physics" / "data" / "tyres"
CARAVAN = DATA / "caravan_165R13_standin.tir"
CAR = DATA / "car_185-65R14_standin.tir"
FILES = [CARAVAN, CAR]
LOADS = [800.0, 2000.0, 3700.0, 5500.0, 7800.0]


def tno_style(tir):
    """The same tyre written TNO style: mu_y = PDY1 + PDY2 dfz positive."""
    return tir.with_values(PDY1=-tir.number("PDY1"), PDY2=-tir.number("PDY2"))


# shifts and kappa-induced side force switched on, so that the combined-slip
# normalisations G(.)/G0 and S_Vyk are exercised (all zero in the book set)
SHIFTED = dict(PHX1=0.002, PHY1=0.003, PVY1=0.02, PVX1=0.01, RHX1=0.01,
               RHY1=0.01, RHY2=0.005, RVY1=0.05, RVY4=3.0, RVY5=1.9, RVY6=10.0,
               QHZ1=0.002, PKY6=-0.9, PVY3=-0.2, QBZ10=0.3)


def fd_slope(f, x, h):
    return (f(x + h) - f(x - h)) / (2.0 * h)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
@pytest.mark.parametrize("fz", LOADS)
def test_cornering_stiffness_analytic_and_numeric(path, fz):
    tir = read_tir(path)
    tyre = MagicFormulaTyre(tir)
    fnom = tir.number("FNOMIN")
    # MF 6.1 eq. 4.E25 at gamma = 0, nominal pressure, LFZO = LKY = 1
    ky = -tir.number("PKY1") * fnom * math.sin(
        tir.number("PKY4") * math.atan(fz / (tir.number("PKY2") * fnom)))
    num = -fd_slope(lambda a: tyre.forces(fz, 0.0, a, 0.0)[1], 0.0, 1e-5)
    assert num == pytest.approx(ky, rel=1e-6)
    assert tyre.cornering_stiffness(fz) == pytest.approx(ky, rel=1e-9)


@pytest.mark.parametrize("gamma", [-0.06, 0.04])
def test_cornering_stiffness_with_camber_and_shifts_matches_slope(gamma):
    # the analytic slope must include camber (PKY3) and the horizontal shifts
    tyre = MagicFormulaTyre(read_tir(CARAVAN).with_values(**SHIFTED))
    for fz in LOADS:
        num = -fd_slope(lambda a: tyre.pure_lateral(fz, a, gamma), 0.0, 1e-5)
        assert tyre.cornering_stiffness(fz, gamma) == pytest.approx(num, rel=1e-6)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_longitudinal_stiffness(path):
    tir = read_tir(path)
    tyre = MagicFormulaTyre(tir)
    for fz in LOADS:
        kx = tir.number("PKX1") * fz          # PKX2 = PKX3 = 0 in the stand-ins
        num = fd_slope(lambda k: tyre.forces(fz, k, 0.0, 0.0)[0], 0.0, 1e-6)
        assert num == pytest.approx(kx, rel=1e-6)
        assert tyre.longitudinal_stiffness(fz) == pytest.approx(kx, rel=1e-9)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
@pytest.mark.parametrize("fz", [1500.0, 3700.0, 6000.0])
def test_peaks_equal_D(path, fz):
    tir = read_tir(path)
    tyre = MagicFormulaTyre(tir)
    dfz = (fz - tir.number("FNOMIN")) / tir.number("FNOMIN")
    dy = abs(tir.number("PDY1") + tir.number("PDY2") * dfz) * fz
    dx = abs(tir.number("PDX1") + tir.number("PDX2") * dfz) * fz
    n = 6000
    fy_peak = max(abs(tyre.forces(fz, 0.0, 0.6 * i / n, 0.0)[1]) for i in range(n + 1))
    fx_peak = max(abs(tyre.forces(fz, 0.8 * i / n, 0.0, 0.0)[0]) for i in range(n + 1))
    # sampled every 1e-4 rad / 1.3e-4 of slip: the flat top is found to better than 1e-4
    assert fy_peak == pytest.approx(dy, rel=1e-4)
    assert fx_peak == pytest.approx(dx, rel=1e-4)
    # the sine never exceeds 1: D is an upper bound, not just a level
    assert fy_peak <= dy * (1 + 1e-12) and fx_peak <= dx * (1 + 1e-12)
    mux, muy = tyre.friction_coefficients(fz)
    assert (mux * fz, muy * fz) == pytest.approx((dx, dy), rel=1e-12)


@pytest.mark.parametrize("changes", [{}, SHIFTED], ids=["book", "shifted"])
def test_combined_reduces_to_pure_at_zero_cross_slip(changes):
    tyre = MagicFormulaTyre(read_tir(CARAVAN).with_values(**changes))
    for fz in LOADS:
        for gamma in (-0.05, 0.0, 0.03):
            for alpha in (-0.3, -0.04, 0.0, 0.01, 0.12):
                fy = tyre.forces(fz, 0.0, alpha, gamma)[1]
                assert fy == pytest.approx(tyre.pure_lateral(fz, alpha, gamma),
                                           rel=1e-12, abs=1e-9)
            for kappa in (-0.5, -0.05, 0.0, 0.02, 0.3):
                fx = tyre.forces(fz, kappa, 0.0, gamma)[0]
                assert fx == pytest.approx(tyre.pure_longitudinal(fz, kappa, gamma),
                                           rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_combined_slip_reduces_lateral_force(path):
    tyre = MagicFormulaTyre.from_tir(path)
    fz = tyre.nominal_load
    mu_max = max(tyre.friction_coefficients(fz))
    for alpha in (0.03, 0.08, 0.2):
        for sign in (1.0, -1.0):          # driving and braking
            prev = abs(tyre.forces(fz, 0.0, alpha, 0.0)[1])
            for i in range(1, 41):
                fx, fy, _ = tyre.forces(fz, sign * 0.02 * i, alpha, 0.0)
                assert abs(fy) < prev
                prev = abs(fy)
                # friction-ellipse-like: the resultant stays within the larger peak
                assert math.hypot(fx, fy) <= mu_max * fz * (1 + 1e-9)
            assert prev < 0.5 * abs(tyre.forces(fz, 0.0, alpha, 0.0)[1])
    # and longitudinal force drops with slip angle
    fx0 = tyre.forces(fz, 0.05, 0.0, 0.0)[0]
    assert tyre.forces(fz, 0.05, 0.1, 0.0)[0] < 0.9 * fx0


def test_scaling_lky_scales_cornering_stiffness_only():
    base = MagicFormulaTyre.from_tir(CARAVAN)
    soft = MagicFormulaTyre.from_tir(CARAVAN, scaling={"LKY": 0.8})
    for fz in LOADS:
        assert soft.cornering_stiffness(fz) == pytest.approx(
            0.8 * base.cornering_stiffness(fz), rel=1e-9)
        num = -fd_slope(lambda a: soft.forces(fz, 0.0, a, 0.0)[1], 0.0, 1e-5)
        assert num == pytest.approx(0.8 * base.cornering_stiffness(fz), rel=1e-6)
        assert soft.friction_coefficients(fz) == base.friction_coefficients(fz)
    # lower stiffness, same friction: the peak is reached later but is as high
    fz = 3700.0
    peak = lambda t: max(abs(t.forces(fz, 0.0, 0.6 * i / 3000, 0.0)[1]) for i in range(3001))
    assert peak(soft) == pytest.approx(peak(base), rel=1e-4)


def test_scaling_multiplies_the_file_factor_and_rejects_unknown_names():
    # a calibrated file factor (LKY = 0.5) composes with a run-time scale: 0.5 x 1.6 = 0.8
    tir = read_tir(CARAVAN).with_values(LKY=0.5)
    half = MagicFormulaTyre(tir)
    scaled = MagicFormulaTyre(tir, scaling={"lky": 1.6})   # case-insensitive
    base = MagicFormulaTyre.from_tir(CARAVAN)
    assert half.cornering_stiffness(3000.0) == pytest.approx(0.5 * base.cornering_stiffness(3000.0))
    assert scaled.cornering_stiffness(3000.0) == pytest.approx(0.8 * base.cornering_stiffness(3000.0))
    with pytest.raises(ValueError, match="LKYY"):
        MagicFormulaTyre.from_tir(CARAVAN, scaling={"LKYY": 0.8})


@pytest.mark.parametrize("style", ["book", "tno"])
def test_sae_signs_for_both_file_styles(style):
    tir = read_tir(CARAVAN)
    assert tir.number("PDY1") < 0 and tir.number("PKY1") < 0      # book style
    if style == "tno":
        tir = tno_style(tir)                                       # PDY1 > 0, PKY1 < 0
    tyre = MagicFormulaTyre(tir)
    for fz in (1000.0, 3700.0, 7000.0):
        for gamma in (-0.05, 0.0, 0.05):
            for alpha in (0.001, 0.02, 0.1, 0.4):
                assert tyre.forces(fz, 0.0, alpha, gamma)[1] < 0.0   # to the left
                assert tyre.forces(fz, 0.0, -alpha, gamma)[1] > 0.0
                assert tyre.forces(fz, 0.05, alpha, gamma)[1] < 0.0
        assert tyre.forces(fz, 0.05, 0.0, 0.0)[0] > 0.0             # driving
        assert tyre.forces(fz, -0.05, 0.0, 0.0)[0] < 0.0            # braking
        assert tyre.cornering_stiffness(fz) > 0.0
        assert tyre.longitudinal_stiffness(fz) > 0.0


def test_both_file_styles_give_the_same_lateral_force():
    # Dy sin(C atan(By x)) is unchanged when D and B = K/(C D) both flip sign
    book = MagicFormulaTyre.from_tir(CARAVAN)
    tir = read_tir(CARAVAN)
    tno = MagicFormulaTyre(tno_style(tir))
    for alpha in (-0.2, 0.01, 0.15):
        assert tno.forces(3000.0, 0.03, alpha, 0.02) == pytest.approx(
            book.forces(3000.0, 0.03, alpha, 0.02), rel=1e-12)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_aligning_moment_sign_and_pneumatic_trail(path):
    """Free rolling, small positive alpha (wheel moving to its right): F_y
    points left and acts a pneumatic trail t > 0 behind the contact centre.
    Moment about z-down of F = (0, F_y) at (-t, 0): M_z = -t F_y > 0, i.e.
    the tyre turns the wheel nose-right, toward its velocity."""
    tir = read_tir(path)
    tyre = MagicFormulaTyre(tir)
    fz = tyre.nominal_load
    for alpha in (0.002, 0.01, 0.03):
        _, fy, mz = tyre.forces(fz, 0.0, alpha, 0.0)
        assert fy < 0.0 and mz > 0.0
        # odd part of M_z over odd part of F_y is the trail (M_zr is even)
        _, fy_m, mz_m = tyre.forces(fz, 0.0, -alpha, 0.0)
        assert mz - mz_m > 0.0
    alpha = 0.002
    _, fy, mz = tyre.forces(fz, 0.0, alpha, 0.0)
    _, fy_m, mz_m = tyre.forces(fz, 0.0, -alpha, 0.0)
    trail = -(mz - mz_m) / (fy - fy_m)
    # at alpha -> 0 the trail is D_t = R0 (QDZ1 + QDZ2 dfz) Fz/FNOMIN (4.E42)
    t0 = tir.number("UNLOADED_RADIUS") * tir.number("QDZ1")
    assert trail == pytest.approx(t0, rel=2e-3)
    # the trail collapses toward the peak of F_y (sliding spreads backwards)
    _, fy, mz = tyre.forces(fz, 0.0, 0.25, 0.0)
    _, fy_m, mz_m = tyre.forces(fz, 0.0, -0.25, 0.0)
    assert -(mz - mz_m) / (fy - fy_m) < 0.5 * t0


def test_combined_aligning_moment_includes_s_fx():
    # with SSZ1 > 0, driving force adds s*F_x (ISO) i.e. -s*F_x in SAE
    tir = read_tir(CARAVAN)
    on = MagicFormulaTyre(tir)
    off = MagicFormulaTyre(tir.with_values(SSZ1=0.0))
    fz, kappa = 3700.0, 0.05
    fx, _, mz_on = on.forces(fz, kappa, 0.0, 0.0)
    mz_off = off.forces(fz, kappa, 0.0, 0.0)[2]
    s = tir.number("SSZ1") * tir.number("UNLOADED_RADIUS")
    assert mz_on - mz_off == pytest.approx(-s * fx, rel=1e-9)


def test_zero_and_negative_load_give_zero():
    for path in FILES:
        tyre = MagicFormulaTyre.from_tir(path)
        for fz in (0.0, -50.0):
            assert tyre.forces(fz, 0.1, 0.1, 0.05) == (0.0, 0.0, 0.0)
            assert tyre.pure_lateral(fz, 0.1) == 0.0
            assert tyre.pure_longitudinal(fz, 0.1) == 0.0
            assert tyre.cornering_stiffness(fz) == 0.0
        # and the forces vanish continuously as the wheel unloads
        fx, fy, mz = tyre.forces(1e-3, 0.1, 0.1, 0.05)
        assert abs(fx) < 2e-3 and abs(fy) < 2e-3 and abs(mz) < 1e-3


def test_properties_and_return_types():
    tyre = MagicFormulaTyre.from_tir(CARAVAN)
    assert tyre.unloaded_radius == 0.300
    assert tyre.vertical_stiffness == 130000.0
    assert tyre.nominal_load == 3700.0
    car = MagicFormulaTyre.from_tir(CAR)
    assert (car.unloaded_radius, car.vertical_stiffness, car.nominal_load) == (0.298, 184000.0, 3900.0)
    out = tyre.forces(3000, 0, 0, 0)
    assert isinstance(out, tuple) and all(type(v) is float for v in out)


def test_pressure_terms_vanish_at_nominal_and_act_otherwise():
    tir = read_tir(CARAVAN).with_values(PPY1=-0.5, PPY3=0.3)
    at_nominal = MagicFormulaTyre(tir)
    base = MagicFormulaTyre.from_tir(CARAVAN)
    assert at_nominal.cornering_stiffness(3000.0) == base.cornering_stiffness(3000.0)
    low = MagicFormulaTyre(tir.with_values(INFLPRES=0.8 * tir.number("NOMPRES")))
    # dpi = -0.2: K_y factor (1 + PPY1 dpi) = 1.1, mu_y factor (1 + PPY3 dpi) = 0.94
    assert low.cornering_stiffness(3000.0) == pytest.approx(1.1 * base.cornering_stiffness(3000.0), rel=1e-6)
    assert low.friction_coefficients(3000.0)[1] == pytest.approx(0.94 * base.friction_coefficients(3000.0)[1])


def test_camber_thrust_direction_survives_the_iso_to_sae_conversion():
    """gamma > 0 tilts the wheel top to its right in both ISO and SAE. A TNO
    camber stiffness PKY6 < 0 gives F_y,ISO < 0 (to the right, y left), so
    the SAE force must be positive (to the right, toward the lean)."""
    tyre = MagicFormulaTyre(read_tir(CARAVAN).with_values(PKY6=-0.9))
    for fz in (2000.0, 3700.0, 6000.0):
        assert tyre.forces(fz, 0.0, 0.0, 0.05)[1] > 0.0
        assert tyre.forces(fz, 0.0, 0.0, -0.05)[1] < 0.0
        # camber thrust ~ K_yg0 gamma* for small gamma (4.E30, via S_Hy)
        assert tyre.forces(fz, 0.0, 0.0, 0.001)[1] == pytest.approx(
            0.9 * fz * math.sin(0.001), rel=1e-3)


def test_finite_and_friction_bounded_over_the_whole_envelope():
    import random
    rng = random.Random(7)
    for path in FILES:
        tyre = MagicFormulaTyre.from_tir(path)
        for _ in range(3000):
            fz = rng.uniform(0.0, 16000.0)
            kappa = rng.choice([rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 3.0), 0.0])
            alpha = rng.uniform(-1.55, 1.55)
            gamma = rng.uniform(-0.2, 0.2)
            fx, fy, mz = tyre.forces(fz, kappa, alpha, gamma)
            assert all(math.isfinite(v) for v in (fx, fy, mz))
            mux, muy = tyre.friction_coefficients(fz, gamma)
            # G <= 1 weightings: neither component exceeds its own peak
            assert abs(fx) <= mux * fz * (1 + 1e-9)
            assert abs(fy) <= muy * fz * (1 + 1e-9)
