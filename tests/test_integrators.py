"""RK4 sub-steps from the stability limit (vehicle_physics/integrators.py)."""
import math

import numpy as np
import pytest

from vehicle_physics.differences import jacobian
from vehicle_physics.integrators import integrate_rk4, rk4_stability_factor, rk4_stable_step, stable_substep


def test_rk4_stability_boundary_on_the_axes():
    # classical RK4: |R(z)| = 1 at z = -2.7853 on the real axis and z = +-2 sqrt(2) i on the imaginary one
    assert rk4_stable_step([-1.0]) == pytest.approx(2.785293563, rel=1e-8)
    assert rk4_stable_step([10.0j, -10.0j]) == pytest.approx(2.0 * math.sqrt(2.0) / 10.0, rel=1e-6)
    # the stiffest eigenvalue sets the limit; growing and rigid-body modes do not limit it
    assert rk4_stable_step([-1.0, -100.0, 0.0, 0.5]) == pytest.approx(0.02785293563, rel=1e-8)
    assert rk4_stable_step([0.0, 2.0]) == math.inf
    z = -3.0 + 4.0j
    h = rk4_stable_step([z])
    assert rk4_stability_factor(h * z) == pytest.approx(1.0, abs=1e-9)


def _oscillator(omega=400.0, zeta=0.05):
    a = np.array([[0.0, 1.0], [-omega ** 2, -2.0 * zeta * omega]])
    return lambda x: a @ x


def test_stable_substep_keeps_a_stiff_oscillator_bounded_and_the_limit_is_sharp():
    f = _oscillator()
    x0 = np.array([1.0, 0.0])
    limit = stable_substep(f, x0, 1.0, 1.0)
    assert np.linalg.norm(jacobian(f, x0) - np.array([[0.0, 1.0], [-1.6e5, -40.0]])) < 1e-3 * 1.6e5

    def amplitude_after(h_sub):
        return np.abs(integrate_rk4(lambda _t, x: f(x), 0.0, x0, 2.0, h_sub)).max()

    assert amplitude_after(0.98 * limit) < 1.0      # inside: damped out
    assert amplitude_after(1.02 * limit) > 10.0     # outside: grows
    assert stable_substep(f, x0, 0.6, 1.0) == pytest.approx(0.6 * limit)
    assert stable_substep(f, x0, 0.6, 1e-4) == 1e-4   # max_substep caps it


# ----------------------------------------------------------------------------- ROS2 (Rosenbrock-W)
def _ros2(jac, f, x0, t_end, h, method="ros2"):
    from vehicle_physics.integrators import FrozenJacobianRosenbrock
    return FrozenJacobianRosenbrock(jac, method).integrate(f, 0.0, np.asarray(x0, float), t_end, h)


def _slow_fast(t, x):
    """A slow forced nonlinear oscillator (u, v) driven by t, and a stiff variable w relaxing onto u."""
    u, v, w = x
    return np.array([v, -4.0 * u - 0.1 * u ** 3 + math.sin(3.0 * t), -5000.0 * (w - u)])


@pytest.mark.parametrize("method,order", [("ros2", 2.0), ("ros34pw2", 3.0)])
def test_rosenbrock_w_keeps_its_order_with_the_exact_and_with_a_wrong_jacobian(method, order):
    """A W-method: its order whatever the matrix (here the true linear part, and nothing at all)."""
    x0 = [1.0, 0.0, 0.0]
    ref = integrate_rk4(_slow_fast, 0.0, np.array(x0), 1.0, 1e-5)
    j_true = np.array([[0.0, 1.0, 0.0], [-4.0, 0.0, 0.0], [5000.0, 0.0, -5000.0]])
    for jac, steps in ((j_true, (0.04, 0.02, 0.01)), (np.zeros((3, 3)), (2e-4, 1e-4, 5e-5))):
        errs = [np.abs(_ros2(jac, _slow_fast, x0, 1.0, h, method)[:2] - ref[:2]).max() for h in steps]
        orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
        assert np.all((orders > order - 0.25) & (orders < order + 0.5)), (errs, orders)


