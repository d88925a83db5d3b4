"""The five body rows both vehicles share (vehicle_physics.planar_body), against a dense solve."""
import numpy as np
import pytest

from vehicle_physics.planar_body import solve_body_rows, symmetric_inverse


@pytest.mark.parametrize("seed", range(5))
def test_the_rows_are_solved_as_the_five_by_five_system_they_state(seed):
    """Random masses, couplings and right-hand sides: (du, dq, dl, dp, dr) satisfy
    [M S 0 0 -c phi; S J_y 0 0 0; 0 0 M E S theta; 0 0 E J_x 0; -c phi 0 S theta 0 I_zz] x = b
    to rounding (numpy's dense solve as the reference)."""
    rng = np.random.default_rng(seed)
    m, s, e = rng.uniform(500, 3000), rng.uniform(10, 100), rng.uniform(100, 1500)
    jy, jx, iz = rng.uniform(1000, 3000), e * e / m + rng.uniform(100, 800), rng.uniform(800, 4000)
    c_phi, s_theta = rng.uniform(-60, 60), rng.uniform(-5, 5)
    b = rng.normal(0.0, 2000.0, 5)
    got = solve_body_rows(*symmetric_inverse(m, s, jy), *symmetric_inverse(m, e, jx), iz, c_phi, s_theta, *b)
    a = np.array([[m, s, 0, 0, -c_phi], [s, jy, 0, 0, 0], [0, 0, m, e, s_theta], [0, 0, e, jx, 0],
                  [-c_phi, 0, s_theta, 0, iz]])
    assert np.asarray(got) == pytest.approx(np.linalg.solve(a, b), rel=1e-11, abs=1e-12)


def test_the_symmetric_inverse_is_the_inverse():
    inv = symmetric_inverse(1400.0, 40.3, 2122.6)
    full = np.array([[inv[0], inv[1]], [inv[1], inv[2]]]) @ np.array([[1400.0, 40.3], [40.3, 2122.6]])
    assert full == pytest.approx(np.eye(2), abs=1e-14)
