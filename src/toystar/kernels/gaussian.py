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


# exp(-t) without a library call, so that the loops vectorise (a call to
# exp does not): t = n / EXP_STEPS + r with 0 <= r < 1 / EXP_STEPS, exp(-n /
# EXP_STEPS) from a table (2049 entries, 16 KB) and exp(-r) from its Taylor
# series to degree 7 (truncation error (1/32)^8 / 8! = 2.2e-17), evaluated
# by Estrin's scheme: four multiply-add levels deep instead of Horner's
# seven (the pair-once rows are scalar, and an exp's latency is most of a
# pair's: the cut Gaussian's 2D step at N = 1e6, 2 threads, 0.51 -> 0.44 s
# on this project's 2-core AMD EPYC VM). r is exact (Sterbenz), so the error is the table's
# and the polynomial's rounding: at most 3.3e-16 relative to numpy's exp over
# 0 <= t < 64 (tests/test_kernels.py). Beyond t = EXP_T_MAX (q = 8) f is 0;
# exp(-64) = 1.6e-28 is below any sum's resolution.
EXP_STEPS = 32
EXP_T_MAX = 64.0
EXP_TABLE = np.exp(-np.arange(int(EXP_T_MAX) * EXP_STEPS + 1) / EXP_STEPS)


@inline
def exp_neg(t):
    """exp(-t) for t >= 0, to 3.3e-16 relative (0 for t >= ``EXP_T_MAX``):
    a table lookup and a degree-7 polynomial, branch-free. A NaN gives NaN
    (and reads the table at a valid index)."""
    tt = t if t < EXP_T_MAX else EXP_T_MAX  # (NaN compares false: the last entry)
    n = int(tt * EXP_STEPS)
    r = tt - n * (1.0 / EXP_STEPS)
    r2 = r * r
    # sum_k (-r)^k / k!, k = 0 .. 7, as (p01 + p23 r^2) + (p45 + p67 r^2) r^4
    p01 = 1.0 - r
    p23 = 0.5 - r * (1.0 / 6.0)
    p45 = 1.0 / 24.0 - r * (1.0 / 120.0)
    p67 = 1.0 / 720.0 - r * (1.0 / 5040.0)
    p = (p01 + p23 * r2) + (p45 + p67 * r2) * (r2 * r2)
    e = EXP_TABLE[n] * p
    if t < EXP_T_MAX:
        return e
    return 0.0 if t >= EXP_T_MAX else t


@inline
def f(q, dim):
    """Shape f(q) = exp(-q^2) of eq. (4) (:func:`exp_neg`)."""
    return exp_neg(q * q)


@inline
def df(q, dim):
    """f'(q) = -2 q exp(-q^2)."""
    return -2.0 * q * exp_neg(q * q)


def w_numpy(r, h, dim):
    """Vectorised eq. (4), (1 / (h sqrt(pi)))^d exp(-r^2/h^2), for the oracle and tests."""
    r = np.asarray(r, dtype=float)
    return (1.0 / (h * math.sqrt(math.pi))) ** dim * np.exp(-((r / h) ** 2))


def dwdr_numpy(r, h, dim):
    """Vectorised dW/dr of eq. (4): -2 r / h^2 W."""
    return -2.0 * np.asarray(r, dtype=float) / h**2 * w_numpy(r, h, dim)
