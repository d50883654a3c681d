"""The standard scheme: artificial viscosity and the energy equation.

Density: eq. (11) of the report, and its derivative d rho_i / d h_i for
the grad-h term Omega_i = 1 + h_i / (d rho_i) d rho_i / d h_i of an
adaptive h (Springel & Hernquist 2002, eq. 8; Price 2012, eq. 29). Between
the loops, the equation of state gives P,
pr = P / rho^2 and the sound speed c: the polytrope P = k rho^gamma, or the
ideal gas P = (gamma - 1) rho u of the evolved specific internal energy u
(:mod:`toystar.eos`). Force loop, with F_i = dW/dr(r_ij, h_i) / r_ij and
F_bar = (F_i + F_j) / 2 (so grad_i W = F (r_i - r_j)):

momentum (Price 2012, J. Comput. Phys. 231, 759, eqs. 34 and 101), with
pr = P / (Omega rho^2) (Omega = 1 for a fixed h)::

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

Fields: ``D = (rho, drho_dh, inv_h)``;
``F = (vel, pr, rho, cs, alpha, du, vsig, beta_over_alpha)`` with ``vel``
(N, 3) the velocities the forces see (the leapfrog's prediction) and ``du``,
``vsig`` (N,) outputs.
"""

import math

import numpy as np

from ... import eos
from ..._numba import prange
from ..build import interaction, particle_loop

# Bound by toystar.sph.build for each compiled copy.
K = None
DIM = 0
UNIFORM_H = False


# ---- density loop: eq. (11) and d rho / d h --------------------------------
@interaction
def density_start(i, D):
    return (D[2][i],)


@interaction
def density_zero():
    return (0.0, 0.0)


@interaction
def density_gather(s, ci, j, mj, dx, dy, dz, r, fi, dfi, D):
    """j's terms of rho_i and of d rho_i / d h_i (kernel shapes, normalised
    at the end): sum m_j f(q) and sum m_j (d f(q) + q f'(q)), q = r / h_i."""
    q = r * ci[0]
    return (s[0] + mj * fi, s[1] + mj * (DIM * fi + q * dfi))


@interaction
def density_both(s, ci, i, j, mi, mj, dx, dy, dz, r, fi, dfi, fj, dfj, D):
    qj = r * D[2][j]
    D[0][j] += mi * fj
    D[1][j] += mi * (DIM * fj + qj * dfj)
    q = r * ci[0]
    return (s[0] + mj * fi, s[1] + mj * (DIM * fi + q * dfi))


@interaction
def density_clear(i, D):
    D[0][i] = 0.0
    D[1][i] = 0.0


@interaction
def density_add(i, s, D):
    D[0][i] += s[0]
    D[1][i] += s[1]


@interaction
def density_finish(i, hi, D):
    """rho_i = sigma_d / h_i^d sum_j m_j f(q_ij) and
    d rho_i / d h_i = - sigma_d / h_i^(d+1) sum_j m_j (d f + q f')
    (the derivative of W = sigma_d h^-d f(r / h) at fixed r)."""
    norm = K.sigma(DIM) * D[2][i] ** DIM
    D[0][i] *= norm
    D[1][i] *= -norm * D[2][i]


# ---- force loop -------------------------------------------------------------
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


# ---- adaptive h: h_i = eta (m_i / rho_i)^(1/d) --------------------------------
@particle_loop
def newton_h(h, m, rho, drho_dh, eta, tol, h_max, lo, hi, h_new):
    """One Newton-Raphson step of h_i = eta (m_i / rho_i)^(1/d) for every
    particle (Price 2012, sec. 3.2.2), with a bisection fallback.

    Solves f(h) = rho_sum(h) - rho_h(h) = 0, rho_h = m (eta / h)^d, with
    f'(h) = d rho / d h + d rho_h / h. f < 0 means h is too small (the
    kernel holds too little mass): the bracket [lo, hi] (0 and inf to start)
    shrinks around the root at every step, and a Newton step that leaves it
    is replaced by bisection (or a doubling / halving while a side is
    open). h is capped at ``h_max`` (a particle that has left the gas keeps
    h_max and counts as converged). Writes ``h_new``; returns the number of
    particles whose step |h_new - h| exceeds ``tol`` h (0: converged, and
    rho, drho_dh belong to h).
    """
    n = h.shape[0]
    count = 0
    for i in prange(n):
        hi_ = h[i]
        rho_h = m[i] * (eta / hi_) ** DIM
        f = rho[i] - rho_h
        df = drho_dh[i] + DIM * rho_h / hi_
        if f < 0.0:
            lo[i] = max(lo[i], hi_)
        else:
            hi[i] = min(hi[i], hi_)
        step = hi_ - f / df if df > 0.0 else -1.0
        if not (lo[i] <= step <= hi[i]):  # (step = h at the root: kept, not bisected)
            if math.isinf(hi[i]):
                step = 2.0 * hi_
            elif lo[i] == 0.0:
                step = 0.5 * hi_
            else:
                step = 0.5 * (lo[i] + hi[i])
        step = min(step, h_max)
        h_new[i] = step
        if abs(step - hi_) > tol * hi_:
            count += 1
    return count


@particle_loop
def grad_h_omega(h, rho, drho_dh, pr):
    """pr_i /= Omega_i, Omega_i = 1 + h_i / (d rho_i) d rho_i / d h_i
    (Price 2012, eq. 29 with h = eta (m / rho)^(1/d))."""
    for i in prange(h.shape[0]):
        omega = 1.0 + h[i] / (DIM * rho[i]) * drho_dh[i]
        pr[i] /= omega


# ---- driver -----------------------------------------------------------------
def work_arrays(n):
    """Scratch of one force evaluation: ``pr`` = P / (Omega rho^2), sound
    speed ``cs``, d rho / d h."""
    return {"pr": np.empty(n), "cs": np.empty(n), "drho_dh": np.empty(n)}


def density(t, p, work, cfg):
    """The density loop: rho and d rho / d h into ``p.rho``, ``work["drho_dh"]``."""
    t.density((p.rho, work["drho_dh"], t.inv_h))


def forces(t, p, work, cfg, adaptive=False):
    """EOS, then the force loop: ``p.acc``, ``p.du``, ``p.vsig``. The forces
    see the predicted velocities ``p.vpred`` and, for the ideal gas, the
    predicted ``p.upred``; with ``adaptive`` the grad-h factor Omega."""
    gamma = cfg.resolved_gamma()
    if cfg.eos == "adiabatic":
        eos.adiabatic_state(p.rho, p.upred, gamma, p.pressure, work["pr"], work["cs"])
    else:
        eos.polytrope_state(p.rho, cfg.k, gamma, p.pressure, work["pr"], work["cs"])
    if adaptive:
        t.loops.scheme.grad_h_omega(p.h, p.rho, work["drho_dh"], work["pr"])
    beta_over_alpha = cfg.beta / cfg.alpha if cfg.alpha > 0 else 0.0
    F = (p.vpred, work["pr"], p.rho, work["cs"], p.alpha, p.du, p.vsig, beta_over_alpha)
    t.force(F, p.acc)


def accelerate(t, p, work, cfg):
    """One force evaluation at fixed h: :func:`density`, then :func:`forces`."""
    density(t, p, work, cfg)
    forces(t, p, work, cfg)
