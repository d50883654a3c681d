"""Time integrators, each declaring its order; registry :data:`INTEGRATORS`.

An integrator advances a :class:`~toystar.particles.Particles` by ``dt``
given ``accelerate(particles, lag, kick)``, which fills ``particles.acc``
from the current positions and velocities (``lag``: the time since the
velocities' last kick) and then, with ``kick``, adds ``kick`` times it to
the velocities in the same pass. On entry ``particles.acc`` must hold the
acceleration at the current time.
"""

import numpy as np

from ._numba import pjit, prange


def kick_drift(pos, vel, acc, half, dt, dim):
    """v += half a, then r += dt v, in one pass (eqs. 12 and 13 as corrected),
    for the components 0 .. ``dim`` - 1 (the others are zero and stay so).

    Returns the new positions' bounds (:func:`position_bounds`), which
    :func:`toystar.neighbours.cells.sort_by_cell` takes instead of a pass of
    its own."""
    return _drift(pos, vel, acc, half, dt, dim, True)


def position_bounds(pos, dim):
    """Smallest and largest value of each of the ``dim`` active position
    components, in one parallel pass: lo0, lo1, lo2, hi0, hi1, hi2, with
    (0, 0) for the components beyond ``dim`` (zero). The drift's pass
    without the drift, so the two agree to the bit (min and max do not
    depend on the order). ``pos`` stands in for the velocities, never read
    here, so that a run's positions and velocities (both component arrays,
    :func:`toystar.particles.component_array`) give the drift one signature
    for both uses, compiled once (a (0, 3) stand-in typed C-contiguous, a
    second signature: 1.1-1.7 s more of a cold run's compiling)."""
    return _drift(pos, pos, pos, 0.0, 0.0, dim, False)


@pjit
def _drift(pos, vel, acc, half, dt, dim, move):
    """:func:`kick_drift` (``move``) or :func:`position_bounds` alone."""
    lo0 = lo1 = lo2 = np.inf
    hi0 = hi1 = hi2 = -np.inf
    for i in prange(pos.shape[0]):
        if move:
            for k in range(3):
                if k < dim:  # (range(3) unrolls; range(dim) would not: 1.6x slower)
                    v = vel[i, k] + half * acc[i, k]
                    vel[i, k] = v
                    pos[i, k] += dt * v
        lo0 = min(lo0, pos[i, 0])
        hi0 = max(hi0, pos[i, 0])
        if dim >= 2:
            lo1 = min(lo1, pos[i, 1])
            hi1 = max(hi1, pos[i, 1])
        if dim == 3:
            lo2 = min(lo2, pos[i, 2])
            hi2 = max(hi2, pos[i, 2])
    if dim < 2:
        lo1 = hi1 = 0.0
    if dim < 3:
        lo2 = hi2 = 0.0
    return lo0, lo1, lo2, hi0, hi1, hi2


@pjit
def axpy1(y, a, x):
    """y += a x in place for (N,) arrays."""
    for i in prange(y.shape[0]):
        y[i] += a * x[i]


def leapfrog_kdk(p, dt, accelerate):
    """Leapfrog kick-drift-kick, report eqs. (12)-(14) as corrected (NOTES 6).

        v(t + dt/2) = v(t) + dt/2 a(t)
        r(t + dt)   = r(t) + dt v(t + dt/2)
        v(t + dt)   = v(t + dt/2) + dt/2 a(t + dt)

    The damping part of a(t + dt) is evaluated with v(t + dt/2), the
    velocity known when the acceleration is computed (the report's eq. 14
    approximation). Without damping the scheme is symplectic and time
    reversible, second order.

    With an evolved internal energy (``p.u`` and ``p.du`` set) u is kicked
    like v: u(t + dt/2) = u(t) + dt/2 du/dt(t), u(t + dt) = u(t + dt/2) +
    dt/2 du/dt(t + dt); so is a viscosity switch's alpha
    (:meth:`~toystar.particles.Particles.evolved`). ``accelerate(p, lag)`` is told the half step, so a
    scheme whose forces depend on v and u can predict them to t + dt, and
    makes the closing velocity kick with the external forces' pass.
    """
    half = 0.5 * dt
    p.bounds = kick_drift(p.pos, p.vel, p.acc, half, dt, p.dim)
    for value, rate in p.evolved():
        axpy1(value, half, rate)
    accelerate(p, half, half)
    for value, rate in p.evolved():  # (arrays of the new cell order)
        axpy1(value, half, rate)


INTEGRATORS = {
    "leapfrog": (leapfrog_kdk, 2),
}
