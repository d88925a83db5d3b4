"""The Magic Formula's load, camber and pressure dependences and its digressive friction scaling,
against the book's equations (Pacejka, 3rd ed., 4.E1-4.E30) at chosen points, with the coefficients
that both stand-in files leave at zero given values. Found needed by the sign-flip sweep
(scripts/sign_mutants.py): a flipped sign in any term of a zero coefficient passed every test,
and a user's own .tir file carries such terms."""
import math

import pytest

from vehicle_physics.tyre import MagicFormulaTyre, read_tir
from vehicle_physics.parameters import data_file

TIR = read_tir(data_file("tyres/caravan_165R13_standin.tir"))
FZ0 = TIR.number("FNOMIN")
LOW = 0.8           # inflation pressure over the nominal one: dpi = -0.2
DPI = LOW - 1.0
FULL = dict(PDX2=-0.05, PDX3=2.0, PKX2=-1.5, PKX3=0.4, PHX2=0.002, PPX1=-0.3, PPX2=0.4, PPX3=0.2, PPX4=0.5,
            PPY2=0.6, PPY3=0.25, PPY4=0.7, PPY5=-0.4, PKY6=-0.9, PKY7=0.3, PDY2=0.145)


def _tyre(scaling=None, pressure=1.0, **values):
    tir = TIR.with_values(**{**FULL, **values})
    if pressure != 1.0:
        tir = tir.with_values(INFLPRES=pressure * tir.number("NOMPRES"))
    return MagicFormulaTyre(tir, scaling)


@pytest.mark.parametrize("fz,gamma", [(FZ0, 0.0), (1.5 * FZ0, 0.05), (0.6 * FZ0, -0.08)])
def test_peak_friction_follows_load_camber_and_pressure(fz, gamma):
    """mu_x = (PDX1 + PDX2 dfz)(1 - PDX3 gamma*^2)(1 + PPX3 dpi + PPX4 dpi^2) (4.E13) and mu_y =
    (PDY1 + PDY2 dfz)(1 - PDY3 gamma*^2)(1 + PPY3 dpi + PPY4 dpi^2) (4.E23)."""
    dfz = fz / FZ0 - 1.0
    g2 = math.sin(gamma) ** 2
    mux, muy = _tyre(pressure=LOW).friction_coefficients(fz, gamma)
    want_x = (TIR.number("PDX1") + FULL["PDX2"] * dfz) * (1.0 - FULL["PDX3"] * g2) \
        * (1.0 + FULL["PPX3"] * DPI + FULL["PPX4"] * DPI ** 2)
    want_y = (TIR.number("PDY1") + FULL["PDY2"] * dfz) * (1.0 - TIR.number("PDY3") * g2) \
        * (1.0 + FULL["PPY3"] * DPI + FULL["PPY4"] * DPI ** 2)
    assert mux == pytest.approx(abs(want_x), rel=1e-12) and muy == pytest.approx(abs(want_y), rel=1e-12)


@pytest.mark.parametrize("fz", [0.6 * FZ0, 1.4 * FZ0])
def test_longitudinal_stiffness_follows_load_and_pressure(fz):
    """K_xk = F_z (PKX1 + PKX2 dfz) exp(PKX3 dfz)(1 + PPX1 dpi + PPX2 dpi^2) (4.E15)."""
    dfz = fz / FZ0 - 1.0
    want = fz * (TIR.number("PKX1") + FULL["PKX2"] * dfz) * math.exp(FULL["PKX3"] * dfz) \
        * (1.0 + FULL["PPX1"] * DPI + FULL["PPX2"] * DPI ** 2)
    # (the slope at zero slip is K_xk where no horizontal shift moves the curve)
    assert _tyre(pressure=LOW, PHX2=0.0).longitudinal_stiffness(fz) == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize("fz", [0.6 * FZ0, 1.4 * FZ0])