def test_ros2_is_stable_far_beyond_the_rk4_limit_on_a_stiff_oscillator():
    """The vehicles' wheel-spin mode in miniature: 400 rad/s, RK4 limit ~7 ms; ROS2 with the
    Jacobian at the start damps it at 20 ms, where RK4 blows up."""
    f = _oscillator()
    x0 = np.array([1.0, 0.0])
    jac = jacobian(f, x0)
    assert np.abs(_ros2(jac, lambda _t, x: f(x), x0, 2.0, 0.02)).max() < 1.0
    assert np.abs(_ros2(jac, lambda _t, x: f(x), x0, 2.0, 0.02, "ros34pw2")).max() < 1.0
    assert np.abs(integrate_rk4(lambda _t, x: f(x), 0.0, x0, 2.0, 0.02)).max() > 1e3


def test_ros2_keeps_w_inverse_for_one_substep_size():
    from vehicle_physics.integrators import ROS2_GAMMA, FrozenJacobianRosenbrock
    jac = np.array([[-3.0, 1.0], [0.5, -2.0]])
    r = FrozenJacobianRosenbrock(jac, "ros2")
    w = r.w_inv(0.01)
    assert r.w_inv(0.01) is w
    np.testing.assert_allclose(w @ (np.eye(2) - ROS2_GAMMA * 0.01 * jac), np.eye(2), atol=1e-14)
    assert r.w_inv(0.02) is not w


# ----------------------------------------------------------------------------- stiff modes only
def _with_spectrum(eigenvalues, seed=3):
    """A real matrix with the given spectrum (complex values in conjugate pairs) in a random basis."""
    rng = np.random.default_rng(seed)
    n = len(eigenvalues)
    block = np.zeros((n, n))
    i = 0
    while i < n:
        lam = eigenvalues[i]
        if lam.imag:
            block[i:i + 2, i:i + 2] = [[lam.real, lam.imag], [-lam.imag, lam.real]]
            i += 2
        else:
            block[i, i] = lam.real
            i += 1
    basis = rng.normal(size=(n, n)) + 3.0 * np.eye(n)
    return basis @ block @ np.linalg.inv(basis), basis, block


def test_stiff_modes_keep_exactly_the_stiff_part_and_solve_without_a_factorisation():
    from vehicle_physics.integrators import StiffModes
    spectrum = [complex(-42.0, 466.0), complex(-42.0, -466.0), -225.0 + 0j, -3.0 + 0j,
                complex(-0.5, 6.0), complex(-0.5, -6.0)]
    jac, basis, block = _with_spectrum(spectrum)
    modes = StiffModes.of(jac, 0.01)      # |lambda| h > 1: the pair and -225
    assert sorted(np.round(np.abs(modes.lam), 6)) == [225.0, pytest.approx(467.888, abs=1e-3),
                                                       pytest.approx(467.888, abs=1e-3)]
    stiff_block = block.copy()
    stiff_block[3:, 3:] = 0.0
    expected = basis @ stiff_block @ np.linalg.inv(basis)
    np.testing.assert_allclose(modes.matrix(), expected, atol=1e-9 * np.abs(jac).max())
    v = np.arange(1.0, 7.0)
    np.testing.assert_allclose(modes.times(v), expected @ v, rtol=1e-10, atol=1e-9)
    for c in (0.0, 0.002, 0.0436):
        np.testing.assert_allclose(modes.solver(c)(v), np.linalg.solve(np.eye(6) - c * expected, v),
                                   rtol=1e-10, atol=1e-10)
    # what stays explicit is the rest of the spectrum
    rest = np.linalg.eigvals(jac - modes.matrix())
    assert np.max(np.abs(rest)) == pytest.approx(abs(complex(-0.5, 6.0)), rel=1e-6)


