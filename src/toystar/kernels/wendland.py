"""Wendland kernels C2, C4 and C6 (Wendland 1995; Dehnen & Aly 2012, table 1).

Dehnen & Aly write them with support radius H and t = r / H:

    W(r) = sigma_H / H^d phi(t),  phi(t) = (1 - t)^e P(t)  for t < 1, 0 beyond,

with, in 2D and 3D (the 3D functions psi_{3,k}, used in 2D as well),

    C2: (1 - t)^4 (1 + 4 t)                      sigma_H = 7/pi,     21/(2 pi)
    C4: (1 - t)^6 (1 + 6 t + 35/3 t^2)           sigma_H = 9/pi,     495/(32 pi)
    C6: (1 - t)^8 (1 + 8 t + 25 t^2 + 32 t^3)    sigma_H = 78/(7 pi), 1365/(64 pi)

and in 1D (psi_{1,k})

    C2: (1 - t)^3 (1 + 3 t)                      sigma_H = 5/4
    C4: (1 - t)^5 (1 + 5 t + 8 t^2)              sigma_H = 3/2
    C6: (1 - t)^7 (1 + 7 t + 19 t^2 + 21 t^3)    sigma_H = 55/32

toystar gives them support 2h like the cubic spline (H = 2h, as Phantom
does), so q = r / h, t = q / 2 and

    W(r, h) = sigma_d / h^d f(q),  sigma_d = sigma_H / 2^d,  f(q) = phi(q / 2),
    f'(q) = phi'(q / 2) / 2.

The derivatives phi'(t), by hand and checked with sympy:

    2D/3D  C2: -20 t (1 - t)^3
           C4: -56/3 t (1 + 5 t) (1 - t)^5
           C6: -22 t (1 + 7 t + 16 t^2) (1 - t)^7
    1D     C2: -12 t (1 - t)^2
           C4: -14 t (1 + 4 t) (1 - t)^4
           C6: -6 t (3 + 18 t + 35 t^2) (1 - t)^6

Each kernel is a namespace (:data:`C2`, :data:`C4`, :data:`C6`) with the
compiled ``sigma(dim)``, ``f(q, dim)``, ``df(q, dim)`` that the traversals
inline (``dim`` is a compile-time constant there, so the 1D branch folds)
and numpy twins built from the (e, P) table instead of the hand-written
derivatives, so the tests compare two independent forms.
"""

import math
import types

import numpy as np

from .._numba import inline

SUPPORT = 2.0

#: sigma_H of Dehnen & Aly table 1 (support H), by kernel and dimension
SIGMA_H = {
    "c2": {1: 5.0 / 4.0, 2: 7.0 / math.pi, 3: 21.0 / (2.0 * math.pi)},
    "c4": {1: 3.0 / 2.0, 2: 9.0 / math.pi, 3: 495.0 / (32.0 * math.pi)},
    "c6": {1: 55.0 / 32.0, 2: 78.0 / (7.0 * math.pi), 3: 1365.0 / (64.0 * math.pi)},
}
#: phi = (1 - t)^e P(t): (e, P coefficients from t^0 up), by kernel; 1D, then 2D/3D
TABLE = {
    "c2": ((3, (1.0, 3.0)), (4, (1.0, 4.0))),
    "c4": ((5, (1.0, 5.0, 8.0)), (6, (1.0, 6.0, 35.0 / 3.0))),
    "c6": ((7, (1.0, 7.0, 19.0, 21.0)), (8, (1.0, 8.0, 25.0, 32.0))),
}


@inline
def sigma_c2(dim):
    if dim == 1:
        return 5.0 / 4.0 / 2.0
    if dim == 2:
        return 7.0 / math.pi / 4.0
    return 21.0 / (2.0 * math.pi) / 8.0


@inline
def f_c2(q, dim):
    t = 0.5 * q
    a = max(1.0 - t, 0.0)
    if dim == 1:
        return a * a * a * (1.0 + 3.0 * t)
    a2 = a * a
    return a2 * a2 * (1.0 + 4.0 * t)


