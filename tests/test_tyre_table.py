"""TableTyre: interpolation accuracy, Bakker combined slip, F_x, CSV errors."""

import math
from pathlib import Path

import pytest

from vehicle_physics.tyre import (MagicFormulaTyre, TableFormatError, TableTyre,
                                  load_tyre, read_tir, write_table_csv)

DATA = Path(__file__).resolve().parents[1] / "vehicle_physics" / "data" / "tyres"
CARAVAN = DATA / "caravan_165R13_standin.tir"
DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def mf():
    return MagicFormulaTyre.from_tir(CARAVAN)


@pytest.fixture(scope="module")
def mf_camber():
    # camber thrust and a ply-steer shift: F_y(alpha = 0) != 0
    return MagicFormulaTyre(read_tir(CARAVAN).with_values(PKY6=-0.9, PVY3=-0.2, PHY1=0.004))


def grid(df, da, dg):
    fz = [1000.0 + df * i for i in range(round(6000 / df) + 1)]
    al = [-12.0 + da * i for i in range(round(24 / da) + 1)]
    ga = [-6.0 + dg * i for i in range(round(12 / dg) + 1)]
    return fz, al, ga


@pytest.fixture(scope="module")
def tables(mf, tmp_path_factory):
    out = {}
    for name, steps in (("coarse", (1000.0, 2.0, 2.0)), ("fine", (500.0, 1.0, 1.0))):
        path = tmp_path_factory.mktemp("tab") / f"{name}.csv"
        write_table_csv(mf, path, *grid(*steps), comment="sampled from the MF stand-in")
        out[name] = (TableTyre(path), steps)
    return out


def test_reproduces_mf_at_grid_nodes(mf, tables):
    table = tables["coarse"][0]
    for fz in (1000.0, 4000.0, 7000.0):
        for a in (-12.0, -2.0, 0.0, 6.0):
            for g in (-6.0, 0.0, 4.0):
                fy, mz = table.pure_lateral_and_moment(fz, a * DEG, g * DEG)
                _, fy_mf, mz_mf = mf.forces(fz, 0.0, a * DEG, g * DEG)
                assert (fy, mz) == pytest.approx((fy_mf, mz_mf), rel=1e-12, abs=1e-9)


def test_off_grid_error_is_second_order_and_within_bound(mf, tables):
    """Linear interpolation at relative position theta in a cell of width h
    errs by at most theta (1 - theta) h^2/2 max|f''|; the trilinear error is
    at most the sum over the three axes (each interpolation is a convex
    combination). At theta = 1/3 in every axis that is h^2/9 max|f_ii|
    summed, and halving h divides the error by 4 (the test points sit at
    theta = 1/3 of the coarse cells, i.e. theta = 2/3 of the fine ones, so
    theta (1 - theta) is the same on both grids)."""
    coarse, (df, da, dg) = tables["coarse"]
    fine, _ = tables["fine"]
    pts = [(1000.0 + df * (i + 1 / 3), -12.0 + da * (j + 1 / 3), -6.0 + dg * (k + 1 / 3))
           for i in range(6) for j in range(12) for k in range(6)]

    def f(q, fz, a, g):
        return mf.forces(fz, 0.0, a * DEG, g * DEG)[q + 1]

    # max |second derivative| per axis, central differences on a dense
    # sample of cell-interior points (none within a step of the gamma = 0
    # kink of the MF's |gamma| terms, which are grid nodes)
    dense = [(1000.0 + 500.0 * (i + 1 / 3), -12.0 + 0.25 * (j + 1 / 3), -6.0 + 1.0 * (k + 1 / 3))
             for i in range(12) for j in range(96) for k in range(12)]
    for q in (0, 1):                         # F_y, M_z
        m = [0.0, 0.0, 0.0]
        for fz, a, g in dense:
            c = f(q, fz, a, g)
            m[0] = max(m[0], abs(f(q, fz + 10.0, a, g) - 2 * c + f(q, fz - 10.0, a, g)) / 100.0)
            m[1] = max(m[1], abs(f(q, fz, a + 0.01, g) - 2 * c + f(q, fz, a - 0.01, g)) / 1e-4)
            m[2] = max(m[2], abs(f(q, fz, a, g + 0.01) - 2 * c + f(q, fz, a, g - 0.01)) / 1e-4)
        bound = sum(h * h / 9.0 * mi for h, mi in zip((df, da, dg), m))
        err_c = max(abs(coarse.pure_lateral_and_moment(fz, a * DEG, g * DEG)[q] - f(q, fz, a, g))
                    for fz, a, g in pts)
        err_f = max(abs(fine.pure_lateral_and_moment(fz, a * DEG, g * DEG)[q] - f(q, fz, a, g))
                    for fz, a, g in pts)
        assert err_c <= bound
        assert 3.0 < err_c / err_f < 5.0


