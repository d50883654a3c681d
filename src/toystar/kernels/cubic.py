"""Cubic spline M4 kernel, report eq. (5) (Monaghan & Lattanzio 1985).

With q = r / h and support radius 2h,

    W(r, h) = sigma_d / h^d * f(q),          dW/dr = sigma_d / h^(d+1) * f'(q)
    f(q) = 1/4 (2 - q)^3 - (1 - q)^3   0 <= q < 1
         = 1/4 (2 - q)^3               1 <= q < 2
         = 0                           q >= 2
    f'(q) = -3/4 (2 - q)^2 + 3 (1 - q)^2   0 <= q < 1
          = -3/4 (2 - q)^2                 1 <= q < 2

sigma_1 = 2/3, sigma_2 = 10/(7 pi) (eq. 5), sigma_3 = 1/pi (NOTES erratum 4);
each makes the integral of W over R^d equal to one.
"""

import math

import numpy as np

from .._numba import inline

SIGMA = {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}
SUPPORT = 2.0


@inline
def sigma(dim):
    """Normalisation sigma_d of eq. (5) and NOTES erratum 4."""
    if dim == 1:
        return 2.0 / 3.0
    if dim == 2:
        return 10.0 / (7.0 * math.pi)
    return 1.0 / math.pi


@inline
def f(q, dim):
    """Shape f(q) of eq. (5), written without branches:
    f = 1/4 max(2 - q, 0)^3 - max(1 - q, 0)^3 (so the loops vectorise)."""
    a = max(2.0 - q, 0.0)
    b = max(1.0 - q, 0.0)
    return 0.25 * a * a * a - b * b * b


@inline
def df(q, dim):
    """f'(q) of eq. (5), branch-free: -3/4 max(2 - q, 0)^2 + 3 max(1 - q, 0)^2."""
    a = max(2.0 - q, 0.0)
    b = max(1.0 - q, 0.0)
    return -0.75 * a * a + 3.0 * b * b


def w_numpy(r, h, dim):
    """Vectorised eq. (5) for the oracle and tests."""
    q = np.asarray(r, dtype=float) / h
    a = np.clip(2.0 - q, 0.0, None)
    b = np.clip(1.0 - q, 0.0, None)
    return SIGMA[dim] / h**dim * (0.25 * a**3 - b**3)


def dwdr_numpy(r, h, dim):
    """Vectorised dW/dr of eq. (5)."""
    q = np.asarray(r, dtype=float) / h
    a = np.clip(2.0 - q, 0.0, None)
    b = np.clip(1.0 - q, 0.0, None)
    return SIGMA[dim] / h ** (dim + 1) * (-0.75 * a**2 + 3.0 * b**2)
