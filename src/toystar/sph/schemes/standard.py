"""The standard scheme: artificial viscosity and the energy equation.

Density: eq. (11) of the report, as the report scheme (its functions are
used here unchanged). Between the loops, the equation of state gives P,
pr = P / rho^2 and the sound speed c: the polytrope P = k rho^gamma, or the
ideal gas P = (gamma - 1) rho u of the evolved specific internal energy u
(:mod:`toystar.eos`). Force loop, with F_i = dW/dr(r_ij, h_i) / r_ij and
F_bar = (F_i + F_j) / 2 (so grad_i W = F (r_i - r_j)):

momentum (Price 2012, J. Comput. Phys. 231, 759, eqs. 34 and 101, with
Omega = 1 for a fixed h)::

    a_i = - sum_j m_j [pr_i F_i + pr_j F_j + Pi_ij F_bar] (r_i - r_j)

energy (Price 2012, eqs. 35 and 102)::

    du_i/dt = sum_j m_j [pr_i F_i + Pi_ij F_bar / 2] v_ij . r_ij

with v_ij = v_i - v_j and r_ij = r_i - r_j, so that
d/dt [sum m v^2 / 2 + sum m u] = 0 pair by pair (docs/equations.md).

Artificial viscosity, Monaghan (1997, J. Comput. Phys. 136, 298, eq. 4.10)
in its signal-velocity form, for approaching pairs (w_ij = v_ij . r_ij / r_ij
< 0; zero otherwise)::

    Pi_ij = - v_sig,ij w_ij / rho_bar,   v_sig,ij = alpha_ij c_bar - beta_ij w_ij

c_bar = (c_i + c_j) / 2, rho_bar = (rho_i + rho_j) / 2,
alpha_ij = (alpha_i + alpha_j) / 2 and beta_ij = (beta / alpha) alpha_ij, so
that alpha and beta are the linear and quadratic coefficients of Monaghan &
Gingold (1983) (beta = 2 alpha by default) and a viscosity switch scales
both. This is Monaghan's Pi = -alpha v_sig w / (2 rho_bar) with
v_sig = c_i + c_j - (2 beta / alpha) w. Pi_ij >= 0, so the viscous term only
heats.

Signal speed for the Courant step (Monaghan 1997, sec. 4):
v_sig,i = max(2 c_i, max_j [c_i + c_j - 3 min(w_ij, 0)]).

Fields: ``D = (rho,)``;
``F = (vel, pr, rho, cs, alpha, du, vsig, beta_over_alpha)`` with ``vel``
(N, 3) the velocities the forces see (the leapfrog's prediction) and ``du``,
``vsig`` (N,) outputs.
"""

import numpy as np

from ... import eos
from ..build import interaction
from .report import (  # noqa: F401 (compiled into this scheme by build)
    density_add,
    density_both,
    density_clear,
    density_finish,
    density_gather,
    density_start,
    density_zero,
)

# Bound by toystar.sph.build for each compiled copy.
K = None
DIM = 0
UNIFORM_H = False


@interaction
def force_start(i, F):
    vel = F[0]
    vy = vel[i, 1] if DIM >= 2 else 0.0
    vz = vel[i, 2] if DIM == 3 else 0.0
    return (vel[i, 0], vy, vz, F[1][i], F[2][i], F[3][i], F[4][i])


@interaction
def force_zero():
    return (0.0, 0.0)


@interaction
def _pair(ci, j, dx, dy, dz, inv_r, fi, fj, F):
    """The pair's g (momentum), its terms of du_i/dt and du_j/dt per unit
    partner mass, and v_sig,ij."""
    vel = F[0]
    pr_j = F[1][j]
    c_j = F[3][j]
    vr = (ci[0] - vel[j, 0]) * dx
    if DIM >= 2:
        vr += (ci[1] - vel[j, 1]) * dy
    if DIM == 3:
        vr += (ci[2] - vel[j, 2]) * dz
    w = min(vr * inv_r, 0.0)  # approaching pairs only
    alpha_ij = 0.5 * (ci[6] + F[4][j])
    v_sig = alpha_ij * (0.5 * (ci[5] + c_j) - F[7] * w)
    pi_ij = -v_sig * w / (0.5 * (ci[4] + F[2][j]))
    fbar = 0.5 * (fi + fj)
    visc = pi_ij * fbar
    g = ci[3] * fi + pr_j * fj + visc
    du_i = (ci[3] * fi + 0.5 * visc) * vr
    du_j = (pr_j * fj + 0.5 * visc) * vr
    # neighbours only: a compact kernel's traversal also hands over the
    # candidates past the support, whose F_i = F_j = 0
    v_sig_pair = ci[5] + c_j - 3.0 * w if (fi != 0.0 or fj != 0.0) else 0.0
    return g, du_i, du_j, v_sig_pair


@interaction
def force_gather(s, ci, j, mj, dx, dy, dz, r, inv_r, fi, fj, F):
    """j's terms of i's acceleration (returned g), du_i/dt and v_sig,i."""
    g, du_i, du_j, vs = _pair(ci, j, dx, dy, dz, inv_r, fi, fj, F)
    return g, (s[0] + mj * du_i, max(s[1], vs))


@interaction
def force_both(s, ci, i, j, mi, mj, dx, dy, dz, r, inv_r, fi, fj, F):
    """Both sides of the pair: i's returned, j's du and v_sig added to F."""
    g, du_i, du_j, vs = _pair(ci, j, dx, dy, dz, inv_r, fi, fj, F)
    F[5][j] += mi * du_j
    F[6][j] = max(F[6][j], vs)
    return g, (s[0] + mj * du_i, max(s[1], vs))


@interaction
def force_clear(i, F):
    F[5][i] = 0.0
    F[6][i] = 2.0 * F[3][i]


@interaction
def force_add(i, s, F):
    F[5][i] += s[0]
    F[6][i] = max(F[6][i], s[1])


@interaction
def force_finish(i, F):
    pass


# ---- driver -----------------------------------------------------------------
def work_arrays(n):
    """Scratch of one force evaluation: ``pr`` = P / rho^2, sound speed ``cs``."""
    return {"pr": np.empty(n), "cs": np.empty(n)}


def accelerate(t, p, work, cfg):
    """One force evaluation: density (eq. 11) -> EOS -> pair accelerations,
    du/dt and v_sig into ``p.acc``, ``p.du``, ``p.vsig``. The forces see the
    predicted velocities ``p.vpred`` and, for the ideal gas, the predicted
    ``p.upred``."""
    t.density((p.rho,))
    gamma = cfg.resolved_gamma()
    if cfg.eos == "adiabatic":
        eos.adiabatic_state(p.rho, p.upred, gamma, p.pressure, work["pr"], work["cs"])
    else:
        eos.polytrope_state(p.rho, cfg.k, gamma, p.pressure, work["pr"], work["cs"])
    beta_over_alpha = cfg.beta / cfg.alpha if cfg.alpha > 0 else 0.0
    F = (p.vpred, work["pr"], p.rho, work["cs"], p.alpha, p.du, p.vsig, beta_over_alpha)
    t.force(F, p.acc)