def test_cornering_stiffness_follows_pressure(fz):
    """K_ya = PKY1 F_z0 (1 + PPY1 dpi) sin(PKY4 atan(F_z / (PKY2 (1 + PPY2 dpi) F_z0))) at gamma = 0 (4.E25)."""
    want = -TIR.number("PKY1") * FZ0 * math.sin(
        TIR.number("PKY4") * math.atan(fz / (TIR.number("PKY2") * (1.0 + FULL["PPY2"] * DPI) * FZ0)))
    assert _tyre(pressure=LOW).cornering_stiffness(fz) == pytest.approx(want, rel=1e-6)


def test_camber_thrust_follows_load_and_pressure():
    """K_yg0 = F_z (PKY6 + PKY7 dfz)(1 + PPY5 dpi) (4.E30): the side force of a small camber alone,
    towards the lean (SAE)."""
    fz, gamma = 1.4 * FZ0, 0.001
    dfz = fz / FZ0 - 1.0
    want = -fz * (FULL["PKY6"] + FULL["PKY7"] * dfz) * (1.0 + FULL["PPY5"] * DPI) * math.sin(gamma)
    assert _tyre(pressure=LOW).forces(fz, 0.0, 0.0, gamma)[1] == pytest.approx(want, rel=2e-3)


def test_the_longitudinal_force_vanishes_at_the_shifted_slip():
    """S_Hx = PHX1 + PHX2 dfz (4.E17): without a vertical shift F_x is zero at kappa = -S_Hx."""
    tyre = _tyre(PHX1=0.003)
    for fz in (0.6 * FZ0, 1.4 * FZ0):
        kappa = -(0.003 + FULL["PHX2"] * (fz / FZ0 - 1.0))
        assert abs(tyre.forces(fz, kappa, 0.0, 0.0)[0]) < 1e-9 * fz
        assert abs(tyre.forces(fz, 0.0, 0.0, 0.0)[0]) > 1.0


@pytest.mark.parametrize("scale", [1.0, 0.5, 1.6])
def test_the_vertical_shifts_scale_with_the_digressive_friction_factor(scale):
    """At zero slip the force is its vertical shift, S_Vx = F_z PVX1 LMUX' and S_Vy = F_z PVY1 LMUY'
    with LMU' = 10 LMU / (1 + 9 LMU) (4.E8): equal to the scale at 1, digressive away from it."""
    tyre = _tyre({"LMUX": scale, "LMUY": scale}, PVX1=0.02, PVY1=0.03, PDX3=0.0, PKY6=0.0)
    digressive = 10.0 * scale / (1.0 + 9.0 * scale)
    fx, fy, _ = tyre.forces(FZ0, 0.0, 0.0, 0.0)
    assert fx == pytest.approx(FZ0 * 0.02 * digressive, rel=1e-9)
    assert fy == pytest.approx(-FZ0 * 0.03 * digressive, rel=1e-9)        # ISO's +y is SAE's -y


@pytest.mark.parametrize("fz", [0.6 * FZ0, 1.4 * FZ0])
def test_the_pure_slip_forces_are_the_combined_ones_without_the_other_slip(fz):
    """pure_longitudinal at alpha = 0 and pure_lateral at kappa = 0 are what forces() gives there
    (G = 1), for a tyre whose every term acts (the full-coefficient golden tyre)."""
    from golden_derivatives import full_coefficient_tyre
    tyre = full_coefficient_tyre()
    for kappa, gamma in ((0.05, 0.0), (-0.12, 0.04)):
        assert tyre.pure_longitudinal(fz, kappa, gamma) == pytest.approx(tyre.forces(fz, kappa, 0.0, gamma)[0],
                                                                          rel=1e-12)
    for alpha, gamma in ((0.04, 0.0), (-0.09, -0.05)):
        assert tyre.pure_lateral(fz, alpha, gamma) == pytest.approx(tyre.forces(fz, 0.0, alpha, gamma)[1], rel=1e-12)