@inline
def df_c2(q, dim):
    t = 0.5 * q
    a = max(1.0 - t, 0.0)
    if dim == 1:
        return -6.0 * t * a * a
    return -10.0 * t * a * a * a


@inline
def sigma_c4(dim):
    if dim == 1:
        return 3.0 / 2.0 / 2.0
    if dim == 2:
        return 9.0 / math.pi / 4.0
    return 495.0 / (32.0 * math.pi) / 8.0


@inline
def f_c4(q, dim):
    t = 0.5 * q
    a = max(1.0 - t, 0.0)
    a2 = a * a
    if dim == 1:
        return a2 * a2 * a * (1.0 + t * (5.0 + 8.0 * t))
    return a2 * a2 * a2 * (1.0 + t * (6.0 + 35.0 / 3.0 * t))


@inline
def df_c4(q, dim):
    t = 0.5 * q
    a = max(1.0 - t, 0.0)
    a2 = a * a
    if dim == 1:
        return -7.0 * t * (1.0 + 4.0 * t) * a2 * a2
    return -28.0 / 3.0 * t * (1.0 + 5.0 * t) * a2 * a2 * a


@inline
def sigma_c6(dim):
    if dim == 1:
        return 55.0 / 32.0 / 2.0
    if dim == 2:
        return 78.0 / (7.0 * math.pi) / 4.0
    return 1365.0 / (64.0 * math.pi) / 8.0


@inline
def f_c6(q, dim):
    t = 0.5 * q
    a = max(1.0 - t, 0.0)
    a2 = a * a
    a4 = a2 * a2
    if dim == 1:
        return a4 * a2 * a * (1.0 + t * (7.0 + t * (19.0 + 21.0 * t)))
    return a4 * a4 * (1.0 + t * (8.0 + t * (25.0 + 32.0 * t)))


@inline
def df_c6(q, dim):
    t = 0.5 * q
    a = max(1.0 - t, 0.0)
    a2 = a * a
    a4 = a2 * a2
    if dim == 1:
        return -3.0 * t * (3.0 + t * (18.0 + 35.0 * t)) * a4 * a2
    return -11.0 * t * (1.0 + t * (7.0 + 16.0 * t)) * a4 * a2 * a


def _phi_numpy(name, t, dim, derivative):
    """phi(t) or phi'(t) from the (e, P) table, product rule for the derivative."""
    e, coeffs = TABLE[name][0 if dim == 1 else 1]
    poly = np.polynomial.Polynomial(coeffs)
    a = np.clip(1.0 - t, 0.0, None)
    if not derivative:
        return a**e * poly(t)
    return -e * a ** (e - 1) * poly(t) + a**e * poly.deriv()(t) * (t < 1.0)


def _namespace(name, sigma, f, df):
    """A kernel module: what :class:`toystar.kernels.Kernel` and the traversals use."""
    ns = types.ModuleType(f"{__name__}.{name}")
    ns.__file__ = __file__
    ns.SUPPORT = SUPPORT
    ns.SIGMA = {d: SIGMA_H[name][d] / 2.0**d for d in (1, 2, 3)}
    ns.sigma, ns.f, ns.df = sigma, f, df

    def w_numpy(r, h, dim):
        t = 0.5 * np.asarray(r, dtype=float) / h
        return ns.SIGMA[dim] / h**dim * _phi_numpy(name, t, dim, False)

    def dwdr_numpy(r, h, dim):
        t = 0.5 * np.asarray(r, dtype=float) / h
        return ns.SIGMA[dim] / h ** (dim + 1) * 0.5 * _phi_numpy(name, t, dim, True)

    ns.w_numpy, ns.dwdr_numpy = w_numpy, dwdr_numpy
    ns.__doc__ = f"Wendland {name.upper()} kernel, support 2h (see toystar.kernels.wendland)."
    return ns


C2 = _namespace("c2", sigma_c2, f_c2, df_c2)
C4 = _namespace("c4", sigma_c4, f_c4, df_c4)
C6 = _namespace("c6", sigma_c6, f_c6, df_c6)
