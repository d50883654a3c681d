"""Equations of state: the polytrope of report eq. (2) and the ideal gas of the energy equation."""

import math

import numpy as np

from ._numba import inline, pjit, prange


@inline
def polytrope_terms(rho, k, n):
    """P = k rho^(1 + 1/n) (eq. 2) and P / rho^2 of one density ``rho``.

    The force loop of eq. (10) needs P / rho^2; n = 1 (P = k rho^2, the
    report's case) avoids the general power.
    """
    if n == 1.0:
        p = k * rho * rho
    else:
        p = k * rho ** (1.0 + 1.0 / n)
    return p, p / (rho * rho)


def pressure(rho, k, n):
    """P = k rho^(1 + 1/n), report eq. (2)."""
    return k * np.power(rho, 1.0 + 1.0 / n)


def sound_speed(rho, k, n):
    """c = sqrt(dP/drho) = sqrt(k (1 + 1/n) rho^(1/n)), from eq. (2)."""
    return np.sqrt(k * (1.0 + 1.0 / n) * np.power(rho, 1.0 / n))


def internal_energy(rho, k, n):
    """Specific internal energy u = P / ((gamma - 1) rho) = n k rho^(1/n).

    gamma = 1 + 1/n is the adiabatic index of the polytrope P = k rho^gamma.
    """
    return n * k * np.power(rho, 1.0 / n)


def adiabatic_index(n):
    """gamma = 1 + 1/n."""
    return 1.0 + 1.0 / n


@pjit
def polytrope_state(rho, k, gamma, pressure, pr, cs):
    """P = k rho^gamma (eq. 2 with gamma = 1 + 1/n), pr = P / rho^2 and the
    sound speed c = sqrt(gamma P / rho), for the standard scheme."""
    for i in prange(rho.shape[0]):
        r = rho[i]
        p = k * r**gamma
        pressure[i] = p
        pr[i] = p / (r * r)
        cs[i] = math.sqrt(gamma * p / r)


@pjit
def adiabatic_state(rho, u, gamma, pressure, pr, cs):
    """Ideal gas P = (gamma - 1) rho u, pr = P / rho^2 and c = sqrt(gamma P / rho)
    (Price 2012, eq. 27 and below); u below zero (not reached by the
    equations, which only heat or do reversible work) is read as zero."""
    for i in prange(rho.shape[0]):
        r = rho[i]
        p = (gamma - 1.0) * r * max(u[i], 0.0)
        pressure[i] = p
        pr[i] = p / (r * r)
        cs[i] = math.sqrt(gamma * p / r)


def isentropic_internal_energy(rho, k, gamma):
    """u = k rho^(gamma - 1) / (gamma - 1): the gas on the adiabat P = k rho^gamma."""
    return k * np.power(rho, gamma - 1.0) / (gamma - 1.0)
