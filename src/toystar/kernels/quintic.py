"""Quintic spline M6 kernel (Schoenberg 1946; Morris 1996; Price 2012, eq. 11).

With q = r / h and support radius 3h,

    W(r, h) = sigma_d / h^d f(q),            dW/dr = sigma_d / h^(d+1) f'(q)
    f(q) = (3 - q)^5 - 6 (2 - q)^5 + 15 (1 - q)^5   0 <= q < 1
         = (3 - q)^5 - 6 (2 - q)^5                  1 <= q < 2
         = (3 - q)^5                                2 <= q < 3
         = 0                                        q >= 3

written branch-free as f = a^5 - 6 b^5 + 15 c^5 with a = max(3 - q, 0),
b = max(2 - q, 0), c = max(1 - q, 0); f' = -5 (a^4 - 6 b^4 + 15 c^4).
sigma_1 = 1/120, sigma_2 = 7/(478 pi), sigma_3 = 1/(120 pi) (each makes
the integral of W over R^d one; derived with sympy, checked by quadrature
in tests/test_kernels.py).
"""

import math

import numpy as np

from .._numba import inline

SIGMA = {1: 1.0 / 120.0, 2: 7.0 / (478.0 * math.pi), 3: 1.0 / (120.0 * math.pi)}
SUPPORT = 3.0


@inline
def sigma(dim):
    """Normalisation sigma_d of the M6 spline."""
    if dim == 1:
        return 1.0 / 120.0
    if dim == 2:
        return 7.0 / (478.0 * math.pi)
    return 1.0 / (120.0 * math.pi)


@inline
def _powers(q):
    """Squares and first powers of a = max(3 - q, 0), b = max(2 - q, 0), c = max(1 - q, 0)."""
    a = max(3.0 - q, 0.0)
    b = max(2.0 - q, 0.0)
    c = max(1.0 - q, 0.0)
    return a, b, c, a * a, b * b, c * c


@inline
def f(q, dim):
    """Shape f(q) = a^5 - 6 b^5 + 15 c^5 (see the module docstring)."""
    a, b, c, a2, b2, c2 = _powers(q)
    return a2 * a2 * a - 6.0 * b2 * b2 * b + 15.0 * c2 * c2 * c


@inline
def df(q, dim):
    """f'(q) = -5 (a^4 - 6 b^4 + 15 c^4)."""
    a, b, c, a2, b2, c2 = _powers(q)
    return -5.0 * (a2 * a2 - 6.0 * b2 * b2 + 15.0 * c2 * c2)


def _pieces(r, h):
    q = np.asarray(r, dtype=float) / h
    return (np.clip(s - q, 0.0, None) for s in (3.0, 2.0, 1.0))


def w_numpy(r, h, dim):
    """Vectorised M6 W(r, h) for the oracle and tests."""
    a, b, c = _pieces(r, h)
    return SIGMA[dim] / h**dim * (a**5 - 6.0 * b**5 + 15.0 * c**5)


def dwdr_numpy(r, h, dim):
    """Vectorised dW/dr of the M6 spline."""
    a, b, c = _pieces(r, h)
    return SIGMA[dim] / h ** (dim + 1) * (-5.0) * (a**4 - 6.0 * b**4 + 15.0 * c**4)
