"""Linear oscillation modes of a toy star, in 1, 2 and 3 dimensions.

A polytrope P = k rho^(1 + 1/n) in the linear gravity -g r (report eq. 17
without damping) has the equilibrium of eq. (20), with enthalpy
w0 = g (R^2 - r^2) / 2. For small irrotational motions v = grad phi the
enthalpy perturbation w1 = -d phi / dt obeys (docs/equations.md)

    d^2 w1 / dt^2 = c0^2 / rho0 div(rho0 grad w1) = (w0 / n) lap w1 + grad w0 . grad w1

(c0^2 = w0 / n, grad rho0 / rho0 = n grad w0 / w0). With r in units of R
and t in units of 1 / sqrt(g), w1 = H_l(x) f(s) cos(omega t), H_l a solid
harmonic of degree l (r^l times a spherical harmonic; in 2D r^m cos(m theta),
in 1D 1 or x) and f a polynomial of degree k in s = r^2, the s^k terms give

    omega^2 / g = l + 2 k + k (2 k - 2 + 2 l + d) / n              (modes)

and the lower coefficients of f follow from the recursion of
:func:`radial_coefficients`. Special cases: l = 1, k = 0 is the rigid
sloshing of the star in the potential (omega^2 = g, any n); l = 2, k = 0 the
bar mode (omega^2 = 2 g); l = 0, k = 1 the breathing mode
(omega^2 = g (2 + d/n), :func:`toystar.exact.polytrope.breathing_omega`).
In 1D, with j = l + 2 k, omega^2 = g (j + j (j - 1) / (2 n)): for n = 1
omega^2 = g j (j + 1) / 2, the modes of Monaghan & Price (2004, MNRAS 350,
1449); in 2D the m = l, radial order k modes of Monaghan & Price (2006,
MNRAS 365, 991).
"""

import math

import numpy as np


def mode_omega(l, k, n, dim, g=1.0):
    """omega of mode (l, k): omega^2 = g [l + 2k + k (2k - 2 + 2l + d) / n]."""
    return math.sqrt(g * (l + 2 * k + k * (2 * k - 2 + 2 * l + dim) / n))


def radial_coefficients(l, k, n, dim):
    """a_0 .. a_k of f(s) = sum a_i s^i (a_0 = 1): from the s^i terms of
    (1 - s)(4 s f'' + (4l + 2d) f') + 2n (omega^2 - l) f - 4 n s f' = 0,

        a_(i+1) = a_i [4 i (i - 1) + (4l + 2d) i + 4 n i + 2 n (l - omega^2)] / [(i + 1)(4 i + 4 l + 2 d)]

    (omega^2 in units of g), which ends at i = k."""
    w2 = mode_omega(l, k, n, dim) ** 2
    a = [1.0]
    for i in range(k):
        num = 4 * i * (i - 1) + (4 * l + 2 * dim) * i + 4 * n * i + 2 * n * (l - w2)
        a.append(a[-1] * num / ((i + 1) * (4 * i + 4 * l + 2 * dim)))
    return a


def solid_harmonic(l, dim, x):
    """H_l and its gradient at the points x (N, 3) (components beyond dim 0):
    1D: 1, x; 2D: Re (x + i y)^l (r^l cos(l theta)); 3D: r^l P_l(cos theta)
    for l <= 2 (1, z, (3 z^2 - r^2) / 2)."""
    n = len(x)
    grad = np.zeros((n, 3))
    X, Y, Z = x[:, 0], x[:, 1], x[:, 2]
    if l == 0:
        return np.ones(n), grad
    if dim == 1:
        if l != 1:
            raise ValueError("1D modes have l = 0 or 1 (even or odd)")
        grad[:, 0] = 1.0
        return X.copy(), grad
    if dim == 2:
        zeta = (X + 1j * Y) ** l
        dzeta = l * (X + 1j * Y) ** (l - 1)
        grad[:, 0] = dzeta.real  # d/dx Re(zeta) = Re(zeta'), d/dy Re(zeta) = -Im(zeta')
        grad[:, 1] = -dzeta.imag
        return zeta.real, grad
    if l == 1:
        grad[:, 2] = 1.0
        return Z.copy(), grad
    if l == 2:
        grad[:, 0] = -X
        grad[:, 1] = -Y
        grad[:, 2] = 2.0 * Z
        return 1.5 * Z * Z - 0.5 * (X * X + Y * Y + Z * Z), grad
    raise ValueError("3D modes are implemented for l <= 2")


def mode_shape(x, l, k, n, dim, R):
    """The mode's psi = H_l(x / R) f(|x|^2 / R^2) and grad psi (N, 3) at
    positions x (N, 3) measured from the star's centre; the mode's velocity
    field is proportional to grad psi."""
    u = np.asarray(x, dtype=float) / R
    h, dh = solid_harmonic(l, dim, u)
    s = np.einsum("ij,ij->i", u, u)
    a = radial_coefficients(l, k, n, dim)
    f = sum(c * s**i for i, c in enumerate(a))
    df = sum(i * c * s ** (i - 1) for i, c in enumerate(a) if i > 0) if k > 0 else np.zeros_like(s)
    psi = h * f
    grad = (dh * f[:, None] + h[:, None] * df[:, None] * 2.0 * u) / R
    return psi, grad
