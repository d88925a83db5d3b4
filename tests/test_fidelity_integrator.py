"""The integrator probe of docs/validation.md: fixed-step implicit integration of the linearised
combination against its exact (matrix-exponential) impulse response."""
from analysis.fidelity import _implicit_impulse_damping
from analysis.linear import combination, linear_thesis_damping, linearise


def test_backward_euler_damps_with_its_step_and_bdf2_hardly():
    """Backward Euler converges on the exact D as its step shrinks and adds damping as it grows;
    the second-order BDF stays on the exact D at 50 ms (its numerical damping is of order (w h)^3)."""
    lin = linearise(combination(20.0))
    exact = linear_thesis_damping(lin)
    assert abs(_implicit_impulse_damping(lin, 0.002, "bdf1") - exact) < 0.01
    coarse = _implicit_impulse_damping(lin, 0.05, "bdf1")
    assert coarse > exact + 0.05
    assert coarse > _implicit_impulse_damping(lin, 0.01, "bdf1") > exact
    assert abs(_implicit_impulse_damping(lin, 0.05, "bdf2") - exact) < 0.01