def test_cornering_stiffness_converges_to_mf(mf, tmp_path):
    # the central slope over +-h sees only the odd part K h + c3 h^3 + ...:
    # error c3 h^2 (+ O(h^4)), so 4x smaller at h/2
    errs = []
    for h in (0.5, 0.25):
        path = tmp_path / f"h{h}.csv"
        write_table_csv(mf, path, [2000.0, 4000.0, 6000.0], [-h, 0.0, h], [0.0])
        t = TableTyre(path)
        errs.append([t.cornering_stiffness(fz) - mf.cornering_stiffness(fz)
                     for fz in (2000.0, 4000.0, 6000.0)])
    for e_c, e_f in zip(*errs):
        assert 3.8 < e_c / e_f < 4.2


def test_clamped_at_edges_and_linear_to_zero_load(tables):
    table = tables["coarse"][0]
    assert table.pure_lateral(4000.0, 30 * DEG) == table.pure_lateral(4000.0, 12 * DEG)
    assert table.pure_lateral(9000.0, 5 * DEG) == table.pure_lateral(7000.0, 5 * DEG)
    assert table.pure_lateral(4000.0, 5 * DEG, 10 * DEG) == table.pure_lateral(4000.0, 5 * DEG, 6 * DEG)
    low = table.pure_lateral_and_moment(1000.0, 5 * DEG, 1 * DEG)
    for share in (0.5, 0.1):
        assert table.pure_lateral_and_moment(share * 1000.0, 5 * DEG, 1 * DEG) == pytest.approx(
            (share * low[0], share * low[1]), rel=1e-12)
    assert table.forces(0.0, 0.1, 0.1, 0.0) == (0.0, 0.0, 0.0)
    assert table.forces(-1.0, 0.1, 0.1, 0.0) == (0.0, 0.0, 0.0)
    fx, fy, mz = table.forces(1e-3, 0.1, 0.1, 0.0)
    assert abs(fx) < 2e-3 and abs(fy) < 2e-3 and abs(mz) < 1e-3


def test_signs_follow_sae(tables):
    table = tables["coarse"][0]
    assert table.forces(3700.0, 0.0, 0.05, 0.0)[1] < 0.0
    assert table.forces(3700.0, 0.0, 0.01, 0.0)[2] > 0.0     # trail as in the MF
    assert table.forces(3700.0, 0.05, 0.0, 0.0)[0] > 0.0
    assert table.forces(3700.0, -0.05, 0.0, 0.0)[0] < 0.0


@pytest.fixture(scope="module")
def camber_table(mf_camber, tmp_path_factory):
    path = tmp_path_factory.mktemp("tab") / "camber.csv"
    write_table_csv(mf_camber, path, [1000, 3000, 5000, 7000], range(-19, 20), range(-6, 7, 2))
    return TableTyre(path)


def test_bakker_reduces_to_pure_lateral_at_zero_kappa(camber_table):
    t = camber_table
    for fz in (600.0, 2500.0, 3700.0, 6000.0):
        for g in (-5.0, -1.3, 0.0, 3.0):
            for a in (-15.0, -4.4, -0.3, 0.0, 0.7, 2.5, 11.0):
                _, fy, mz = t.forces(fz, 0.0, a * DEG, g * DEG)
                assert (fy, mz) == pytest.approx(
                    t.pure_lateral_and_moment(fz, a * DEG, g * DEG), rel=1e-9, abs=1e-9)
                assert t.forces(fz, 0.0, a * DEG, g * DEG)[0] == 0.0


def test_bakker_reduces_to_pure_longitudinal_at_zero_lateral_slip(tables):
    # a tyre without shifts has F_y(alpha = 0) = 0, so alpha = 0 is zero lateral slip
    t = tables["coarse"][0]
    for fz in (800.0, 3700.0, 6500.0):
        for kappa in (-1.0, -0.5, -0.08, -0.01, 0.004, 0.05, 0.2, 1.5):
            fx, fy, mz = t.forces(fz, kappa, 0.0, 0.0)
            assert fx == pytest.approx(t.pure_longitudinal(fz, kappa), rel=1e-12)
            assert fy == 0.0


def test_longitudinal_function_slope_and_peak(tables):
    t = TableTyre(tables["coarse"][0].path, cx_per_load=25.0, mu_x=1.1, mu_x_per_load=-2e-5)
    for fz in (1000.0, 3700.0, 6000.0):
        h = 1e-6
        slope = (t.pure_longitudinal(fz, h) - t.pure_longitudinal(fz, -h)) / (2 * h)
        assert slope == pytest.approx(25.0 * fz, rel=1e-8)
        assert t.longitudinal_stiffness(fz) == 25.0 * fz
        peak = max(abs(t.pure_longitudinal(fz, i / 4000)) for i in range(4001))
        assert peak == pytest.approx((1.1 - 2e-5 * fz) * fz, rel=1e-6)


