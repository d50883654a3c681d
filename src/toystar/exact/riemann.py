"""Exact solution of the Riemann problem of an ideal gas (Toro 2009, ch. 4).

Left state (rho_L, u_L, P_L) for x < x0 and right state (rho_R, u_R, P_R)
for x > x0 at t = 0. The star-region pressure p* solves (Toro eq. 4.5)

    f_L(p*) + f_R(p*) + u_R - u_L = 0,
    f_K(p) = (p - P_K) sqrt(A_K / (p + B_K))                  p > P_K (shock)
           = 2 c_K / (gamma - 1) [(p / P_K)^((gamma-1)/(2 gamma)) - 1]   p <= P_K (rarefaction)

with A_K = 2 / ((gamma + 1) rho_K), B_K = (gamma - 1) / (gamma + 1) P_K,
c_K = sqrt(gamma P_K / rho_K), solved by Newton's method from the
two-rarefaction guess; u* = (u_L + u_R) / 2 + (f_R - f_L) / 2 (eq. 4.9).
The solution is self-similar in xi = (x - x0) / t and sampled as in
Toro's section 4.5 (shock and rarefaction fans on either side, the contact
at u*).
"""

import math

import numpy as np


def _f(p, rho, pk, gamma):
    """f_K(p) and its derivative (Toro eqs. 4.6, 4.7, 4.37)."""
    c = math.sqrt(gamma * pk / rho)
    if p > pk:
        a = 2.0 / ((gamma + 1.0) * rho)
        b = (gamma - 1.0) / (gamma + 1.0) * pk
        root = math.sqrt(a / (p + b))
        return (p - pk) * root, root * (1.0 - 0.5 * (p - pk) / (p + b))
    e = (gamma - 1.0) / (2.0 * gamma)
    return 2.0 * c / (gamma - 1.0) * ((p / pk) ** e - 1.0), (p / pk) ** (-(gamma + 1.0) / (2.0 * gamma)) / (rho * c)


def star_state(left, right, gamma):
    """p* and u* of the Riemann problem; ``left``, ``right`` = (rho, u, P)."""
    rl, ul, pl = left
    rr, ur, pr = right
    cl, cr = math.sqrt(gamma * pl / rl), math.sqrt(gamma * pr / rr)
    e = (gamma - 1.0) / (2.0 * gamma)
    # two-rarefaction guess (Toro eq. 4.46)
    p = ((cl + cr - 0.5 * (gamma - 1.0) * (ur - ul)) / (cl / pl**e + cr / pr**e)) ** (1.0 / e)
    for _ in range(100):
        fl, dfl = _f(p, rl, pl, gamma)
        fr, dfr = _f(p, rr, pr, gamma)
        p_new = max(p - (fl + fr + ur - ul) / (dfl + dfr), 1e-14 * p)
        if abs(p_new - p) <= 1e-14 * (p_new + p):
            p = p_new
            break
        p = p_new
    fl, _ = _f(p, rl, pl, gamma)
    fr, _ = _f(p, rr, pr, gamma)
    return p, 0.5 * (ul + ur) + 0.5 * (fr - fl)


def sample(x, t, left, right, gamma, x0=0.0):
    """Density, velocity and pressure at positions ``x`` (array) and time t > 0."""
    rl, ul, pl = left
    rr, ur, pr = right
    ps, us = star_state(left, right, gamma)
    g1 = (gamma - 1.0) / (gamma + 1.0)
    xi = (np.asarray(x, dtype=float) - x0) / t
    rho, u, p = np.empty_like(xi), np.empty_like(xi), np.empty_like(xi)
    for k, s in enumerate(xi):
        if s <= us:  # left of the contact
            r0, u0, p0, sign = rl, ul, pl, 1.0
        else:
            r0, u0, p0, sign = rr, ur, pr, -1.0
        c0 = math.sqrt(gamma * p0 / r0)
        if ps > p0:  # shock on this side
            speed = u0 - sign * c0 * math.sqrt((gamma + 1.0) / (2.0 * gamma) * ps / p0 + (gamma - 1.0) / (2.0 * gamma))
            outside = s < speed if sign > 0 else s > speed
            if outside:
                rho[k], u[k], p[k] = r0, u0, p0
            else:
                rho[k] = r0 * (ps / p0 + g1) / (g1 * ps / p0 + 1.0)
                u[k], p[k] = us, ps
        else:  # rarefaction fan on this side
            cs = c0 * (ps / p0) ** ((gamma - 1.0) / (2.0 * gamma))
            head, tail = u0 - sign * c0, us - sign * cs
            if (s < head) if sign > 0 else (s > head):
                rho[k], u[k], p[k] = r0, u0, p0
            elif (s > tail) if sign > 0 else (s < tail):
                rho[k], u[k], p[k] = r0 * (ps / p0) ** (1.0 / gamma), us, ps
            else:  # inside the fan (Toro eqs. 4.56 and 4.63): B = c / c0
                b = 2.0 / (gamma + 1.0) + sign * (gamma - 1.0) / ((gamma + 1.0) * c0) * (u0 - s)
                u[k] = 2.0 / (gamma + 1.0) * (sign * c0 + 0.5 * (gamma - 1.0) * u0 + s)
                rho[k] = r0 * b ** (2.0 / (gamma - 1.0))
                p[k] = p0 * b ** (2.0 * gamma / (gamma - 1.0))
    return rho, u, p
