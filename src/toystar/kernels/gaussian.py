"""Gaussian kernel, report eq. (4) with the exponent corrected (NOTES erratum 3).

    W(r, h) = sigma_d / h^d f(q),   q = r / h,   sigma_d = pi^(-d/2),
    f(q) = exp(-q^2),   f'(q) = -2 q exp(-q^2),   dW/dr = sigma_d / h^(d+1) f'(q)

which is (1 / (h sqrt(pi)))^d exp(-r^2 / h^2). It has no compact support:
toystar evaluates it either over all pairs (``neighbours = "all_pairs"``,
exact) or truncated at ``gaussian_cutoff * h`` through the cell list (the
cost in accuracy is measured in docs/equations.md).
"""

import math

import numpy as np

from .._numba import inline


@inline
def sigma(dim):
    """Normalisation sigma_d = pi^(-d/2)."""
    if dim == 1:
        return 0.5641895835477563
    if dim == 2:
        return 0.3183098861837907
    return 0.17958712212516656


@inline
def f(q, dim):
    """Shape f(q) = exp(-q^2) of eq. (4)."""
    return math.exp(-q * q)


@inline
def df(q, dim):
    """f'(q) = -2 q exp(-q^2)."""
    return -2.0 * q * math.exp(-q * q)


def w_numpy(r, h, dim):
    """Vectorised eq. (4), (1 / (h sqrt(pi)))^d exp(-r^2/h^2), for the oracle and tests."""
    r = np.asarray(r, dtype=float)
    return (1.0 / (h * math.sqrt(math.pi))) ** dim * np.exp(-((r / h) ** 2))


def dwdr_numpy(r, h, dim):
    """Vectorised dW/dr of eq. (4): -2 r / h^2 W."""
    return -2.0 * np.asarray(r, dtype=float) / h**2 * w_numpy(r, h, dim)
