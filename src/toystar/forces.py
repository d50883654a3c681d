"""External accelerations of the toy star, report eq. (17).

    dv_i/dt = -eps v_i + (SPH pressure term) - g r_i

``damping`` is eps, ``gravity`` is g (a number, or eq. 22 through
:func:`toystar.exact.polytrope.equilibrium_gravity`).
"""

import math

import numpy as np

from ._numba import pjit, prange


def add_external(acc, pos, vel, damping, gravity, dim=3):
    """Add -eps v - g r (eq. 17) to ``acc`` in place; all arrays (N, 3)
    (:func:`add_external_kick` without the kick)."""
    add_external_kick(acc, pos, vel, damping, gravity, 0.0, dim)


@pjit
def add_external_kick(acc, pos, vel, damping, gravity, half, dim):
    """Add -eps v - g r (eq. 17) to ``acc`` in place, then (``half`` not 0)
    the leapfrog's closing kick v += half a (eq. 14 as corrected), in one
    pass; all arrays (N, 3), components 0 .. ``dim`` - 1 (the others are
    zero in r, v and a, and stay so).

    Returns the state check of :meth:`toystar.simulation.Simulation._check`
    on the way: the number of particles with a non-finite |r|^2 or |a|^2,
    and the largest finite |r|^2 (a count and a maximum: exact at any
    thread count).
    """
    bad = 0
    r2max = 0.0
    for i in prange(acc.shape[0]):
        r2 = 0.0
        a2 = 0.0
        for k in range(3):
            if k < dim:  # (unrolled, as range(dim) would not be)
                a = acc[i, k] - (damping * vel[i, k] + gravity * pos[i, k])
                acc[i, k] = a
                if half != 0.0:
                    vel[i, k] += half * a
                r2 += pos[i, k] ** 2
                a2 += a * a
        if not (math.isfinite(r2) and math.isfinite(a2)):
            bad += 1
        else:
            r2max = max(r2max, r2)
    return bad, r2max


def external_potential(pos, mass, gravity):
    """Potential energy of the linear gravity: sum_i m_i g |r_i|^2 / 2."""
    return 0.5 * gravity * float(np.sum(mass * np.einsum("ij,ij->i", pos, pos)))
