"""Numerical helpers of the physics tests."""
import numpy as np


def central_gradient(f, x: np.ndarray, rel: float = 1e-6) -> np.ndarray:
    """The gradient of the scalar f at x by central differences, each step rel * max(1, |x_i|)."""
    grad = np.empty(len(x))
    for i in range(len(x)):
        h = rel * max(1.0, abs(x[i]))
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        grad[i] = (f(xp) - f(xm)) / (2 * h)
    return grad