def test_bakker_combined_slip_trends(camber_table):
    """|F_y| = sigma_y F(atan sigma)/sigma with sigma >= sigma_y(kappa=0) =
    tan(alpha - alpha_0) and F(atan s)/s non-increasing for a concave
    characteristic, so |F_y(kappa)| <= |F_y(0)|/(1 + kappa): under driving
    it must fall; under light braking it may rise by at most 1/(1 + kappa)
    (the brush-model effect of theoretical slip)."""
    t = camber_table
    fz = 3700.0
    for a in (2.0, 6.0):
        f0 = abs(t.forces(fz, 0.0, a * DEG, 0.0)[1])
        prev = f0
        for i in range(1, 30):
            kappa = 0.02 * i
            fy = abs(t.forces(fz, kappa, a * DEG, 0.0)[1])
            assert fy < prev
            prev = fy
            fy_b = abs(t.forces(fz, -kappa, a * DEG, 0.0)[1])
            assert fy_b <= f0 / (1.0 - kappa) * (1 + 1e-12)
            if kappa >= 0.06:
                assert fy_b < f0
        assert prev < 0.25 * f0
    # longitudinal force also falls with slip angle
    fx0 = t.forces(fz, -0.05, 0.0, 0.0)[0]
    assert abs(t.forces(fz, -0.05, 8 * DEG, 0.0)[0]) < abs(fx0)
    # locked wheel sliding forward-right: both components oppose the sliding
    # (Bakker's weighting keeps the quadrant; the angle follows the slip
    # direction only where the pure-slip curves coincide, which they do not)
    fx, fy, _ = t.forces(fz, -1.0, 5 * DEG, 0.0)
    assert fx < 0.0 and fy < 0.0
    assert t.forces(fz, -1.0, -5 * DEG, 0.0)[1] > 0.0


def test_no_jump_near_zero_slip_with_camber_thrust(camber_table):
    t = camber_table
    fz, g = 3700.0, 4.0 * DEG
    thrust = t.forces(fz, 0.0, 0.0, g)[1]
    assert abs(thrust) > 100.0          # there is camber thrust to lose
    for kappa in (1e-7, -1e-7, 1e-5):
        assert t.forces(fz, kappa, 0.0, g)[1] == pytest.approx(thrust, abs=0.5)


def test_lateral_scale_multiplies_fy_and_mz(tables):
    base = tables["coarse"][0]
    soft = load_tyre(base.path, lateral_scale=0.8)
    assert isinstance(soft, TableTyre)
    assert soft.cornering_stiffness(3000.0) == pytest.approx(0.8 * base.cornering_stiffness(3000.0))
    _, fy, mz = base.forces(3000.0, 0.0, 3 * DEG, 1 * DEG)
    assert soft.forces(3000.0, 0.0, 3 * DEG, 1 * DEG)[1:] == pytest.approx((0.8 * fy, 0.8 * mz))


# ---------------------------------------------------------------- errors
HEADER = "fz_N,alpha_deg,gamma_deg,fy_N,mz_Nm\n"
GOOD_ROWS = ["1000,-1,0,100,-1", "1000,1,0,-100,1", "2000,-1,0,200,-2", "2000,1,0,-200,2"]


def write(tmp_path, text, name="tab.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_good_small_table_any_row_order_and_comments(tmp_path):
    t = TableTyre(write(tmp_path, "# comment\n" + HEADER + "\n".join(reversed(GOOD_ROWS)) + "\n"))
    assert t.fz_values == [1000.0, 2000.0] and t.alpha_deg_values == [-1.0, 1.0]
    assert t.pure_lateral(1500.0, 0.0) == 0.0
    assert t.cornering_stiffness(1500.0) == pytest.approx(150.0 / DEG)


def test_non_numeric_value_names_file_and_line(tmp_path):
    rows = GOOD_ROWS[:2] + ["2000,-1,0,abc,-2"] + GOOD_ROWS[3:]
    with pytest.raises(TableFormatError, match=r"tab.csv line 5: non-numeric value 'abc'"):
        TableTyre(write(tmp_path, "# c\n" + HEADER + "\n".join(rows)))


def test_missing_column_names_column_and_line(tmp_path):
    text = "# c\nfz_N,alpha_deg,gamma_deg,fy_N\n1000,1,0,1\n"
    with pytest.raises(TableFormatError, match=r"tab.csv line 2: missing column\(s\) mz_Nm"):
        TableTyre(write(tmp_path, text))


def test_wrong_number_of_values_names_line(tmp_path):
    with pytest.raises(TableFormatError, match=r"tab.csv line 3: expected 5 values, got 4"):
        TableTyre(write(tmp_path, HEADER + GOOD_ROWS[0] + "\n1000,1,0,-100\n"))


def test_non_rectangular_grid(tmp_path):
    with pytest.raises(TableFormatError, match=r"not rectangular.*fz=2000.0, alpha=1.0"):
        TableTyre(write(tmp_path, HEADER + "\n".join(GOOD_ROWS[:3])))
    with pytest.raises(TableFormatError, match=r"line 6: duplicate grid point.*line 2"):
        TableTyre(write(tmp_path, HEADER + "\n".join(GOOD_ROWS + [GOOD_ROWS[0]])))


def test_missing_csv_file(tmp_path):
    with pytest.raises(TableFormatError, match="absent.csv"):
        load_tyre(tmp_path / "absent.csv")
