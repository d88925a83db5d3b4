"""The car's and caravan's derivative vectors at fixed states, pinned (tests/golden_derivatives.py)."""
import json

import numpy as np
import pytest

from golden_derivatives import GOLDEN, TYRE_GOLDEN, car_cases, caravan_cases, tyre_cases

STORED = json.loads(GOLDEN.read_text())
CASES = list(caravan_cases()) + list(car_cases())


def test_every_golden_case_is_computed():
    assert sorted(STORED) == sorted(case[0] for case in CASES)


@pytest.mark.parametrize("name,x,dx,rhs", CASES, ids=[c[0] for c in CASES])
def test_derivative_vector_matches_golden(name, x, dx, rhs):
    want = np.asarray(STORED[name])
    # every entry of the state's derivative to 1e-12 of its own size (or of the vector's)
    tol = 1e-12 * np.maximum(np.abs(want), 1e-3 * np.max(np.abs(want)))
    bad = np.nonzero(np.abs(dx - want) > tol)[0]
    assert bad.size == 0, f"{name}: entries {bad.tolist()} moved (regenerate only for a deliberate change)"


@pytest.mark.parametrize("name,x,dx,rhs", CASES, ids=[c[0] for c in CASES])
def test_golden_states_excite_every_rate(name, x, dx, rhs):
    # the body rates (u, v, r, q, p, w) must all be non-zero, or a sign there could hide
    idx = [3, 4, 5, 7, 9, 11]
    assert np.all(np.abs(dx[idx]) > 1e-6)



@pytest.mark.parametrize("name,x,dx,rhs", CASES, ids=[c[0] for c in CASES])
def test_outputs_skip_only_the_lag_rates(name, x, dx, rhs):
    """The outputs' derivative call (lag_rates=False, no Magic Formula) gives the same body and
    wheel rates as the full one, and leaves only the tyre lag rates out."""
    from golden_derivatives import cr, cv
    first_lag = cr.FX1 if name.startswith("car/") else cv.FX1
    partial = rhs(lag_rates=False)
    assert np.array_equal(partial[:first_lag], dx[:first_lag])
    assert np.all(partial[first_lag:] == 0.0) and np.all(np.abs(dx[first_lag:]) > 0.0)


TYRE_STORED = json.loads(TYRE_GOLDEN.read_text())
TYRE_CASES = list(tyre_cases())


def test_the_full_coefficient_tyre_s_forces_match_golden():
    """A tyre with every Magic Formula coefficient non-zero (the stand-ins leave many at zero, so
    their terms' signs go unchecked by the vehicles' goldens), pinned at 45 points."""
    assert sorted(TYRE_STORED) == sorted(name for name, _, _ in TYRE_CASES)
    moved = []
    for name, _, forces in TYRE_CASES:
        want = np.asarray(TYRE_STORED[name])
        if np.any(np.abs(np.asarray(forces) - want) > 1e-12 * np.maximum(np.abs(want), 1.0)):
            moved.append(name)
    assert not moved, f"tyre forces moved at {moved[:5]} (regenerate only for a deliberate change)"
    # every force of every point is non-zero: a term multiplied by a zero would hide a sign
    assert all(abs(f) > 1e-3 for name, point, forces in TYRE_CASES if point[0] > 0 and point[1:] != (0.0, 0.0, 0.0)
               for f in forces)
