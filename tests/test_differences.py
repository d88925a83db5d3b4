"""The one finite-difference Jacobian (vehicle_physics.differences): against an analytic one, with
forward differences first order and central ones second order in the step."""
import numpy as np
import pytest

from vehicle_physics.differences import jacobian


def _f(x):
    return np.array([np.sin(x[0]) * x[1], x[0] ** 3 + np.exp(x[1]), 2.0 * x[1]])


def _exact(x):
    return np.array([[np.cos(x[0]) * x[1], np.sin(x[0])], [3 * x[0] ** 2, np.exp(x[1])], [0.0, 2.0]])


@pytest.mark.parametrize("central,order", [(False, 1), (True, 2)])
def test_the_error_falls_with_the_steps_order(central, order):
    x = np.array([0.7, -1.3])
    errors = [np.max(np.abs(jacobian(_f, x, h, central=central) - _exact(x))) for h in (1e-3, 1e-4)]
    assert errors[0] < 1e-2
    assert errors[0] / errors[1] == pytest.approx(10.0 ** order, rel=0.2)


def test_a_given_f0_is_used_and_the_scale_floors_the_step():
    x = np.array([0.0, 0.0])          # at 0 the step is rel_step * scale, not 0
    calls = []

    def f(y):
        calls.append(y.copy())
        return _f(y)
    jac = jacobian(f, x, 1e-6, scale=np.array([100.0, 1.0]), f0=_f(x))
    assert len(calls) == 2                                  # f(x) not evaluated again
    assert calls[0][0] == pytest.approx(1e-4) and calls[1][1] == pytest.approx(1e-6)
    np.testing.assert_allclose(jac, _exact(x), atol=1e-3)


def test_the_step_actually_taken_divides():
    # far from 0 the asked step does not survive rounding (here 1.0e-7 becomes 1.04e-7); 2 y is
    # evaluated exactly, so dividing by the step taken gives its slope exactly, the asked one 4 % off
    x = np.array([1e8 + 0.1])
    assert jacobian(lambda y: 2.0 * y, x, 1e-15)[0, 0] == 2.0
    assert jacobian(lambda y: 2.0 * y, x, 1e-15, central=True)[0, 0] == 2.0