def test_ros34pw2_stiff_keeps_order_3_and_is_stable_far_beyond_the_rk4_limit():
    from vehicle_physics.integrators import FrozenJacobianRosenbrock, StiffModes
    x0 = np.array([1.0, 0.0, 0.0])
    j_true = np.array([[0.0, 1.0, 0.0], [-4.0, 0.0, 0.0], [5000.0, 0.0, -5000.0]])
    ref = integrate_rk4(_slow_fast, 0.0, x0, 1.0, 1e-5)
    errs = []
    for h in (0.04, 0.02, 0.01):     # h * 5000 = 50..200: RK4 would need h < 0.56 ms
        scheme = FrozenJacobianRosenbrock(StiffModes.of(j_true, h), "ros34pw2-stiff")
        errs.append(np.abs(scheme.integrate(_slow_fast, 0.0, x0, 1.0, h)[:2] - ref[:2]).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 2.75) & (orders < 3.5)), (errs, orders)
    with np.errstate(all="ignore"):
        blown = integrate_rk4(_slow_fast, 0.0, x0, 1.0, 0.01)
    assert not np.all(np.abs(blown) < 1e3)     # RK4 at the same step: overflow or nan


def test_ros34pw2_stiff_round_trips_through_plain_data_exactly():
    import json
    from vehicle_physics.integrators import FrozenJacobianRosenbrock, StiffModes
    jac, _, _ = _with_spectrum([complex(-42.0, 466.0), complex(-42.0, -466.0), -2.0 + 0j])
    scheme = FrozenJacobianRosenbrock(StiffModes.of(jac, 0.01), "ros34pw2-stiff")
    again = FrozenJacobianRosenbrock.from_plain(json.loads(json.dumps(scheme.to_plain())))
    f = lambda t, x: jac @ x + np.array([math.sin(t), 0.0, 1.0])
    x0 = np.array([0.3, -0.2, 1.0])
    assert np.array_equal(scheme.integrate(f, 0.0, x0, 0.05, 0.01), again.integrate(f, 0.0, x0, 0.05, 0.01))
    with pytest.raises(ValueError, match="StiffModes"):
        FrozenJacobianRosenbrock(jac, "ros34pw2-stiff")


def test_ros34pw2_stiff_without_a_stiff_mode_round_trips_too():
    """No mode stiff at the sub-step (k = 0): JSON keeps no shape for the empty arrays."""
    import json
    from vehicle_physics.integrators import FrozenJacobianRosenbrock, StiffModes
    jac = np.array([[-1.0, 0.5], [0.0, -2.0]])
    scheme = FrozenJacobianRosenbrock(StiffModes.of(jac, 0.01), "ros34pw2-stiff")
    again = FrozenJacobianRosenbrock.from_plain(json.loads(json.dumps(scheme.to_plain())))
    f = lambda t, x: jac @ x
    x0 = np.array([1.0, -1.0])
    assert np.array_equal(scheme.integrate(f, 0.0, x0, 0.1, 0.01), again.integrate(f, 0.0, x0, 0.1, 0.01))


def test_stiff_modes_never_split_a_cluster_at_the_threshold():
    """At 60 m/s the caravan's lateral tyre-lag decays sit at |lambda| h = 60/0.6 * 0.01 = 1 exactly, where
    round-off in J and J^T may put them on either side of the threshold: they are kept together."""
    from vehicle_physics import caravan as cv
    from vehicle_physics.integrators import StiffModes
    m = cv.CaravanModel(cv.CaravanParameters.baseline())
    x0 = cv.caravan_initial_state(m, 60.0)
    inputs = cv.CaravanInputs(hitch_fz=-m.s.nose_load)
    jac = jacobian(lambda x: cv.caravan_derivatives(x, inputs, m), x0)
    modes = StiffModes.of(jac, 0.01)
    assert modes is not None
    v = np.linspace(-1.0, 1.0, jac.shape[0])
    dense = modes.matrix()
    np.testing.assert_allclose(modes.solver(0.004)(v), np.linalg.solve(np.eye(v.size) - 0.004 * dense, v),
                               rtol=1e-9, atol=1e-9)
