"""Equilibrium of a toy star: report eqs. (18)-(22) as corrected in NOTES.

Hydrostatic balance with linear gravity, (1/rho) dP/dr = -g r, and
P = k rho^(1+1/n) give (NOTES erratum 1)

    rho(r) = [ g (R^2 - r^2) / (2 k (n+1)) ]^n,   r < R;   0 beyond.   (20)

The mass condition M = int_{|r|<R} rho d^d r fixes g (eq. 22 in 2D). With
A = g / (2 k (n+1)) and the d-ball integral
int_{|r|<R} (R^2 - r^2)^n d^d r = pi^(d/2) Gamma(n+1) / Gamma(n+1+d/2) R^(d+2n),

    g = 2 k (n+1) [ M Gamma(n+1+d/2) / (pi^(d/2) Gamma(n+1) R^(d+2n)) ]^(1/n)

which for d = 2 is eq. (22): g = 2k pi^(-1/n) (M(1+n)/R^2)^(1+1/n) / M.
The derivation is written out in docs/equations.md.
"""

import math

import numpy as np


def ball_integral(R, n, dim):
    """int over the d-ball of radius R of (R^2 - r^2)^n d^d r."""
    return math.pi ** (dim / 2) * math.gamma(n + 1) / math.gamma(n + 1 + dim / 2) * R ** (dim + 2 * n)


def equilibrium_gravity(M, R, k, n, dim):
    """g such that the profile of eq. (20) holds mass M within radius R (eq. 22, d-dim)."""
    # in logarithms: Gamma(n + 1) and R^(2n) overflow long before g does
    log_i = dim / 2 * math.log(math.pi) + math.lgamma(n + 1) - math.lgamma(n + 1 + dim / 2)
    log_i += (dim + 2 * n) * math.log(R)
    return 2.0 * k * (n + 1.0) * math.exp((math.log(M) - log_i) / n)


def density_profile(r, g, R, k, n):
    """rho(r) of eq. (20) as corrected; zero outside R. r: array of radii."""
    r = np.asarray(r, dtype=float)
    base = g * (R * R - r * r) / (2.0 * k * (n + 1.0))
    return np.where(r < R, np.power(np.clip(base, 0.0, None), n), 0.0)


def central_density(g, R, k, n):
    """rho(0) of eq. (20)."""
    return (g * R * R / (2.0 * k * (n + 1.0))) ** n


def equilibrium_radius(M, g, k, n, dim):
    """Radius R of the equilibrium star of mass M in gravity g (inverse of eq. 22)."""
    # M = (g / (2k(n+1)))^n * C * R^(d+2n), C = ball_integral(1, n, dim)
    A = g / (2.0 * k * (n + 1.0))
    return (M / (A**n * ball_integral(1.0, n, dim))) ** (1.0 / (dim + 2 * n))


def breathing_omega(g, n, dim):
    """Angular frequency of the linear breathing mode: omega^2 = g (2 + d / n).

    Homologous motion v = (dR/dt / R) r keeps the profile of eq. (20) with a
    time-dependent radius R(t) and obeys exactly (docs/equations.md)

        d^2 R / dt^2 = g R0^(2 + d/n) R^(-1 - d/n) - g R,

    whose linearisation about R0 gives omega^2 = g (2 + d/n).
    """
    return math.sqrt(g * (2.0 + dim / n))


def breathing_radius(t, g, n, dim, R0, v0):
    """R(t) / R0 of the exact nonlinear breathing motion started at R0 with dR/dt = v0."""
    from scipy.integrate import solve_ivp

    e = 2.0 + dim / n

    def rhs(_, y):
        return [y[1], g * R0**e * y[0] ** (1.0 - e) - g * y[0]]

    t = np.asarray(t, dtype=float)
    sol = solve_ivp(rhs, (0.0, float(t.max())), [R0, v0], t_eval=t, rtol=1e-10, atol=1e-12)
    return sol.y[0] / R0
