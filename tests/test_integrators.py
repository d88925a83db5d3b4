"""RK4 sub-steps from the stability limit (vehicle_physics/integrators.py)."""
import math

import numpy as np
import pytest

from vehicle_physics.integrators import (integrate_rk4, jacobian, rk4_stability_factor, rk4_stable_step,
                                         stable_substep)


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
